// AdmitSessions: new sessions are admitted while the predicted load stays
// within its bound, refused by name (load, backlog, retry hint) past it.
#include "server/segmenter/stream_admission.h"

#include <string>

#include "gtest/gtest.h"

namespace dtfcn::server {
namespace {

TEST(StreamAdmissionTest, AdmitsWhileThePredictedLoadStaysWithinItsBound) {
  // 100 sessions keep the scheduler busy 40 % of the time: 0.004 each.
  const StreamLoad load{.busy = 0.4, .sessions = 100, .backlog = absl::Milliseconds(2), .busy_per_session = 0.004};
  const StreamAdmissionOptions options{.max_load = 0.8};
  EXPECT_TRUE(AdmitSessions(load, 100, 1, options).ok());
  EXPECT_TRUE(AdmitSessions(load, 100, 100, options).ok()) << "0.8 exactly is within";
  const absl::Status refused = AdmitSessions(load, 100, 101, options);
  EXPECT_EQ(refused.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(refused.message(),
            "live streams are at capacity: 101 more session(s) beside 100 would load the server to 0.80, over its "
            "bound of 0.80 (now 0.40, with 100 sessions stepping); retry in 2s or on another replica");
  // Eight performers of one capture count as eight sessions.
  EXPECT_EQ(AdmitSessions(load, 195, 8, options).code(), absl::StatusCode::kResourceExhausted);
  EXPECT_TRUE(AdmitSessions(load, 190, 8, options).ok());
}

TEST(StreamAdmissionTest, ABacklogUnderLoadRefusesEveryNewSession) {
  const StreamLoad late{.busy = 0.45, .sessions = 50, .backlog = absl::Milliseconds(35), .busy_per_session = 0.009};
  const absl::Status refused = AdmitSessions(late, 50, 1, {.max_backlog = absl::Milliseconds(20)});
  EXPECT_EQ(refused.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(std::string(refused.message()).find("sessions wait up to 35ms for their steps (bound 20ms"),
            std::string::npos) << refused.message();
  // The same wait with the scheduler nearly idle (one slow step, the process paused) admits.
  const StreamLoad paused{.busy = 0.05, .sessions = 1, .backlog = absl::Milliseconds(560), .busy_per_session = 0.05};
  EXPECT_TRUE(AdmitSessions(paused, 1, 1, {.max_backlog = absl::Milliseconds(20)}).ok());
}

// A cost per session measured in a transient (streams ending together,
// each a large flush; refused configs retrying) would keep a nearly idle
// server refusing for ever: 12 sessions at 0.05 predict 0.85 for 17. The
// prediction refuses only from half the bound on.
TEST(StreamAdmissionTest, AnInflatedCostPerSessionDoesNotLockANearlyIdleServer) {
  const StreamAdmissionOptions options{.max_load = 0.8};
  const StreamLoad idle{.busy = 0.05, .sessions = 12, .backlog = absl::Milliseconds(1), .busy_per_session = 0.05};
  EXPECT_TRUE(AdmitSessions(idle, 12, 5, options).ok());
  const StreamLoad loaded{.busy = 0.4, .sessions = 8, .backlog = absl::Milliseconds(1), .busy_per_session = 0.05};
  EXPECT_EQ(AdmitSessions(loaded, 12, 5, options).code(), absl::StatusCode::kResourceExhausted);
}

TEST(StreamAdmissionTest, AnUnmeasuredLoadOrAZeroBoundAdmits) {
  EXPECT_TRUE(AdmitSessions(StreamLoad{}, 5000, 100, {}).ok()) << "no session has stepped yet: nothing to predict from";
  const StreamLoad full{.busy = 1, .sessions = 10, .backlog = absl::Seconds(1), .busy_per_session = 0.1};
  EXPECT_TRUE(AdmitSessions(full, 10, 1, {.max_load = 0}).ok());
}

// A cold server has measured nothing: it admits one window's worth of new
// sessions (64, or as many as the last window stepped), then waits for the
// next window's measurement; one config always passes in a fresh window.
TEST(StreamAdmissionTest, ABurstOfNewSessionsIsAdmittedInStepsTheLoadIsMeasuredBetween) {
  StreamAdmission admission({.min_sessions_per_window = 64});
  StreamLoad cold{.window = 0};
  absl::Duration retry;
  for (int i = 0; i < 8; ++i) EXPECT_TRUE(admission.Admit(cold, 8 * i, 8, &retry).ok()) << "stream " << i;
  const absl::Status refused = admission.Admit(cold, 64, 8, &retry);
  EXPECT_EQ(refused.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(refused.message(),
            "live streams are starting up: 64 session(s) were admitted in the last 500ms, at most 64 until their load "
            "is measured; retry in 500ms");
  EXPECT_EQ(retry, absl::Milliseconds(500)) << "the next window admits more";
  // The next window stepped those 64, which send labels now: up to 64 more.
  StreamLoad measured{.busy = 0.064, .sessions = 64, .warm_sessions = 64, .busy_per_session = 0.001, .window = 1};
  EXPECT_TRUE(admission.Admit(measured, 64, 64, &retry).ok());
  EXPECT_FALSE(admission.Admit(measured, 128, 1, &retry).ok());
  // A capture larger than the slow start's step still passes alone in a fresh window.
  StreamLoad next = measured;
  next.window = 2;
  EXPECT_TRUE(admission.Admit(next, 128, 100, &retry).ok());
  // A refusal by load names its own, longer, hint.
  StreamLoad full{.busy = 0.8, .sessions = 800, .warm_sessions = 800, .busy_per_session = 0.001, .window = 3};
  // Sessions still filling their lookahead do not widen the slow start.
  StreamAdmission fresh({.min_sessions_per_window = 64});
  StreamLoad filling{.busy = 0.1, .sessions = 200, .warm_sessions = 0, .busy_per_session = 0.0005, .window = 7};
  EXPECT_TRUE(fresh.Admit(filling, 200, 60, &retry).ok());
  EXPECT_FALSE(fresh.Admit(filling, 260, 10, &retry).ok());
  EXPECT_FALSE(admission.Admit(full, 800, 8, &retry).ok());
  EXPECT_EQ(retry, absl::Seconds(2));
}

}  // namespace
}  // namespace dtfcn::server

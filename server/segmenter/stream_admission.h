// Admission of live sessions by measured load, not by a fixed count: the
// stream scheduler measures how busy it is and how long woken sessions
// wait for their step (StreamLoad); a stream config that would push the
// sessions already admitted past their delay bound is refused with
// RESOURCE_EXHAUSTED naming the load and when to retry, so that overload
// sheds new work instead of making every session lag.
#ifndef DTFCN_SERVER_SEGMENTER_STREAM_ADMISSION_H_
#define DTFCN_SERVER_SEGMENTER_STREAM_ADMISSION_H_

#include <cstdint>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"

namespace dtfcn::server {

// The stream scheduler measures its load over windows this long: short
// enough that admission sees a burst of new sessions soon, long enough to
// hold many steps.
inline constexpr absl::Duration kStreamLoadWindow = absl::Milliseconds(500);

// The stream scheduler's load over its last full window.
struct StreamLoad {
  // The larger of the share of the window the scheduler thread spent
  // stepping and the process's CPU time over the window on the cores it
  // may use (gRPC's threads and the inference pool share those cores).
  double busy = 0;
  int64_t sessions = 0;           // distinct engine sessions stepped in the window
  int64_t warm_sessions = 0;      // ... of them past their lookahead (sending final labels)
  absl::Duration backlog;         // the longest a woken session waited for its step
  // The cost of a session: busy / sessions of each window that stepped
  // any, rising at once and falling by a tenth of the gap per window (a
  // half-life of ~3.3 s: a session costs less before its lookahead has
  // filled and it sends no labels yet), kept through idle windows, so it is
  // known before the next burst.
  double busy_per_session = 0;
  int64_t window = -1;  // which window (counts up); -1 before the first
};

struct StreamAdmissionOptions {
  // The load the admitted sessions may reach (0: no admission by load).
  // Below 1: a step's time varies, and a scheduler always at work lags.
  double max_load = 0.8;
  // Sessions already wait this long for their steps, with the scheduler
  // busy at least half of max_load: admit nobody more.
  absl::Duration max_backlog = absl::Milliseconds(20);
  // The retry hint of a refusal by load; one by the slow start below says
  // one window (the next admits more).
  absl::Duration retry_after = absl::Seconds(2);
  // Slow start: sessions admitted per load window at most max(this, the
  // warm sessions of the last window), so the measured load catches up with
  // a burst of new sessions (a cold server has measured nothing, and a new
  // session shows its whole cost only once it sends labels) before the next
  // burst is admitted. The first config of a window always passes this test.
  int64_t min_sessions_per_window = 64;
};

// OK if `adding` sessions beside `others` admitted ones keep the predicted
// load (busy_per_session × all of them) within max_load and the backlog
// within max_backlog; else RESOURCE_EXHAUSTED saying which, with the load,
// and "retry in N s". Both refuse only while busy is at least half of
// max_load: a server below that admits (paced by StreamAdmission's slow
// start). A load never measured admits.
absl::Status AdmitSessions(const StreamLoad& load, int64_t others, int64_t adding,
                           const StreamAdmissionOptions& options);

// AdmitSessions plus the slow start, for the configs of every stream (any thread).
class StreamAdmission {
 public:
  explicit StreamAdmission(StreamAdmissionOptions options) : options_(options) {}
  // As AdmitSessions; a refusal sets `retry_after` to the delay its message names.
  absl::Status Admit(const StreamLoad& load, int64_t others, int64_t adding, absl::Duration* retry_after);
  const StreamAdmissionOptions& options() const { return options_; }

 private:
  const StreamAdmissionOptions options_;
  absl::Mutex mu_;
  int64_t window_ ABSL_GUARDED_BY(mu_) = -2;  // the window admitted_ counts in
  int64_t admitted_ ABSL_GUARDED_BY(mu_) = 0;
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_SEGMENTER_STREAM_ADMISSION_H_

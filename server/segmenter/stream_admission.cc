#include "server/segmenter/stream_admission.h"

#include <algorithm>

#include "absl/strings/str_format.h"
#include "model/util/status_macros.h"

namespace dtfcn::server {

absl::Status AdmitSessions(const StreamLoad& load, int64_t others, int64_t adding,
                           const StreamAdmissionOptions& options) {
  if (options.max_load <= 0) return absl::OkStatus();
  const std::string retry = absl::StrFormat("; retry in %s or on another replica",
                                            absl::FormatDuration(options.retry_after));
  // A backlog with the scheduler mostly idle is one slow step or the machine
  // pausing the process, not sessions out-running it: it refuses only with load.
  if (load.backlog > options.max_backlog && load.busy >= options.max_load / 2) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "live streams are at capacity: sessions wait up to %s for their steps (bound %s; the server is loaded to "
        "%.2f with %d sessions)%s",
        absl::FormatDuration(absl::Trunc(load.backlog, absl::Microseconds(100))),
        absl::FormatDuration(options.max_backlog), load.busy, load.sessions, retry));
  }
  // The prediction refuses only a server that is loaded now: a cost per
  // session measured in a transient (a burst of streams warming up or
  // ending together, refusals) would otherwise keep a nearly idle server
  // refusing. Below half the bound the slow start paces new sessions.
  const double predicted = load.busy_per_session * static_cast<double>(others + adding);
  if (predicted > options.max_load && load.busy >= options.max_load / 2) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "live streams are at capacity: %d more session(s) beside %d would load the server to %.2f, over its "
        "bound of %.2f (now %.2f, with %d sessions stepping)%s",
        adding, others, predicted, options.max_load, load.busy, load.sessions, retry));
  }
  return absl::OkStatus();
}

absl::Status StreamAdmission::Admit(const StreamLoad& load, int64_t others, int64_t adding,
                                    absl::Duration* retry_after) {
  *retry_after = options_.retry_after;
  RETURN_IF_ERROR(AdmitSessions(load, others, adding, options_));
  if (options_.max_load <= 0) return absl::OkStatus();
  absl::MutexLock lock(&mu_);
  if (load.window != window_) {
    window_ = load.window;
    admitted_ = 0;
  }
  const int64_t allowed = std::max(options_.min_sessions_per_window, load.warm_sessions);
  if (admitted_ > 0 && admitted_ + adding > allowed) {
    *retry_after = kStreamLoadWindow;
    return absl::ResourceExhaustedError(absl::StrFormat(
        "live streams are starting up: %d session(s) were admitted in the last %s, at most %d until their load is "
        "measured; retry in %s",
        admitted_, absl::FormatDuration(kStreamLoadWindow), allowed, absl::FormatDuration(*retry_after)));
  }
  admitted_ += adding;
  return absl::OkStatus();
}

}  // namespace dtfcn::server

// The exit codes of `dtfcn`, documented in `dtfcn --help` and the README:
//   0  everything asked was done
//   1  not all done: some inputs failed (each listed on stderr), or the
//      command's work failed (a training job failed or was cancelled)
//   2  usage error: an unknown command or flag, a bad flag value, a missing operand
//   3  a service is unreachable or not serving (UNAVAILABLE), so nothing
//      or not everything could be done; rerun when it is back
#ifndef DTFCN_CLIENT_CLI_EXIT_CODE_H_
#define DTFCN_CLIENT_CLI_EXIT_CODE_H_

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace dtfcn::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailed = 1;
inline constexpr int kExitUsage = 2;
inline constexpr int kExitUnavailable = 3;

// The text of the list above, for `dtfcn --help`.
extern const char kExitCodesHelp[];

// An INVALID_ARGUMENT that means the command line is wrong (exit 2), as
// opposed to an input the command read (a malformed file: exit 1).
absl::Status UsageError(absl::string_view message);
bool IsUsageError(const absl::Status& status);

int ExitCodeOf(const absl::Status& status);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_EXIT_CODE_H_

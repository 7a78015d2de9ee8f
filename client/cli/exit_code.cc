#include "client/cli/exit_code.h"

#include "absl/strings/cord.h"

namespace dtfcn::cli {
namespace {

constexpr absl::string_view kUsagePayload = "dtfcn.cli/usage";

}  // namespace

const char kExitCodesHelp[] =
    "Exit codes: 0 all done; 1 some inputs failed (listed on stderr) or the command's work failed;\n"
    "2 usage error; 3 a service unreachable or not serving.";

absl::Status UsageError(absl::string_view message) {
  absl::Status status = absl::InvalidArgumentError(message);
  status.SetPayload(kUsagePayload, absl::Cord());
  return status;
}

bool IsUsageError(const absl::Status& status) { return status.GetPayload(kUsagePayload).has_value(); }

int ExitCodeOf(const absl::Status& status) {
  if (status.ok()) return kExitOk;
  if (IsUsageError(status)) return kExitUsage;
  if (absl::IsUnavailable(status)) return kExitUnavailable;
  return kExitFailed;
}

}  // namespace dtfcn::cli

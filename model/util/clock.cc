#include "model/util/clock.h"

#include "absl/time/clock.h"
#include "absl/time/time.h"

namespace dtfcn {

std::string NowRfc3339() { return absl::FormatTime("%Y-%m-%dT%H:%M:%SZ", absl::Now(), absl::UTCTimeZone()); }

}  // namespace dtfcn

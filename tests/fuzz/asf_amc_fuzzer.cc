// libFuzzer target for the ASF/AMC reader and the automatic skeleton map. An
// input is an ASF skeleton and an AMC take, split at the first line "%%"
// (no such line: all ASF, no frames). Each must be refused with
// INVALID_ARGUMENT / RESOURCE_EXHAUSTED or read into a valid Motion, which
// then maps onto the canonical body or is refused the same way.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "absl/strings/string_view.h"
#include "model/encode/body.h"
#include "model/io/motion_file.h"

namespace {

bool IsRefusal(const absl::Status& s) {
  return s.code() == absl::StatusCode::kInvalidArgument || s.code() == absl::StatusCode::kResourceExhausted;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const absl::string_view input(reinterpret_cast<const char*>(data), size);
  const size_t split = input.find("\n%%\n");
  const absl::string_view asf = input.substr(0, split);
  const absl::string_view amc = split == absl::string_view::npos ? absl::string_view() : input.substr(split + 4);
  // Small limits keep each run fast; the limit checks themselves are exercised too.
  dtfcn::MotionReadOptions options;
  options.max_frames = 2048;
  options.max_joints = 256;
  auto motion = dtfcn::ParseAmcMotion(amc, asf, "fuzz.amc", "fuzz.asf", options);
  if (!motion.ok()) {
    if (!IsRefusal(motion.status())) std::abort();
    return 0;
  }
  if (!dtfcn::ValidateMotion(*motion).ok()) std::abort();
  if (motion->num_end_sites() != static_cast<int>(motion->end_sites.names.size())) std::abort();
  auto canonical = dtfcn::MapToCanonicalBody(*motion, nullptr);
  if (!canonical.ok() && canonical.status().code() != absl::StatusCode::kInvalidArgument) std::abort();
  if (canonical.ok() && canonical->num_frames != motion->num_frames) std::abort();
  return 0;
}

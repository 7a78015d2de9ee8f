// libFuzzer target for the BVH reader. Any input must either be refused with
// INVALID_ARGUMENT or parse into a clip that survives forward kinematics and
// a write/read round trip unchanged.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "absl/strings/string_view.h"
#include "model/io/bvh.h"
#include "model/io/kinematics.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const absl::string_view text(reinterpret_cast<const char*>(data), size);
  // Small limits keep each run fast; the limit checks themselves are exercised too.
  const dtfcn::BvhReadOptions options{.max_joints = 256, .max_depth = 64, .max_frames = 4096,
                                      .max_values = 1 << 20};
  auto clip = dtfcn::ParseBvh(text, "fuzz.bvh", options);
  if (!clip.ok()) {
    if (clip.status().code() != absl::StatusCode::kInvalidArgument &&
        clip.status().code() != absl::StatusCode::kResourceExhausted) {
      std::abort();
    }
    return 0;
  }
  auto motion = dtfcn::ForwardKinematics(*clip);
  if (!motion.ok() && clip->skeleton.joints.size() > 0) std::abort();
  const std::string written = dtfcn::WriteBvh(*clip);
  auto again = dtfcn::ParseBvh(written, "rewritten.bvh", options);
  if (!again.ok()) std::abort();
  if (again->values != clip->values || again->num_frames != clip->num_frames ||
      again->skeleton.joints.size() != clip->skeleton.joints.size()) {
    std::abort();
  }
  return 0;
}

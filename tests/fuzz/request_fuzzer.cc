// libFuzzer target for the Segment request path up to the forward pass: the
// bytes as a serialized dtfcn.v1.SegmentRequest, its Motion (BVH bytes or
// packed positions) converted as the server does (MotionFromProto). Refused
// inputs get INVALID_ARGUMENT or RESOURCE_EXHAUSTED; accepted ones are a
// well-formed motion (finite positions, [frames, joints, 3], within limits).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "dtfcn/v1/segmenter.pb.h"
#include "model/io/motion_proto.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  dtfcn::v1::SegmentRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return 0;
  // Small limits keep each run fast; the limit checks themselves are exercised too.
  const dtfcn::MotionLimits limits{.max_frames = 4096, .max_joints = 256};
  auto motion = dtfcn::MotionFromProto(request.motion(), limits);
  if (!motion.ok()) {
    const absl::StatusCode code = motion.status().code();
    if (code != absl::StatusCode::kInvalidArgument && code != absl::StatusCode::kResourceExhausted) std::abort();
    return 0;
  }
  const int64_t joints = motion->num_joints();
  if (motion->num_frames < 1 || motion->num_frames > limits.max_frames) std::abort();
  if (joints < 1 || joints > limits.max_joints) std::abort();
  if (static_cast<int64_t>(motion->positions.size()) != motion->num_frames * joints * 3) std::abort();
  for (float v : motion->positions) {
    if (!std::isfinite(v)) std::abort();
  }
  if (!(motion->frame_rate > 0) || !std::isfinite(motion->frame_rate)) std::abort();
  return 0;
}

// libFuzzer target for the Segment request path up to the forward pass: the
// bytes as a serialized dtfcn.v1.SegmentRequest, its Motion (BVH bytes or
// packed positions) converted as the server does (MotionFromProto), checked
// against the model's rate and frame limit (CheckResampledLength), then
// encoded as Servable::Encode does for a four-joint model at 60 Hz, or for a
// model of the canonical body through the request's skeleton map (joint
// mapping or skeleton map, resampling, body-frame features) and the model's frames mapped
// back to the caller's (ResampleLabels). Refused inputs get INVALID_ARGUMENT
// or RESOURCE_EXHAUSTED; accepted ones are a well-formed motion (finite
// positions within ±kMaxCoordinate, [frames, joints, 3], within limits) and
// a finite motion image of the length the limit allows, every caller frame
// mapped to a model frame.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <optional>
#include <string>
#include <vector>

#include "dtfcn/v1/segmenter.pb.h"
#include "model/encode/body.h"
#include "model/encode/encode.h"
#include "model/io/motion_proto.h"

namespace {

bool Refused(const absl::Status& status) {
  return status.code() == absl::StatusCode::kInvalidArgument || status.code() == absl::StatusCode::kResourceExhausted;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  dtfcn::v1::SegmentRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return 0;
  // Small limits keep each run fast; the limit checks themselves are exercised too.
  const dtfcn::MotionLimits limits{.max_frames = 4096, .max_joints = 256};
  auto motion = dtfcn::MotionFromProto(request.motion(), limits);
  if (!motion.ok()) {
    if (!Refused(motion.status())) std::abort();
    return 0;
  }
  const int64_t joints = motion->num_joints();
  if (motion->num_frames < 1 || motion->num_frames > limits.max_frames) std::abort();
  if (joints < 1 || joints > limits.max_joints) std::abort();
  if (static_cast<int64_t>(motion->positions.size()) != motion->num_frames * joints * 3) std::abort();
  for (float v : motion->positions) {
    if (!std::isfinite(v) || std::abs(v) > dtfcn::kMaxCoordinate) std::abort();
  }
  if (!(motion->frame_rate > 0) || !std::isfinite(motion->frame_rate)) std::abort();

  // The model's side, as the server runs it before the forward pass: a model
  // of its own four joints, or (include_probabilities set) of the canonical
  // body, through request.skeleton_map (a map's name or text) or the best built-in map.
  const bool canonical = request.include_probabilities();
  static const std::vector<std::string> kOwnJoints = {"Hips", "Spine", "LeftUpLeg", "RightUpLeg"};
  const std::vector<std::string>& kModelJoints = canonical ? dtfcn::CanonicalPoints() : kOwnJoints;
  constexpr double kModelRate = 60;
  static const dtfcn::NormalizationStats kOwnStats =
      *dtfcn::DefaultStatsLayout(kOwnJoints, dtfcn::BodyFrame::kBodyFrame);
  static const dtfcn::NormalizationStats kCanonicalStats =
      *dtfcn::DefaultStatsLayout(dtfcn::CanonicalPoints(), dtfcn::BodyFrame::kBodyFrame);
  const dtfcn::NormalizationStats& kStats = canonical ? kCanonicalStats : kOwnStats;
  std::optional<dtfcn::SkeletonMap> map;
  if (canonical && !request.skeleton_map().empty()) {
    auto parsed = dtfcn::SkeletonMapFromSpec(request.skeleton_map(), "skeleton_map");
    if (!parsed.ok()) {
      if (parsed.status().code() != absl::StatusCode::kInvalidArgument) std::abort();
      return 0;
    }
    // What the parser accepts, it writes out and reads back the same.
    auto again = dtfcn::ParseSkeletonMap(dtfcn::FormatSkeletonMap(*parsed), "formatted");
    if (!again.ok() || again->sources != parsed->sources || again->up != parsed->up) std::abort();
    map = *std::move(parsed);
  }
  if (const absl::Status s = dtfcn::CheckResampledLength(*motion, kModelRate, limits.max_frames); !s.ok()) {
    if (!Refused(s)) std::abort();
    return 0;
  }
  auto mapped = dtfcn::MapToModelBody(*motion, canonical ? dtfcn::kCanonicalBody : "", kModelJoints,
                                      map ? &*map : nullptr);
  if (!mapped.ok()) {
    if (mapped.status().code() != absl::StatusCode::kInvalidArgument) std::abort();
    return 0;
  }
  const dtfcn::MotionImage image = dtfcn::EncodeMotion(dtfcn::ResampleMotion(*mapped, kModelRate), kStats);
  const int64_t model_frames = dtfcn::ResampledLength(motion->num_frames, motion->frame_rate, kModelRate);
  if (image.frames != model_frames || image.frames < 1 || image.frames > limits.max_frames) std::abort();
  if (image.joints != static_cast<int>(kModelJoints.size())) std::abort();
  if (static_cast<int64_t>(image.data.size()) != 3 * image.joints * image.frames) std::abort();
  for (float v : image.data) {
    if (!std::isfinite(v)) std::abort();
  }
  std::vector<int> model_index(static_cast<size_t>(image.frames));
  for (int64_t t = 0; t < image.frames; ++t) model_index[t] = static_cast<int>(t);
  const std::vector<int> source =
      dtfcn::ResampleLabels(model_index, kModelRate, motion->frame_rate, motion->num_frames);
  if (static_cast<int64_t>(source.size()) != motion->num_frames) std::abort();
  for (int m : source) {
    if (m < 0 || m >= image.frames) std::abort();
  }
  return 0;
}

// From a Motion to the network's input "motion image" [1, 3, J, T]:
// joint mapping by name, resampling to the model's frame rate, and
// normalisation with statistics fitted on training data. Also the reverse
// resampling of per-frame labels back to the caller's rate.
//
// Plain floats only: this header is included by the server and the CLI and
// must not pull in LibTorch.
#ifndef DTFCN_MODEL_ENCODE_ENCODE_H_
#define DTFCN_MODEL_ENCODE_ENCODE_H_

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "model/io/motion.h"

namespace dtfcn {
namespace v1 {
class NormalizationStats;
}

// Channels-first image, data[(axis * joints + joint) * frames + frame].
struct MotionImage {
  int joints = 0;
  int64_t frames = 0;
  std::vector<float> data;
  float at(int axis, int joint, int64_t frame) const {
    return data[(static_cast<int64_t>(axis) * joints + joint) * frames + frame];
  }
};

// Reorders/selects the joints of `motion` to `target` (by exact name).
// INVALID_ARGUMENT listing every missing joint by name.
absl::StatusOr<Motion> MapJoints(const Motion& motion, const std::vector<std::string>& target);

// Rates within 1e-4 of each other count as equal, so that a file whose frame
// time is written as 0.0083333 is taken as 120 Hz and not resampled.
bool SameFrameRate(double a, double b);

// A take is upsampled to the model's rate at most this many times: every
// source frame becomes up to that many model frames, so a rate near zero
// would ask for an unbounded number of them.
inline constexpr double kMaxUpsampling = 20;
// INVALID_ARGUMENT unless `from_rate` is a positive number and at least
// `to_rate` / kMaxUpsampling. Every caller of the resampling below checks it
// first for a rate that came from outside (a request, a stream, a dataset).
absl::Status CheckResampling(double from_rate, double to_rate);
// CheckResampling, then RESOURCE_EXHAUSTED if the take is more than
// `max_frames` frames at `to_rate`: the forward pass runs at the model's
// rate, so a frame limit must hold there too.
absl::Status CheckResampledLength(const Motion& motion, double to_rate, int64_t max_frames);

// Number of frames a take of `frames` frames has at another rate: the frames
// that fit in the same duration, at least 1.
int64_t ResampledLength(int64_t frames, double from_rate, double to_rate);
// Linear interpolation of positions to `to_rate`.
Motion ResampleMotion(const Motion& motion, double to_rate);
// Per-frame labels (or any per-frame value) from frames at `from_rate` to
// `to_frames` frames at `to_rate`: each target frame takes the nearest source frame in time.
// The frame at `from_rate` nearest in time to `frame` at `to_rate` (unclamped).
int64_t NearestSourceFrame(int64_t frame, double from_rate, double to_rate);
// The same, within the `source_frames` frames a take has (the last for a
// frame past its end); unclamped while the count is not known (< 0). The one
// mapping of labels back to a caller's rate, for Segment and streams alike.
int64_t NearestSourceFrameOf(int64_t frame, double from_rate, double to_rate, int64_t source_frames);
std::vector<int> ResampleLabels(std::span<const int> labels, double from_rate, double to_rate,
                                int64_t to_frames);

enum class BodyFrame { kRootRelative = 1, kBodyFrame = 2 };

struct NormalizationStats {
  BodyFrame frame = BodyFrame::kBodyFrame;
  int root_joint = 0;
  int left_hip_joint = -1;
  int right_hip_joint = -1;
  std::vector<float> offset;  // 3 J, index joint * 3 + axis
  std::vector<float> scale;   // 3 J
};

void StatsToProto(const NormalizationStats& stats, v1::NormalizationStats* proto);
// Validates sizes against `num_joints`.
absl::StatusOr<NormalizationStats> StatsFromProto(const v1::NormalizationStats& proto,
                                                  int num_joints);

// Finds the root (first joint) and the hip pair by name in `joint_names`.
// BODY_FRAME needs a left/right hip pair (LeftUpLeg/RightUpLeg, LeftHip/RightHip, ...).
absl::StatusOr<NormalizationStats> DefaultStatsLayout(const std::vector<std::string>& joint_names,
                                                      BodyFrame frame);

// Features before scaling, [T, J, 3] like Motion::positions; all motions must
// have the stats' skeleton (joint order). Frame t depends on frames t-1 and t only.
std::vector<float> BodyFeatures(const Motion& motion, const NormalizationStats& layout);

// What BodyFeatures carries from one frame to the next, so that a stream can
// compute the same features one frame at a time.
struct BodyFeatureState {
  bool has_previous = false;
  double heading = 0, root_x = 0, root_z = 0;
};
// Features of one frame: `positions` is [J, 3], `features` receives [J, 3].
void FrameFeatures(const float* positions, int num_joints, const NormalizationStats& layout,
                   BodyFeatureState* state, float* features);
// One encoded column of the motion image: scaled features in [axis][joint]
// order (3 J floats); kAbsentFeature where a position is NaN.
void EncodeFrame(const float* positions, int num_joints, const NormalizationStats& stats,
                 BodyFeatureState* state, float* column);

// The encoded value of a point the take does not give (a NaN position, e.g.
// the upper body of a lower-body marker set): outside the [0, 1] that
// normalisation maps training data to, so that a network trained with such
// takes can tell "absent" from any position.
inline constexpr float kAbsentFeature = -1.0f;

// Fits offset/scale (min-max to [0, 1]) on the features of `motions`
// (NaN features, of absent points, are left out).
absl::StatusOr<NormalizationStats> FitNormalization(std::span<const Motion* const> motions,
                                                    NormalizationStats layout);

// Features, scaled, transposed to a [3, J, T] image.
MotionImage EncodeMotion(const Motion& motion, const NormalizationStats& stats);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_ENCODE_ENCODE_H_

// Synthetic labelled motion capture: a humanoid that stands, walks (with
// begin/end steps), turns in place and reaches/retrieves, with the paper's ten
// labels; on request also jumps, runs and sits down (labelled beyond the ten). Deterministic by seed. The default skeleton is the CMU 31-joint one
// (same names, hierarchy and offsets as the CMU BVH conversions); any BVH
// hierarchy with recognisable leg and arm joint names can be animated instead.
#ifndef DTFCN_MODEL_SYNTH_SYNTH_H_
#define DTFCN_MODEL_SYNTH_SYNTH_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "model/io/bvh.h"
#include "model/io/labels.h"

namespace dtfcn {

// The stance knee's flexion at mid-step in the generator's walk, degrees.
inline constexpr double kDefaultStanceKneeDegrees = 6;

struct SynthOptions {
  int num_sequences = 70;
  uint64_t seed = 1;
  double frame_rate = 60.0;
  int64_t min_frames = 600;
  int64_t max_frames = 1500;
  // Standard deviation of the sensor noise added to rotation channels (degrees)
  // and to the root position (skeleton units). The per-sequence level is drawn
  // from [0.5, 1.5] times these.
  double rotation_noise_degrees = 0.6;
  double position_noise = 0.05;
  // Peak knee flexion of the stance leg over a walking step, in degrees
  // beyond the knee's rest angle. Real walkers bend it 15-20 degrees after
  // heel strike; away from the default the pelvis moves down (or up) by what
  // keeps the stance foot on the floor. The default keeps the takes as they were.
  double stance_knee_degrees = kDefaultStanceKneeDegrees;
  // Skeleton to animate; empty = CmuSkeleton().
  std::optional<BvhSkeleton> skeleton;
  // Motions beyond the paper's, off by default (ExtraMotionNames()): each
  // named one is planned beside the others and labelled with its own name,
  // after the paper's ten labels. For motion a model has never seen.
  std::vector<std::string> extra_motions;
  // Paper motions left out ("turn", or "reach" for reach and retrieve): never planned, their labels stay in the label set.
  // For training a model that has not seen them.
  std::vector<std::string> without;
};

// "jump" (a standing jump, forward or on the spot), "run" (a bout of
// running strides), "sit_down" (sits on an unseen seat, stays, stands up).
const std::vector<std::string>& ExtraMotionNames();
// The label set of a dataset made with `options`: the paper's ten, then the
// extra motions in ExtraMotionNames() order. INVALID_ARGUMENT names an
// unknown motion.
absl::StatusOr<std::vector<std::string>> SynthLabelNames(const SynthOptions& options);

struct SynthSequence {
  BvhClip clip;
  std::vector<int> labels;  // class index (PaperLabelNames order) per frame
};

// The CMU 31-joint skeleton, channels "Zrotation Yrotation Xrotation" (root
// also has X/Y/Z position), in file order.
BvhSkeleton CmuSkeleton();

// Sequence `index` of the dataset described by `options`; the same options
// and index always give the same sequence.
absl::StatusOr<SynthSequence> SynthesizeSequence(const SynthOptions& options, int index);

// Writes <dir>/seq_NNN.bvh + seq_NNN.segments for every sequence and a
// manifest.json (written last, so an interrupted run leaves no manifest).
absl::Status WriteSynthDataset(const std::string& dir, const SynthOptions& options,
                               const std::string& source_description);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_SYNTH_SYNTH_H_

// Ground-truth step labels from a C3D's gait events (heel strikes), so that a
// lab's own annotations score a model (`dtfcn-trainer eval`, datasets).
//
// The rule, "heel strike to heel strike": a step of one foot runs from the
// other foot's heel strike to its own heel strike. That is the half gait
// cycle in which that foot swings from behind the body to in front of it
// (its toe-off and swing lie inside), and it is how the synthetic generator
// defines left_step / right_step: steps that tile the walk with no gap, each
// ending when the swinging foot lands. Frames before the first heel strike
// belong to the step that ends there; frames after the last one to the
// other foot's step, which has begun. Toe-off events are not needed.
#ifndef DTFCN_MODEL_IO_GAIT_H_
#define DTFCN_MODEL_IO_GAIT_H_

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/io/c3d.h"

namespace dtfcn {

// The name DatasetManifest.Sequence.labels_from_events gives this rule.
inline constexpr char kGaitStepsRule[] = "gait_steps";

struct HeelStrike {
  double time_s = 0;
  bool left = false;
};

// Heel strikes among `events`, in time order: labels "LHS"/"RHS" (the
// 4-character header style of Qualisys), or context "Left"/"Right" with
// label "Foot Strike" (Vicon Nexus). INVALID_ARGUMENT (naming `source`) if
// there are none or two in a row are of the same foot.
absl::StatusOr<std::vector<HeelStrike>> HeelStrikes(const std::vector<C3dEvent>& events, absl::string_view source);

// A trial's foot events by foot ([0] left, [1] right), each list in time
// order, in seconds of capture time: heel strikes and foot-offs (labels
// LHS/RHS and LTO/RTO, or context Left/Right with label "Foot Strike" /
// "Foot Off"). Unlike HeelStrikes, the feet need not alternate: a lab may
// mark one foot only (force plates), or only the strides it analyses.
struct FootEvents {
  std::array<std::vector<double>, 2> strikes, offs;
  int64_t size() const;
};
FootEvents FootEventsOf(const std::vector<C3dEvent>& events);

// Per-frame labels of the file's frames by the rule above, as indices of
// `left_step` and `right_step`. Frame t is at capture time
// (first_frame - 1 + t) / rate; a heel strike falls on the frame nearest its
// time, which is the first frame of the next step.
absl::StatusOr<std::vector<int>> GaitStepLabels(const C3dFile& file, absl::string_view source, int left_step,
                                                int right_step);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_IO_GAIT_H_

// The classic kinematic rule for gait events (Zeni, Richards and Higginson,
// Gait & Posture 2008), the baseline every model figure is compared with: a
// foot strikes when its heel is furthest in front of the pelvis along the
// walking direction, and leaves the ground when its toe is furthest behind.
//
// On a take on the canonical body (+Y up), which has no heel point:
// OnCanonicalBodyWithHeels puts a marker set's heel markers at the ankle
// points; a rig without them (BVH skeletons) has its ankle read instead. The walking direction is the
// body's own forward axis (perpendicular to the hip line in the horizontal
// plane, averaged over a second), so treadmill walking, which does not
// progress, works as overground walking does.
#ifndef DTFCN_MODEL_EVAL_ZENI_H_
#define DTFCN_MODEL_EVAL_ZENI_H_

#include "absl/status/statusor.h"
#include "model/io/gait.h"
#include "model/io/motion.h"

namespace dtfcn {

// The take on the canonical body by the built-in map that fits it, with the
// heel markers (Plug-in Gait LHEE/RHEE, Qualisys L_FCC/R_FCC) at the ankle
// points where the take has them, frame by frame.
absl::StatusOr<Motion> OnCanonicalBodyWithHeels(const Motion& take);

// Strikes at the local maxima of ankle (heel) minus pelvis along the walking
// direction (in front of the pelvis), foot-offs at the local minima of toe
// minus pelvis (behind it), each the extreme of ±0.3 s around it; frames in
// a gap of any point used are skipped. Frame t is at time_of_first_frame +
// t / frame_rate.
FootEvents ZeniEvents(const Motion& canonical, double time_of_first_frame);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_EVAL_ZENI_H_

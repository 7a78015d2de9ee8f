// The classic kinematic rule for gait events (Zeni, Richards and Higginson,
// Gait & Posture 2008), the baseline every model figure is compared with: a
// foot strikes when its heel is furthest in front of the pelvis along the
// walking direction, and leaves the ground when its toe is furthest behind.
//
// On a take on the canonical body (MapToCanonicalBody: +Y up), which has no
// heel point: the ankle stands in for the heel. The walking direction is the
// body's own forward axis (perpendicular to the hip line in the horizontal
// plane, averaged over a second), so treadmill walking, which does not
// progress, works as overground walking does.
#ifndef DTFCN_MODEL_EVAL_ZENI_H_
#define DTFCN_MODEL_EVAL_ZENI_H_

#include "model/io/gait.h"
#include "model/io/motion.h"

namespace dtfcn {

// Strikes at the local maxima of ankle minus pelvis along the walking
// direction (in front of the pelvis), foot-offs at the local minima of toe
// minus pelvis (behind it), each the extreme of ±0.3 s around it; frames in
// a gap of any point used are skipped. Frame t is at time_of_first_frame +
// t / frame_rate.
FootEvents ZeniEvents(const Motion& canonical, double time_of_first_frame);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_EVAL_ZENI_H_

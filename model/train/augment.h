// Variants of a training take that are takes of the same motion, for data
// as scarce as a few real gait trials (an epoch draws one variant of each take):
//  - mirrored (training.mirror_takes): reflected in a vertical plane, its
//    left and right points and labels swapped: the other side of the body,
//    so that a performer who favours one foot teaches both;
//  - time-stretched (training.time_stretch): played slower or faster, so
//    that a few performers' cadences teach a range of them.
#ifndef DTFCN_MODEL_TRAIN_AUGMENT_H_
#define DTFCN_MODEL_TRAIN_AUGMENT_H_

#include <string>
#include <vector>

#include "model/io/motion.h"

namespace dtfcn {

// The name with its side swapped ("left_knee" <-> "right_knee",
// "begin_left_step" <-> "begin_right_step"); unchanged without one.
std::string OtherSide(const std::string& name);

// `motion` reflected in the plane x = 0 (x negated; the canonical body is
// +Y up, so the plane is vertical), each point that has an other side
// (OtherSide names another of its points) trading places with it. Gaps
// follow their points.
Motion MirroredMotion(const Motion& motion);

// For each label index, the index of its other side among `label_names`
// (itself when it has none or the other side is not a label).
std::vector<int> MirroredLabelIndex(const std::vector<std::string>& label_names);

// `motion` played `factor` times slower (> 1) or faster (< 1) at its own
// rate: resampled to frame_rate x factor frames per second of motion.
Motion StretchedMotion(const Motion& motion, double factor);

// The stretch factors of training.time_stretch = s > 1: 1/s, 1/sqrt(s),
// sqrt(s) and s (the take itself, factor 1, is not among them); none for s <= 1.
std::vector<double> StretchFactors(double s);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_TRAIN_AUGMENT_H_

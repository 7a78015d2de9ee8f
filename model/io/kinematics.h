// Forward kinematics: BVH channels -> world joint positions.
#ifndef DTFCN_MODEL_IO_KINEMATICS_H_
#define DTFCN_MODEL_IO_KINEMATICS_H_

#include "absl/status/statusor.h"
#include "model/io/bvh.h"
#include "model/io/motion.h"

namespace dtfcn {

// A joint's End Site in a Motion: "<joint>_end" (a second suffix where the
// rig has a joint of that name).
inline constexpr char kEndSiteSuffix[] = "_end";

// World positions of every named joint for every frame, as float32
// [T, J, 3], and of each End Site in Motion::end_sites (a foot without a toe
// joint ends in one).
//
// Conventions (those of the Biovision format and of the CMU conversions):
// a joint's local transform is a translation by OFFSET plus its position
// channels, followed by its rotation channels composed in the order listed,
// so "Zrotation Xrotation Yrotation" means R = Rz * Rx * Ry applied to the
// children's offsets. Angles are in degrees. Computed in double precision.
absl::StatusOr<Motion> ForwardKinematics(const BvhClip& clip);

// Reads a BVH file and runs forward kinematics; clip warnings are dropped.
absl::StatusOr<Motion> ReadMotionFromBvhFile(const std::string& path);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_IO_KINEMATICS_H_

// A skeleton map found from a rig's joint names and hierarchy, so that a
// humanoid rig nobody wrote a map for reads with no option (as a game
// engine's humanoid auto-configuration maps most rigs from names and
// topology alone).
//
// Names: a namespace ("mixamorig:", "Subject|") and a rig prefix ("Bip01 ",
// "CC_Base_", "DEF-", "ORG-") are dropped; the rest is split into words at
// separators, case changes and digits. The side is a word (Left, L, l,
// left_, ..._L, ....L, "Bip01 L ...") or a leading l/r glued to a segment
// word (lThigh, lfemur). The other words name the segment, in any of its
// usual spellings (UpLeg, UpperLeg, Thigh, femur; Leg, LowerLeg, Shin, Calf,
// tibia; Foot, Ankle; ToeBase, Toes, Toe, Ball; Arm, UpperArm, Shldr,
// humerus; ForeArm, LowerArm, radius; Hand, Wrist; Spine, Chest, thorax;
// Neck; Head). Where a segment has a collar before it (CMU's LeftShoulder
// before LeftArm) the more specific word wins.
//
// Hierarchy (Motion::parents; optional): the pelvis is where the two leg
// chains meet (placed as the canonical body has it, a third of the way from
// the hips to the chest: pelvis_from(...) in body.h); the chest is the highest spine joint below the neck; a point
// with several candidates takes the one nearest the body's root when they lie
// on one chain; a foot without a toe joint takes its only child (a BVH End
// Site, read as "<foot>_end") as the toe.
#ifndef DTFCN_MODEL_ENCODE_AUTO_MAP_H_
#define DTFCN_MODEL_ENCODE_AUTO_MAP_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "model/encode/body.h"

namespace dtfcn {

// The name of every automatic map (SegmentResponse.skeleton_map says "auto").
inline constexpr char kAutoMapName[] = "auto";

// The map, with the rig's own joint names in it (FormatSkeletonMap writes it
// as a file to edit). INVALID_ARGUMENT when the lower body cannot be placed,
// naming the points not found and the rig's joints that came closest, or the
// two joints a point could be; `parents` may be empty (names only).
// `lower_body_found` (if not null) receives how many of the lower body's
// points it placed, also when it fails.
absl::StatusOr<SkeletonMap> AutoSkeletonMap(const std::vector<std::string>& joint_names,
                                            const std::vector<int>& parents, int* lower_body_found = nullptr);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_ENCODE_AUTO_MAP_H_

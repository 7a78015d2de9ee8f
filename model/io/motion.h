// Motion: the one value type that flows from parsing to the network.
#ifndef DTFCN_MODEL_IO_MOTION_H_
#define DTFCN_MODEL_IO_MOTION_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace dtfcn {

// A stretch of frames in which a recording has no data for one joint or
// marker (longer than the reader's gap limit). Its positions there are a
// bridge (linear between the frames around it, held at the ends), never data.
struct MotionGap {
  int joint = 0;
  int64_t start = 0;   // first frame
  int64_t frames = 0;  // length, >= 1
  bool operator==(const MotionGap&) const = default;
};

// World positions of J named joints over T frames.
struct Motion {
  std::vector<std::string> joint_names;
  // Parent index of each joint (-1 for a root), or empty when unknown.
  std::vector<int> parents;
  double frame_rate = 0.0;  // frames per second, > 0
  int64_t num_frames = 0;
  // Row-major [T, J, 3]: positions[(t * J + j) * 3 + axis].
  std::vector<float> positions;
  // Points the recording names but cannot give (e.g. a C3D marker missing in
  // every frame), each "name: why"; they are not among joint_names, and a
  // mapping that needs one reports the reason.
  std::vector<std::string> unusable_joints;
  // Long gaps, by joint then start; none for BVH and packed positions.
  std::vector<MotionGap> gaps;
  // Where bones without a child joint end: a BVH's End Sites, an ASF's leaf
  // bones. They are no joints of the rig (a model of the rig's own joints
  // never sees them); a skeleton map may use one (a foot without a toe joint).
  // Each is named "<joint>_end" with its joint as parent; positions
  // [T, E, 3] as above. Functions that make a new take from this one (resampled,
  // mirrored, mapped) drop them; where their size disagrees with the frames
  // (a take cut by hand), nothing reads them.
  struct EndSites {
    std::vector<std::string> names;
    std::vector<int> parents;
    std::vector<float> positions;
  } end_sites;
  // How many End Sites can be read: all of them, or 0 where their sizes
  // disagree with the take's frames.
  int num_end_sites() const {
    const size_t e = end_sites.names.size();
    return end_sites.parents.size() == e && end_sites.positions.size() == static_cast<size_t>(num_frames) * e * 3
               ? static_cast<int>(e)
               : 0;
  }

  int num_joints() const { return static_cast<int>(joint_names.size()); }
  float at(int64_t t, int j, int axis) const {
    return positions[(t * num_joints() + j) * 3 + axis];
  }
  // Index of the joint called `name`, or -1.
  int FindJoint(const std::string& name) const;
};

// Largest coordinate accepted, in the take's own units: 10 km even in
// millimetres. Beyond it no capture volume is meant, and the features (which
// subtract and rotate positions in float) would overflow to infinity.
inline constexpr float kMaxCoordinate = 1e7f;

// Checks sizes, frame rate, finite values within ±kMaxCoordinate and unique
// non-empty joint names. The message names the first offending joint, frame
// or field.
absl::Status ValidateMotion(const Motion& motion);

// Each parent is -1 or another joint's index, and following parents from any
// joint reaches a root (no cycle). The message names the joint.
absl::Status CheckParents(const std::vector<int>& parents, const std::vector<std::string>& joint_names);

// The take with its End Sites as joints after the rig's own (and none left
// apart): what a skeleton map, or a stream's joint list, may draw on.
Motion WithEndSitesAsJoints(const Motion& motion);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_IO_MOTION_H_

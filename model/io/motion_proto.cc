#include "model/io/motion_proto.h"

#include "absl/strings/str_cat.h"
#include "model/io/bvh.h"
#include "model/io/kinematics.h"
#include "model/util/status_macros.h"

namespace dtfcn {

absl::StatusOr<Motion> MotionFromProto(const v1::Motion& proto, const MotionLimits& limits) {
  const std::string name = proto.name().empty() ? "motion" : proto.name();
  if (!proto.bvh().empty()) {
    if (!proto.positions().empty() || !proto.joint_names().empty() || proto.frame_rate() != 0) {
      return absl::InvalidArgumentError("motion: set either bvh or positions/joint_names/frame_rate, not both");
    }
    BvhReadOptions options;
    options.max_frames = limits.max_frames;
    options.max_joints = limits.max_joints;
    ASSIGN_OR_RETURN(BvhClip clip, ParseBvh(proto.bvh(), name, options));
    // A skeleton-only file parses; there is nothing to segment in it.
    if (clip.num_frames == 0) return absl::InvalidArgumentError(absl::StrCat(name, ": the BVH has no frame rows"));
    ASSIGN_OR_RETURN(Motion motion, ForwardKinematics(clip));
    if (absl::Status s = ValidateMotion(motion); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(name, ": ", s.message()));
    }
    return motion;
  }
  Motion motion;
  motion.joint_names.assign(proto.joint_names().begin(), proto.joint_names().end());
  motion.frame_rate = proto.frame_rate();
  if (motion.joint_names.empty()) return absl::InvalidArgumentError("motion.joint_names is empty");
  if (static_cast<int>(motion.joint_names.size()) > limits.max_joints) {
    return absl::ResourceExhaustedError(absl::StrCat("motion has ", motion.joint_names.size(),
                                                     " joints, over the limit of ", limits.max_joints));
  }
  const int64_t per_frame = static_cast<int64_t>(motion.joint_names.size()) * 3;
  if (proto.positions_size() % per_frame != 0) {
    return absl::InvalidArgumentError(absl::StrCat("motion.positions has ", proto.positions_size(),
                                                   " values, not a multiple of joints x 3 = ", per_frame));
  }
  motion.num_frames = proto.positions_size() / per_frame;
  if (motion.num_frames == 0) return absl::InvalidArgumentError("motion has no frames");
  if (motion.num_frames > limits.max_frames) {
    return absl::ResourceExhaustedError(absl::StrCat("motion has ", motion.num_frames,
                                                     " frames, over the limit of ", limits.max_frames));
  }
  motion.positions.assign(proto.positions().begin(), proto.positions().end());
  RETURN_IF_ERROR(ValidateMotion(motion));
  return motion;
}

}  // namespace dtfcn

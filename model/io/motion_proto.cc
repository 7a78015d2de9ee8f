#include "model/io/motion_proto.h"

#include "absl/strings/str_cat.h"
#include "model/io/motion_file.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

namespace dtfcn {

absl::StatusOr<Motion> MotionFromProto(const v1::Motion& proto, const MotionLimits& limits) {
  const std::string name = proto.name().empty() ? "motion" : proto.name();
  const bool has_positions = !proto.positions().empty() || !proto.joint_names().empty() || proto.frame_rate() != 0;
  if (int(has_positions) + int(!proto.bvh().empty()) + int(!proto.c3d().empty()) + int(!proto.amc().empty()) > 1) {
    return absl::InvalidArgumentError("motion: set one of bvh, c3d, amc or positions/joint_names/frame_rate");
  }
  if (proto.amc().empty() != proto.asf().empty()) {
    return absl::InvalidArgumentError(proto.amc().empty() ? "motion.asf is set without motion.amc (the take)"
                                                          : "motion.amc needs motion.asf, the text of its ASF skeleton");
  }
  if (!proto.amc().empty()) {
    MotionReadOptions options;
    options.max_frames = limits.max_frames;
    options.max_joints = limits.max_joints;
    return ParseAmcMotion(proto.amc(), proto.asf(), name, absl::StrCat(name, " (motion.asf)"), options);
  }
  if (!proto.bvh().empty() || !proto.c3d().empty()) {
    MotionReadOptions options;
    options.max_frames = limits.max_frames;
    options.max_joints = limits.max_joints;
    const bool bvh = !proto.bvh().empty();
    return ParseMotion(bvh ? proto.bvh() : proto.c3d(), bvh ? MotionFormat::kBvh : MotionFormat::kC3d, name,
                       options);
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
  if (!proto.joint_parents().empty()) {
    if (proto.joint_parents_size() != proto.joint_names_size()) {
      return absl::InvalidArgumentError(absl::StrCat("motion.joint_parents has ", proto.joint_parents_size(),
                                                     " entries for ", proto.joint_names_size(), " joint_names"));
    }
    motion.parents.assign(proto.joint_parents().begin(), proto.joint_parents().end());
    if (absl::Status s = CheckParents(motion.parents, motion.joint_names); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("motion.joint_parents: ", s.message()));
    }
  }
  RETURN_IF_ERROR(ValidateMotion(motion));
  return motion;
}

absl::Status SetMotionFile(const std::string& path, std::string bytes, v1::Motion* proto,
                           const std::string& asf_path) {
  ASSIGN_OR_RETURN(const MotionFormat format, MotionFormatOf(path));
  if (format == MotionFormat::kBvh) {
    proto->set_bvh(std::move(bytes));
  } else if (format == MotionFormat::kAmc) {
    ASSIGN_OR_RETURN(const std::string skeleton, AsfPathFor(path, {.asf_path = asf_path}));
    ASSIGN_OR_RETURN(*proto->mutable_asf(), ReadFile(skeleton));
    proto->set_amc(std::move(bytes));
  } else {
    proto->set_c3d(std::move(bytes));
  }
  proto->set_name(path);
  return absl::OkStatus();
}

}  // namespace dtfcn

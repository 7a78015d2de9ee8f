#include "model/io/motion.h"

#include <cmath>
#include <string>

#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "model/io/coordinates.h"
#include "model/util/status_macros.h"

namespace dtfcn {

int Motion::FindJoint(const std::string& name) const {
  for (int j = 0; j < num_joints(); ++j) {
    if (joint_names[j] == name) return j;
  }
  return -1;
}

absl::Status ValidateMotion(const Motion& motion) {
  if (!(motion.frame_rate > 0.0) || !std::isfinite(motion.frame_rate)) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame_rate must be a positive number, got ", motion.frame_rate));
  }
  if (motion.joint_names.empty()) {
    return absl::InvalidArgumentError("motion has no joints");
  }
  absl::flat_hash_set<std::string> seen;
  for (const std::string& name : motion.joint_names) {
    if (name.empty()) return absl::InvalidArgumentError("a joint name is empty");
    if (!seen.insert(name).second) {
      return absl::InvalidArgumentError(absl::StrCat("duplicate joint name '", name, "'"));
    }
  }
  if (!motion.parents.empty() && motion.parents.size() != motion.joint_names.size()) {
    return absl::InvalidArgumentError(absl::StrCat("parents has ", motion.parents.size(),
                                                   " entries for ", motion.num_joints(),
                                                   " joints"));
  }
  if (!motion.parents.empty()) RETURN_IF_ERROR(CheckParents(motion.parents, motion.joint_names));
  if (motion.num_frames < 0) {
    return absl::InvalidArgumentError("num_frames is negative");
  }
  const int64_t expected = motion.num_frames * motion.num_joints() * 3;
  if (static_cast<int64_t>(motion.positions.size()) != expected) {
    return absl::InvalidArgumentError(absl::StrCat(
        "positions has ", motion.positions.size(), " values; ", motion.num_frames,
        " frames x ", motion.num_joints(), " joints x 3 needs ", expected));
  }
  for (const MotionGap& g : motion.gaps) {
    if (g.joint < 0 || g.joint >= motion.num_joints() || g.start < 0 || g.frames < 1 ||
        g.frames > motion.num_frames - g.start) {
      return absl::InvalidArgumentError(absl::StrCat("gap of joint ", g.joint, " (frames ", g.start, " + ", g.frames,
                                                     ") lies outside the take's ", motion.num_joints(), " joints x ",
                                                     motion.num_frames, " frames"));
    }
  }
  if (const size_t i = FirstBadCoordinate(motion.positions); i < motion.positions.size()) {
    const float v = motion.positions[i];
    const int64_t per_frame = int64_t{motion.num_joints()} * 3;
    const int64_t t = static_cast<int64_t>(i) / per_frame;
    const int j = static_cast<int>((static_cast<int64_t>(i) % per_frame) / 3);
    const std::string where = absl::StrCat(" at frame ", t, ", joint '", motion.joint_names[j], "', axis ",
                                           absl::string_view(&"XYZ"[i % 3], 1));
    if (!std::isfinite(v)) return absl::InvalidArgumentError(absl::StrCat("non-finite position (", v, ")", where));
    return absl::InvalidArgumentError(
        absl::StrCat("position ", v, where, " is beyond ±", kMaxCoordinate, " (no capture volume is that large)"));
  }
  return absl::OkStatus();
}

absl::Status CheckParents(const std::vector<int>& parents, const std::vector<std::string>& joint_names) {
  const int n = static_cast<int>(parents.size());
  auto name = [&](int j) { return j < static_cast<int>(joint_names.size()) ? joint_names[j] : absl::StrCat(j); };
  for (int j = 0; j < n; ++j) {
    if (parents[j] < -1 || parents[j] >= n || parents[j] == j) {
      return absl::InvalidArgumentError(absl::StrCat("the parent of joint '", name(j), "' is ", parents[j],
                                                     ": not -1 or another joint's index"));
    }
  }
  // A walk up from any joint reaches a root within n steps, or it is in a cycle.
  for (int j = 0; j < n; ++j) {
    int steps = 0;
    for (int a = parents[j]; a >= 0; a = parents[a]) {
      if (++steps > n) return absl::InvalidArgumentError(absl::StrCat("joint '", name(j), "' is its own ancestor"));
    }
  }
  return absl::OkStatus();
}

Motion WithEndSitesAsJoints(const Motion& motion) {
  const size_t E = static_cast<size_t>(motion.num_end_sites());
  if (E == 0) {
    Motion out = motion;
    out.end_sites = {};
    return out;
  }
  Motion out;
  out.frame_rate = motion.frame_rate;
  out.num_frames = motion.num_frames;
  out.joint_names = motion.joint_names;
  out.joint_names.insert(out.joint_names.end(), motion.end_sites.names.begin(), motion.end_sites.names.end());
  if (motion.parents.size() == motion.joint_names.size()) {
    out.parents = motion.parents;
    out.parents.insert(out.parents.end(), motion.end_sites.parents.begin(), motion.end_sites.parents.end());
  }
  out.unusable_joints = motion.unusable_joints;
  out.gaps = motion.gaps;
  const size_t J = motion.joint_names.size();
  out.positions.reserve(static_cast<size_t>(motion.num_frames) * (J + E) * 3);
  for (int64_t t = 0; t < motion.num_frames; ++t) {
    const float* joints = motion.positions.data() + t * J * 3;
    const float* ends = motion.end_sites.positions.data() + t * E * 3;
    out.positions.insert(out.positions.end(), joints, joints + J * 3);
    out.positions.insert(out.positions.end(), ends, ends + E * 3);
  }
  return out;
}

}  // namespace dtfcn

#include "model/io/kinematics.h"

#include <cmath>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "model/util/status_macros.h"

namespace dtfcn {
namespace {

// Rigid transform: world = rotation * local + translation.
struct Transform {
  double r[3][3];
  double t[3];
};

// m = m * R_axis(degrees), i.e. the rotation is applied before m.
void PostRotate(double m[3][3], int axis, double degrees) {
  const double rad = degrees * (std::numbers::pi / 180.0);
  const double c = std::cos(rad);
  const double s = std::sin(rad);
  // Columns a, b of m are mixed; the axis column stays.
  const int a = (axis + 1) % 3;
  const int b = (axis + 2) % 3;
  for (int row = 0; row < 3; ++row) {
    const double ma = m[row][a];
    const double mb = m[row][b];
    m[row][a] = ma * c + mb * s;
    m[row][b] = -ma * s + mb * c;
  }
}

}  // namespace

absl::StatusOr<Motion> ForwardKinematics(const BvhClip& clip) {
  const BvhSkeleton& skeleton = clip.skeleton;
  const int num_joints = static_cast<int>(skeleton.joints.size());
  if (num_joints == 0) return absl::InvalidArgumentError("skeleton has no joints");
  if (!(clip.frame_time > 0)) return absl::InvalidArgumentError("frame time must be positive");
  if (static_cast<int64_t>(clip.values.size()) != clip.num_frames * skeleton.num_channels) {
    return absl::InvalidArgumentError(absl::StrCat("clip has ", clip.values.size(), " values for ",
                                                   clip.num_frames, " frames x ",
                                                   skeleton.num_channels, " channels"));
  }
  for (int j = 0; j < num_joints; ++j) {
    if (skeleton.joints[j].parent >= j) {
      return absl::InvalidArgumentError(
          absl::StrCat("joint '", skeleton.joints[j].name, "' comes before its parent"));
    }
  }

  Motion motion;
  motion.frame_rate = clip.frame_rate();
  motion.num_frames = clip.num_frames;
  motion.joint_names.reserve(num_joints);
  motion.parents.reserve(num_joints);
  for (const BvhJoint& joint : skeleton.joints) {
    motion.joint_names.push_back(joint.name);
    motion.parents.push_back(joint.parent);
  }
  // End Sites apart, named for their joint.
  std::vector<int> end_sites;
  for (int j = 0; j < num_joints; ++j) {
    if (!skeleton.joints[j].end_site) continue;
    std::string name = absl::StrCat(skeleton.joints[j].name, kEndSiteSuffix);
    while (skeleton.FindJoint(name) >= 0) absl::StrAppend(&name, kEndSiteSuffix);
    end_sites.push_back(j);
    motion.end_sites.names.push_back(std::move(name));
    motion.end_sites.parents.push_back(j);
  }
  const int E = static_cast<int>(end_sites.size());
  motion.positions.resize(static_cast<size_t>(clip.num_frames) * num_joints * 3);
  motion.end_sites.positions.resize(static_cast<size_t>(clip.num_frames) * E * 3);

  std::vector<Transform> world(num_joints);
  for (int64_t t = 0; t < clip.num_frames; ++t) {
    const float* row = clip.values.data() + t * skeleton.num_channels;
    for (int j = 0; j < num_joints; ++j) {
      const BvhJoint& joint = skeleton.joints[j];
      double local_t[3] = {joint.offset[0], joint.offset[1], joint.offset[2]};
      Transform& w = world[j];
      if (joint.parent < 0) {
        w = Transform{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, {0, 0, 0}};
      } else {
        w = world[joint.parent];
      }
      for (size_t c = 0; c < joint.channels.size(); ++c) {
        if (!IsRotation(joint.channels[c])) local_t[ChannelAxis(joint.channels[c])] += row[joint.first_channel + c];
      }
      // Translate in the parent's frame, then rotate.
      double translated[3];
      for (int i = 0; i < 3; ++i) {
        translated[i] = w.t[i] + w.r[i][0] * local_t[0] + w.r[i][1] * local_t[1] + w.r[i][2] * local_t[2];
      }
      for (int i = 0; i < 3; ++i) w.t[i] = translated[i];
      for (size_t c = 0; c < joint.channels.size(); ++c) {
        if (IsRotation(joint.channels[c])) {
          PostRotate(w.r, ChannelAxis(joint.channels[c]), row[joint.first_channel + c]);
        }
      }
      float* out = motion.positions.data() + (t * num_joints + j) * 3;
      out[0] = static_cast<float>(w.t[0]);
      out[1] = static_cast<float>(w.t[1]);
      out[2] = static_cast<float>(w.t[2]);
    }
    for (size_t e = 0; e < end_sites.size(); ++e) {
      const Transform& w = world[end_sites[e]];
      const Vec3& site = *skeleton.joints[end_sites[e]].end_site;
      float* out = motion.end_sites.positions.data() + (t * E + static_cast<int>(e)) * 3;
      for (int i = 0; i < 3; ++i) {
        out[i] = static_cast<float>(w.t[i] + w.r[i][0] * site[0] + w.r[i][1] * site[1] + w.r[i][2] * site[2]);
      }
    }
  }
  return motion;
}

absl::StatusOr<Motion> ReadMotionFromBvhFile(const std::string& path) {
  ASSIGN_OR_RETURN(BvhClip clip, ReadBvhFile(path));
  return ForwardKinematics(clip);
}

}  // namespace dtfcn

#include "model/train/augment.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_replace.h"
#include "model/encode/encode.h"

namespace dtfcn {

std::string OtherSide(const std::string& name) {
  // Through a placeholder, so that "left" -> "right" is not undone by "right" -> "left".
  return absl::StrReplaceAll(absl::StrReplaceAll(name, {{"left", "\x01"}, {"right", "left"}}), {{"\x01", "right"}});
}

namespace {

// For each index of `names`, the index of its other side there (itself when none).
std::vector<int> OtherSideIndex(const std::vector<std::string>& names) {
  std::vector<int> out(names.size());
  for (size_t i = 0; i < names.size(); ++i) {
    const auto it = std::find(names.begin(), names.end(), OtherSide(names[i]));
    out[i] = it == names.end() ? static_cast<int>(i) : static_cast<int>(it - names.begin());
  }
  return out;
}

}  // namespace

Motion MirroredMotion(const Motion& motion) {
  const std::vector<int> other = OtherSideIndex(motion.joint_names);
  const int J = motion.num_joints();
  Motion out = motion;
  for (int64_t t = 0; t < motion.num_frames; ++t) {
    for (int j = 0; j < J; ++j) {
      const float* from = motion.positions.data() + (t * J + other[j]) * 3;
      float* to = out.positions.data() + (t * J + j) * 3;
      to[0] = -from[0];
      to[1] = from[1];
      to[2] = from[2];
    }
  }
  if (!motion.parents.empty()) {
    // Joint j now holds what other[j] held; its parent is the other side of that joint's parent.
    for (int j = 0; j < J; ++j) {
      const int p = motion.parents[other[j]];
      out.parents[j] = p < 0 ? p : other[p];
    }
  }
  for (MotionGap& gap : out.gaps) gap.joint = other[gap.joint];
  out.end_sites = {};
  std::sort(out.gaps.begin(), out.gaps.end(), [](const MotionGap& a, const MotionGap& b) {
    return a.joint != b.joint ? a.joint < b.joint : a.start < b.start;
  });
  return out;
}

std::vector<int> MirroredLabelIndex(const std::vector<std::string>& label_names) {
  return OtherSideIndex(label_names);
}

Motion StretchedMotion(const Motion& motion, double factor) {
  Motion out = ResampleMotion(motion, motion.frame_rate * factor);
  out.frame_rate = motion.frame_rate;
  return out;
}

std::vector<double> StretchFactors(double s) {
  if (!(s > 1)) return {};
  return {1 / s, 1 / std::sqrt(s), std::sqrt(s), s};
}

}  // namespace dtfcn

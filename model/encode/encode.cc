#include "model/encode/encode.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "dtfcn/v1/model.pb.h"

namespace dtfcn {
namespace {

// Left/right hip joint names tried, in order, for the body heading.
constexpr std::pair<const char*, const char*> kHipPairs[] = {
    {"LeftUpLeg", "RightUpLeg"}, {"LeftHip", "RightHip"},     {"LeftThigh", "RightThigh"},
    {"LThigh", "RThigh"},        {"LHipJoint", "RHipJoint"}, {"L_Hip", "R_Hip"},
    {"left_hip", "right_hip"}};  // the canonical body's

double WrapDegrees(double d) {
  while (d > 180) d -= 360;
  while (d < -180) d += 360;
  return d;
}

}  // namespace

absl::StatusOr<Motion> MapJoints(const Motion& motion, const std::vector<std::string>& target) {
  std::vector<int> source(target.size());
  std::vector<std::string> missing;
  for (size_t i = 0; i < target.size(); ++i) {
    source[i] = motion.FindJoint(target[i]);
    if (source[i] < 0) missing.push_back(target[i]);
  }
  if (!missing.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "motion lacks ", missing.size(), " joint(s) the model needs: ", absl::StrJoin(missing, ", ")));
  }
  Motion out;
  out.joint_names = target;
  out.frame_rate = motion.frame_rate;
  out.num_frames = motion.num_frames;
  out.positions.resize(static_cast<size_t>(motion.num_frames) * target.size() * 3);
  const int in_j = motion.num_joints();
  const int out_j = static_cast<int>(target.size());
  for (int64_t t = 0; t < motion.num_frames; ++t) {
    for (int j = 0; j < out_j; ++j) {
      for (int a = 0; a < 3; ++a) {
        out.positions[(t * out_j + j) * 3 + a] = motion.positions[(t * in_j + source[j]) * 3 + a];
      }
    }
  }
  for (const MotionGap& g : motion.gaps) {
    for (int j = 0; j < out_j; ++j) {
      if (source[j] == g.joint) out.gaps.push_back({j, g.start, g.frames});
    }
  }
  std::stable_sort(out.gaps.begin(), out.gaps.end(),
                   [](const MotionGap& a, const MotionGap& b) { return a.joint < b.joint; });
  if (!motion.parents.empty()) {
    // Parents are kept only where the parent is also selected.
    out.parents.resize(target.size(), -1);
    for (int j = 0; j < out_j; ++j) {
      const int p = motion.parents[source[j]];
      if (p >= 0) {
        auto it = std::find(source.begin(), source.end(), p);
        if (it != source.end()) out.parents[j] = static_cast<int>(it - source.begin());
      }
    }
  }
  return out;
}

bool SameFrameRate(double a, double b) { return std::abs(a - b) <= 1e-4 * std::max(a, b); }

absl::Status CheckResampling(double from_rate, double to_rate) {
  if (!(from_rate > 0) || !std::isfinite(from_rate)) {
    return absl::InvalidArgumentError(absl::StrCat("frame rate must be a positive number, got ", from_rate));
  }
  if (from_rate * kMaxUpsampling < to_rate) {
    return absl::InvalidArgumentError(absl::StrCat("frame rate ", from_rate, " Hz is too low for a model at ", to_rate,
                                                   " Hz: at least ", to_rate / kMaxUpsampling,
                                                   " Hz (a take is upsampled at most ", kMaxUpsampling, " times)"));
  }
  return absl::OkStatus();
}

absl::Status CheckResampledLength(const Motion& motion, double to_rate, int64_t max_frames) {
  if (absl::Status s = CheckResampling(motion.frame_rate, to_rate); !s.ok()) return s;
  const int64_t frames = ResampledLength(motion.num_frames, motion.frame_rate, to_rate);
  if (frames > max_frames) {
    return absl::ResourceExhaustedError(absl::StrCat("motion is ", frames, " frames at the model's ", to_rate, " Hz (",
                                                     motion.num_frames, " at ", motion.frame_rate,
                                                     " Hz), over the limit of ", max_frames));
  }
  return absl::OkStatus();
}

int64_t ResampledLength(int64_t frames, double from_rate, double to_rate) {
  if (frames <= 0) return 0;
  if (SameFrameRate(from_rate, to_rate)) return frames;
  // Frames k with k / to_rate <= (frames - 1) / from_rate, plus a tiny tolerance.
  const double last = static_cast<double>(frames - 1) * to_rate / from_rate;
  return static_cast<int64_t>(std::floor(last + 1e-9)) + 1;
}

Motion ResampleMotion(const Motion& motion, double to_rate) {
  if (SameFrameRate(motion.frame_rate, to_rate)) return motion;
  Motion out;
  out.joint_names = motion.joint_names;
  out.parents = motion.parents;
  out.frame_rate = to_rate;
  out.num_frames = ResampledLength(motion.num_frames, motion.frame_rate, to_rate);
  const int64_t per_frame = int64_t{motion.num_joints()} * 3;
  out.positions.resize(static_cast<size_t>(out.num_frames * per_frame));
  for (int64_t k = 0; k < out.num_frames; ++k) {
    const double x = static_cast<double>(k) * motion.frame_rate / to_rate;
    const int64_t i0 = std::min<int64_t>(static_cast<int64_t>(std::floor(x)), motion.num_frames - 1);
    const int64_t i1 = std::min<int64_t>(i0 + 1, motion.num_frames - 1);
    const float w = static_cast<float>(x - static_cast<double>(i0));
    const float* a = motion.positions.data() + i0 * per_frame;
    const float* b = motion.positions.data() + i1 * per_frame;
    float* o = out.positions.data() + k * per_frame;
    for (int64_t v = 0; v < per_frame; ++v) o[v] = a[v] + w * (b[v] - a[v]);
  }
  // A gap covers every new frame that interpolates from one of its frames.
  const double ratio = to_rate / motion.frame_rate;
  for (const MotionGap& g : motion.gaps) {
    const int64_t first = std::max<int64_t>(0, static_cast<int64_t>(std::floor((g.start - 1) * ratio + 1e-9)) + 1);
    const int64_t end = std::min<int64_t>(out.num_frames,
                                          static_cast<int64_t>(std::ceil((g.start + g.frames) * ratio - 1e-9)));
    if (end > first) out.gaps.push_back({g.joint, first, end - first});
  }
  return out;
}

int64_t NearestSourceFrame(int64_t frame, double from_rate, double to_rate) {
  if (SameFrameRate(from_rate, to_rate)) return frame;
  return std::llround(static_cast<double>(frame) * from_rate / to_rate);
}

int64_t NearestSourceFrameOf(int64_t frame, double from_rate, double to_rate, int64_t source_frames) {
  const int64_t i = NearestSourceFrame(frame, from_rate, to_rate);
  return source_frames < 0 ? i : std::clamp<int64_t>(i, 0, source_frames - 1);
}

std::vector<int> ResampleLabels(std::span<const int> labels, double from_rate, double to_rate,
                                int64_t to_frames) {
  std::vector<int> out(static_cast<size_t>(std::max<int64_t>(to_frames, 0)));
  if (labels.empty()) return out;
  const int64_t n = static_cast<int64_t>(labels.size());
  for (int64_t k = 0; k < to_frames; ++k) out[k] = labels[NearestSourceFrameOf(k, from_rate, to_rate, n)];
  return out;
}

void StatsToProto(const NormalizationStats& stats, v1::NormalizationStats* proto) {
  proto->Clear();
  proto->set_frame(stats.frame == BodyFrame::kBodyFrame ? v1::NormalizationStats::BODY_FRAME
                                                        : v1::NormalizationStats::ROOT_RELATIVE);
  proto->set_root_joint(stats.root_joint);
  proto->set_left_hip_joint(stats.left_hip_joint);
  proto->set_right_hip_joint(stats.right_hip_joint);
  for (float v : stats.offset) proto->add_offset(v);
  for (float v : stats.scale) proto->add_scale(v);
}

absl::StatusOr<NormalizationStats> StatsFromProto(const v1::NormalizationStats& proto,
                                                  int num_joints) {
  NormalizationStats stats;
  switch (proto.frame()) {
    case v1::NormalizationStats::ROOT_RELATIVE: stats.frame = BodyFrame::kRootRelative; break;
    case v1::NormalizationStats::BODY_FRAME: stats.frame = BodyFrame::kBodyFrame; break;
    default: return absl::InvalidArgumentError("normalization.frame is unset or unknown");
  }
  stats.root_joint = proto.root_joint();
  stats.left_hip_joint = proto.left_hip_joint();
  stats.right_hip_joint = proto.right_hip_joint();
  auto in_range = [&](int j) { return j >= 0 && j < num_joints; };
  if (!in_range(stats.root_joint)) {
    return absl::InvalidArgumentError(absl::StrCat("normalization.root_joint ", stats.root_joint,
                                                   " is not a joint index below ", num_joints));
  }
  if (stats.frame == BodyFrame::kBodyFrame &&
      (!in_range(stats.left_hip_joint) || !in_range(stats.right_hip_joint))) {
    return absl::InvalidArgumentError("normalization: BODY_FRAME needs valid hip joint indices");
  }
  const int expected = 3 * num_joints;
  if (proto.offset_size() != expected || proto.scale_size() != expected) {
    return absl::InvalidArgumentError(absl::StrCat("normalization has ", proto.offset_size(),
                                                   " offsets and ", proto.scale_size(),
                                                   " scales; ", num_joints, " joints need ",
                                                   expected, " of each"));
  }
  stats.offset.assign(proto.offset().begin(), proto.offset().end());
  stats.scale.assign(proto.scale().begin(), proto.scale().end());
  for (int i = 0; i < expected; ++i) {
    if (!std::isfinite(stats.offset[i]) || !std::isfinite(stats.scale[i]) || stats.scale[i] == 0) {
      return absl::InvalidArgumentError(absl::StrCat("normalization value ", i, " is not usable"));
    }
  }
  return stats;
}

absl::StatusOr<NormalizationStats> DefaultStatsLayout(const std::vector<std::string>& joint_names,
                                                      BodyFrame frame) {
  if (joint_names.empty()) return absl::InvalidArgumentError("skeleton has no joints");
  NormalizationStats stats;
  stats.frame = frame;
  stats.root_joint = 0;
  for (const auto& [left, right] : kHipPairs) {
    auto l = std::find(joint_names.begin(), joint_names.end(), left);
    auto r = std::find(joint_names.begin(), joint_names.end(), right);
    if (l != joint_names.end() && r != joint_names.end()) {
      stats.left_hip_joint = static_cast<int>(l - joint_names.begin());
      stats.right_hip_joint = static_cast<int>(r - joint_names.begin());
      break;
    }
  }
  if (frame == BodyFrame::kBodyFrame && stats.left_hip_joint < 0) {
    return absl::InvalidArgumentError(
        "BODY_FRAME normalisation needs a left/right hip joint pair (e.g. LeftUpLeg/RightUpLeg)");
  }
  const size_t n = joint_names.size() * 3;
  stats.offset.assign(n, 0.0f);
  stats.scale.assign(n, 1.0f);
  return stats;
}

void FrameFeatures(const float* in, int J, const NormalizationStats& layout, BodyFeatureState* state,
                   float* o) {
  const int root = layout.root_joint;
  const double rx = in[root * 3], ry = in[root * 3 + 1], rz = in[root * 3 + 2];
  if (layout.frame == BodyFrame::kRootRelative) {
    for (int j = 0; j < J; ++j) {
      o[j * 3] = static_cast<float>(in[j * 3] - rx);
      o[j * 3 + 1] = static_cast<float>(in[j * 3 + 1] - ry);
      o[j * 3 + 2] = static_cast<float>(in[j * 3 + 2] - rz);
    }
    return;
  }
  // Heading from the hip line: forward = lateral x up.
  const float* l = in + layout.left_hip_joint * 3;
  const float* r = in + layout.right_hip_joint * 3;
  const double lx = l[0] - r[0], lz = l[2] - r[2];
  const double heading = std::atan2(-lz, lx);  // atan2(forward.x, forward.z)
  const double c = std::cos(heading), s = std::sin(heading);
  for (int j = 0; j < J; ++j) {
    const double x = in[j * 3] - rx, y = in[j * 3 + 1] - ry, z = in[j * 3 + 2] - rz;
    o[j * 3] = static_cast<float>(x * c - z * s);
    o[j * 3 + 1] = static_cast<float>(y);
    o[j * 3 + 2] = static_cast<float>(x * s + z * c);
  }
  // The root's row is free: yaw rate, height, forward speed.
  double yaw_rate = 0, speed = 0;
  if (state->has_previous) {
    yaw_rate = WrapDegrees((heading - state->heading) * 180.0 / std::numbers::pi);
    speed = (rx - state->root_x) * s + (rz - state->root_z) * c;
  }
  o[root * 3] = static_cast<float>(yaw_rate);
  o[root * 3 + 1] = static_cast<float>(ry);
  o[root * 3 + 2] = static_cast<float>(speed);
  *state = {true, heading, rx, rz};
}

std::vector<float> BodyFeatures(const Motion& motion, const NormalizationStats& layout) {
  const int J = motion.num_joints();
  std::vector<float> out(static_cast<size_t>(motion.num_frames) * J * 3);
  BodyFeatureState state;
  for (int64_t t = 0; t < motion.num_frames; ++t) {
    FrameFeatures(motion.positions.data() + t * J * 3, J, layout, &state, out.data() + t * J * 3);
  }
  return out;
}

void EncodeFrame(const float* positions, int J, const NormalizationStats& stats, BodyFeatureState* state,
                 float* column) {
  std::vector<float> f(static_cast<size_t>(J) * 3);
  FrameFeatures(positions, J, stats, state, f.data());
  for (int j = 0; j < J; ++j) {
    for (int a = 0; a < 3; ++a) {
      const size_t i = static_cast<size_t>(j) * 3 + a;
      column[a * J + j] = std::isnan(f[i]) ? kAbsentFeature : (f[i] - stats.offset[i]) * stats.scale[i];
    }
  }
}

absl::StatusOr<NormalizationStats> FitNormalization(std::span<const Motion* const> motions,
                                                    NormalizationStats layout) {
  if (motions.empty()) return absl::InvalidArgumentError("no motions to fit normalisation on");
  const int J = motions.front()->num_joints();
  const size_t n = static_cast<size_t>(J) * 3;
  std::vector<float> lo(n, std::numeric_limits<float>::infinity());
  std::vector<float> hi(n, -std::numeric_limits<float>::infinity());
  for (const Motion* m : motions) {
    if (m->num_joints() != J) {
      return absl::InvalidArgumentError(absl::StrCat("motions have different joint counts (", J,
                                                     " and ", m->num_joints(), ")"));
    }
    const std::vector<float> features = BodyFeatures(*m, layout);
    for (size_t i = 0; i < features.size(); ++i) {
      if (std::isnan(features[i])) continue;
      lo[i % n] = std::min(lo[i % n], features[i]);
      hi[i % n] = std::max(hi[i % n], features[i]);
    }
  }
  layout.offset.assign(n, 0.0f);
  layout.scale.assign(n, 1.0f);
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(lo[i])) continue;  // no frames at all
    layout.offset[i] = lo[i];
    const float range = hi[i] - lo[i];
    layout.scale[i] = range > 1e-6f ? 1.0f / range : 1.0f;
  }
  return layout;
}

MotionImage EncodeMotion(const Motion& motion, const NormalizationStats& stats) {
  MotionImage image;
  image.joints = motion.num_joints();
  image.frames = motion.num_frames;
  const int J = image.joints;
  const int64_t T = image.frames;
  image.data.resize(static_cast<size_t>(T) * J * 3);
  BodyFeatureState state;
  std::vector<float> column(static_cast<size_t>(J) * 3);
  for (int64_t t = 0; t < T; ++t) {
    EncodeFrame(motion.positions.data() + t * J * 3, J, stats, &state, column.data());
    for (int64_t r = 0; r < 3 * J; ++r) image.data[r * T + t] = column[r];
  }
  return image;
}

}  // namespace dtfcn

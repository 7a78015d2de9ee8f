#include "model/synth/synth.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "dtfcn/v1/model.pb.h"
#include "model/io/dataset.h"
#include "model/util/file_util.h"
#include "model/util/random.h"
#include "model/util/status_macros.h"

namespace dtfcn {
namespace {

// ---------------------------------------------------------------- 3-D maths

using Mat3 = std::array<std::array<double, 3>, 3>;

constexpr Mat3 kIdentity = {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};

Mat3 Mul(const Mat3& a, const Mat3& b) {
  Mat3 m{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) m[i][j] += a[i][k] * b[k][j];
  return m;
}

Mat3 Transpose(const Mat3& a) {
  Mat3 m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m[i][j] = a[j][i];
  return m;
}

Vec3 Apply(const Mat3& m, const Vec3& v) {
  return {m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
          m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
          m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2]};
}

double Norm(const Vec3& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

Vec3 Normalized(const Vec3& v) {
  const double n = Norm(v);
  return {v[0] / n, v[1] / n, v[2] / n};
}

double Radians(double degrees) { return degrees * std::numbers::pi / 180.0; }

// Right-handed rotation about axis 0/1/2 (X/Y/Z), as in the BVH convention.
Mat3 Rot(int axis, double degrees) {
  const double c = std::cos(Radians(degrees));
  const double s = std::sin(Radians(degrees));
  const int a = (axis + 1) % 3;
  const int b = (axis + 2) % 3;
  Mat3 m = kIdentity;
  m[a][a] = c;
  m[a][b] = -s;
  m[b][a] = s;
  m[b][b] = c;
  return m;
}

// Smallest rotation taking direction `from` to direction `to`.
Mat3 Align(const Vec3& from, const Vec3& to) {
  const Vec3 a = Normalized(from);
  const Vec3 b = Normalized(to);
  const Vec3 v = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
  const double c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  if (c < -0.999999) {
    // Opposite directions: half turn about any axis orthogonal to `a`.
    const int axis = std::abs(a[0]) < 0.9 ? 0 : 1;
    Vec3 e{};
    e[axis] = 1;
    const Vec3 n = Normalized({a[1] * e[2] - a[2] * e[1], a[2] * e[0] - a[0] * e[2],
                               a[0] * e[1] - a[1] * e[0]});
    Mat3 m;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) m[i][j] = 2 * n[i] * n[j] - (i == j ? 1 : 0);
    return m;
  }
  const Mat3 vx = {{{0, -v[2], v[1]}, {v[2], 0, -v[0]}, {-v[1], v[0], 0}}};
  const Mat3 vx2 = Mul(vx, vx);
  Mat3 m = kIdentity;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m[i][j] += vx[i][j] + vx2[i][j] / (1 + c);
  return m;
}

// Angles (degrees) with R = R_i(a0) * R_j(a1) * R_k(a2) for distinct axes i, j, k.
std::array<double, 3> DecomposeEuler(const Mat3& r, int i, int j, int k) {
  const double sign = ((j - i + 3) % 3 == 1) ? 1.0 : -1.0;  // even permutation of XYZ
  const double sb = std::clamp(sign * r[i][k], -1.0, 1.0);
  const double to_deg = 180.0 / std::numbers::pi;
  return {std::atan2(-sign * r[j][k], r[k][k]) * to_deg, std::asin(sb) * to_deg,
          std::atan2(-sign * r[i][j], r[i][i]) * to_deg};
}

// --------------------------------------------------------- skeleton roles

enum Role {
  kRoot, kSpine, kHead, kHipL, kHipR, kKneeL, kKneeR, kAnkleL, kAnkleR,
  kArmL, kArmR, kElbowL, kElbowR, kNumRoles
};

// Joint names tried for each role, first match wins (CMU names first).
const std::vector<std::vector<std::string>>& RoleAliases() {
  static const auto* aliases = new std::vector<std::vector<std::string>>{
      {},  // root: the first root joint
      {"LowerBack", "Ab", "Spine", "Abdomen", "Chest"},
      {"Neck", "Head"},
      {"LeftUpLeg", "LeftHip", "LeftThigh", "LThigh", "L_Hip"},
      {"RightUpLeg", "RightHip", "RightThigh", "RThigh", "R_Hip"},
      {"LeftLeg", "LeftKnee", "LeftShin", "LShin", "L_Knee"},
      {"RightLeg", "RightKnee", "RightShin", "RShin", "R_Knee"},
      {"LeftFoot", "LeftAnkle", "LFoot", "L_Ankle"},
      {"RightFoot", "RightAnkle", "RFoot", "R_Ankle"},
      {"LeftArm", "LeftUpArm", "LeftUpperArm", "LeftShoulder", "LShldr", "L_Shoulder"},
      {"RightArm", "RightUpArm", "RightUpperArm", "RightShoulder", "RShldr", "R_Shoulder"},
      {"LeftForeArm", "LeftElbow", "LeftLowArm", "LForeArm", "L_Elbow"},
      {"RightForeArm", "RightElbow", "RightLowArm", "RForeArm", "R_Elbow"},
  };
  return *aliases;
}

constexpr absl::string_view kRoleNames[kNumRoles] = {
    "root", "spine", "head", "left_hip", "right_hip", "left_knee", "right_knee",
    "left_ankle", "right_ankle", "left_arm", "right_arm", "left_elbow", "right_elbow"};

// ------------------------------------------------------------------ poses

// Anatomical pose: angles in degrees about the body's axes (X to the
// subject's left, Y up, Z forward); [0] is left, [1] right.
struct Pose {
  double heading = 0;
  Vec3 shift{};  // pelvis displacement in the body frame (lateral, vertical, forward)
  double pelvis_yaw = 0, pelvis_roll = 0, trunk_lean = 0, trunk_twist = 0, head_pitch = 0;
  double hip_flex[2]{}, hip_abd[2]{}, knee[2]{}, ankle[2]{};
  double arm_flex[2]{}, arm_abd[2]{}, elbow[2]{};
};

// Per-sequence subject and style.
struct Style {
  double speed, step_seconds, hip_amp, knee_amp, arm_ratio, bob, sway;
  double knee_rest, elbow_rest, arm_abd, hip_abd, lean;
  double leg_length;
  double stance_knee;  // SynthOptions::stance_knee_degrees
};

// How much lower the pelvis must sit for the stance foot to stay on the
// floor when the stance knee bends `knee` instead of `knee0` degrees with
// the thigh at `thigh` degrees of flexion (thigh and shank each about 0.45
// of the leg, as Crouch()).
double StanceDrop(const Style& st, double thigh, double knee0, double knee) {
  return 0.45 * st.leg_length * (std::cos(Radians(thigh - knee0)) - std::cos(Radians(thigh - knee)));
}

double Ease(double s) { return 0.5 - 0.5 * std::cos(std::numbers::pi * s); }
double Lerp(double a, double b, double u) { return a + (b - a) * u; }

Pose Neutral(const Style& st) {
  Pose p;
  for (int i = 0; i < 2; ++i) {
    p.knee[i] = st.knee_rest;
    p.elbow[i] = st.elbow_rest;
    p.arm_abd[i] = st.arm_abd;
    p.hip_abd[i] = st.hip_abd;
  }
  p.trunk_lean = st.lean;
  return p;
}

enum class Kind { kStand, kBeginStep, kStep, kEndStep, kTurn, kReach, kRetrieve, kJump, kRun, kSitDown };

struct Activity {
  Kind kind;
  int label;
  int64_t frames;
  int side = 0;          // swing leg / reaching arm: 0 left, 1 right
  double amount = 0;     // turn: degrees; reach: shoulder flexion; jump: crouch knee angle;
                         // run: amplitude at the start (0..1)
  double amount2 = 0;    // reach: elbow target; jump: height / leg; run: amplitude at the end
  double amount3 = 0;    // reach: trunk lean; jump: distance / leg; run: stride / leg
  double phase = 0;      // standing: idle phase
};

// Both legs bent by `knee` degrees with the thighs at half that angle and
// the feet flat: the pelvis sinks straight down over the feet (thigh and
// shank each about 0.45 of the hip height).
void Crouch(const Style& st, double knee, Pose* p) {
  for (int i = 0; i < 2; ++i) {
    p->knee[i] += knee;
    p->hip_flex[i] += 0.5 * knee;
    p->ankle[i] += 0.5 * knee;
  }
  p->shift[1] -= 0.9 * st.leg_length * (1 - std::cos(Radians(0.5 * knee)));
  p->trunk_lean += 0.25 * knee;
}

// A standing jump: crouch with the arms back, push off swinging them up,
// a flight of `amount2` leg lengths up and `amount3` forward, land in a
// crouch and stand.
void Jump(const Activity& a, const Style& st, double s, Pose* p, double* forward) {
  const double k = a.amount;
  double crouch = 0, arms = 0, lift = 0;
  if (s < 0.3) {
    const double c = Ease(s / 0.3);
    crouch = k * c;
    arms = -40 * c;
  } else if (s < 0.42) {
    const double c = Ease((s - 0.3) / 0.12);
    crouch = k * (1 - c);
    arms = Lerp(-40, 130, c);
    for (int i = 0; i < 2; ++i) p->ankle[i] -= 25 * c;  // toes push off
  } else if (s < 0.68) {
    const double f = (s - 0.42) / 0.26;
    lift = std::sin(std::numbers::pi * f);
    arms = Lerp(130, 60, f);
    for (int i = 0; i < 2; ++i) {
      p->knee[i] += 30 * lift;
      p->hip_flex[i] += 25 * lift;
      p->ankle[i] -= 15 * lift;
    }
  } else {
    const double f = (s - 0.68) / 0.32;
    crouch = 0.8 * k * std::sin(std::numbers::pi * f);
    arms = 60 * (1 - Ease(f));
  }
  Crouch(st, crouch, p);
  p->shift[1] += a.amount2 * st.leg_length * lift;
  for (int i = 0; i < 2; ++i) {
    p->arm_flex[i] = arms;
    p->elbow[i] += 15 * std::abs(arms) / 130;
  }
  p->head_pitch = -0.1 * arms;
  *forward = a.amount3 * st.leg_length * Ease(std::clamp((s - 0.36) / 0.34, 0.0, 1.0));
}

// One running stride, leg `side` swinging: long fast swings, the swing
// knee high, elbows bent, trunk forward, the pelvis highest in the flight
// phase. The amplitude ramps from `amount` to `amount2` over the stride.
void RunStride(const Activity& a, const Style& st, double s, Pose* p, double* forward) {
  const double pi = std::numbers::pi;
  const int sw = a.side, sn = 1 - sw;
  const double amp = Lerp(a.amount, a.amount2, s);
  const double hip = 40 * amp * std::sqrt(st.speed);
  const double u = Ease(s), bell = std::sin(pi * s);
  p->hip_flex[sw] = -hip + 2 * hip * u;
  p->hip_flex[sn] = hip - 2 * hip * u;
  p->knee[sw] += 100 * amp * std::pow(bell, 1.2);
  p->knee[sn] += 25 * amp * std::sin(pi * std::min(1.0, s / 0.6));
  p->ankle[sw] = 15 * bell;
  p->ankle[sn] = -20 * amp * u;
  p->arm_flex[sn] = -0.8 * hip + 1.6 * hip * u;
  p->arm_flex[sw] = 0.8 * hip - 1.6 * hip * u;
  for (int i = 0; i < 2; ++i) p->elbow[i] = Lerp(st.elbow_rest, 90, amp);
  p->trunk_lean += 10 * amp;
  // The stance foot stays on the floor (thigh and shank each ~0.45 of the hip
  // height), then leaves it: a flight phase over the last 30 % of the stride.
  const double thigh = Radians(p->hip_flex[sn]), shank = Radians(p->hip_flex[sn] - (p->knee[sn] - st.knee_rest));
  const double flight = s > 0.7 ? std::sin(pi * (s - 0.7) / 0.3) : 0.0;
  p->shift[1] = -0.45 * st.leg_length * (2 - std::cos(thigh) - std::cos(shank)) + 0.05 * st.leg_length * amp * flight;
  p->pelvis_yaw = -0.15 * (p->hip_flex[0] - p->hip_flex[1]);
  p->trunk_twist = -0.8 * p->pelvis_yaw;
  *forward = a.amount3 * st.leg_length * 0.5 * (a.amount + a.amount2) * s;
}

// Sits down on a seat at knee height (thighs level, shanks upright, the
// pelvis back over the seat, leaning forward on the way), stays, stands up.
void SitDown(const Style& st, double s, Pose* p) {
  double c = 1, lean = 0;
  if (s < 0.35) {
    c = Ease(s / 0.35);
    lean = std::sin(std::numbers::pi * s / 0.35);
  } else if (s > 0.65) {
    c = 1 - Ease((s - 0.65) / 0.35);
    lean = std::sin(std::numbers::pi * (s - 0.65) / 0.35);
  }
  const double a = 90 * c;
  for (int i = 0; i < 2; ++i) {
    p->hip_flex[i] = a;
    p->knee[i] += a;
    p->arm_flex[i] = 25 * lean + 10 * c;
    p->elbow[i] += 20 * c;
  }
  p->shift[1] = -0.45 * st.leg_length * (1 - std::cos(Radians(a)));
  p->shift[2] = -0.45 * st.leg_length * std::sin(Radians(a));
  p->trunk_lean += 20 * lean + 5 * c;
  p->head_pitch = -10 * lean;
}

// Pose at phase s in [0, 1) of an activity, and the forward travel of the
// pelvis since the activity began (body frame of its start heading).
Pose Evaluate(const Activity& a, const Style& st, double s, double* forward) {
  Pose p = Neutral(st);
  *forward = 0;
  const double u = Ease(s);
  const double bell = std::sin(std::numbers::pi * s);
  const double pi = std::numbers::pi;
  switch (a.kind) {
    case Kind::kStand: {
      const double w = bell * bell;
      p.shift[0] = 0.01 * st.leg_length * w * std::sin(2 * pi * s + a.phase);
      p.arm_flex[0] = 2.5 * w * std::sin(a.phase);
      p.arm_flex[1] = 2.5 * w * std::cos(a.phase);
      p.head_pitch = 4 * w * std::sin(a.phase * 1.7);
      p.knee[0] += 2 * w;
      break;
    }
    case Kind::kBeginStep:
    case Kind::kStep:
    case Kind::kEndStep: {
      const int sw = a.side;
      const int sn = 1 - sw;
      const double ws = a.kind == Kind::kBeginStep ? 0.0 : 1.0;  // start amplitude / A
      const double we = a.kind == Kind::kEndStep ? 0.0 : 1.0;    // end amplitude / A
      const double k = 0.5 * (ws + we);
      const double as = ws * st.hip_amp, ae = we * st.hip_amp;
      p.hip_flex[sw] = -as + (as + ae) * u;
      p.hip_flex[sn] = as - (as + ae) * u;
      p.knee[sw] += st.knee_amp * (0.6 + 0.4 * k) * std::pow(bell, 1.5);
      // The default knee, whose pelvis height the bob alone sets.
      const double default_knee = p.knee[sn] + kDefaultStanceKneeDegrees * k * bell;
      p.knee[sn] += st.stance_knee * k * bell;
      p.ankle[sw] = 12 * bell;
      p.ankle[sn] = -10 * k * u;
      const double bs = as * st.arm_ratio, be = ae * st.arm_ratio;
      p.arm_flex[sn] = -bs + (bs + be) * u;
      p.arm_flex[sw] = bs - (bs + be) * u;
      p.elbow[sn] += 0.4 * std::max(0.0, p.arm_flex[sn]);
      p.elbow[sw] += 0.4 * std::max(0.0, p.arm_flex[sw]);
      const double side_sign = sn == 0 ? 1.0 : -1.0;  // pelvis moves over the stance leg
      p.shift[0] = st.sway * k * bell * side_sign;
      p.shift[1] = -st.bob * (1 - bell) * (ws * (1 - u) + we * u);
      if (st.stance_knee != kDefaultStanceKneeDegrees) {
        p.shift[1] -= StanceDrop(st, p.hip_flex[sn], default_knee, p.knee[sn]);
      }
      p.pelvis_yaw = -0.2 * (p.hip_flex[0] - p.hip_flex[1]);
      p.pelvis_roll = 2.5 * k * bell * side_sign;
      p.trunk_twist = -0.6 * p.pelvis_yaw;
      const double step = 2 * st.leg_length * std::sin(Radians(st.hip_amp));
      if (a.kind == Kind::kStep) {
        *forward = step * s;
      } else if (a.kind == Kind::kBeginStep) {
        *forward = 0.5 * step * s * s;
      } else {
        *forward = 0.5 * step * (1 - (1 - s) * (1 - s));
      }
      break;
    }
    case Kind::kTurn: {
      p.heading = a.amount * (3 * s * s - 2 * s * s * s);
      const int shuffles = std::max(2, static_cast<int>(std::lround(std::abs(a.amount) / 45)));
      const double q = s * shuffles;
      const int leg = static_cast<int>(q) % 2;
      const double sub = std::sin(pi * (q - std::floor(q)));
      p.knee[leg] += 22 * sub;
      p.hip_flex[leg] = 8 * sub;
      p.ankle[leg] = 6 * sub;
      p.shift[1] = -0.1 * st.bob * sub;
      p.trunk_twist = 10 * bell * (a.amount > 0 ? 1 : -1);
      p.pelvis_yaw = 4 * bell * (a.amount > 0 ? 1 : -1);
      p.arm_abd[0] += 4 * bell;
      p.arm_abd[1] += 4 * bell;
      break;
    }
    case Kind::kReach: {
      // Extend over the first 80 %, then hold at the target.
      const double r = Ease(std::min(1.0, s / 0.8));
      const int arm = a.side;
      p.arm_flex[arm] = a.amount * r;
      p.arm_abd[arm] = Lerp(st.arm_abd, 12, r);
      p.elbow[arm] = Lerp(st.elbow_rest, a.amount2, r);
      p.trunk_lean = Lerp(st.lean, a.amount3, r);
      p.knee[0] += 6 * r;
      p.knee[1] += 6 * r;
      p.head_pitch = 10 * r;
      p.arm_flex[1 - arm] = 6 * r;
      break;
    }
    case Kind::kRetrieve: {
      const int arm = a.side;
      p.arm_flex[arm] = a.amount * (1 - u);
      p.arm_abd[arm] = Lerp(12, st.arm_abd, u);
      // Bring the object in towards the body: the elbow bends on the way back.
      p.elbow[arm] = Lerp(a.amount2, st.elbow_rest, u) + 50 * bell;
      p.trunk_lean = Lerp(a.amount3, st.lean, u);
      p.knee[0] += 6 * (1 - u);
      p.knee[1] += 6 * (1 - u);
      p.head_pitch = 10 * (1 - u);
      p.arm_flex[1 - arm] = 6 * (1 - u);
      break;
    }
    case Kind::kJump:
      Jump(a, st, s, &p, forward);
      break;
    case Kind::kRun:
      RunStride(a, st, s, &p, forward);
      break;
    case Kind::kSitDown:
      SitDown(st, s, &p);
      break;
  }
  return p;
}

// ---------------------------------------------------------------- planning

enum Label {
  kStanding, kLeftStep, kRightStep, kBeginLeftStep, kEndLeftStep, kBeginRightStep,
  kEndRightStep, kReachLabel, kRetrieveLabel, kTurnLabel
};

int64_t Frames(double seconds, double fps) {
  return std::max<int64_t>(2, std::llround(seconds * fps));
}

Activity Standing(Rng& rng, const Style& st, double fps, double lo, double hi) {
  return {.kind = Kind::kStand, .label = kStanding, .frames = Frames(rng.Uniform(lo, hi), fps),
          .phase = rng.Uniform(0, 2 * std::numbers::pi)};
}

std::vector<Activity> WalkBout(Rng& rng, const Style& st, double fps) {
  std::vector<Activity> bout;
  int leg = rng.UniformInt(0, 1);
  auto step_frames = [&](double factor) {
    return Frames(st.step_seconds * factor * rng.Uniform(0.9, 1.1), fps);
  };
  bout.push_back({.kind = Kind::kBeginStep, .label = leg == 0 ? kBeginLeftStep : kBeginRightStep,
                  .frames = step_frames(0.85), .side = leg});
  const int steps = rng.UniformInt(1, 6);
  for (int i = 0; i < steps; ++i) {
    leg = 1 - leg;
    bout.push_back({.kind = Kind::kStep, .label = leg == 0 ? kLeftStep : kRightStep,
                    .frames = step_frames(1.0), .side = leg});
  }
  leg = 1 - leg;  // the trailing leg closes the bout
  bout.push_back({.kind = Kind::kEndStep, .label = leg == 0 ? kEndLeftStep : kEndRightStep,
                  .frames = step_frames(0.85), .side = leg});
  return bout;
}

// What a take may contain beyond walking and standing: the paper's
// omittable motions, and the label of each extra motion (-1: off).
struct Repertoire {
  bool turn = true, reach = true;
  std::vector<std::pair<Kind, int>> extras;  // kind, label
};

std::vector<Activity> RunBout(Rng& rng, const Style& st, double fps, int label) {
  std::vector<Activity> bout;
  const int strides = rng.UniformInt(4, 10);
  const double stride = rng.Uniform(1.1, 1.5);
  int leg = rng.UniformInt(0, 1);
  for (int i = 0; i < strides; ++i, leg = 1 - leg) {
    bout.push_back({.kind = Kind::kRun, .label = label,
                    .frames = Frames(rng.Uniform(0.30, 0.38) / std::sqrt(st.speed), fps), .side = leg,
                    .amount = i == 0 ? 0.3 : 1.0, .amount2 = i + 1 == strides ? 0.3 : 1.0, .amount3 = stride});
  }
  return bout;
}

std::vector<Activity> Extra(Rng& rng, const Style& st, double fps, Kind kind, int label) {
  switch (kind) {
    case Kind::kJump: {
      std::vector<Activity> jumps;
      const int n = rng.UniformInt(1, 3);
      for (int i = 0; i < n; ++i) {
        jumps.push_back({.kind = Kind::kJump, .label = label, .frames = Frames(rng.Uniform(0.9, 1.4) / st.speed, fps),
                         .amount = rng.Uniform(60, 100), .amount2 = rng.Uniform(0.1, 0.3),
                         .amount3 = rng.Chance(0.3) ? 0.0 : rng.Uniform(0.3, 1.2)});
      }
      return jumps;
    }
    case Kind::kRun:
      return RunBout(rng, st, fps, label);
    default:
      return {{.kind = Kind::kSitDown, .label = label, .frames = Frames(rng.Uniform(2.5, 4.0) / st.speed, fps)}};
  }
}

std::vector<Activity> Plan(Rng& rng, const Style& st, double fps, int64_t total_frames, const Repertoire& repertoire) {
  std::vector<Activity> plan;
  int64_t used = 0;
  auto push_all = [&](const std::vector<Activity>& acts) {
    int64_t n = 0;
    for (const Activity& a : acts) n += a.frames;
    if (used + n > total_frames) return false;
    for (const Activity& a : acts) plan.push_back(a);
    used += n;
    return true;
  };
  push_all({Standing(rng, st, fps, 0.5, 2.0)});
  for (int attempt = 0; attempt < 64; ++attempt) {
    std::vector<Activity> next;
    // Extra motions draw first, and only when asked for: the default takes stay as they were.
    if (!repertoire.extras.empty() && rng.Chance(0.35)) {
      const auto& [kind, label] = repertoire.extras[rng.UniformInt(0, static_cast<int>(repertoire.extras.size()) - 1)];
      next = Extra(rng, st, fps, kind, label);
      if (rng.Chance(0.5)) next.push_back(Standing(rng, st, fps, 0.3, 1.5));
      if (!push_all(next)) break;
      continue;
    }
    const double r = rng.Uniform(0, 1);
    if (r < 0.45) {
      next = WalkBout(rng, st, fps);
    } else if ((r < 0.65 && !repertoire.turn) || (r >= 0.65 && r < 0.9 && !repertoire.reach)) {
      next.push_back(Standing(rng, st, fps, 0.5, 2.5));  // an omitted motion
    } else if (r < 0.65) {
      const double degrees = rng.Uniform(60, 180) * (rng.Chance(0.5) ? 1 : -1);
      next.push_back({.kind = Kind::kTurn, .label = kTurnLabel,
                      .frames = Frames((0.8 + std::abs(degrees) / 120) / st.speed, fps),
                      .amount = degrees});
    } else if (r < 0.9) {
      const int arm = rng.Chance(0.6) ? 1 : 0;
      const double flex = rng.Uniform(55, 110);
      const double elbow = rng.Uniform(0, 20);
      const double lean = rng.Uniform(3, 20);
      next.push_back({.kind = Kind::kReach, .label = kReachLabel,
                      .frames = Frames(rng.Uniform(0.6, 1.3) / st.speed, fps), .side = arm,
                      .amount = flex, .amount2 = elbow, .amount3 = lean});
      next.push_back({.kind = Kind::kRetrieve, .label = kRetrieveLabel,
                      .frames = Frames(rng.Uniform(0.6, 1.4) / st.speed, fps), .side = arm,
                      .amount = flex, .amount2 = elbow, .amount3 = lean});
    } else {
      next.push_back(Standing(rng, st, fps, 0.5, 2.5));
    }
    if (next.front().kind != Kind::kStand && rng.Chance(0.5)) {
      next.push_back(Standing(rng, st, fps, 0.3, 1.5));
    }
    if (!push_all(next)) break;
  }
  // Fill the rest of the take with standing.
  if (used < total_frames) {
    Activity rest = Standing(rng, st, fps, 1, 1);
    rest.frames = total_frames - used;
    if (!plan.empty() && plan.back().kind == Kind::kStand) {
      plan.back().frames += rest.frames;
    } else {
      plan.push_back(rest);
    }
  }
  return plan;
}

// ------------------------------------------------------------- animation

struct Rig {
  BvhSkeleton skeleton;
  std::array<int, kNumRoles> roles;
  std::vector<Mat3> base_local;   // rotation taking the rest pose to neutral standing
  std::vector<Mat3> base_world;   // accumulated base rotations
  double root_height = 0;         // pelvis height that puts the lowest point on the floor
  double leg_length = 0;
};

// Direction of a joint's bone: its first non-degenerate child offset or End Site.
std::optional<Vec3> BoneDirection(const BvhSkeleton& skeleton, int joint) {
  for (size_t c = joint + 1; c < skeleton.joints.size(); ++c) {
    if (skeleton.joints[c].parent == joint && Norm(skeleton.joints[c].offset) > 1e-6) {
      return skeleton.joints[c].offset;
    }
  }
  if (skeleton.joints[joint].end_site && Norm(*skeleton.joints[joint].end_site) > 1e-6) {
    return *skeleton.joints[joint].end_site;
  }
  return std::nullopt;
}

absl::StatusOr<Rig> BuildRig(BvhSkeleton skeleton) {
  Rig rig;
  const int n = static_cast<int>(skeleton.joints.size());
  if (n == 0) return absl::InvalidArgumentError("template skeleton has no joints");
  rig.roles.fill(-1);
  rig.roles[kRoot] = 0;
  for (int role = 1; role < kNumRoles; ++role) {
    for (const std::string& alias : RoleAliases()[role]) {
      if (int j = skeleton.FindJoint(alias); j >= 0) {
        rig.roles[role] = j;
        break;
      }
    }
  }
  for (int role : {kHipL, kHipR, kKneeL, kKneeR}) {
    if (rig.roles[role] < 0) {
      std::string tried;
      for (const std::string& alias : RoleAliases()[role]) absl::StrAppend(&tried, tried.empty() ? "" : ", ", alias);
      return absl::InvalidArgumentError(absl::StrCat("template skeleton has no joint for the ",
                                                     kRoleNames[role], " (tried ", tried, ")"));
    }
  }
  // Where each role's bone should point when standing neutral.
  std::array<std::optional<Vec3>, kNumRoles> target;
  target[kSpine] = Vec3{0, 1, 0};
  target[kHipL] = target[kHipR] = target[kKneeL] = target[kKneeR] = Vec3{0, -1, 0};
  target[kArmL] = Vec3{0.08, -1, 0};
  target[kArmR] = Vec3{-0.08, -1, 0};
  target[kElbowL] = target[kElbowR] = Vec3{0, -1, 0.05};

  rig.base_local.assign(n, kIdentity);
  rig.base_world.assign(n, kIdentity);
  for (int j = 0; j < n; ++j) {
    const int parent = skeleton.joints[j].parent;
    const Mat3 parent_world = parent >= 0 ? rig.base_world[parent] : kIdentity;
    for (int role = 0; role < kNumRoles; ++role) {
      if (rig.roles[role] != j || !target[role]) continue;
      if (std::optional<Vec3> bone = BoneDirection(skeleton, j)) {
        rig.base_local[j] = Align(*bone, Apply(Transpose(parent_world), *target[role]));
      }
    }
    rig.base_world[j] = Mul(parent_world, rig.base_local[j]);
  }
  // Neutral pose positions relative to the root, to stand on the floor.
  std::vector<Vec3> pos(n);
  double lowest = 0;
  for (int j = 0; j < n; ++j) {
    const int parent = skeleton.joints[j].parent;
    if (parent < 0) {
      pos[j] = {0, 0, 0};
    } else {
      const Vec3 d = Apply(rig.base_world[parent], skeleton.joints[j].offset);
      pos[j] = {pos[parent][0] + d[0], pos[parent][1] + d[1], pos[parent][2] + d[2]};
    }
    lowest = std::min(lowest, pos[j][1]);
    if (skeleton.joints[j].end_site) {
      lowest = std::min(lowest, pos[j][1] + Apply(rig.base_world[j], *skeleton.joints[j].end_site)[1]);
    }
  }
  rig.root_height = -lowest;
  rig.leg_length = pos[rig.roles[kHipL]][1] - lowest;
  if (rig.leg_length <= 0) return absl::InvalidArgumentError("template skeleton has no legs below the hips");
  rig.skeleton = std::move(skeleton);
  return rig;
}

// Anatomical rotation of each role for a pose.
std::array<Mat3, kNumRoles> RoleRotations(const Pose& p) {
  std::array<Mat3, kNumRoles> m;
  m[kRoot] = Mul(Rot(1, p.heading + p.pelvis_yaw), Rot(2, p.pelvis_roll));
  m[kSpine] = Mul(Rot(0, p.trunk_lean), Rot(1, p.trunk_twist));
  m[kHead] = Rot(0, p.head_pitch);
  for (int i = 0; i < 2; ++i) {
    const double side = i == 0 ? 1.0 : -1.0;  // abduction moves the left limb to +X
    m[kHipL + i] = Mul(Rot(0, -p.hip_flex[i]), Rot(2, side * p.hip_abd[i]));
    m[kKneeL + i] = Rot(0, p.knee[i]);
    m[kAnkleL + i] = Rot(0, -p.ankle[i]);
    m[kArmL + i] = Mul(Rot(0, -p.arm_flex[i]), Rot(2, side * p.arm_abd[i]));
    m[kElbowL + i] = Rot(0, -p.elbow[i]);
  }
  return m;
}

// Writes one frame of channel values for the given pose and root position.
void PoseToChannels(const Rig& rig, const Pose& pose, const Vec3& root_position, float* row) {
  const BvhSkeleton& sk = rig.skeleton;
  const std::array<Mat3, kNumRoles> motion = RoleRotations(pose);
  for (int j = 0; j < static_cast<int>(sk.joints.size()); ++j) {
    const BvhJoint& joint = sk.joints[j];
    Mat3 m = kIdentity;
    for (int role = 0; role < kNumRoles; ++role) {
      if (rig.roles[role] == j) m = motion[role];
    }
    // Motion is about the body's axes: conjugate by the parent's neutral orientation.
    Mat3 local = rig.base_local[j];
    if (joint.parent >= 0) {
      const Mat3& w = rig.base_world[joint.parent];
      local = Mul(Mul(Mul(Transpose(w), m), w), local);
    } else {
      local = Mul(m, local);
    }
    int axes[3];
    int rotations = 0;
    for (size_t c = 0; c < joint.channels.size(); ++c) {
      const BvhChannel ch = joint.channels[c];
      if (IsRotation(ch)) {
        if (rotations < 3) axes[rotations] = ChannelAxis(ch);
        ++rotations;
      } else {
        const int axis = ChannelAxis(ch);
        row[joint.first_channel + c] =
            joint.parent < 0 ? static_cast<float>(root_position[axis] - joint.offset[axis]) : 0.0f;
      }
    }
    // Joints with fewer than three rotation channels cannot take an arbitrary
    // rotation; they keep their rest orientation.
    std::array<double, 3> angles{0, 0, 0};
    if (rotations == 3) angles = DecomposeEuler(local, axes[0], axes[1], axes[2]);
    int r = 0;
    for (size_t c = 0; c < joint.channels.size(); ++c) {
      if (IsRotation(joint.channels[c])) row[joint.first_channel + c] = static_cast<float>(angles[r++]);
    }
  }
}

BvhSkeleton ScaledSkeleton(const BvhSkeleton& base, double scale, double leg_ratio,
                           const std::array<int, kNumRoles>& roles) {
  BvhSkeleton sk = base;
  std::vector<bool> in_leg(sk.joints.size(), false);
  for (size_t j = 0; j < sk.joints.size(); ++j) {
    const int parent = sk.joints[j].parent;
    in_leg[j] = parent >= 0 && (in_leg[parent] || parent == roles[kHipL] || parent == roles[kHipR]);
    const double f = scale * (in_leg[j] ? leg_ratio : 1.0);
    for (double& v : sk.joints[j].offset) v *= f;
    if (sk.joints[j].end_site) {
      for (double& v : *sk.joints[j].end_site) v *= f;
    }
  }
  return sk;
}

}  // namespace

BvhSkeleton CmuSkeleton() {
  struct Row {
    const char* name;
    int parent;
    Vec3 offset;
    std::optional<Vec3> end_site;
  };
  // Hierarchy and offsets of the CMU motion capture database's BVH conversion.
  static constexpr std::optional<Vec3> kNone = std::nullopt;
  const Row rows[] = {
      {"Hips", -1, {0, 0, 0}, kNone},
      {"LHipJoint", 0, {0, 0, 0}, kNone},
      {"LeftUpLeg", 1, {1.36306, -1.79463, 0.83929}, kNone},
      {"LeftLeg", 2, {2.44811, -6.72613, 0}, kNone},
      {"LeftFoot", 3, {2.5622, -7.03959, 0}, kNone},
      {"LeftToeBase", 4, {0.15764, -0.43311, 2.32255}, Vec3{0, 0, 1.18966}},
      {"RHipJoint", 0, {0, 0, 0}, kNone},
      {"RightUpLeg", 6, {-1.30552, -1.79463, 0.83929}, kNone},
      {"RightLeg", 7, {-2.54253, -6.98555, 0}, kNone},
      {"RightFoot", 8, {-2.56826, -7.05623, 0}, kNone},
      {"RightToeBase", 9, {-0.16473, -0.45259, 2.36315}, Vec3{0, 0, 1.21082}},
      {"LowerBack", 0, {0, 0, 0}, kNone},
      {"Spine", 11, {0.02827, 2.03559, -0.19338}, kNone},
      {"Spine1", 12, {0.05672, 2.04885, -0.04275}, kNone},
      {"Neck", 13, {0, 0, 0}, kNone},
      {"Neck1", 14, {-0.05417, 1.74624, 0.17202}, kNone},
      {"Head", 15, {0.10407, 1.76136, -0.12397}, Vec3{0.0372, 1.77044, -0.06241}},
      {"LeftShoulder", 13, {0, 0, 0}, kNone},
      {"LeftArm", 17, {3.36241, 1.20089, -0.31121}, kNone},
      {"LeftForeArm", 18, {4.983, 0, 0}, kNone},
      {"LeftHand", 19, {3.48356, 0, 0}, kNone},
      {"LeftFingerBase", 20, {0, 0, 0}, kNone},
      {"LFingers", 21, {0.71526, 0, 0}, Vec3{0.57666, 0, 0}},
      {"LThumb", 20, {0, 0, 0}, Vec3{0.58547, 0, 0.58547}},
      {"RightShoulder", 13, {0, 0, 0}, kNone},
      {"RightArm", 24, {-3.1366, 1.37405, -0.40465}, kNone},
      {"RightForeArm", 25, {-5.2419, 0, 0}, kNone},
      {"RightHand", 26, {-3.44417, 0, 0}, kNone},
      {"RightFingerBase", 27, {0, 0, 0}, kNone},
      {"RFingers", 28, {-0.62253, 0, 0}, Vec3{-0.5019, 0, 0}},
      {"RThumb", 27, {0, 0, 0}, Vec3{-0.50956, 0, 0.50956}},
  };
  BvhSkeleton sk;
  for (const Row& row : rows) {
    BvhJoint joint{.name = row.name, .parent = row.parent, .offset = row.offset};
    if (row.parent < 0) {
      joint.channels = {BvhChannel::kXposition, BvhChannel::kYposition, BvhChannel::kZposition};
    }
    joint.channels.insert(joint.channels.end(),
                          {BvhChannel::kZrotation, BvhChannel::kYrotation, BvhChannel::kXrotation});
    joint.first_channel = sk.num_channels;
    sk.num_channels += static_cast<int>(joint.channels.size());
    joint.end_site = row.end_site;
    sk.joints.push_back(std::move(joint));
  }
  return sk;
}

namespace {

absl::StatusOr<Repertoire> RepertoireOf(const SynthOptions& options) {
  Repertoire r;
  for (const std::string& name : options.without) {
    if (name == "turn") {
      r.turn = false;
    } else if (name == "reach") {
      r.reach = false;
    } else {
      return absl::InvalidArgumentError(absl::StrCat("cannot leave out '", name, "' (known: turn, reach)"));
    }
  }
  const std::vector<std::string>& extras = ExtraMotionNames();
  for (const std::string& name : options.extra_motions) {
    if (std::find(extras.begin(), extras.end(), name) == extras.end()) {
      return absl::InvalidArgumentError(absl::StrCat("unknown extra motion '", name, "' (known: jump, run, sit_down)"));
    }
  }
  // Labels after the paper's ten, in ExtraMotionNames() order.
  int label = static_cast<int>(PaperLabelNames().size());
  constexpr Kind kKinds[] = {Kind::kJump, Kind::kRun, Kind::kSitDown};
  for (size_t i = 0; i < extras.size(); ++i) {
    if (std::find(options.extra_motions.begin(), options.extra_motions.end(), extras[i]) != options.extra_motions.end()) {
      r.extras.push_back({kKinds[i], label++});
    }
  }
  return r;
}

}  // namespace

const std::vector<std::string>& ExtraMotionNames() {
  static const auto* names = new std::vector<std::string>{"jump", "run", "sit_down"};
  return *names;
}

absl::StatusOr<std::vector<std::string>> SynthLabelNames(const SynthOptions& options) {
  ASSIGN_OR_RETURN(const Repertoire repertoire, RepertoireOf(options));
  std::vector<std::string> names = PaperLabelNames();
  for (const std::string& extra : ExtraMotionNames()) {
    if (std::find(options.extra_motions.begin(), options.extra_motions.end(), extra) != options.extra_motions.end()) {
      names.push_back(extra);
    }
  }
  return names;
}

absl::StatusOr<SynthSequence> SynthesizeSequence(const SynthOptions& options, int index) {
  if (!(options.frame_rate > 0)) return absl::InvalidArgumentError("frame rate must be positive");
  if (!(options.stance_knee_degrees >= 0 && options.stance_knee_degrees <= 60)) {
    return absl::InvalidArgumentError(
        absl::StrCat("stance knee flexion must be 0-60 degrees, not ", options.stance_knee_degrees));
  }
  if (options.min_frames < 2 || options.max_frames < options.min_frames) {
    return absl::InvalidArgumentError(absl::StrCat("bad frame range [", options.min_frames, ", ",
                                                   options.max_frames, "]"));
  }
  Rng rng(options.seed * 0x2545f4914f6cdd1dull + static_cast<uint64_t>(index) * 0x9e3779b97f4a7c15ull + 1);
  for (int i = 0; i < 4; ++i) rng.Next();

  ASSIGN_OR_RETURN(Rig template_rig, BuildRig(options.skeleton ? *options.skeleton : CmuSkeleton()));
  const double scale = rng.Uniform(0.85, 1.15);
  const double leg_ratio = rng.Uniform(0.95, 1.05);
  ASSIGN_OR_RETURN(Rig rig, BuildRig(ScaledSkeleton(template_rig.skeleton, scale, leg_ratio,
                                                    template_rig.roles)));

  Style st;
  st.speed = rng.Uniform(0.8, 1.25);
  st.step_seconds = rng.Uniform(0.5, 0.6) / st.speed;
  st.hip_amp = rng.Uniform(16, 24) * std::sqrt(st.speed);
  st.knee_amp = rng.Uniform(45, 62);
  st.arm_ratio = rng.Uniform(0.5, 1.1);
  st.leg_length = rig.leg_length;
  st.bob = rig.leg_length * rng.Uniform(0.015, 0.03);
  st.sway = rig.leg_length * rng.Uniform(0.02, 0.04);
  st.knee_rest = rng.Uniform(2, 6);
  st.elbow_rest = rng.Uniform(8, 20);
  st.arm_abd = rng.Uniform(4, 12);
  st.hip_abd = rng.Uniform(1, 4);
  st.lean = rng.Uniform(0, 5);
  st.stance_knee = options.stance_knee_degrees;
  const double rot_noise = options.rotation_noise_degrees * rng.Uniform(0.5, 1.5);
  const double pos_noise = options.position_noise * rng.Uniform(0.5, 1.5);

  const int64_t total = rng.UniformInt(static_cast<int>(options.min_frames),
                                       static_cast<int>(options.max_frames));
  ASSIGN_OR_RETURN(const Repertoire repertoire, RepertoireOf(options));
  const std::vector<Activity> plan = Plan(rng, st, options.frame_rate, total, repertoire);

  SynthSequence seq;
  seq.clip.skeleton = rig.skeleton;
  seq.clip.frame_time = 1.0 / options.frame_rate;
  seq.clip.num_frames = total;
  const int channels = rig.skeleton.num_channels;
  seq.clip.values.assign(static_cast<size_t>(total) * channels, 0.0f);
  seq.labels.reserve(static_cast<size_t>(total));

  double heading = rng.Uniform(0, 360);
  Vec3 start = {rng.Uniform(-20, 20), 0, rng.Uniform(-20, 20)};
  int64_t t = 0;
  for (const Activity& a : plan) {
    for (int64_t f = 0; f < a.frames; ++f, ++t) {
      double forward = 0;
      Pose pose = Evaluate(a, st, static_cast<double>(f) / a.frames, &forward);
      const Mat3 h = Rot(1, heading);
      // Travel along the start heading; the sway and bob follow the current one.
      const Vec3 travel = Apply(h, {0, 0, forward});
      pose.heading += heading;
      const Vec3 shift = Apply(Rot(1, pose.heading), pose.shift);
      const Vec3 root = {start[0] + travel[0] + shift[0] + pos_noise * rng.Normal(),
                         rig.root_height + shift[1] + pos_noise * rng.Normal(),
                         start[2] + travel[2] + shift[2] + pos_noise * rng.Normal()};
      float* row = seq.clip.values.data() + t * channels;
      PoseToChannels(rig, pose, root, row);
      for (const BvhJoint& joint : rig.skeleton.joints) {
        for (size_t c = 0; c < joint.channels.size(); ++c) {
          if (IsRotation(joint.channels[c])) {
            row[joint.first_channel + c] += static_cast<float>(rot_noise * rng.Normal());
          }
        }
      }
      seq.labels.push_back(a.label);
    }
    // Carry the end state of the activity into the next one.
    double forward = 0;
    Pose end = Evaluate(a, st, 1.0, &forward);
    const Vec3 travel = Apply(Rot(1, heading), {0, 0, forward});
    start = {start[0] + travel[0], 0, start[2] + travel[2]};
    heading += end.heading;
  }
  return seq;
}

absl::Status WriteSynthDataset(const std::string& dir, const SynthOptions& options,
                               const std::string& source_description) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", dir, ": ", ec.message()));
  ASSIGN_OR_RETURN(const std::vector<std::string> names, SynthLabelNames(options));
  ASSIGN_OR_RETURN(LabelSet labels, LabelSet::Create(names));
  dtfcn::v1::DatasetManifest manifest;
  manifest.set_name(std::filesystem::path(dir).filename().string());
  for (const std::string& name : labels.names()) manifest.add_label_names(name);
  manifest.set_frame_rate(options.frame_rate);
  manifest.set_source(source_description);
  for (int i = 0; i < options.num_sequences; ++i) {
    ASSIGN_OR_RETURN(SynthSequence seq, SynthesizeSequence(options, i));
    const std::string stem = absl::StrFormat("seq_%03d", i);
    RETURN_IF_ERROR(WriteBvhFile((std::filesystem::path(dir) / (stem + ".bvh")).string(), seq.clip));
    RETURN_IF_ERROR(WriteFileAtomically((std::filesystem::path(dir) / (stem + ".segments")).string(),
                                        FormatSegmentsText(FramesToSegments(seq.labels), labels)));
    auto* entry = manifest.add_sequences();
    entry->set_motion(stem + ".bvh");
    entry->set_labels(stem + ".segments");
  }
  return WriteManifest(dir, manifest);
}

}  // namespace dtfcn

#include "model/synth/synth.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>

#include "gtest/gtest.h"
#include "model/io/kinematics.h"
#include "model/util/status_macros.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

SynthOptions Small(uint64_t seed) {
  SynthOptions options;
  options.seed = seed;
  return options;
}

// The i-th take of `options` with its joints' world positions.
struct SynthesizedTake {
  std::vector<int> labels;
  Motion motion;
};
absl::StatusOr<SynthesizedTake> SynthesizeWithMotion(const SynthOptions& options, int i) {
  ASSIGN_OR_RETURN(auto seq, SynthesizeSequence(options, i));
  ASSIGN_OR_RETURN(Motion motion, ForwardKinematics(seq.clip));
  return SynthesizedTake{seq.labels, std::move(motion)};
}

// Every frame keeps the head above the hips, and the feet reach the floor
// without sinking far below it; returns the lowest toe height.
double ExpectUprightOnTheFloor(const Motion& m, double leg) {
  const int hips = m.FindJoint("Hips"), head = m.FindJoint("Head");
  const int ltoe = m.FindJoint("LeftToeBase"), rtoe = m.FindJoint("RightToeBase");
  double lowest = 1e9;
  for (int64_t t = 0; t < m.num_frames; ++t) {
    lowest = std::min<double>({lowest, m.at(t, ltoe, 1), m.at(t, rtoe, 1)});
    EXPECT_GT(m.at(t, head, 1), m.at(t, hips, 1) + 0.3 * leg) << "head above hips, frame " << t;
  }
  EXPECT_NEAR(lowest, 0.0, 0.12 * leg) << "feet reach the floor and do not sink far below it";
  return lowest;
}

TEST(SynthTest, DeterministicBySeed) {
  auto a = SynthesizeSequence(Small(7), 3);
  auto b = SynthesizeSequence(Small(7), 3);
  auto c = SynthesizeSequence(Small(8), 3);
  auto d = SynthesizeSequence(Small(7), 4);
  ASSERT_OK(a);
  ASSERT_OK(b);
  ASSERT_OK(c);
  ASSERT_OK(d);
  EXPECT_EQ(WriteBvh(a->clip), WriteBvh(b->clip));
  EXPECT_EQ(a->labels, b->labels);
  EXPECT_NE(WriteBvh(a->clip), WriteBvh(c->clip));
  EXPECT_NE(WriteBvh(a->clip), WriteBvh(d->clip));
}

TEST(SynthTest, LengthsRateAndSkeleton) {
  std::set<int> labels_seen;
  for (int i = 0; i < 20; ++i) {
    auto seq = SynthesizeSequence(Small(1), i);
    ASSERT_OK(seq);
    EXPECT_GE(seq->clip.num_frames, 600);
    EXPECT_LE(seq->clip.num_frames, 1500);
    EXPECT_EQ(static_cast<int64_t>(seq->labels.size()), seq->clip.num_frames);
    EXPECT_NEAR(seq->clip.frame_rate(), 60.0, 1e-9);
    EXPECT_EQ(seq->clip.skeleton.joints.size(), 31u);
    labels_seen.insert(seq->labels.begin(), seq->labels.end());
  }
  EXPECT_EQ(labels_seen.size(), 10u) << "every one of the paper's labels occurs in 20 takes";
}

TEST(SynthTest, SameSkeletonAsCmuFiles) {
  auto cmu = ReadBvhFile(DTFCN_CMU_BVH("01_01.bvh"));
  ASSERT_OK(cmu);
  const BvhSkeleton ours = CmuSkeleton();
  ASSERT_EQ(ours.joints.size(), cmu->skeleton.joints.size());
  for (size_t j = 0; j < ours.joints.size(); ++j) {
    EXPECT_EQ(ours.joints[j].name, cmu->skeleton.joints[j].name);
    EXPECT_EQ(ours.joints[j].parent, cmu->skeleton.joints[j].parent);
    EXPECT_EQ(ours.joints[j].channels, cmu->skeleton.joints[j].channels);
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(ours.joints[j].offset[a], cmu->skeleton.joints[j].offset[a], 1e-5);
  }
}

// Body heading (degrees) from the hip line, as a person would judge it.
double Heading(const Motion& m, int64_t t) {
  const int l = m.FindJoint("LeftUpLeg");
  const int r = m.FindJoint("RightUpLeg");
  const double lx = m.at(t, l, 0) - m.at(t, r, 0);
  const double lz = m.at(t, l, 2) - m.at(t, r, 2);
  return std::atan2(-lz, lx) * 180 / std::numbers::pi;
}

double AngleDiff(double a, double b) {
  double d = a - b;
  while (d > 180) d -= 360;
  while (d < -180) d += 360;
  return d;
}

// Knee flexion in degrees: the angle between thigh and shank, 0 when straight.
double KneeFlexion(const Motion& m, int64_t t, const char* hip, const char* knee, const char* ankle) {
  const int h = m.FindJoint(hip), k = m.FindJoint(knee), a = m.FindJoint(ankle);
  double u[3], w[3], uu = 0, ww = 0, uw = 0;
  for (int i = 0; i < 3; ++i) {
    u[i] = m.at(t, h, i) - m.at(t, k, i);
    w[i] = m.at(t, a, i) - m.at(t, k, i);
    uu += u[i] * u[i], ww += w[i] * w[i], uw += u[i] * w[i];
  }
  return 180 - std::acos(std::clamp(uw / std::sqrt(uu * ww), -1.0, 1.0)) * 180 / std::numbers::pi;
}

// A walk with a bent stance knee: the stance leg's knee bends more in the
// middle of each step, the pelvis sits lower to keep that foot on the floor,
// and nothing else about the takes changes (labels, frame count).
TEST(SynthTest, AFlexedStanceKneeLowersThePelvisAndKeepsTheFootDown) {
  SynthOptions bent = Small(5);
  bent.stance_knee_degrees = 20;
  double knee_default = 0, knee_bent = 0, pelvis_default = 0, pelvis_bent = 0;
  int steps = 0;
  for (int i = 0; i < 4; ++i) {
    auto plain = SynthesizeWithMotion(Small(5), i);
    auto flexed = SynthesizeWithMotion(bent, i);
    ASSERT_OK(plain);
    ASSERT_OK(flexed);
    ASSERT_EQ(plain->labels, flexed->labels);
    const int hips = flexed->motion.FindJoint("Hips");
    const double leg = flexed->motion.at(0, hips, 1);
    ExpectUprightOnTheFloor(flexed->motion, leg);
    for (const LabeledSegment& s : FramesToSegments(flexed->labels)) {
      if (s.label != 1 && s.label != 2) continue;  // left_step, right_step: the other leg stands
      const int64_t mid = (s.start + s.end) / 2;
      const bool left_swings = s.label == 1;
      const char* hip = left_swings ? "RightUpLeg" : "LeftUpLeg";
      const char* knee = left_swings ? "RightLeg" : "LeftLeg";
      const char* ankle = left_swings ? "RightFoot" : "LeftFoot";
      knee_default += KneeFlexion(plain->motion, mid, hip, knee, ankle);
      knee_bent += KneeFlexion(flexed->motion, mid, hip, knee, ankle);
      pelvis_default += plain->motion.at(mid, hips, 1) / leg;
      pelvis_bent += flexed->motion.at(mid, hips, 1) / leg;
      // The stance foot stays down: its ankle no higher than with a straight knee.
      const int stance_ankle = flexed->motion.FindJoint(ankle);
      EXPECT_NEAR(flexed->motion.at(mid, stance_ankle, 1), plain->motion.at(mid, stance_ankle, 1), 0.01 * leg)
          << "sequence " << i << " frame " << mid;
      ++steps;
    }
  }
  ASSERT_GT(steps, 10);
  EXPECT_GT((knee_bent - knee_default) / steps, 10) << "mid-stance knee flexion rises by most of the 14 degrees";
  EXPECT_LT(pelvis_bent / steps, pelvis_default / steps - 0.01) << "the pelvis sits lower";
  bent.stance_knee_degrees = 90;
  const absl::Status refused = SynthesizeSequence(bent, 0).status();
  EXPECT_EQ(refused.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(refused.message().find("stance knee flexion must be 0-60 degrees, not 90"), std::string::npos) << refused;
}

TEST(SynthTest, KinematicsArePlausible) {
  int walks = 0, turns = 0, reaches = 0;
  for (int i = 0; i < 10; ++i) {
    auto take = SynthesizeWithMotion(Small(2), i);
    ASSERT_OK(take);
    const Motion& m = take->motion;
    const int hips = m.FindJoint("Hips");
    const int ltoe = m.FindJoint("LeftToeBase"), rtoe = m.FindJoint("RightToeBase");
    const int lfoot = m.FindJoint("LeftFoot");
    const double leg = m.at(0, hips, 1);  // standing at frame 0: hip height ~ leg length
    EXPECT_GT(leg, 12);
    EXPECT_LT(leg, 22);
    ExpectUprightOnTheFloor(m, leg);

    for (const LabeledSegment& s : FramesToSegments(take->labels)) {
      const int64_t a = s.start, b = s.end - 1;
      const double dx = m.at(b, hips, 0) - m.at(a, hips, 0);
      const double dz = m.at(b, hips, 2) - m.at(a, hips, 2);
      if (s.label == 1 || s.label == 2) {  // left_step, right_step
        ++walks;
        EXPECT_GT(std::hypot(dx, dz), 0.2 * leg) << "a step moves the body, sequence " << i;
        double lift = 0;
        const int toe = s.label == 1 ? ltoe : rtoe;
        for (int64_t t = a; t <= b; ++t) lift = std::max<double>(lift, m.at(t, toe, 1) - m.at(a, toe, 1));
        EXPECT_GT(lift, 0.02 * leg) << "the swing foot leaves the floor";
      } else if (s.label == 9) {  // turn
        ++turns;
        EXPECT_GT(std::abs(AngleDiff(Heading(m, b), Heading(m, a))), 40);
        EXPECT_LT(std::hypot(dx, dz), 0.2 * leg) << "turns happen in place";
      } else if (s.label == 7) {  // reach: a hand ends up far in front of the body
        ++reaches;
        const double h = Heading(m, b) * std::numbers::pi / 180;
        double best = -1e9;
        for (const char* hand : {"LeftHand", "RightHand"}) {
          const int j = m.FindJoint(hand);
          const double fx = m.at(b, j, 0) - m.at(b, hips, 0), fz = m.at(b, j, 2) - m.at(b, hips, 2);
          best = std::max(best, fx * std::sin(h) + fz * std::cos(h));
        }
        EXPECT_GT(best, 0.4 * leg) << "sequence " << i << " frame " << b;
      } else if (s.label == 0 && s.end - s.start > 10) {
        EXPECT_LT(m.at(a + 5, lfoot, 1), 0.2 * leg) << "feet on the floor when standing";
      }
    }
  }
  EXPECT_GT(walks, 10);
  EXPECT_GT(turns, 2);
  EXPECT_GT(reaches, 2);
}

TEST(SynthTest, ExtraMotionsAreOffByDefaultAndLabelledAfterTheTen) {
  auto plain = SynthLabelNames(SynthOptions());
  ASSERT_OK(plain);
  EXPECT_EQ(*plain, PaperLabelNames());
  SynthOptions options;
  options.extra_motions = {"sit_down", "jump"};
  auto names = SynthLabelNames(options);
  ASSERT_OK(names);
  ASSERT_EQ(names->size(), 12u);
  EXPECT_EQ((*names)[10], "jump");  // ExtraMotionNames() order, whatever the order asked
  EXPECT_EQ((*names)[11], "sit_down");
  options.extra_motions = {"cartwheel"};
  EXPECT_EQ(SynthLabelNames(options).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(SynthesizeSequence(options, 0).status().message().find("'cartwheel'"), std::string::npos);
  options.extra_motions.clear();
  options.without = {"walk"};
  EXPECT_NE(SynthesizeSequence(options, 0).status().message().find("cannot leave out 'walk'"), std::string::npos);
}

TEST(SynthTest, LeftOutMotionsNeverAppear) {
  for (const auto& [without, labels] : std::vector<std::pair<std::string, std::set<int>>>{{"turn", {9}}, {"reach", {7, 8}}}) {
    SynthOptions options = Small(4);
    options.without = {without};
    std::set<int> seen;
    for (int i = 0; i < 20; ++i) {
      auto seq = SynthesizeSequence(options, i);
      ASSERT_OK(seq);
      seen.insert(seq->labels.begin(), seq->labels.end());
    }
    for (int label : labels) EXPECT_EQ(seen.count(label), 0u) << without;
    EXPECT_GE(seen.size(), 10u - labels.size()) << "the other motions are all still there, without " << without;
  }
}

// Jumps leave the floor with both feet and rise; runs have flight phases and
// cover ground faster than walking; sitting down lowers the hips by a third
// of the leg or more. Feet stay near the floor otherwise.
TEST(SynthTest, ExtraMotionsArePlausible) {
  SynthOptions options = Small(5);
  options.extra_motions = {"jump", "run", "sit_down"};
  int jumps = 0, runs = 0, sits = 0;
  for (int i = 0; i < 12; ++i) {
    auto take = SynthesizeWithMotion(options, i);
    ASSERT_OK(take);
    const Motion& m = take->motion;
    const int hips = m.FindJoint("Hips");
    const int ltoe = m.FindJoint("LeftToeBase"), rtoe = m.FindJoint("RightToeBase");
    const double leg = m.at(0, hips, 1);
    const double lowest = ExpectUprightOnTheFloor(m, leg);
    for (const LabeledSegment& s : FramesToSegments(take->labels)) {
      const int64_t a = s.start, b = s.end - 1;
      double both_off = -1e9, top = -1e9, bottom = 1e9;
      for (int64_t t = a; t <= b; ++t) {
        both_off = std::max<double>(both_off, std::min(m.at(t, ltoe, 1), m.at(t, rtoe, 1)) - lowest);
        top = std::max<double>(top, m.at(t, hips, 1));
        bottom = std::min<double>(bottom, m.at(t, hips, 1));
      }
      const double travel = std::hypot(m.at(b, hips, 0) - m.at(a, hips, 0), m.at(b, hips, 2) - m.at(a, hips, 2));
      if (s.label == 10) {  // jump
        ++jumps;
        EXPECT_GT(both_off, 0.05 * leg) << "both feet leave the floor, sequence " << i << " frame " << a;
        EXPECT_GT(top, leg + 0.05 * leg) << "the hips rise above standing, sequence " << i;
        EXPECT_LT(bottom, leg - 0.1 * leg) << "a crouch before the jump";
      } else if (s.label == 11) {  // run
        ++runs;
        EXPECT_GT(both_off, 0.01 * leg) << "flight phases, sequence " << i << " frame " << a;
        const double seconds = static_cast<double>(s.end - s.start) / options.frame_rate;
        EXPECT_GT(travel / seconds, 2.0 * leg) << "faster than walking, sequence " << i;
      } else if (s.label == 12) {  // sit_down
        ++sits;
        EXPECT_LT(bottom, leg - 0.3 * leg) << "the hips go down to a seat, sequence " << i;
        EXPECT_LT(travel, 0.2 * leg) << "and come back up where they were";
      }
    }
  }
  EXPECT_GT(jumps, 2);
  EXPECT_GT(runs, 2);
  EXPECT_GT(sits, 2);
}

TEST(SynthTest, AnimatesAnotherSkeleton) {
  auto boxing = ReadBvhFile(DTFCN_CMU_BVH("Boxing_Toes.bvh"));
  ASSERT_OK(boxing);
  SynthOptions options = Small(3);
  options.skeleton = boxing->skeleton;
  auto seq = SynthesizeSequence(options, 0);
  ASSERT_OK(seq);
  EXPECT_EQ(seq->clip.skeleton.joints.size(), 21u);
  auto motion = ForwardKinematics(seq->clip);
  ASSERT_OK(motion);
  const int hips = motion->FindJoint("Hips"), head = motion->FindJoint("Head");
  const int ankle = motion->FindJoint("LeftAnkle");
  EXPECT_GT(motion->at(0, head, 1), motion->at(0, hips, 1));
  EXPECT_LT(motion->at(0, ankle, 1), 0.3 * motion->at(0, hips, 1));
}

TEST(SynthTest, RefusesSkeletonWithoutLegs) {
  SynthOptions options;
  BvhSkeleton sk;
  sk.joints.push_back(BvhJoint{.name = "Blob", .channels = {BvhChannel::kXposition}});
  sk.num_channels = 1;
  options.skeleton = sk;
  auto seq = SynthesizeSequence(options, 0);
  EXPECT_EQ(seq.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(seq.status().message().find("left_hip"), std::string::npos) << seq.status();
}

}  // namespace
}  // namespace dtfcn

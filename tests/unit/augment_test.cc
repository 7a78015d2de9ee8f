// Variants of training takes (model/train/augment.h): a mirrored take is the
// other side of the same body (its body-frame features are the original's
// with sides swapped and the lateral axis negated), a stretched take is the
// same path at another speed, and a fold draws from each take's variants
// with labels that match them.
#include "model/train/augment.h"

#include <cmath>
#include <filesystem>

#include "gtest/gtest.h"
#include "model/encode/body.h"
#include "model/encode/encode.h"
#include "model/train/train.h"
#include "model/util/file_util.h"
#include "model/util/random.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

TEST(AugmentTest, OtherSideSwapsLeftAndRightInAName) {
  EXPECT_EQ(OtherSide("left_knee"), "right_knee");
  EXPECT_EQ(OtherSide("right_step"), "left_step");
  EXPECT_EQ(OtherSide("begin_left_step"), "begin_right_step");
  EXPECT_EQ(OtherSide("pelvis"), "pelvis");
  EXPECT_EQ(MirroredLabelIndex({"walk", "right_step", "jump", "left_step", "left_only"}),
            (std::vector<int>{0, 3, 2, 1, 4}));  // "right_only" is no label: left_only stays
}

// A canonical-body take: the pelvis walking along a curve, every point off it by its own offset.
Motion CurvedWalk(int64_t frames) {
  Motion m;
  m.joint_names = CanonicalPoints();
  m.frame_rate = 100;
  m.num_frames = frames;
  const int J = m.num_joints();
  m.positions.resize(static_cast<size_t>(frames * J * 3));
  Rng rng(3);
  std::vector<float> offset(static_cast<size_t>(J) * 3);
  for (float& v : offset) v = static_cast<float>(rng.Uniform(-0.5, 0.5));
  for (int64_t t = 0; t < frames; ++t) {
    const double angle = 0.01 * static_cast<double>(t);
    for (int j = 0; j < J; ++j) {
      float* p = m.positions.data() + (t * J + j) * 3;
      p[0] = static_cast<float>(std::sin(angle) * 3) + offset[j * 3] + 0.02f * std::sin(0.3f * t + j);
      p[1] = 1.0f + offset[j * 3 + 1];
      p[2] = static_cast<float>(std::cos(angle) * 3) + offset[j * 3 + 2];
    }
  }
  m.gaps = {{m.FindJoint("left_knee"), 5, 3}, {m.FindJoint("pelvis"), 2, 1}};
  return m;
}

TEST(AugmentTest, AMirroredTakeIsTheOtherSideOfTheSameBody) {
  const Motion walk = CurvedWalk(60);
  const Motion mirror = MirroredMotion(walk);
  ASSERT_OK(ValidateMotion(mirror));
  const int J = walk.num_joints();
  const int left = walk.FindJoint("left_knee"), right = walk.FindJoint("right_knee"), pelvis = walk.FindJoint("pelvis");
  for (int64_t t : {0, 17, 59}) {
    EXPECT_FLOAT_EQ(mirror.at(t, left, 0), -walk.at(t, right, 0));
    EXPECT_FLOAT_EQ(mirror.at(t, left, 1), walk.at(t, right, 1));
    EXPECT_FLOAT_EQ(mirror.at(t, right, 2), walk.at(t, left, 2));
    EXPECT_FLOAT_EQ(mirror.at(t, pelvis, 0), -walk.at(t, pelvis, 0));
  }
  // The left knee's gap is now the right knee's; the pelvis keeps its own.
  EXPECT_EQ(mirror.gaps, (std::vector<MotionGap>{{pelvis, 2, 1}, {right, 5, 3}}));
  const Motion twice = MirroredMotion(mirror);
  EXPECT_EQ(twice.positions, walk.positions);
  EXPECT_EQ(twice.gaps, (std::vector<MotionGap>{{pelvis, 2, 1}, {left, 5, 3}}));

  // What the network sees: in the body frame every point's lateral coordinate
  // (and the yaw rate) changes sign and the sides trade places; forward and up,
  // height and speed stay. This holds only if the heading, taken from the hip
  // line, turns with the swapped hips.
  auto layout = DefaultStatsLayout(walk.joint_names, BodyFrame::kBodyFrame);
  ASSERT_OK(layout);
  const std::vector<float> a = BodyFeatures(walk, *layout), b = BodyFeatures(mirror, *layout);
  for (int64_t t = 0; t < walk.num_frames; ++t) {
    for (int j = 0; j < J; ++j) {
      const int o = walk.FindJoint(OtherSide(walk.joint_names[j]));
      const float* original = a.data() + (t * J + o) * 3;
      const float* mirrored = b.data() + (t * J + j) * 3;
      ASSERT_NEAR(mirrored[0], -original[0], 1e-4) << walk.joint_names[j] << " frame " << t;
      ASSERT_NEAR(mirrored[1], original[1], 1e-4) << walk.joint_names[j] << " frame " << t;
      ASSERT_NEAR(mirrored[2], original[2], 1e-4) << walk.joint_names[j] << " frame " << t;
    }
  }
}

TEST(AugmentTest, AStretchedTakeFollowsTheSamePathAtAnotherSpeed) {
  const Motion walk = CurvedWalk(61);
  const Motion slow = StretchedMotion(walk, 2.0);
  EXPECT_EQ(slow.frame_rate, walk.frame_rate);
  EXPECT_EQ(slow.num_frames, ResampledLength(61, 100, 200));
  for (int64_t t = 0; t < walk.num_frames; ++t) {
    ASSERT_FLOAT_EQ(slow.at(2 * t, 3, 0), walk.at(t, 3, 0)) << t;
  }
  // Half-way frames lie between their neighbours' positions.
  EXPECT_NEAR(slow.at(21, 3, 2), (walk.at(10, 3, 2) + walk.at(11, 3, 2)) / 2, 1e-5);
  // The gap of frames 5..7 covers the frames that interpolate from them.
  const int left = walk.FindJoint("left_knee");
  bool found = false;
  for (const MotionGap& g : slow.gaps) {
    if (g.joint != left) continue;
    found = true;
    EXPECT_LE(g.start, 10);
    EXPECT_GE(g.start + g.frames, 15);
  }
  EXPECT_TRUE(found);
  const Motion fast = StretchedMotion(walk, 0.5);
  EXPECT_EQ(fast.num_frames, ResampledLength(61, 100, 50));
  EXPECT_FLOAT_EQ(fast.at(7, 3, 0), walk.at(14, 3, 0));

  const std::vector<double> factors = StretchFactors(1.44);
  ASSERT_EQ(factors.size(), 4u);
  EXPECT_NEAR(factors[0], 1 / 1.44, 1e-12);
  EXPECT_NEAR(factors[1], 1 / 1.2, 1e-12);
  EXPECT_NEAR(factors[2], 1.2, 1e-12);
  EXPECT_NEAR(factors[3], 1.44, 1e-12);
  EXPECT_TRUE(StretchFactors(0).empty());
  EXPECT_TRUE(StretchFactors(1).empty());
}

// Two real trials labelled from their heel strikes, on the canonical body.
Dataset RealTrials() {
  const fs::path dir = fs::path(::testing::TempDir()) / "augment_test";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string gait = std::string(DTFCN_TEST_GAIT_DIR) + "/";
  fs::create_symlink(gait + "kineticstoolkit/walk.c3d", dir / "walk.c3d");
  fs::create_symlink(gait + "gaitalytics/test_small.c3d", dir / "small.c3d");
  EXPECT_OK(WriteFileAtomically((dir / "manifest.json").string(), R"({"name": "real", "frame_rate": 100,
      "label_names": ["right_step", "left_step"],
      "sequences": [{"motion": "walk.c3d", "labels_from_events": "gait_steps"},
                    {"motion": "small.c3d", "labels_from_events": "gait_steps"}]})"));
  auto dataset = LoadDataset(dir.string());
  EXPECT_OK(dataset);
  auto canonical = OnCanonicalBody(*dataset, true);
  EXPECT_OK(canonical);
  return *std::move(canonical);
}

TrainOptions Options() {
  TrainOptions o;
  o.body = kCanonicalBody;
  o.architecture.set_name("dtfcn");
  o.architecture.set_channels(8);
  o.training.set_folds(2);
  return o;
}

TEST(AugmentTest, AFoldDrawsFromEachTakesVariantsWithLabelsThatMatchThem) {
  const Dataset real = RealTrials();
  auto plain = PrepareFold(real, Options(), 0);
  ASSERT_OK(plain);
  ASSERT_EQ(plain->train_set.size(), 1u);  // one trial trains, one tests
  EXPECT_EQ(plain->train_variants, (std::vector<std::vector<int>>{{0}}));

  TrainOptions options = Options();
  options.training.set_mirror_takes(true);
  options.training.set_time_stretch(1.3f);
  auto fold = PrepareFold(real, options, 0);
  ASSERT_OK(fold);
  ASSERT_EQ(fold->train_variants.size(), 1u);
  const std::vector<int>& variants = fold->train_variants[0];
  ASSERT_EQ(variants.size(), 10u);  // itself and 4 speeds, each also mirrored
  ASSERT_EQ(fold->train_set.size(), 10u);
  ASSERT_EQ(fold->train_labels.size(), 10u);
  EXPECT_EQ(fold->test_set.size(), 1u);  // tests stay as they are
  const EncodedTake& take = fold->train_set[variants[0]];
  EXPECT_EQ(take.labels, plain->train_set[0].labels);
  EXPECT_NE(fold->stats.offset, plain->stats.offset)
      << "without a parent, the normalisation is fitted on the mirror images too";
  auto count = [](const std::vector<int>& labels, int label) {
    return std::count(labels.begin(), labels.end(), label);
  };
  const int right = real.labels.Find("right_step"), left = real.labels.Find("left_step");
  for (int v = 0; v < 5; ++v) {
    const double factor = v == 0 ? 1.0 : StretchFactors(1.3)[v - 1];
    const EncodedTake& stretched = fold->train_set[variants[v]];
    const EncodedTake& mirrored = fold->train_set[variants[v + 5]];
    EXPECT_EQ(stretched.frames, ResampledLength(take.frames, 100, 100 * factor)) << factor;
    ASSERT_EQ(stretched.labels.size(), static_cast<size_t>(stretched.frames));
    // The same share of each step, at any speed; the mirror image swaps them.
    EXPECT_NEAR(static_cast<double>(count(stretched.labels, left)) / stretched.frames,
                static_cast<double>(count(take.labels, left)) / take.frames, 0.02)
        << factor;
    EXPECT_EQ(mirrored.frames, stretched.frames);
    EXPECT_EQ(count(mirrored.labels, left), count(stretched.labels, right)) << factor;
    EXPECT_EQ(count(mirrored.labels, right), count(stretched.labels, left)) << factor;
    EXPECT_EQ(fold->train_labels[variants[v + 5]], mirrored.labels) << "no label noise asked";
    EXPECT_NE(mirrored.image, stretched.image);
  }
}

TEST(AugmentTest, OptionsOutOfRangeAreRefusedByField) {
  TrainOptions stretch = Options();
  stretch.training.set_time_stretch(3);
  EXPECT_NE(CompleteTrainOptions(&stretch).message().find("training.time_stretch must be 0 (off) or in (1, 2], got 3"),
            std::string::npos);
  TrainOptions own_skeleton = Options();
  own_skeleton.body = "";
  own_skeleton.training.set_mirror_takes(true);
  EXPECT_NE(CompleteTrainOptions(&own_skeleton).message().find("training.mirror_takes is for the canonical body"),
            std::string::npos);
  own_skeleton.init_from = "repo/walker/1";  // the body is the parent's, checked once it is known
  EXPECT_OK(CompleteTrainOptions(&own_skeleton));
}

}  // namespace
}  // namespace dtfcn

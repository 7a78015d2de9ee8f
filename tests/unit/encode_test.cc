#include "model/encode/encode.h"

#include <cmath>
#include <limits>
#include <numbers>

#include "dtfcn/v1/model.pb.h"
#include "gtest/gtest.h"
#include "model/io/kinematics.h"
#include "model/synth/synth.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

Motion Ramp(int64_t frames, double rate) {
  Motion m;
  m.joint_names = {"Hips", "LeftUpLeg", "RightUpLeg", "Head"};
  m.frame_rate = rate;
  m.num_frames = frames;
  for (int64_t t = 0; t < frames; ++t) {
    const float x = static_cast<float>(t);
    for (float v : {x, 10.f, 0.f, x + 1, 9.f, 0.f, x - 1, 9.f, 0.f, x, 15.f, 1.f}) m.positions.push_back(v);
  }
  return m;
}

TEST(MapJointsTest, ReordersAndNamesMissingJoints) {
  Motion m = Ramp(3, 30);
  auto mapped = MapJoints(m, {"Head", "Hips"});
  ASSERT_OK(mapped);
  EXPECT_EQ(mapped->num_joints(), 2);
  EXPECT_FLOAT_EQ(mapped->at(2, 0, 1), 15.f);
  EXPECT_FLOAT_EQ(mapped->at(2, 1, 0), 2.f);
  auto missing = MapJoints(m, {"Hips", "LeftHand", "Neck"});
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(missing.status().message().find("LeftHand, Neck"), std::string::npos) << missing.status();
}

TEST(ResampleTest, LengthsAndLinearValues) {
  EXPECT_EQ(ResampledLength(121, 120, 60), 61);
  EXPECT_EQ(ResampledLength(120, 120, 60), 60);
  EXPECT_EQ(ResampledLength(61, 60, 120), 121);
  EXPECT_EQ(ResampledLength(1, 120, 30), 1);
  EXPECT_EQ(ResampledLength(0, 120, 30), 0);
  Motion m = Ramp(121, 120);
  Motion half = ResampleMotion(m, 60);
  EXPECT_EQ(half.num_frames, 61);
  EXPECT_DOUBLE_EQ(half.frame_rate, 60);
  EXPECT_FLOAT_EQ(half.at(10, 0, 0), 20.f);  // frame 10 at 60 Hz = frame 20 at 120 Hz
  Motion up = ResampleMotion(Ramp(4, 30), 60);
  EXPECT_EQ(up.num_frames, 7);
  EXPECT_FLOAT_EQ(up.at(3, 0, 0), 1.5f);  // halfway between frames 1 and 2
}

TEST(ResampleTest, UpsamplingIsBoundedAndTheLengthLimitHoldsAtTheModelsRate) {
  EXPECT_OK(CheckResampling(3, 60));  // exactly kMaxUpsampling
  EXPECT_OK(CheckResampling(1000, 60));
  const absl::Status low = CheckResampling(2.9, 60);
  EXPECT_EQ(low.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(low.message(),
            "frame rate 2.9 Hz is too low for a model at 60 Hz: at least 3 Hz (a take is upsampled at most 20 times)");
  // A rate near zero would be an unbounded number of model frames.
  EXPECT_EQ(CheckResampling(1e-12, 60).code(), absl::StatusCode::kInvalidArgument);
  for (double bad : {0.0, -60.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    EXPECT_EQ(CheckResampling(bad, 60).code(), absl::StatusCode::kInvalidArgument) << bad;
  }
  // 100 frames at 10 Hz are 595 frames at 60 Hz.
  const Motion m = Ramp(100, 10);
  EXPECT_OK(CheckResampledLength(m, 60, 595));
  const absl::Status longer = CheckResampledLength(m, 60, 594);
  EXPECT_EQ(longer.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(longer.message(), "motion is 595 frames at the model's 60 Hz (100 at 10 Hz), over the limit of 594");
  EXPECT_EQ(CheckResampledLength(Ramp(100, 1), 60, 1 << 20).code(), absl::StatusCode::kInvalidArgument);
}

TEST(ResampleTest, LabelsGoBackToTheCallersRate) {
  const std::vector<int> model_labels = {0, 0, 1, 1, 2};  // 60 Hz
  const std::vector<int> caller = ResampleLabels(model_labels, 60, 120, 9);
  EXPECT_EQ(caller, (std::vector<int>{0, 0, 0, 1, 1, 1, 1, 2, 2}));
  EXPECT_EQ(ResampleLabels(model_labels, 60, 60, 5), model_labels);
}

TEST(NormalizationTest, FitMapsTrainingDataToUnitRange) {
  auto seq = SynthesizeSequence(SynthOptions{}, 0);
  ASSERT_OK(seq);
  auto motion = ForwardKinematics(seq->clip);
  ASSERT_OK(motion);
  for (BodyFrame frame : {BodyFrame::kRootRelative, BodyFrame::kBodyFrame}) {
    auto layout = DefaultStatsLayout(motion->joint_names, frame);
    ASSERT_OK(layout);
    const Motion* motions[] = {&*motion};
    auto stats = FitNormalization(motions, *layout);
    ASSERT_OK(stats);
    MotionImage image = EncodeMotion(*motion, *stats);
    EXPECT_EQ(image.joints, 31);
    EXPECT_EQ(image.frames, motion->num_frames);
    float lo = 1e9, hi = -1e9;
    for (float v : image.data) {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    EXPECT_NEAR(lo, 0.f, 1e-5);
    EXPECT_NEAR(hi, 1.f, 1e-5);
  }
}

// Rotating a take about the vertical axis and moving it leaves BODY_FRAME features unchanged.
TEST(NormalizationTest, BodyFrameIsHeadingAndPositionInvariant) {
  auto seq = SynthesizeSequence(SynthOptions{}, 1);
  ASSERT_OK(seq);
  auto motion = ForwardKinematics(seq->clip);
  ASSERT_OK(motion);
  Motion turned = *motion;
  const double a = 1.1;
  for (size_t i = 0; i < turned.positions.size(); i += 3) {
    const double x = turned.positions[i], z = turned.positions[i + 2];
    turned.positions[i] = static_cast<float>(x * std::cos(a) + z * std::sin(a) + 50);
    turned.positions[i + 2] = static_cast<float>(-x * std::sin(a) + z * std::cos(a) - 20);
  }
  auto layout = DefaultStatsLayout(motion->joint_names, BodyFrame::kBodyFrame);
  ASSERT_OK(layout);
  const std::vector<float> f1 = BodyFeatures(*motion, *layout);
  const std::vector<float> f2 = BodyFeatures(turned, *layout);
  ASSERT_EQ(f1.size(), f2.size());
  double worst = 0;
  for (size_t i = 0; i < f1.size(); ++i) worst = std::max(worst, std::abs(double{f1[i]} - f2[i]));
  EXPECT_LT(worst, 2e-3);
  // ROOT_RELATIVE is not invariant to heading.
  auto rel = DefaultStatsLayout(motion->joint_names, BodyFrame::kRootRelative);
  const std::vector<float> r1 = BodyFeatures(*motion, *rel);
  const std::vector<float> r2 = BodyFeatures(turned, *rel);
  double diff = 0;
  for (size_t i = 0; i < r1.size(); ++i) diff = std::max(diff, std::abs(double{r1[i]} - r2[i]));
  EXPECT_GT(diff, 1.0);
}

TEST(NormalizationTest, StatsProtoRoundTripAndValidation) {
  auto layout = DefaultStatsLayout(Ramp(1, 30).joint_names, BodyFrame::kBodyFrame);
  ASSERT_OK(layout);
  EXPECT_EQ(layout->left_hip_joint, 1);
  EXPECT_EQ(layout->right_hip_joint, 2);
  Motion m = Ramp(10, 30);
  const Motion* motions[] = {&m};
  auto stats = FitNormalization(motions, *layout);
  ASSERT_OK(stats);
  v1::NormalizationStats proto;
  StatsToProto(*stats, &proto);
  auto back = StatsFromProto(proto, 4);
  ASSERT_OK(back);
  EXPECT_EQ(back->offset, stats->offset);
  EXPECT_EQ(back->scale, stats->scale);
  EXPECT_EQ(back->frame, BodyFrame::kBodyFrame);
  EXPECT_FALSE(StatsFromProto(proto, 5).ok()) << "sizes must match the skeleton";
  proto.set_root_joint(9);
  EXPECT_FALSE(StatsFromProto(proto, 4).ok());
  EXPECT_FALSE(DefaultStatsLayout({"A", "B"}, BodyFrame::kBodyFrame).ok());
  EXPECT_OK(DefaultStatsLayout({"A", "B"}, BodyFrame::kRootRelative));
}

}  // namespace
}  // namespace dtfcn

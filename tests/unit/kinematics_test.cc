#include "model/io/kinematics.h"

#include "gtest/gtest.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

// A root with the given channels and one child bone of length 1 along +X.
BvhClip Arm(std::vector<BvhChannel> root_channels, std::vector<float> values) {
  BvhClip clip;
  clip.skeleton.joints.push_back(
      BvhJoint{.name = "root", .parent = -1, .offset = {1, 2, 3}, .channels = root_channels});
  clip.skeleton.joints.push_back(BvhJoint{.name = "hand", .parent = 0, .offset = {1, 0, 0},
                                          .first_channel = static_cast<int>(root_channels.size())});
  clip.skeleton.num_channels = static_cast<int>(root_channels.size());
  clip.frame_time = 0.1;
  clip.num_frames = 1;
  clip.values = std::move(values);
  return clip;
}

void ExpectPosition(const Motion& m, int joint, float x, float y, float z) {
  EXPECT_NEAR(m.at(0, joint, 0), x, 1e-5);
  EXPECT_NEAR(m.at(0, joint, 1), y, 1e-5);
  EXPECT_NEAR(m.at(0, joint, 2), z, 1e-5);
}

TEST(KinematicsTest, PositionChannelsAddToOffset) {
  auto m = ForwardKinematics(Arm({BvhChannel::kXposition, BvhChannel::kYposition, BvhChannel::kZposition},
                                 {10, 20, 30}));
  ASSERT_OK(m);
  ExpectPosition(*m, 0, 11, 22, 33);
  ExpectPosition(*m, 1, 12, 22, 33);
  EXPECT_DOUBLE_EQ(m->frame_rate, 10.0);
  EXPECT_EQ(m->parents, (std::vector<int>{-1, 0}));
}

TEST(KinematicsTest, RotationsAreRightHandedDegrees) {
  // +90 about Z takes +X to +Y.
  auto z = ForwardKinematics(Arm({BvhChannel::kZrotation}, {90}));
  ASSERT_OK(z);
  ExpectPosition(*z, 1, 1, 3, 3);
  // +90 about Y takes +X to -Z.
  auto y = ForwardKinematics(Arm({BvhChannel::kYrotation}, {90}));
  ASSERT_OK(y);
  ExpectPosition(*y, 1, 1, 2, 2);
}

TEST(KinematicsTest, RotationOrderFollowsChannelOrder) {
  // "Zrotation Yrotation": R = Rz(90) * Ry(90). Ry takes +X to -Z; Rz leaves -Z alone.
  auto zy = ForwardKinematics(Arm({BvhChannel::kZrotation, BvhChannel::kYrotation}, {90, 90}));
  ASSERT_OK(zy);
  ExpectPosition(*zy, 1, 1, 2, 2);
  // "Yrotation Zrotation": R = Ry(90) * Rz(90). Rz takes +X to +Y; Ry leaves +Y alone.
  auto yz = ForwardKinematics(Arm({BvhChannel::kYrotation, BvhChannel::kZrotation}, {90, 90}));
  ASSERT_OK(yz);
  ExpectPosition(*yz, 1, 1, 3, 3);
}

TEST(KinematicsTest, RefusesInconsistentClip) {
  BvhClip clip = Arm({BvhChannel::kZrotation}, {90, 1});
  EXPECT_EQ(ForwardKinematics(clip).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace dtfcn

#include <cmath>

#include "gtest/gtest.h"
#include "model/io/bvh.h"
#include "model/io/kinematics.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

void ExpectSameClip(const BvhClip& a, const BvhClip& b, double tolerance) {
  ASSERT_EQ(a.skeleton.joints.size(), b.skeleton.joints.size());
  for (size_t j = 0; j < a.skeleton.joints.size(); ++j) {
    const BvhJoint& x = a.skeleton.joints[j];
    const BvhJoint& y = b.skeleton.joints[j];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.parent, y.parent);
    EXPECT_EQ(x.channels, y.channels);
    EXPECT_EQ(x.first_channel, y.first_channel);
    EXPECT_EQ(x.end_site.has_value(), y.end_site.has_value()) << x.name;
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(x.offset[k], y.offset[k], tolerance) << x.name;
  }
  EXPECT_EQ(a.num_frames, b.num_frames);
  EXPECT_NEAR(a.frame_time, b.frame_time, 1e-12);
  ASSERT_EQ(a.values.size(), b.values.size());
  double worst = 0;
  for (size_t i = 0; i < a.values.size(); ++i) worst = std::max(worst, std::abs(double{a.values[i]} - b.values[i]));
  EXPECT_LE(worst, tolerance);
}

class RoundTripTest : public ::testing::TestWithParam<const char*> {};

TEST_P(RoundTripTest, ReadWriteReadIsExact) {
  auto first = ReadBvhFile(DTFCN_CMU_BVH(GetParam()));
  ASSERT_OK(first);
  const std::string text = WriteBvh(*first);
  auto second = ParseBvh(text, "rewritten.bvh");
  ASSERT_OK(second);
  ExpectSameClip(*first, *second, 1e-4);
  // Shortest round-trip formatting: writing again gives the same bytes.
  EXPECT_EQ(WriteBvh(*second), text);
  // And the same world positions.
  auto m1 = ForwardKinematics(*first);
  auto m2 = ForwardKinematics(*second);
  ASSERT_OK(m1);
  ASSERT_OK(m2);
  ASSERT_EQ(m1->positions.size(), m2->positions.size());
  for (size_t i = 0; i < m1->positions.size(); i += 97) {
    EXPECT_NEAR(m1->positions[i], m2->positions[i], 1e-4);
  }
}

INSTANTIATE_TEST_SUITE_P(Cmu, RoundTripTest, ::testing::Values("01_01.bvh", "Boxing_Toes.bvh"),
                         [](const auto& info) {
                           std::string name = info.param;
                           return name.substr(0, name.find('.'));
                         });

TEST(BvhWriterTest, WritesEndSitesAndHeader) {
  BvhClip clip;
  clip.skeleton.joints.push_back(BvhJoint{.name = "Root", .parent = -1, .offset = {0, 0, 0},
                                          .channels = {BvhChannel::kYposition, BvhChannel::kXrotation}});
  clip.skeleton.joints.push_back(BvhJoint{.name = "Tip", .parent = 0, .offset = {0, 2.5, 0},
                                          .channels = {BvhChannel::kZrotation}, .first_channel = 2,
                                          .end_site = Vec3{0, 1, 0}});
  clip.skeleton.num_channels = 3;
  clip.frame_time = 0.01;
  clip.num_frames = 1;
  clip.values = {1.25f, -90.0f, 0.5f};
  const std::string text = WriteBvh(clip);
  EXPECT_NE(text.find("ROOT Root"), std::string::npos) << text;
  EXPECT_NE(text.find("CHANNELS 2 Yposition Xrotation"), std::string::npos) << text;
  EXPECT_NE(text.find("End Site"), std::string::npos) << text;
  EXPECT_NE(text.find("Frames: 1\nFrame Time: 0.01\n1.25 -90 0.5\n"), std::string::npos) << text;
  auto back = ParseBvh(text);
  ASSERT_OK(back);
  ExpectSameClip(clip, *back, 0);
}

}  // namespace
}  // namespace dtfcn

#include <cmath>

#include "absl/strings/str_replace.h"
#include "gtest/gtest.h"
#include "model/io/bvh.h"
#include "model/io/coordinates.h"
#include "model/io/kinematics.h"
#include "tests/unit/bvh_samples.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

// kTwoJointBvh with its numbers in other notations (exponents, signs).
const std::string kTwoJoints = absl::StrReplaceAll(
    kTwoJointBvh, {{"OFFSET 0 1 0\n    CHANNELS", "OFFSET 0 1.5e0 0\n    CHANNELS"}, {"4 5 6 0 0 0", "-1.5e1 2E-1 +3 90 0 0"}});

TEST(BvhReaderTest, ParsesHierarchyAndRows) {
  auto clip = ParseBvh(kTwoJoints, "two.bvh");
  ASSERT_OK(clip);
  ASSERT_EQ(clip->skeleton.joints.size(), 2u);
  EXPECT_EQ(clip->skeleton.joints[0].name, "Hips");
  EXPECT_EQ(clip->skeleton.joints[1].name, "Chest");
  EXPECT_EQ(clip->skeleton.joints[1].parent, 0);
  EXPECT_EQ(clip->skeleton.joints[1].first_channel, 6);
  EXPECT_EQ(clip->skeleton.num_channels, 9);
  ASSERT_TRUE(clip->skeleton.joints[1].end_site.has_value());
  EXPECT_DOUBLE_EQ((*clip->skeleton.joints[1].end_site)[1], 1.0);
  EXPECT_DOUBLE_EQ(clip->skeleton.joints[1].offset[1], 1.5);
  EXPECT_EQ(clip->num_frames, 2);
  EXPECT_NEAR(clip->frame_rate(), 30.0, 1e-3);
  // Scientific notation and a leading '+'.
  EXPECT_FLOAT_EQ(clip->value(1, 0), -15.0f);
  EXPECT_FLOAT_EQ(clip->value(1, 1), 0.2f);
  EXPECT_FLOAT_EQ(clip->value(1, 2), 3.0f);
  EXPECT_TRUE(clip->warnings.empty());
}

TEST(BvhReaderTest, AcceptsCrlfTabsAndBraceOnNameLine) {
  std::string text = absl::StrReplaceAll(kTwoJoints, {{"\n", "\r\n"}, {"  ", "\t"}});
  text = absl::StrReplaceAll(text, {{"ROOT Hips\r\n{", "ROOT Hips {"}});
  auto clip = ParseBvh(text, "crlf.bvh");
  ASSERT_OK(clip);
  EXPECT_EQ(clip->num_frames, 2);
  EXPECT_EQ(clip->skeleton.joints[0].name, "Hips");
  EXPECT_FLOAT_EQ(clip->value(1, 3), 90.0f);
}

TEST(BvhReaderTest, JointNamesMayContainSpaces) {
  std::string text = absl::StrReplaceAll(kTwoJoints, {{"JOINT Chest", "JOINT Upper Chest"}});
  auto clip = ParseBvh(text);
  ASSERT_OK(clip);
  EXPECT_EQ(clip->skeleton.joints[1].name, "Upper Chest");
}

TEST(BvhReaderTest, FrameCountMismatchUsesRowsAndWarns) {
  std::string text = absl::StrReplaceAll(kTwoJoints, {{"Frames: 2", "Frames: 5"}});
  auto clip = ParseBvh(text, "short.bvh");
  ASSERT_OK(clip);
  EXPECT_EQ(clip->num_frames, 2);
  ASSERT_EQ(clip->warnings.size(), 1u);
  EXPECT_NE(clip->warnings[0].find("Frames: 5"), std::string::npos) << clip->warnings[0];
}

TEST(BvhReaderTest, BlankLinesBetweenRowsAreIgnored) {
  std::string text = absl::StrReplaceAll(kTwoJoints, {{"0 0 0 0 0 0\n-1.5e1", "0 0 0 0 0 0\n\n  \n-1.5e1"}});
  auto clip = ParseBvh(text);
  ASSERT_OK(clip);
  EXPECT_EQ(clip->num_frames, 2);
}

TEST(BvhReaderTest, MultipleRoots) {
  constexpr char kTwoRoots[] = R"(HIERARCHY
ROOT A
{
OFFSET 0 0 0
CHANNELS 3 Xposition Yposition Zposition
}
ROOT B
{
OFFSET 1 0 0
CHANNELS 1 Yrotation
}
MOTION
Frames: 1
Frame Time: 0.01
1 2 3 45
)";
  auto clip = ParseBvh(kTwoRoots);
  ASSERT_OK(clip);
  EXPECT_EQ(clip->skeleton.joints[1].parent, -1);
  EXPECT_EQ(clip->skeleton.num_channels, 4);
}

// The CMU recordings shipped by Debian's assimp-testmodels.
struct CmuFile {
  const char* name;
  int joints;
  int64_t frames;
  double rate;
  float hips_y_frame0;
  size_t warnings;
};

class CmuFilesTest : public ::testing::TestWithParam<CmuFile> {};

TEST_P(CmuFilesTest, ParsesWithExpectedShape) {
  const CmuFile& f = GetParam();
  auto clip = ReadBvhFile(DTFCN_CMU_BVH(f.name));
  ASSERT_OK(clip);
  EXPECT_EQ(static_cast<int>(clip->skeleton.joints.size()), f.joints);
  EXPECT_EQ(clip->num_frames, f.frames);
  EXPECT_NEAR(clip->frame_rate(), f.rate, 0.01);
  EXPECT_EQ(clip->warnings.size(), f.warnings);
  auto motion = ForwardKinematics(*clip);
  ASSERT_OK(motion);
  EXPECT_EQ(motion->num_frames, f.frames);
  EXPECT_EQ(motion->joint_names[0], "Hips");
  EXPECT_NEAR(motion->at(0, 0, 1), f.hips_y_frame0, 1e-3);
  EXPECT_OK(ValidateMotion(*motion));
}

INSTANTIATE_TEST_SUITE_P(
    Cmu, CmuFilesTest,
    ::testing::Values(CmuFile{"01_01.bvh", 31, 2752, 120.0, 17.8693f, 0},
                      CmuFile{"01_03.bvh", 31, 4511, 120.0, 17.8050f, 0},
                      // Its header says 3069 frames but it has 3070 rows.
                      CmuFile{"Boxing_Toes.bvh", 21, 3070, 100.0, 91.7530f, 1}),
    [](const auto& info) {
      std::string name = info.param.name;
      return name.substr(0, name.find('.'));
    });

TEST(CmuFilesTest, KnownJointPositionsOf0101AtFrame0) {
  auto motion = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_01.bvh"));
  ASSERT_OK(motion);
  const int hips = motion->FindJoint("Hips");
  const int lhip = motion->FindJoint("LHipJoint");
  const int up_leg = motion->FindJoint("LeftUpLeg");
  const int leg = motion->FindJoint("LeftLeg");
  ASSERT_GE(leg, 0);
  EXPECT_NEAR(motion->at(0, hips, 0), 9.3722f, 1e-4);
  EXPECT_NEAR(motion->at(0, hips, 1), 17.8693f, 1e-4);
  EXPECT_NEAR(motion->at(0, hips, 2), -17.3198f, 1e-4);
  // Zero-length bone: LHipJoint sits on the hips.
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(motion->at(0, lhip, a), motion->at(0, hips, a), 1e-5);
  // Hips and LHipJoint are unrotated at frame 0: LeftUpLeg = hips + offset.
  EXPECT_NEAR(motion->at(0, up_leg, 0), 10.73526f, 1e-4);
  EXPECT_NEAR(motion->at(0, up_leg, 1), 16.07467f, 1e-4);
  EXPECT_NEAR(motion->at(0, up_leg, 2), -16.48051f, 1e-4);
  // LeftUpLeg has Zrotation -17 degrees: its child offset (2.44811, -6.72613, 0)
  // rotates to (0.37461, -7.14799, 0), worked by hand.
  EXPECT_NEAR(motion->at(0, leg, 0), 11.10987f, 1e-3);
  EXPECT_NEAR(motion->at(0, leg, 1), 8.92668f, 1e-3);
  EXPECT_NEAR(motion->at(0, leg, 2), -16.48051f, 1e-3);
  // The subject stands: head above hips, toes near the floor.
  EXPECT_GT(motion->at(0, motion->FindJoint("Head"), 1), motion->at(0, hips, 1) + 5);
  EXPECT_LT(motion->at(0, motion->FindJoint("LeftToeBase"), 1), 2.0f);
}

// The check finds the first bad value wherever it is, whatever comes after it;
// the limits themselves pass.
TEST(CoordinatesTest, FirstBadCoordinateFindsTheFirstWherever) {
  const float bad_values[] = {std::nanf(""), INFINITY, -INFINITY, 1.5e7f, -1e8f};
  for (size_t n : {1, 63, 64, 65, 128, 200}) {
    std::vector<float> values(n, -3.0f);
    values[0] = kMaxCoordinate;  // the limits themselves are good
    values[n - 1] = -kMaxCoordinate;
    EXPECT_EQ(FirstBadCoordinate(values), n);
    for (size_t at : {size_t{0}, size_t{1}, size_t{63}, size_t{64}, size_t{100}, n - 1}) {
      if (at >= n) continue;
      for (float bad : bad_values) {
        std::vector<float> v = values;
        v[at] = bad;
        if (at + 70 < n) v[at + 70] = bad;  // a later one, in another block, does not hide it
        EXPECT_EQ(FirstBadCoordinate(v), at) << "n=" << n << " at=" << at << " value=" << bad;
      }
    }
  }
  EXPECT_EQ(FirstBadCoordinate({}), 0u);
}

TEST(CoordinatesTest, ValidateMotionNamesABadValueBeyondTheFirstBlock) {
  auto motion = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_01.bvh"));
  ASSERT_OK(motion);
  const int joint = motion->FindJoint("LeftLeg");
  motion->positions[(40 * motion->num_joints() + joint) * 3 + 2] = std::nanf("");
  const absl::Status s = ValidateMotion(*motion);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("non-finite position (nan) at frame 40, joint 'LeftLeg', axis Z"), std::string::npos)
      << s.message();
}

}  // namespace
}  // namespace dtfcn

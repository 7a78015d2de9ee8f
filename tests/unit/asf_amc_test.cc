// The ASF/AMC reader: the skeleton's fields, forward kinematics against a
// hand-worked bone and against the same CMU take in another BVH rig, where a
// take finds its skeleton, and errors that name the line.
#include "model/io/asf_amc.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "gtest/gtest.h"
#include "model/encode/body.h"
#include "model/io/motion_file.h"
#include "model/util/file_util.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

std::string Cmu(const std::string& name) { return std::string(DTFCN_TEST_CMU_DIR) + "/" + name; }

std::string Text(const std::string& path) {
  auto text = ReadFile(path);
  EXPECT_TRUE(text.ok()) << text.status();
  return text.ok() ? *text : "";
}

double Distance(const Motion& m, int64_t t, int a, int b) {
  double s = 0;
  for (int k = 0; k < 3; ++k) s += std::pow(m.at(t, a, k) - m.at(t, b, k), 2);
  return std::sqrt(s);
}

// One bone whose local frame is the world's turned 90° about Z: its rx turns
// it about the world's Y axis.
constexpr char kOneBoneAsf[] = R"(:version 1.10
:name test
:units
  mass 1.0
  length 1.0
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name arm
     direction 1 0 0
     length 2
     axis 0 0 90 XYZ
    dof rx
    limits (-180.0 180.0)
  end
:hierarchy
  begin
    root arm
  end
)";

TEST(Asf, ReadsCmusSkeleton) {
  ASSERT_OK_AND_ASSIGN(const AsfSkeleton s, ParseAsf(Text(Cmu("amc/13.asf")), "13.asf"));
  EXPECT_EQ(s.name, "VICON");
  EXPECT_DOUBLE_EQ(s.length_unit, 0.45);
  EXPECT_TRUE(s.degrees);
  EXPECT_EQ(s.frame_rate, 120);
  ASSERT_EQ(s.bones.size(), 30u);
  ASSERT_EQ(s.root_order.size(), 6u);
  EXPECT_EQ(s.root_order[3], AsfDof::kRx);
  const int femur = s.FindBone("lfemur");
  ASSERT_GE(femur, 0);
  const AsfBone& b = s.bones[femur];
  EXPECT_EQ(s.bones[b.parent].name, "lhipjoint");
  EXPECT_EQ(b.dofs, (std::vector<AsfDof>{AsfDof::kRx, AsfDof::kRy, AsfDof::kRz}));
  ASSERT_EQ(b.limits.size(), 3u);  // the limits run over three lines
  EXPECT_DOUBLE_EQ(b.limits[0][0], -160.0);
  EXPECT_DOUBLE_EQ(b.limits[2][1], 70.0);
  EXPECT_DOUBLE_EQ(b.axis[2], 20.0);
  // Parents come before their children.
  for (size_t i = 0; i < s.bones.size(); ++i) EXPECT_LT(s.bones[i].parent, static_cast<int>(i)) << s.bones[i].name;
}

TEST(Amc, ForwardKinematicsOfOneBone) {
  ASSERT_OK_AND_ASSIGN(const AsfSkeleton s, ParseAsf(kOneBoneAsf, "one.asf"));
  ASSERT_OK_AND_ASSIGN(const Motion m,
                       ParseAmc(":FULLY-SPECIFIED\n:DEGREES\n1\nroot 1 2 3 0 0 0\narm 0\n2\nroot 1 2 3 0 0 0\narm 90\n",
                                s, "one.amc"));
  ASSERT_EQ(m.joint_names, (std::vector<std::string>{"root", "arm"}));
  EXPECT_EQ(m.parents, (std::vector<int>{-1, 0}));
  ASSERT_EQ(m.end_sites.names, (std::vector<std::string>{"arm_end"}));
  EXPECT_EQ(m.end_sites.parents, (std::vector<int>{1}));
  const Motion ends = WithEndSitesAsJoints(m);
  ASSERT_EQ(m.num_frames, 2);
  // Rest: along +X from the root. rx 90° in the bone's frame is 90° about world Y: +X goes to -Z.
  const float root[3] = {1, 2, 3}, rest[3] = {3, 2, 3}, turned[3] = {1, 2, 1};
  for (int k = 0; k < 3; ++k) {
    EXPECT_FLOAT_EQ(m.at(0, 1, k), root[k]);
    EXPECT_NEAR(ends.at(0, 2, k), rest[k], 1e-6);
    EXPECT_NEAR(ends.at(1, 2, k), turned[k], 1e-6);
  }
}

TEST(Amc, RadiansAndAFrameThatLeavesABoneOut) {
  const std::string asf = absl::StrReplaceAll(kOneBoneAsf, {{"angle deg", "angle rad"}, {"axis 0 0 90", "axis 0 0 1.5707963267948966"}});
  ASSERT_OK_AND_ASSIGN(const AsfSkeleton s, ParseAsf(asf, "rad.asf"));
  EXPECT_FALSE(s.degrees);
  // Not fully specified: frame 2 leaves the arm out, which keeps its rest pose.
  ASSERT_OK_AND_ASSIGN(const Motion amc, ParseAmc("1\nroot 0 0 0 0 0 0\narm 1.5707963267948966\n2\nroot 0 0 0 0 0 0\n", s, "rad.amc"));
  const Motion m = WithEndSitesAsJoints(amc);
  EXPECT_NEAR(m.at(0, 2, 2), -2, 1e-6);
  EXPECT_NEAR(m.at(1, 2, 0), 2, 1e-6);
  EXPECT_NEAR(m.at(1, 2, 2), 0, 1e-6);
}

TEST(Amc, ReadsACmuTakeWithItsBoneLengths) {
  ASSERT_OK_AND_ASSIGN(const Motion m, ReadMotionFile(Cmu("amc/13_11_forward_jump.amc")));
  EXPECT_EQ(m.num_frames, 415);
  EXPECT_EQ(m.frame_rate, 120);
  // The root and 30 bones where they start; the ends of the 7 without children apart.
  EXPECT_EQ(m.num_joints(), 31);
  EXPECT_EQ(m.joint_names[0], "root");
  EXPECT_EQ(m.end_sites.names.size(), 7u);
  const Motion ends = WithEndSitesAsJoints(m);
  EXPECT_EQ(ends.num_joints(), 38);
  EXPECT_GE(ends.FindJoint("ltoes_end"), 0);
  EXPECT_GE(ends.FindJoint("head_end"), 0);
  // Frame 1's root line, in the file's own numbers.
  EXPECT_FLOAT_EQ(m.at(0, 0, 0), 0.320951f);
  EXPECT_FLOAT_EQ(m.at(0, 0, 1), 18.9189f);
  // Every frame keeps the bones' lengths (femur: hip to knee; tibia: knee to ankle).
  ASSERT_OK_AND_ASSIGN(const AsfSkeleton s, ParseAsf(Text(Cmu("amc/13.asf")), "13.asf"));
  const int hip = m.FindJoint("lfemur"), knee = m.FindJoint("ltibia"), ankle = m.FindJoint("lfoot");
  for (int64_t t = 0; t < m.num_frames; t += 37) {
    EXPECT_NEAR(Distance(m, t, hip, knee), s.bones[s.FindBone("lfemur")].length, 1e-4);
    EXPECT_NEAR(Distance(m, t, knee, ankle), s.bones[s.FindBone("ltibia")].length, 1e-4);
  }
  // The knee bends forward: the ankle behind the knee-to-hip line as the take's first frames stand.
  EXPECT_GT(m.at(0, hip, 1), m.at(0, knee, 1));
  EXPECT_GT(m.at(0, knee, 1), m.at(0, ankle, 1));
}

// The same take as CMU's AMC and as the Daz-rig BVH (one T-pose frame more):
// on the canonical body, every point lies where the other format puts it.
TEST(Amc, TheSameTakeAsAmcAndAsDazBvhGivesTheSameCanonicalBody) {
  ASSERT_OK_AND_ASSIGN(const Motion amc, ReadMotionFile(Cmu("amc/13_11_forward_jump.amc")));
  ASSERT_OK_AND_ASSIGN(const Motion daz, ReadMotionFile(Cmu("daz/13_11.bvh")));
  ASSERT_EQ(daz.num_frames, amc.num_frames + 1);
  std::string amc_map, daz_map;
  ASSERT_OK_AND_ASSIGN(const Motion a, MapToCanonicalBody(amc, nullptr, &amc_map));
  ASSERT_OK_AND_ASSIGN(const Motion d, MapToCanonicalBody(daz, nullptr, &daz_map));
  EXPECT_EQ(amc_map, "cmu-asf");
  EXPECT_EQ(daz_map, "auto");
  // Relative to the mid-hip, in leg lengths. The rigs place the pelvis, the
  // spine and the shoulders differently (Daz's hip joint sits at the hips'
  // height), so the legs and the head are what both must agree on.
  const std::vector<int> points = {1, 2, 3, 4, 5, 6, 7, 8, 11};  // hips .. toes, head
  double worst = 0;
  std::string where;
  for (int64_t t = 0; t < amc.num_frames; ++t) {
    for (int p : points) {
      double s = 0;
      for (int k = 0; k < 3; ++k) {
        auto relative = [&](const Motion& m, int64_t f) { return m.at(f, p, k) - 0.5 * (m.at(f, 1, k) + m.at(f, 2, k)); };
        s += std::pow(relative(a, t) - relative(d, t + 1), 2);
      }
      if (std::sqrt(s) > worst) worst = std::sqrt(s), where = absl::StrCat(CanonicalPoints()[p], " at frame ", t);
    }
  }
  EXPECT_LT(worst, 0.1) << where;
}

TEST(Amc, FindsItsSkeletonBesideIt) {
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) / "asf_find";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  auto touch = [&](const std::string& name) { std::ofstream(dir / name) << "x"; };
  touch("07_01_walk.amc");
  // No skeleton at all: the message says what was looked for.
  absl::StatusOr<std::string> none = FindAsfFor((dir / "07_01_walk.amc").string());
  EXPECT_EQ(none.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(none.status().message().find("07.asf"), std::string::npos) << none.status();
  EXPECT_NE(none.status().message().find("--asf"), std::string::npos) << none.status();
  // The only .asf in the folder, whatever its name.
  touch("subject.asf");
  EXPECT_EQ(*FindAsfFor((dir / "07_01_walk.amc").string()), (dir / "subject.asf").string());
  // Two: the subject's own.
  touch("07.ASF");
  EXPECT_EQ(*FindAsfFor((dir / "07_01_walk.amc").string()), (dir / "07.ASF").string());
  touch("08.asf");
  touch("09_01.amc");
  EXPECT_EQ(FindAsfFor((dir / "09_01.amc").string()).status().code(), absl::StatusCode::kNotFound);
}

// Each malformed input is INVALID_ARGUMENT naming the file and line.
TEST(AsfAmc, ErrorsNameTheLine) {
  struct Case {
    std::string asf, amc, where, what;
  };
  const std::string asf = kOneBoneAsf;
  const std::string good_amc = ":FULLY-SPECIFIED\n1\nroot 0 0 0 0 0 0\narm 5\n";
  const std::vector<Case> cases = {
      {asf, "1\nroot 0 0 0 0 0 0\nleg 5\n", "t.amc:3:", "bone 'leg' is not in the skeleton"},
      {asf, "1\nroot 0 0 0 0 0 0\narm\n", "t.amc:3:", "bone 'arm' has 0 of its 1 values (rx)"},
      {asf, "1\nroot 0 0 0 0 0\narm 1\n", "t.amc:2:", "bone 'root' has 5 of its 6 values"},
      {asf, "1\nroot 0 0 0 0 0 0\narm 1 2\n", "t.amc:3:", "more than its 1 values"},
      {asf, "1\nroot 0 0 0 0 0 0\narm x\n", "t.amc:3:", "'x' is not a number"},
      {asf, ":FULLY-SPECIFIED\n1\nroot 0 0 0 0 0 0\n2\nroot 0 0 0 0 0 0\narm 1\n", "t.amc:2:", "frame 1 lacks bone 'arm'"},
      {asf, "1\nroot 0 0 0 0 0 0\n3\nroot 0 0 0 0 0 0\n", "t.amc:3:", "frame 3 follows frame 1"},
      {asf, ":RADIANS\n1\nroot 0 0 0 0 0 0\n", "t.amc:1:", ":RADIANS disagrees with the skeleton's 'angle deg'"},
      {asf, "root 0 0 0 0 0 0\n", "t.amc:1:", "expected a frame number"},
      {asf, "1\narm 1\n", "t.amc:1:", "frame 1 has no root line"},
      {asf, "", "t.amc", "no frames"},
      {absl::StrReplaceAll(asf, {{":bonedata", ":ignored"}}), good_amc, "t.asf:24:", "no :bonedata section"},
      {absl::StrReplaceAll(asf, {{":hierarchy\n  begin\n    root arm\n  end\n", ""}}), good_amc, "t.asf:", "no :hierarchy section"},
      {absl::StrReplaceAll(asf, {{"root arm", "root leg"}}), good_amc, "t.asf:24:", "names bone 'leg', which :bonedata lacks"},
      {absl::StrReplaceAll(asf, {{"root arm", "root"}}), good_amc, "t.asf:24:", "names no children"},
      {absl::StrReplaceAll(asf, {{"     length 2\n", ""}}), good_amc, "t.asf:13:", "bone 'arm' has no length"},
      {absl::StrReplaceAll(asf, {{"dof rx", "dof rq"}}), good_amc, "t.asf:19:", "dof 'rq' is not rx"},
      {absl::StrReplaceAll(asf, {{"(-180.0 180.0)", "(-180.0 180.0) (1 2)"}}), good_amc, "t.asf:20:", "one per dof"},
      {absl::StrReplaceAll(asf, {{"axis 0 0 90 XYZ", "axis 0 0 90 XXY"}}), good_amc, "t.asf:18:", "expected 'axis AX AY AZ ORDER'"},
      {absl::StrReplaceAll(asf, {{"angle deg", "angle grad"}}), good_amc, "t.asf:6:", "angle must be deg or rad"},
      {absl::StrReplaceAll(asf, {{"  end\n:hierarchy", ":hierarchy"}}), good_amc, "t.asf:13:", "no 'end'"},
      {absl::StrReplaceAll(asf, {{"name arm", "name root"}}), good_amc, "t.asf:15:", "'root' names the root"},
      {absl::StrCat("junk\n", asf), good_amc, "t.asf:1:", "expected a section"},
  };
  for (const Case& c : cases) {
    absl::StatusOr<AsfSkeleton> s = ParseAsf(c.asf, "t.asf");
    absl::Status status = s.status();
    if (s.ok()) status = ParseAmc(c.amc, *s, "t.amc").status();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << c.what << ": " << status;
    EXPECT_NE(status.message().find(c.where), std::string::npos) << c.what << ": " << status;
    EXPECT_NE(status.message().find(c.what), std::string::npos) << status;
  }
  // Limits.
  ASSERT_OK_AND_ASSIGN(const AsfSkeleton s, ParseAsf(asf, "t.asf"));
  EXPECT_EQ(ParseAmc("1\nroot 0 0 0 0 0 0\n2\nroot 0 0 0 0 0 0\n", s, "t.amc", {.max_frames = 1}).status().code(),
            absl::StatusCode::kResourceExhausted);
}

TEST(AsfAmc, AmcWithoutItsSkeletonOnTheWireOrByFormatIsRefused) {
  EXPECT_EQ(*MotionFormatOf("x/07_01.AMC"), MotionFormat::kAmc);
  absl::Status s = ParseMotion("1\n", MotionFormat::kAmc, "x.amc").status();
  EXPECT_NE(s.message().find("read with its ASF skeleton"), std::string::npos) << s;
}

}  // namespace
}  // namespace dtfcn

// Skeleton maps onto the canonical body: the file format, the built-in maps
// on real rigs (CMU, Boxing_Toes, Qualisys, the synthetic default), the
// automatic choice, the errors, and the frame convention (+Y up, leg = 1).
#include "model/encode/body.h"

#include <cmath>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "model/io/kinematics.h"
#include "model/io/motion_file.h"
#include "model/synth/synth.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

Motion Read(const std::string& path) {
  auto motion = ReadMotionFile(path);
  EXPECT_TRUE(motion.ok()) << motion.status();
  return motion.ok() ? *std::move(motion) : Motion{};
}
std::string Bvh(const std::string& name) { return std::string(DTFCN_TEST_BVH_DIR) + "/" + name; }
std::string C3d(const std::string& name) { return std::string(DTFCN_TEST_C3D_DIR) + "/" + name; }

int Point(const char* name) {
  const auto& p = CanonicalPoints();
  return static_cast<int>(std::find(p.begin(), p.end(), name) - p.begin());
}

// Upright, leg-length units: the head above the pelvis above the ankles, legs of length ~1.
void ExpectCanonicalFrame(const Motion& m, int64_t t, const std::string& what) {
  const float head = m.at(t, Point("head"), 1), pelvis = m.at(t, Point("pelvis"), 1);
  const float ankle = 0.5f * (m.at(t, Point("left_ankle"), 1) + m.at(t, Point("right_ankle"), 1));
  EXPECT_GT(head, pelvis) << what;
  EXPECT_GT(pelvis, ankle) << what;
  auto d = [&](const char* a, const char* b) {
    double s = 0;
    for (int k = 0; k < 3; ++k) s += std::pow(m.at(t, Point(a), k) - m.at(t, Point(b), k), 2);
    return std::sqrt(s);
  };
  const double leg = 0.5 * (d("left_hip", "left_knee") + d("left_knee", "left_ankle") + d("right_hip", "right_knee") +
                            d("right_knee", "right_ankle"));
  EXPECT_NEAR(leg, 1.0, 1e-4) << what;
  // Pelvis to ankle: between half a leg and a leg, whatever the rig's units were.
  EXPECT_GT(pelvis - ankle, 0.5) << what;
  EXPECT_LT(pelvis - ankle, 1.2) << what;
}

TEST(SkeletonMaps, TheNumberOfCanonicalPointsIsTheirCount) {
  EXPECT_EQ(static_cast<size_t>(kNumCanonicalPoints), CanonicalPoints().size());
}

TEST(SkeletonMaps, EveryBuiltInMapParsesAndRoundTrips) {
  ASSERT_GE(BuiltInSkeletonMaps().size(), 7u);
  for (const SkeletonMap& map : BuiltInSkeletonMaps()) {
    auto again = ParseSkeletonMap(FormatSkeletonMap(map), "formatted");
    ASSERT_TRUE(again.ok()) << map.name << ": " << again.status();
    EXPECT_EQ(again->name, map.name);
    EXPECT_EQ(again->up, map.up);
    EXPECT_EQ(again->sources, map.sources);
  }
}

TEST(SkeletonMaps, ErrorsNameTheLine) {
  const std::string full = FormatSkeletonMap(BuiltInSkeletonMaps()[0]);
  const std::pair<std::string, std::string> cases[] = {
      {"name x\nthigh = LeftUpLeg\n", "my.map:2: 'thigh' is not a canonical point"},
      {full + "pelvis = Root\n", "my.map:22: 'pelvis' is already given on line 4"},
      {"up sideways\n", "my.map:1: up must be x, y, z, -x, -y, -z or auto, not 'sideways'"},
      {"pelvis = \"Bip01 Pelvis\n", "my.map:1: 'pelvis': a quoted name has no closing"},
      {"pelvis =\n", "my.map:1: 'pelvis' has no joint or marker names"},
      {"pelvis Hips\n", "my.map:1: expected 'POINT = NAME...'"},
      {"pelvis = Hips\n", "my.map: the map does not give left_hip, right_hip"},
  };
  for (const auto& [text, message] : cases) {
    auto map = ParseSkeletonMap(text, "my.map");
    ASSERT_FALSE(map.ok()) << text;
    EXPECT_EQ(map.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(map.status().message().find(message), std::string::npos) << map.status();
  }
}

TEST(SkeletonMaps, SpecIsANameOrMapText) {
  auto by_name = SkeletonMapFromSpec("Qualisys", "request");
  ASSERT_TRUE(by_name.ok()) << by_name.status();
  EXPECT_EQ(by_name->name, "qualisys");
  auto by_text = SkeletonMapFromSpec(FormatSkeletonMap(BuiltInSkeletonMaps()[1]), "request");
  ASSERT_TRUE(by_text.ok()) << by_text.status();
  EXPECT_EQ(by_text->sources, BuiltInSkeletonMaps()[1].sources);
  auto unknown = SkeletonMapFromSpec("kinect", "request");
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("'kinect' is no built-in skeleton map (cmu, cmu-asf, boxing, qualisys"),
            std::string::npos)
      << unknown.status();
}

TEST(CanonicalBody, RealRigsPickTheirMapAndComeOutUpright) {
  const std::pair<std::string, std::string> rigs[] = {
      {Bvh("01_01.bvh"), "cmu"}, {Bvh("01_03.bvh"), "cmu"}, {Bvh("Boxing_Toes.bvh"), "boxing"},
      {C3d("Qualisys.c3d"), "qualisys"}};
  for (const auto& [path, expected] : rigs) {
    const Motion motion = Read(path);
    std::string used;
    auto canonical = MapToCanonicalBody(motion, nullptr, &used);
    ASSERT_TRUE(canonical.ok()) << path << ": " << canonical.status();
    EXPECT_EQ(used, expected) << path;
    EXPECT_EQ(canonical->joint_names, CanonicalPoints());
    EXPECT_EQ(canonical->num_frames, motion.num_frames);
    for (int64_t t : {int64_t{0}, motion.num_frames / 2, motion.num_frames - 1}) ExpectCanonicalFrame(*canonical, t, path);
  }
}

TEST(CanonicalBody, SyntheticDefaultRigIsCmu) {
  SynthOptions options;
  options.num_sequences = 1;
  options.min_frames = options.max_frames = 120;
  auto seq = SynthesizeSequence(options, 0);
  ASSERT_TRUE(seq.ok()) << seq.status();
  auto motion = ForwardKinematics(seq->clip);
  ASSERT_TRUE(motion.ok()) << motion.status();
  std::string used;
  auto canonical = MapToCanonicalBody(*motion, nullptr, &used);
  ASSERT_TRUE(canonical.ok()) << canonical.status();
  EXPECT_EQ(used, "cmu");
  ExpectCanonicalFrame(*canonical, 0, "synthetic");
}

// The same take turned to Z-up and in other units maps to the same frames.
TEST(CanonicalBody, InvariantToUpAxisAndUnits) {
  const Motion motion = Read(Bvh("01_01.bvh"));
  Motion turned = motion;
  for (size_t i = 0; i < turned.positions.size(); i += 3) {
    const float x = motion.positions[i], y = motion.positions[i + 1], z = motion.positions[i + 2];
    turned.positions[i] = 25.4f * x, turned.positions[i + 1] = -25.4f * z, turned.positions[i + 2] = 25.4f * y;
  }
  SkeletonMap auto_up = BuiltInSkeletonMaps()[0];
  auto_up.up = 0;  // detected from the head and feet
  auto a = MapToCanonicalBody(motion, &auto_up);
  auto b = MapToCanonicalBody(turned, &auto_up);
  ASSERT_TRUE(a.ok() && b.ok());
  for (size_t i = 0; i < a->positions.size(); ++i) ASSERT_NEAR(a->positions[i], b->positions[i], 1e-4) << i;
}

TEST(CanonicalBody, MarkersAreAveraged) {
  const Motion motion = Read(C3d("Qualisys.c3d"));
  auto canonical = MapToCanonicalBody(motion, nullptr);
  ASSERT_TRUE(canonical.ok());
  // Qualisys is Z-up: canonical Y is the lab's Z, scaled; the knee is the epicondyles' mean.
  const int fle = motion.FindJoint("L_FLE"), fme = motion.FindJoint("L_FME");
  const int ias = motion.FindJoint("L_IAS"), ips = motion.FindJoint("L_IPS");
  const int rias = motion.FindJoint("R_IAS"), rips = motion.FindJoint("R_IPS");
  const double knee_z = 0.5 * (motion.at(5, fle, 2) + motion.at(5, fme, 2));
  const double pelvis_z = 0.25 * (motion.at(5, ias, 2) + motion.at(5, ips, 2) + motion.at(5, rias, 2) + motion.at(5, rips, 2));
  const double ratio = canonical->at(5, Point("left_knee"), 1) / canonical->at(5, Point("pelvis"), 1);
  EXPECT_NEAR(ratio, knee_z / pelvis_z, 1e-4);
}

TEST(CanonicalBody, MissingPointsNamedWithClosestNamesAndGaps) {
  // Vicon.c3d is an upper-body marker set on a subject "Daphnee:": no legs.
  const Motion vicon = Read(C3d("Vicon.c3d"));
  auto canonical = MapToCanonicalBody(vicon, nullptr);
  ASSERT_FALSE(canonical.ok());
  EXPECT_EQ(canonical.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(canonical.status().message().find(
                absl::StrCat("no built-in skeleton map fits the rig's ", vicon.num_joints(), " joint names")),
            std::string::npos)
      << canonical.status();
  EXPECT_NE(canonical.status().message().find("gives 0 of the 9 lower-body points"), std::string::npos)
      << canonical.status();
  EXPECT_NE(canonical.status().message().find("and 5 more); pass a map of your own"), std::string::npos)
      << canonical.status();
  // A marker left out for a long gap says so.
  Motion qualisys = Read(C3d("Qualisys.c3d"));
  const int fle = qualisys.FindJoint("L_FLE");
  qualisys.joint_names[fle] = "L_FLE_gone";
  qualisys.unusable_joints.push_back("L_FLE: missing for 40 frames (0.200 s) from frame 800, longer than the 0.1 s gap limit");
  auto gap = MapToCanonicalBody(qualisys, nullptr);
  ASSERT_FALSE(gap.ok());
  EXPECT_NE(gap.status().message().find("left_knee (needs L_FLE; L_FLE: missing for 40 frames"), std::string::npos)
      << gap.status();
  // Without a reason, the nearest name the rig has.
  qualisys.unusable_joints.clear();
  auto renamed = MapToCanonicalBody(qualisys, nullptr);
  ASSERT_FALSE(renamed.ok());
  EXPECT_NE(renamed.status().message().find("closest: L_FLE_gone"), std::string::npos) << renamed.status();
}

std::string Gait(const std::string& name) { return std::string(DTFCN_TEST_GAIT_DIR) + "/" + name; }

TEST(SkeletonMaps, FormulasWithAlternativesAndAnOptionalUpperBody) {
  const std::string lower = "name legs\nup z\npelvis = A B | C\nleft_hip = A\nright_hip = B\nleft_knee = K1\n"
                            "right_knee = K2\nleft_ankle = A1 | \"Left Ankle\"\nright_ankle = A2\nleft_toe = T1\n"
                            "right_toe = T2\n";
  auto map = ParseSkeletonMap(lower, "legs.map");
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_EQ(map->sources[0], (std::vector<PointFormula>{{.names = {"A", "B"}}, {.names = {"C"}}}));
  EXPECT_EQ(map->sources[5], (std::vector<PointFormula>{{.names = {"A1"}}, {.names = {"Left Ankle"}}}));
  EXPECT_TRUE(map->sources[Point("head")].empty());  // the upper body may be left out
  auto again = ParseSkeletonMap(FormatSkeletonMap(*map), "again");
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->sources, map->sources);
  // Errors name the line; the lower body is required.
  std::string empty_formula = lower;
  empty_formula.replace(empty_formula.find("A B | C"), 7, "A B |");
  auto bad = ParseSkeletonMap(empty_formula, "legs.map");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("legs.map:3: 'pelvis': formula 2 of 2 has no names"),
            std::string::npos)
      << bad.status();
  std::string no_toe = lower;
  no_toe.erase(no_toe.find("right_toe"));
  auto toeless = ParseSkeletonMap(no_toe, "legs.map");
  ASSERT_FALSE(toeless.ok());
  EXPECT_NE(toeless.status().message().find("the map does not give right_toe (every map gives the lower body"),
            std::string::npos)
      << toeless.status();
}

TEST(CanonicalBody, SacrumStandsForThePosteriorSpines) {
  // gaitalytics' test_small: full-body Plug-in Gait with SACR, no LPSI/RPSI.
  const Motion motion = Read(Gait("gaitalytics/test_small.c3d"));
  ASSERT_LT(motion.FindJoint("LPSI"), 0);
  std::string used;
  auto canonical = MapToCanonicalBody(motion, nullptr, &used);
  ASSERT_TRUE(canonical.ok()) << canonical.status();
  EXPECT_EQ(used, "plug-in-gait");
  EXPECT_TRUE(canonical->gaps.empty());
  // Z-up: the pelvis's height over the knee's is that of the mean of LASI, RASI, SACR.
  const int lasi = motion.FindJoint("LASI"), rasi = motion.FindJoint("RASI"), sacr = motion.FindJoint("SACR");
  const int lkne = motion.FindJoint("LKNE");
  const double pelvis_z = (motion.at(9, lasi, 2) + motion.at(9, rasi, 2) + motion.at(9, sacr, 2)) / 3;
  EXPECT_NEAR(canonical->at(9, Point("pelvis"), 1) / canonical->at(9, Point("left_knee"), 1),
              pelvis_z / motion.at(9, lkne, 2), 1e-4);
  ExpectCanonicalFrame(*canonical, 9, "test_small");
}

TEST(SkeletonMaps, HipCentreParsesRoundTripsAndIsOnlyForHips) {
  const std::string legs = "name legs\npelvis = LA RA LP RP\nleft_hip = hip_centre(LA RA LP RP) | LA LP\n"
                           "right_hip = hip_centre( LA RA SACR )\nleft_knee = K1\nright_knee = K2\nleft_ankle = A1\n"
                           "right_ankle = A2\nleft_toe = T1\nright_toe = T2\n";
  auto map = ParseSkeletonMap(legs, "legs.map");
  ASSERT_TRUE(map.ok()) << map.status();
  using Kind = PointFormula::Kind;
  EXPECT_EQ(map->sources[Point("left_hip")],
            (std::vector<PointFormula>{{.kind = Kind::kHipCentre, .names = {"LA", "RA", "LP", "RP"}},
                                       {.names = {"LA", "LP"}}}));
  EXPECT_EQ(map->sources[Point("right_hip")],
            (std::vector<PointFormula>{{.kind = Kind::kHipCentre, .names = {"LA", "RA", "SACR"}}}));
  const std::string text = FormatSkeletonMap(*map);
  EXPECT_NE(text.find("left_hip = hip_centre(LA RA LP RP) | LA LP\n"), std::string::npos) << text;
  auto again = ParseSkeletonMap(text, "again");
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->sources, map->sources);
  // A marker whose name starts so is a marker, and stays one when written out.
  std::string named = legs;
  named.replace(named.find("left_toe = T1"), 13, "left_toe = hip_centre_T1");
  auto marker = ParseSkeletonMap(named, "named.map");
  ASSERT_TRUE(marker.ok()) << marker.status();
  EXPECT_EQ(marker->sources[Point("left_toe")], (std::vector<PointFormula>{{.names = {"hip_centre_T1"}}}));
  auto marker_again = ParseSkeletonMap(FormatSkeletonMap(*marker), "again");
  ASSERT_TRUE(marker_again.ok()) << marker_again.status();
  EXPECT_EQ(marker_again->sources, marker->sources);
  // Errors name the line, the point and what is wrong.
  auto with = [&](const std::string& from, const std::string& to) {
    std::string t = legs;
    t.replace(t.find(from), from.size(), to);
    return ParseSkeletonMap(t, "legs.map").status();
  };
  const absl::Status knee = with("left_knee = K1", "left_knee = hip_centre(LA RA LP)");
  EXPECT_EQ(knee.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(knee.message().find("legs.map:5: 'left_knee': hip_centre(...) estimates a hip joint"), std::string::npos)
      << knee;
  const absl::Status two = with("hip_centre( LA RA SACR )", "hip_centre(LA RA)");
  EXPECT_NE(two.message().find("legs.map:4: 'right_hip': hip_centre(...) takes the left and right anterior iliac "
                               "spines, then one or two posterior pelvis markers (3 or 4 names), not 2"),
            std::string::npos)
      << two;
  const absl::Status open = with("hip_centre( LA RA SACR )", "hip_centre(LA RA SACR");
  EXPECT_NE(open.message().find("'right_hip': write hip_centre(LEFT_ASIS RIGHT_ASIS POSTERIOR...)"), std::string::npos)
      << open;
}

// Rig points of one frame of a four-marker pelvis (and legs) through `map_text`.
std::vector<float> PelvisRigPoints(const std::string& map_text, const float (*markers)[3], int count) {
  std::vector<std::string> names = {"LA", "RA", "LP", "RP", "K1", "K2", "A1", "A2", "T1", "T2"};
  names.resize(count);
  auto map = ParseSkeletonMap(map_text, "pelvis.map");
  EXPECT_TRUE(map.ok()) << map.status();
  auto mapper = BodyMapper::Create(names, {}, &*map);
  EXPECT_TRUE(mapper.ok()) << mapper.status();
  std::vector<float> in(count * 3), out(CanonicalPoints().size() * 3);
  for (int j = 0; j < count; ++j) std::copy(markers[j], markers[j] + 3, in.begin() + j * 3);
  mapper->RigPoints(in.data(), nullptr, out.data());
  return out;
}

TEST(CanonicalBody, HipCentresLieBelowAndInsideTheIliacSpinesAsHarringtonsRegressionSays) {
  // A pelvis in millimetres, Z up, facing +Y: ASIS 240 mm apart (PW), the
  // posterior spines 150 mm behind their midpoint (PD), the whole turned 30
  // degrees about Z and moved: the centres turn and move with it.
  const double pw = 240, pd = 150, turn = 30 * std::numbers::pi / 180;
  const double c = std::cos(turn), s = std::sin(turn);
  auto place = [&](double x, double y, double z, float* out) {  // x right, y forward
    out[0] = static_cast<float>(500 + c * x - s * y);
    out[1] = static_cast<float>(-200 + s * x + c * y);
    out[2] = static_cast<float>(900 + z);
  };
  float markers[10][3];
  place(-pw / 2, 0, 0, markers[0]);        // LA: left is -x when facing +y with z up
  place(pw / 2, 0, 0, markers[1]);         // RA
  place(-50, -pd, 20, markers[2]);         // LP
  place(50, -pd, 20, markers[3]);          // RP (their mean: 150 mm behind, 20 mm up)
  for (int j = 4; j < 10; ++j) place(j % 2 ? 100 : -100, 0, -450.0 * (j / 2 - 1), markers[j]);
  const std::string map = "pelvis = LA RA LP RP\nleft_hip = hip_centre(LA RA LP RP)\n"
                          "right_hip = hip_centre(LA RA LP RP)\nleft_knee = K1\nright_knee = K2\nleft_ankle = A1\n"
                          "right_ankle = A2\nleft_toe = T1\nright_toe = T2\n";
  const std::vector<float> p = PelvisRigPoints(map, markers, 10);
  // The pelvis frame: forward is +y, left is -x and up follows from the
  // posterior markers' mean lying 20 mm higher: the depth is measured
  // square to the ASIS line, so its 20 mm rise tilts the frame a little.
  const double depth = std::hypot(pd, 20.0), tilt = std::atan2(20.0, pd);
  const double ahead = -0.24 * depth - 9.9 * pw / 230, aside = (0.33 + 7.3 / 230) * pw,
               above = -(0.30 + 10.9 / 230) * pw;
  // In the unturned pelvis frame (x right, y forward, z up), tilted back by `tilt`.
  const double fy = std::cos(tilt), fz = -std::sin(tilt), uy = std::sin(tilt), uz = std::cos(tilt);
  for (int side : {+1, -1}) {
    float want[3];
    place(-side * aside, ahead * fy + above * uy, ahead * fz + above * uz, want);
    const int hip = Point(side > 0 ? "left_hip" : "right_hip");
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(p[hip * 3 + a], want[a], 1e-2) << side << " " << a;
    // Worked by hand from the paper's figures: 76 mm below the spines (0.30 PW
    // + 10.9 mm, less the tilt).
    EXPECT_NEAR(p[hip * 3 + 2], 900 - 76.4, 0.5);
  }
  // 2 x (0.33 PW + 7.3 mm) apart: 33 mm inside each spine.
  const int l = Point("left_hip") * 3, r = Point("right_hip") * 3;
  EXPECT_NEAR(std::hypot(p[l] - p[r], p[l + 1] - p[r + 1], p[l + 2] - p[r + 2]), 173.6, 0.5);
  // A pelvis without width gives no hip (NaN), not a point at the spines.
  std::copy(markers[0], markers[0] + 3, markers[1]);
  const std::vector<float> flat = PelvisRigPoints(map, markers, 10);
  EXPECT_TRUE(std::isnan(flat[Point("left_hip") * 3]));
}

TEST(CanonicalBody, PlugInGaitHipsSitBelowThePelvisAsSkeletonsHaveThem) {
  // The iliac-spine means put a hip at the pelvis's own height; the hip
  // centres put it about a tenth of a leg below, where the CMU rig (and the
  // generator) has it.
  auto drop = [](const Motion& canonical) {
    double sum = 0;
    for (int64_t t = 0; t < canonical.num_frames; ++t) {
      sum += canonical.at(t, Point("pelvis"), 1) -
             0.5 * (canonical.at(t, Point("left_hip"), 1) + canonical.at(t, Point("right_hip"), 1));
    }
    return sum / static_cast<double>(canonical.num_frames);
  };
  for (const char* trial : {"kineticstoolkit/walk.c3d", "gaitalytics/test_small.c3d", "btkdata/others__FunctionalWalk.c3d"}) {
    auto canonical = MapToCanonicalBody(Read(Gait(trial)), nullptr);
    ASSERT_TRUE(canonical.ok()) << canonical.status();
    EXPECT_GT(drop(*canonical), 0.06) << trial;
    EXPECT_LT(drop(*canonical), 0.16) << trial;
  }
  auto cmu = MapToCanonicalBody(Read(Bvh("01_01.bvh")), nullptr);
  ASSERT_TRUE(cmu.ok()) << cmu.status();
  EXPECT_GT(drop(*cmu), 0.06);
  EXPECT_LT(drop(*cmu), 0.16);
}

TEST(CanonicalBody, AMarkerThatDropsOutIsReplacedFrameByFrame) {
  Motion motion = Read(Gait("gaitalytics/test_small.c3d"));
  const int lkne = motion.FindJoint("LKNE");
  motion.gaps = {{.joint = lkne, .start = 50, .frames = 40}};
  auto canonical = MapToCanonicalBody(motion, nullptr);
  ASSERT_TRUE(canonical.ok()) << canonical.status();
  // Plug-in Gait's own knee centre (LFEO) stands in for those frames: no gap.
  EXPECT_TRUE(canonical->gaps.empty());
  const int lfeo = motion.FindJoint("LFEO");
  ASSERT_GE(lfeo, 0);
  // Without a stand-in the frames have no data: the leg (the scale) needs the knee.
  for (const char* name : {"LFEO", "LKJC"}) {
    if (const int j = motion.FindJoint(name); j >= 0) motion.joint_names[j] += "_renamed";
  }
  auto without = MapToCanonicalBody(motion, nullptr);
  ASSERT_TRUE(without.ok()) << without.status();
  ASSERT_EQ(without->gaps.size(), CanonicalPoints().size());
  for (const MotionGap& g : without->gaps) EXPECT_EQ(g, (MotionGap{g.joint, 50, 40}));
  std::vector<char> no_data;
  Motion resolved = *without;
  ASSERT_OK(ResolveCanonicalGaps(&resolved, /*upper_body_optional=*/true, &no_data));
  ASSERT_EQ(no_data.size(), static_cast<size_t>(motion.num_frames));
  for (int64_t t = 0; t < motion.num_frames; ++t) EXPECT_EQ(no_data[t] != 0, t >= 50 && t < 90) << t;
  // The bridged frames lie on the line between their neighbours.
  const int knee = Point("left_knee");
  EXPECT_NEAR(without->at(70, knee, 1), 0.5 * (without->at(49, knee, 1) + without->at(90, knee, 1)), 0.02);
}

TEST(CanonicalBody, RigPointsAreTheMarkersMeansInTheRigsOwnCoordinates) {
  // Qualisys.c3d through its map: each point is the mean of its formula's
  // markers, untouched by the upright turn and the leg scale MapFrame applies.
  const Motion motion = Read(C3d("Qualisys.c3d"));
  auto map = SkeletonMapFromSpec("qualisys", "test");
  ASSERT_TRUE(map.ok()) << map.status();
  auto mapper = BodyMapper::Create(motion.joint_names, motion.unusable_joints, &*map);
  ASSERT_TRUE(mapper.ok()) << mapper.status();
  const int J = motion.num_joints();
  std::vector<float> points(CanonicalPoints().size() * 3), canonical(CanonicalPoints().size() * 3);
  const int64_t t = motion.num_frames / 2;
  mapper->RigPoints(motion.positions.data() + t * J * 3, nullptr, points.data());
  mapper->MapFrame(motion.positions.data() + t * J * 3, canonical.data());
  const int knee = Point("left_knee");
  const auto& formula = map->sources[knee][0].names;
  double mean[3] = {0, 0, 0};
  for (const std::string& name : formula) {
    const int j = motion.FindJoint(name);
    ASSERT_GE(j, 0) << name;
    for (int a = 0; a < 3; ++a) mean[a] += motion.at(t, j, a) / formula.size();
  }
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(points[knee * 3 + a], mean[a], 1e-3 * (1 + std::abs(mean[a]))) << a;
  // The canonical frame is another one: in leg units, not the rig's.
  EXPECT_GT(std::abs(points[knee * 3] - canonical[knee * 3]) + std::abs(points[knee * 3 + 2] - canonical[knee * 3 + 2]),
            1.0);
}

TEST(CanonicalBody, LowerBodyMarkerSetsGiveTheLowerBody) {
  // kineticstoolkit's walk: lower-body Plug-in Gait.
  const Motion motion = Read(Gait("kineticstoolkit/walk.c3d"));
  auto mapper = BodyMapper::Create(motion.joint_names, motion.unusable_joints, nullptr);
  ASSERT_TRUE(mapper.ok()) << mapper.status();
  EXPECT_EQ(mapper->map_name(), "plug-in-gait");
  std::vector<std::string> absent;
  for (int p : mapper->absent_points()) absent.push_back(CanonicalPoints()[p]);
  EXPECT_EQ(absent, std::vector<std::string>(CanonicalPoints().begin() + kLowerBodyPoints, CanonicalPoints().end()));
  auto canonical = MapToCanonicalBody(motion, nullptr);
  ASSERT_TRUE(canonical.ok()) << canonical.status();
  ASSERT_EQ(canonical->gaps.size(), absent.size());
  for (const MotionGap& g : canonical->gaps) {
    EXPECT_GE(g.joint, kLowerBodyPoints);
    EXPECT_EQ(g.frames, motion.num_frames);
  }
  for (float v : canonical->positions) ASSERT_TRUE(std::isfinite(v));  // bridged
  // A whole-body model refuses it, naming the points; one trained without upper bodies takes it.
  std::vector<char> no_data;
  Motion whole = *canonical;
  const absl::Status refused = ResolveCanonicalGaps(&whole, false, &no_data);
  EXPECT_EQ(refused.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(refused.message().find("the take gives no chest, neck, head, left_shoulder"), std::string::npos) << refused;
  EXPECT_NE(refused.message().find("upper_body_dropout"), std::string::npos) << refused;
  Motion optional = *canonical;
  ASSERT_OK(ResolveCanonicalGaps(&optional, true, &no_data));
  EXPECT_TRUE(no_data.empty());
  EXPECT_TRUE(std::isnan(optional.at(10, Point("head"), 0)));
  EXPECT_TRUE(std::isfinite(optional.at(10, Point("left_knee"), 0)));
}

TEST(CanonicalBody, TrialEndsWithoutMarkersAreFramesWithoutData) {
  // c3d.org's sample09 (60 Hz): LANK and LTOE are missing for the first 17
  // frames (0.28 s), most lower-body markers over the last ~1.5 s.
  const Motion motion = Read(Gait("btkdata/c3d.org__sample09__PlugInC3D.c3d"));
  auto canonical = MapToCanonicalBody(motion, nullptr);
  ASSERT_TRUE(canonical.ok()) << canonical.status();
  std::vector<char> no_data;
  ASSERT_OK(ResolveCanonicalGaps(&*canonical, true, &no_data));
  ASSERT_EQ(no_data.size(), static_cast<size_t>(motion.num_frames));
  for (int64_t t = 0; t < 17; ++t) EXPECT_TRUE(no_data[t]) << t;
  for (int64_t t = 17; t < 180; ++t) EXPECT_FALSE(no_data[t]) << t;
  EXPECT_TRUE(no_data[motion.num_frames - 1]);
}

TEST(CanonicalBody, PrefixedRigsMatch) {
  Motion mixamo = Read(Bvh("01_01.bvh"));
  for (std::string& name : mixamo.joint_names) {
    if (name == "Spine1") name = "Spine2";
    name = "mixamorig:" + name;
  }
  std::string used;
  ASSERT_TRUE(MapToCanonicalBody(mixamo, nullptr, &used).ok());
  EXPECT_EQ(used, "mixamo");
  Motion subject = Read(Bvh("01_01.bvh"));
  for (std::string& name : subject.joint_names) name = "Actor1:" + name;
  ASSERT_TRUE(MapToCanonicalBody(subject, nullptr, &used).ok());
  EXPECT_EQ(used, "cmu");
}

}  // namespace
}  // namespace dtfcn

// Automatic skeleton maps: rigs of many tools' naming habits (written here
// as joint names and parents), the real Daz and Bandai-style rigs, agreement
// with the built-in maps, and the refusals (a point not found, a point two
// joints could be).
#include "model/encode/auto_map.h"

#include <functional>
#include <map>
#include <utility>

#include "gtest/gtest.h"
#include "model/encode/body.h"
#include "model/io/motion_file.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

// A rig as (joint, parent) pairs, parents first; "" is no parent.
struct Rig {
  std::vector<std::string> names;
  std::vector<int> parents;
};
Rig MakeRig(const std::vector<std::pair<std::string, std::string>>& joints) {
  Rig rig;
  for (const auto& [name, parent] : joints) {
    int p = -1;
    for (size_t i = 0; i < rig.names.size(); ++i) {
      if (rig.names[i] == parent) p = static_cast<int>(i);
    }
    EXPECT_TRUE(parent.empty() || p >= 0) << parent;
    rig.names.push_back(name);
    rig.parents.push_back(p);
  }
  return rig;
}

// The joint each canonical point got, by point name.
std::map<std::string, std::string> Chosen(const SkeletonMap& map) {
  std::map<std::string, std::string> out;
  for (size_t p = 0; p < map.sources.size(); ++p) {
    for (const PointFormula& f : map.sources[p]) {
      if (f.kind == PointFormula::Kind::kMean) out[CanonicalPoints()[p]] = f.names[0];
    }
  }
  return out;
}

// A humanoid in one naming: `n(segment, side)` spells a joint.
Rig Humanoid(const std::function<std::string(const std::string&, int)>& n, bool collars = true, bool toes = true) {
  std::vector<std::pair<std::string, std::string>> j = {{n("root", 0), ""}, {n("pelvis", 0), n("root", 0)}};
  for (int side : {1, -1}) {
    j.push_back({n("thigh", side), n("pelvis", 0)});
    j.push_back({n("shin", side), n("thigh", side)});
    j.push_back({n("foot", side), n("shin", side)});
    if (toes) j.push_back({n("toe", side), n("foot", side)});
  }
  j.push_back({n("spine", 0), n("pelvis", 0)});
  j.push_back({n("chest", 0), n("spine", 0)});
  j.push_back({n("neck", 0), n("chest", 0)});
  j.push_back({n("head", 0), n("neck", 0)});
  for (int side : {1, -1}) {
    std::string from = n("chest", 0);
    if (collars) j.push_back({n("collar", side), from}), from = n("collar", side);
    j.push_back({n("upperarm", side), from});
    j.push_back({n("forearm", side), n("upperarm", side)});
    j.push_back({n("hand", side), n("forearm", side)});
  }
  return MakeRig(j);
}

void ExpectWholeBody(const Rig& rig, const std::string& what, const std::map<std::string, std::string>& expected) {
  absl::StatusOr<SkeletonMap> map = AutoSkeletonMap(rig.names, rig.parents);
  ASSERT_TRUE(map.ok()) << what << ": " << map.status();
  EXPECT_EQ(map->name, kAutoMapName);
  const std::map<std::string, std::string> chosen = Chosen(*map);
  EXPECT_EQ(chosen.size(), CanonicalPoints().size()) << what;
  for (const auto& [point, joint] : expected) {
    EXPECT_EQ(chosen.count(point) ? chosen.at(point) : "(none)", joint) << what << ": " << point;
  }
}

TEST(AutoMap, EverySideSpellingAndSegmentSynonym) {
  struct Style {
    std::string what;
    std::map<std::string, std::string> segment;  // our segment word -> the style's
    std::function<std::string(const std::string&, int)> side;  // word, side -> name
  };
  auto words = [](std::map<std::string, std::string> m) { return m; };
  const std::map<std::string, std::string> unreal = words({{"root", "root"}, {"pelvis", "pelvis"}, {"thigh", "thigh"},
      {"shin", "calf"}, {"foot", "foot"}, {"toe", "ball"}, {"spine", "spine_01"}, {"chest", "spine_03"},
      {"neck", "neck_01"}, {"head", "head"}, {"collar", "clavicle"}, {"upperarm", "upperarm"},
      {"forearm", "lowerarm"}, {"hand", "hand"}});
  const std::map<std::string, std::string> game = words({{"root", "joint_Root"}, {"pelvis", "Hips"},
      {"thigh", "UpperLeg"}, {"shin", "LowerLeg"}, {"foot", "Foot"}, {"toe", "Toes"}, {"spine", "Spine"},
      {"chest", "Chest"}, {"neck", "Neck"}, {"head", "Head"}, {"collar", "Shoulder"}, {"upperarm", "UpperArm"},
      {"forearm", "LowerArm"}, {"hand", "Hand"}});
  const std::map<std::string, std::string> mocap = words({{"root", "Reference"}, {"pelvis", "Hips"},
      {"thigh", "UpLeg"}, {"shin", "Leg"}, {"foot", "Foot"}, {"toe", "ToeBase"}, {"spine", "Spine"},
      {"chest", "Spine1"}, {"neck", "Neck"}, {"head", "Head"}, {"collar", "Shoulder"}, {"upperarm", "Arm"},
      {"forearm", "ForeArm"}, {"hand", "Hand"}});
  const std::map<std::string, std::string> anatomy = words({{"root", "root"}, {"pelvis", "Pelvis"},
      {"thigh", "femur"}, {"shin", "tibia"}, {"foot", "ankle"}, {"toe", "toes"}, {"spine", "abdomen"},
      {"chest", "thorax"}, {"neck", "neck"}, {"head", "head"}, {"collar", "clavicle"}, {"upperarm", "humerus"},
      {"forearm", "radius"}, {"hand", "wrist"}});
  const std::vector<Style> styles = {
      {"…_l (Unreal)", unreal, [](const std::string& w, int s) { return s == 0 ? w : w + (s > 0 ? "_l" : "_r"); }},
      {"…_L (game studio)", game, [](const std::string& w, int s) { return s == 0 ? w : w + (s > 0 ? "_L" : "_R"); }},
      {"….L (Blender)", game, [](const std::string& w, int s) { return s == 0 ? w : w + (s > 0 ? ".L" : ".R"); }},
      {"Left… (Mixamo, CMU BVH)", mocap, [](const std::string& w, int s) { return s == 0 ? w : (s > 0 ? "Left" : "Right") + w; }},
      {"L… (glued capital)", mocap, [](const std::string& w, int s) { return s == 0 ? w : (s > 0 ? "L" : "R") + w; }},
      {"l… (glued, lower case, CMU ASF)", anatomy, [](const std::string& w, int s) { return s == 0 ? w : (s > 0 ? "l" : "r") + w; }},
      {"L_… (prefix)", game, [](const std::string& w, int s) { return s == 0 ? w : (s > 0 ? "L_" : "R_") + w; }},
      {"left_… (snake case)", anatomy, [](const std::string& w, int s) { return s == 0 ? w : (s > 0 ? "left_" : "right_") + w; }},
      {"Bip01 L … (3ds Max Biped)", game, [](const std::string& w, int s) { return "Bip01 " + std::string(s == 0 ? "" : s > 0 ? "L " : "R ") + w; }},
      {"mixamorig: namespace", mocap, [](const std::string& w, int s) { return "mixamorig:" + (s == 0 ? w : (s > 0 ? "Left" : "Right") + w); }},
      {"CC_Base_ prefix", game, [](const std::string& w, int s) { return "CC_Base_" + std::string(s == 0 ? "" : s > 0 ? "L_" : "R_") + w; }},
      {"DEF- prefix", game, [](const std::string& w, int s) { return "DEF-" + w + (s == 0 ? "" : s > 0 ? ".L" : ".R"); }},
  };
  for (const Style& style : styles) {
    auto n = [&](const std::string& segment, int side) { return style.side(style.segment.at(segment), side); };
    ExpectWholeBody(Humanoid(n), style.what,
                    {{"pelvis", n("pelvis", 0)}, {"left_hip", n("thigh", 1)}, {"right_knee", n("shin", -1)},
                     {"left_ankle", n("foot", 1)}, {"right_toe", n("toe", -1)}, {"chest", n("chest", 0)},
                     {"neck", n("neck", 0)}, {"head", n("head", 0)}, {"left_shoulder", n("upperarm", 1)},
                     {"right_elbow", n("forearm", -1)}, {"left_wrist", n("hand", 1)}});
  }
}

TEST(AutoMap, TheHierarchyDecides) {
  // SMPL's 24 joints: "hip" with a side is the hip joint; "left_ankle" and
  // "left_foot" on one chain, the ankle nearer the root; a collar before the
  // "shoulder"; the highest spine joint below the neck is the chest.
  const Rig smpl = MakeRig({{"pelvis", ""}, {"left_hip", "pelvis"}, {"right_hip", "pelvis"}, {"spine1", "pelvis"},
                            {"left_knee", "left_hip"}, {"right_knee", "right_hip"}, {"spine2", "spine1"},
                            {"left_ankle", "left_knee"}, {"right_ankle", "right_knee"}, {"spine3", "spine2"},
                            {"left_foot", "left_ankle"}, {"right_foot", "right_ankle"}, {"neck", "spine3"},
                            {"left_collar", "spine3"}, {"right_collar", "spine3"}, {"head", "neck"},
                            {"left_shoulder", "left_collar"}, {"right_shoulder", "right_collar"},
                            {"left_elbow", "left_shoulder"}, {"right_elbow", "right_shoulder"},
                            {"left_wrist", "left_elbow"}, {"right_wrist", "right_elbow"}});
  ExpectWholeBody(smpl, "SMPL", {{"pelvis", "pelvis"}, {"left_hip", "left_hip"}, {"left_ankle", "left_ankle"},
                                 {"left_toe", "left_foot"}, {"chest", "spine3"}, {"left_shoulder", "left_shoulder"}});
  // CMU's BVH: LHipJoint sits at the pelvis and is no hip; Neck before Neck1;
  // LeftShoulder is the collar, LeftArm the shoulder. The same points as the
  // built-in map.
  const Rig cmu = MakeRig({{"Hips", ""}, {"LHipJoint", "Hips"}, {"LeftUpLeg", "LHipJoint"}, {"LeftLeg", "LeftUpLeg"},
                           {"LeftFoot", "LeftLeg"}, {"LeftToeBase", "LeftFoot"}, {"RHipJoint", "Hips"},
                           {"RightUpLeg", "RHipJoint"}, {"RightLeg", "RightUpLeg"}, {"RightFoot", "RightLeg"},
                           {"RightToeBase", "RightFoot"}, {"LowerBack", "Hips"}, {"Spine", "LowerBack"},
                           {"Spine1", "Spine"}, {"Neck", "Spine1"}, {"Neck1", "Neck"}, {"Head", "Neck1"},
                           {"LeftShoulder", "Spine1"}, {"LeftArm", "LeftShoulder"}, {"LeftForeArm", "LeftArm"},
                           {"LeftHand", "LeftForeArm"}, {"LeftFingerBase", "LeftHand"}, {"LeftHandIndex1", "LeftFingerBase"},
                           {"RightShoulder", "Spine1"}, {"RightArm", "RightShoulder"}, {"RightForeArm", "RightArm"},
                           {"RightHand", "RightForeArm"}});
  ASSERT_OK_AND_ASSIGN(const SkeletonMap found, AutoSkeletonMap(cmu.names, cmu.parents));
  const SkeletonMap& built_in = BuiltInSkeletonMaps()[0];
  ASSERT_EQ(built_in.name, "cmu");
  EXPECT_EQ(Chosen(found), Chosen(built_in));
}

TEST(AutoMap, AFootWithoutAToeJointEndsInItsEndSite) {
  // CMU's Daz-rig BVH: lFoot has only an End Site, read as lFoot_end.
  ASSERT_OK_AND_ASSIGN(const Motion file, ReadMotionFile(std::string(DTFCN_TEST_CMU_DIR) + "/daz/13_11.bvh"));
  EXPECT_LT(file.FindJoint("lFoot_end"), 0);  // no joint of the rig
  const Motion daz = WithEndSitesAsJoints(file);
  ASSERT_GE(daz.FindJoint("lFoot_end"), 0);
  ASSERT_OK_AND_ASSIGN(const SkeletonMap map, AutoSkeletonMap(daz.joint_names, daz.parents));
  const auto chosen = Chosen(map);
  EXPECT_EQ(chosen.at("pelvis"), "hip");  // where the legs meet (through lButtock)
  EXPECT_EQ(chosen.at("left_hip"), "lThigh");
  EXPECT_EQ(chosen.at("left_toe"), "lFoot_end");
  EXPECT_EQ(chosen.at("right_toe"), "rFoot_end");
  EXPECT_EQ(chosen.at("left_shoulder"), "lShldr");
  // The pelvis placed from the hips and the chest, the rig's root where a frame has no chest.
  ASSERT_EQ(map.sources[0].size(), 2u);
  EXPECT_EQ(map.sources[0][0], (PointFormula{.kind = PointFormula::Kind::kPelvisFromHips,
                                             .names = {"lThigh", "rThigh", "chest"}}));
  EXPECT_EQ(FormatFormula(map.sources[0][0]), "pelvis_from(lThigh rThigh chest)");
  // Without the hierarchy, by the End Site's name.
  ASSERT_OK_AND_ASSIGN(const SkeletonMap by_name, AutoSkeletonMap(daz.joint_names, {}));
  EXPECT_EQ(Chosen(by_name).at("left_toe"), "lFoot_end");
  EXPECT_EQ(Chosen(by_name).at("pelvis"), "hip");
}

TEST(AutoMap, ChosenOnlyWhereNoBuiltInMapFitsAndWrittenAsAMapFile) {
  auto game = [](const std::string& w, int s) { return s == 0 ? w : w + (s > 0 ? "_L" : "_R"); };
  std::map<std::string, std::string> words = {{"root", "joint_Root"}, {"pelvis", "Hips"}, {"thigh", "UpperLeg"},
      {"shin", "LowerLeg"}, {"foot", "Foot"}, {"toe", "Toes"}, {"spine", "Spine"}, {"chest", "Chest"},
      {"neck", "Neck"}, {"head", "Head"}, {"collar", "Shoulder"}, {"upperarm", "UpperArm"}, {"forearm", "LowerArm"},
      {"hand", "Hand"}};
  const Rig bandai = Humanoid([&](const std::string& w, int s) { return game(words.at(w), s); });
  ASSERT_OK_AND_ASSIGN(const BodyMapper mapper, BodyMapper::Create(bandai.names, {}, nullptr, bandai.parents));
  EXPECT_EQ(mapper.map_name(), "auto");
  EXPECT_TRUE(mapper.absent_points().empty());
  // As a map file: it reads back, and maps the rig the same way.
  ASSERT_OK_AND_ASSIGN(const SkeletonMap again, ParseSkeletonMap(FormatSkeletonMap(mapper.map()), "written.map"));
  EXPECT_EQ(again.sources, mapper.map().sources);
  ASSERT_OK(BodyMapper::Create(bandai.names, {}, &again).status());
  // A rig a built-in map fits keeps that map's name.
  const Rig cmu = Humanoid([](const std::string& w, int s) {
    const std::map<std::string, std::string> m = {{"root", "Reference"}, {"pelvis", "Hips"}, {"thigh", "UpLeg"},
        {"shin", "Leg"}, {"foot", "Foot"}, {"toe", "ToeBase"}, {"spine", "Spine"}, {"chest", "Spine1"},
        {"neck", "Neck"}, {"head", "Head"}, {"collar", "Shoulder"}, {"upperarm", "Arm"}, {"forearm", "ForeArm"},
        {"hand", "Hand"}};
    return s == 0 ? m.at(w) : (s > 0 ? "Left" : "Right") + m.at(w);
  });
  ASSERT_OK_AND_ASSIGN(const BodyMapper cmu_mapper, BodyMapper::Create(cmu.names, {}, nullptr, cmu.parents));
  EXPECT_EQ(cmu_mapper.map_name(), "cmu");
  EXPECT_TRUE(ChoosesMapAutomatically("auto"));
  EXPECT_TRUE(ChoosesMapAutomatically(""));
  EXPECT_FALSE(ChoosesMapAutomatically("cmu"));
}

TEST(AutoMap, AHierarchyWithACycleIsRefusedAndNeverFollowed) {
  const std::vector<std::string> names = {"Hips", "LeftUpLeg", "LeftLeg"};
  const absl::Status s = CheckParents({2, 0, 1}, names);
  EXPECT_NE(s.message().find("joint 'Hips' is its own ancestor"), std::string::npos) << s;
  EXPECT_NE(CheckParents({-1, 7, 0}, names).message().find("the parent of joint 'LeftUpLeg' is 7"), std::string::npos);
  EXPECT_OK(CheckParents({-1, 0, 1}, names));
  // The automatic map reads such a rig by its names alone, and ends.
  EXPECT_EQ(AutoSkeletonMap(names, {2, 0, 1}).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(AutoMap, UpperBodyPointsMayBeAbsent) {
  const Rig legs = MakeRig({{"Hips", ""}, {"LeftUpLeg", "Hips"}, {"LeftLeg", "LeftUpLeg"}, {"LeftFoot", "LeftLeg"},
                            {"LeftToeBase", "LeftFoot"}, {"RightUpLeg", "Hips"}, {"RightLeg", "RightUpLeg"},
                            {"RightFoot", "RightLeg"}, {"RightToeBase", "RightFoot"}});
  ASSERT_OK_AND_ASSIGN(const SkeletonMap map, AutoSkeletonMap(legs.names, legs.parents));
  EXPECT_EQ(Chosen(map).size(), static_cast<size_t>(kLowerBodyPoints));
}

TEST(AutoMap, RefusalsNameWhatIsMissingOrBothCandidates) {
  // No knees: the points are named, with the rig's joints nearest to them.
  const Rig no_knees = MakeRig({{"Hips", ""}, {"LeftUpLeg", "Hips"}, {"LeftKneeTwist", "LeftUpLeg"},
                                {"LeftFoot", "LeftKneeTwist"}, {"LeftToeBase", "LeftFoot"}, {"RightUpLeg", "Hips"},
                                {"RightKneeTwist", "RightUpLeg"}, {"RightFoot", "RightKneeTwist"},
                                {"RightToeBase", "RightFoot"}});
  int found = -1;
  absl::Status lacking = AutoSkeletonMap(no_knees.names, no_knees.parents, &found).status();
  EXPECT_EQ(lacking.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(found, kLowerBodyPoints - 2);
  EXPECT_NE(lacking.message().find("finds no left_knee"), std::string::npos) << lacking;
  EXPECT_NE(lacking.message().find("right_knee"), std::string::npos) << lacking;
  EXPECT_NE(lacking.message().find("closest: LeftKneeTwist"), std::string::npos) << lacking;
  // Through BodyMapper, the automatic map's reasons are the ones given (it came closest).
  absl::Status refused = BodyMapper::Create(no_knees.names, {}, nullptr, no_knees.parents).status();
  EXPECT_NE(refused.message().find("finds no left_knee"), std::string::npos) << refused;

  // Two left feet below the knee, on different chains: both named.
  const Rig two_feet = MakeRig({{"Hips", ""}, {"UpperLeg_L", "Hips"}, {"LowerLeg_L", "UpperLeg_L"},
                                {"Foot_L", "LowerLeg_L"}, {"Toes_L", "Foot_L"}, {"L_Foot", "LowerLeg_L"},
                                {"UpperLeg_R", "Hips"}, {"LowerLeg_R", "UpperLeg_R"}, {"Foot_R", "LowerLeg_R"},
                                {"Toes_R", "Foot_R"}});
  absl::Status ambiguous = AutoSkeletonMap(two_feet.names, two_feet.parents).status();
  EXPECT_NE(ambiguous.message().find("left_ankle could be 'Foot_L' or 'L_Foot'"), std::string::npos) << ambiguous;
  ambiguous = BodyMapper::Create(two_feet.names, {}, nullptr, two_feet.parents).status();
  EXPECT_NE(ambiguous.message().find("could be 'Foot_L' or 'L_Foot'"), std::string::npos) << ambiguous;
  // One of them elsewhere: the one below the knee.
  Rig elsewhere = two_feet;
  elsewhere.parents[5] = 0;
  ASSERT_OK_AND_ASSIGN(const SkeletonMap below, AutoSkeletonMap(elsewhere.names, elsewhere.parents));
  EXPECT_EQ(Chosen(below).at("left_ankle"), "Foot_L");
  // Without a hierarchy, the same: nothing tells them apart.
  ambiguous = AutoSkeletonMap(two_feet.names, {}).status();
  EXPECT_NE(ambiguous.message().find("no hierarchy to tell them apart"), std::string::npos) << ambiguous;
}

}  // namespace
}  // namespace dtfcn

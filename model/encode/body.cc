#include "model/encode/body.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "model/encode/auto_map.h"
#include "model/encode/encode.h"
#include "model/util/edit_distance.h"
#include "model/util/status_macros.h"

namespace dtfcn {
namespace {

// Built-in maps, in the file format (parsed once, so the parser checks them).
// Marker maps average the markers either side of a joint: knee = lateral and
// medial femoral epicondyles, ankle = the malleoli, wrist = the styloids.
constexpr const char* kBuiltInMaps[] = {
    R"(name cmu
# CMU motion-capture database BVH skeleton (and dtfcn synth's default rig)
up y
pelvis = Hips
left_hip = LeftUpLeg
right_hip = RightUpLeg
left_knee = LeftLeg
right_knee = RightLeg
left_ankle = LeftFoot
right_ankle = RightFoot
left_toe = LeftToeBase
right_toe = RightToeBase
chest = Spine1
neck = Neck
head = Head
left_shoulder = LeftArm
right_shoulder = RightArm
left_elbow = LeftForeArm
right_elbow = RightForeArm
left_wrist = LeftHand
right_wrist = RightHand
)",
    R"(name cmu-asf
# CMU motion-capture database in its own ASF/AMC format (bones where they start: lfemur is the hip)
up y
pelvis = root
left_hip = lfemur
right_hip = rfemur
left_knee = ltibia
right_knee = rtibia
left_ankle = lfoot
right_ankle = rfoot
left_toe = ltoes
right_toe = rtoes
chest = thorax
neck = lowerneck
head = head
left_shoulder = lhumerus
right_shoulder = rhumerus
left_elbow = lradius
right_elbow = rradius
left_wrist = lwrist
right_wrist = rwrist
)",
    R"(name boxing
# BVH rig with Ab/Chest/LeftHip/LeftKnee/LeftToes joints (Debian's Boxing_Toes.bvh)
up y
pelvis = Hips
left_hip = LeftHip
right_hip = RightHip
left_knee = LeftKnee
right_knee = RightKnee
left_ankle = LeftAnkle
right_ankle = RightAnkle
left_toe = LeftToes
right_toe = RightToes
chest = Chest
neck = Neck
head = Head
left_shoulder = LeftShoulder
right_shoulder = RightShoulder
left_elbow = LeftElbow
right_elbow = RightElbow
left_wrist = LeftWrist
right_wrist = RightWrist
)",
    R"(name qualisys
# ISB-style anatomical marker set of Qualisys Track Manager (Qualisys.c3d)
up z
pelvis = L_IAS R_IAS L_IPS R_IPS
left_hip = L_FTC
right_hip = R_FTC
left_knee = L_FLE L_FME
right_knee = R_FLE R_FME
left_ankle = L_FAL L_TAM
right_ankle = R_FAL R_TAM
left_toe = L_FM1 L_FM5
right_toe = R_FM1 R_FM5
chest = SXS TV8
neck = SNJ CV7
head = L_HDF L_HDB R_HDB R_HDF
left_shoulder = L_SAJ
right_shoulder = R_SAJ
left_elbow = L_HLE L_HME
right_elbow = R_HLE R_HME
left_wrist = L_UHE L_RSP
right_wrist = R_UHE R_RSP
)",
    R"(name plug-in-gait
# Vicon Plug-in Gait marker sets, full body or lower body (hip joint centres from the iliac spines: the set has no trochanter marker)
# A sacrum marker may stand for the two posterior ones; where a marker drops
# out, the joint centres Plug-in Gait itself computed (LKJC, LFEO = knee; LAJC,
# LTIO = ankle) take its place. A hip has no such stand-in: the mean of a
# side's iliac spines sits a tenth of a leg above the joint, and a frame
# switching to it would jump, so a frame without the pelvis markers is
# bridged instead.
up z
pelvis = LASI RASI LPSI RPSI | LASI RASI SACR | PELO
left_hip = hip_centre(LASI RASI LPSI RPSI) | hip_centre(LASI RASI SACR)
right_hip = hip_centre(LASI RASI LPSI RPSI) | hip_centre(LASI RASI SACR)
left_knee = LKNE | LKJC | LFEO
right_knee = RKNE | RKJC | RFEO
left_ankle = LANK | LAJC | LTIO
right_ankle = RANK | RAJC | RTIO
left_toe = LTOE
right_toe = RTOE
chest = STRN T10 | CLAV T10 | STRN | T10
neck = CLAV C7 | C7
head = LFHD RFHD LBHD RBHD | LFHD RFHD LBHD | LFHD RFHD RBHD | LFHD LBHD RBHD | RFHD LBHD RBHD
left_shoulder = LSHO
right_shoulder = RSHO
left_elbow = LELB
right_elbow = RELB
left_wrist = LWRA LWRB | LWRA | LWRB
right_wrist = RWRA RWRB | RWRA | RWRB
)",
    R"(name mixamo
# Adobe Mixamo rigs (joint names carry a mixamorig: prefix)
up y
pelvis = mixamorig:Hips
left_hip = mixamorig:LeftUpLeg
right_hip = mixamorig:RightUpLeg
left_knee = mixamorig:LeftLeg
right_knee = mixamorig:RightLeg
left_ankle = mixamorig:LeftFoot
right_ankle = mixamorig:RightFoot
left_toe = mixamorig:LeftToeBase
right_toe = mixamorig:RightToeBase
chest = mixamorig:Spine2
neck = mixamorig:Neck
head = mixamorig:Head
left_shoulder = mixamorig:LeftArm
right_shoulder = mixamorig:RightArm
left_elbow = mixamorig:LeftForeArm
right_elbow = mixamorig:RightForeArm
left_wrist = mixamorig:LeftHand
right_wrist = mixamorig:RightHand
)",
    R"(name biped
# Autodesk 3ds Max Biped (Bip01 L Thigh, ...)
pelvis = "Bip01 Pelvis"
left_hip = "Bip01 L Thigh"
right_hip = "Bip01 R Thigh"
left_knee = "Bip01 L Calf"
right_knee = "Bip01 R Calf"
left_ankle = "Bip01 L Foot"
right_ankle = "Bip01 R Foot"
left_toe = "Bip01 L Toe0"
right_toe = "Bip01 R Toe0"
chest = "Bip01 Spine2"
neck = "Bip01 Neck"
head = "Bip01 Head"
left_shoulder = "Bip01 L UpperArm"
right_shoulder = "Bip01 R UpperArm"
left_elbow = "Bip01 L Forearm"
right_elbow = "Bip01 R Forearm"
left_wrist = "Bip01 L Hand"
right_wrist = "Bip01 R Hand"
)",
};

// Names after '=': separated by blanks; a name with blanks in it is quoted
// ("Bip01 L Thigh"). Empty on an unterminated quote.
std::optional<std::vector<std::string>> SplitSources(absl::string_view rhs) {
  std::vector<std::string> out;
  size_t i = 0;
  while (i < rhs.size()) {
    if (rhs[i] == ' ' || rhs[i] == '\t') {
      ++i;
    } else if (rhs[i] == '"') {
      const size_t close = rhs.find('"', i + 1);
      if (close == absl::string_view::npos) return std::nullopt;
      out.emplace_back(rhs.substr(i + 1, close - i - 1));
      i = close + 1;
    } else {
      size_t j = i;
      while (j < rhs.size() && rhs[j] != ' ' && rhs[j] != '\t') ++j;
      out.emplace_back(rhs.substr(i, j - i));
      i = j;
    }
  }
  return out;
}

// The formulas after '=', split at each '|' outside quotes.
std::vector<absl::string_view> SplitFormulas(absl::string_view rhs) {
  std::vector<absl::string_view> out;
  bool quoted = false;
  size_t start = 0;
  for (size_t i = 0; i < rhs.size(); ++i) {
    if (rhs[i] == '"') quoted = !quoted;
    if (rhs[i] == '|' && !quoted) {
      out.push_back(rhs.substr(start, i - start));
      start = i + 1;
    }
  }
  out.push_back(rhs.substr(start));
  return out;
}

// Lower case, without a "Subject:" prefix.
std::string MatchKey(absl::string_view name) {
  if (size_t colon = name.rfind(':'); colon != absl::string_view::npos) name.remove_prefix(colon + 1);
  return absl::AsciiStrToLower(absl::StripAsciiWhitespace(name));
}

// How many of the map's names the rig has exactly (ignoring case only).
int ExactMatches(const SkeletonMap& map, const std::vector<std::string>& joint_names) {
  int n = 0;
  for (const auto& formulas : map.sources) {
    for (const PointFormula& formula : formulas) {
      for (const std::string& name : formula.names) {
        n += std::any_of(joint_names.begin(), joint_names.end(),
                         [&](const std::string& j) { return absl::EqualsIgnoreCase(j, name); });
      }
    }
  }
  return n;
}

int CanonicalIndex(absl::string_view point) {
  const auto& points = CanonicalPoints();
  auto it = std::find(points.begin(), points.end(), point);
  return it == points.end() ? -1 : static_cast<int>(it - points.begin());
}

constexpr const char* kAxisNames[] = {"-z", "-y", "-x", "auto", "x", "y", "z"};

// Indices in CanonicalPoints().
enum : int { kPelvis = 0, kLeftHip = 1, kRightHip = 2, kLeftKnee = 3, kRightKnee = 4, kLeftAnkle = 5, kRightAnkle = 6, kHead = 11 };

// Where the CMU skeleton (the synthetic takes' rig) has its pelvis: 0.12 leg
// above the hips' midpoint, its chest 0.38 above it (CMU 01_01, measured).
constexpr double kPelvisAlongTrunk = 1.0 / 3.0;

constexpr absl::string_view kHipCentre = "hip_centre";
constexpr absl::string_view kPelvisFrom = "pelvis_from";

// The function a formula's text starts with ("hip_centre(" or "pelvis_from(",
// spaces allowed before the parenthesis; a marker may be called hip_centre_L), or "".
absl::string_view FunctionOf(absl::string_view text) {
  for (absl::string_view f : {kHipCentre, kPelvisFrom}) {
    if (absl::StartsWith(text, f) && absl::StartsWith(absl::StripLeadingAsciiWhitespace(text.substr(f.size())), "(")) {
      return f;
    }
  }
  return "";
}

// One formula of a map line: names to average, hip_centre(NAMES) or pelvis_from(NAMES).
absl::StatusOr<PointFormula> ParseFormula(absl::string_view part, int point) {
  const std::string& name = CanonicalPoints()[point];
  PointFormula formula;
  absl::string_view names = absl::StripAsciiWhitespace(part);
  if (const absl::string_view function = FunctionOf(names); !function.empty()) {
    names = absl::StripLeadingAsciiWhitespace(names.substr(function.size()));
    names.remove_prefix(1);
    const bool hip = function == kHipCentre;
    if (!absl::ConsumeSuffix(&names, ")")) {
      return absl::InvalidArgumentError(absl::StrCat(
          "'", name, "': write ", hip ? "hip_centre(LEFT_ASIS RIGHT_ASIS POSTERIOR...)" : "pelvis_from(LEFT_HIP RIGHT_HIP CHEST)",
          ", in parentheses"));
    }
    if (hip && point != kLeftHip && point != kRightHip) {
      return absl::InvalidArgumentError(
          absl::StrCat("'", name, "': hip_centre(...) estimates a hip joint, so it gives left_hip or right_hip only"));
    }
    if (!hip && point != kPelvis) {
      return absl::InvalidArgumentError(absl::StrCat("'", name, "': pelvis_from(...) gives the pelvis only"));
    }
    formula.kind = hip ? PointFormula::Kind::kHipCentre : PointFormula::Kind::kPelvisFromHips;
  }
  std::optional<std::vector<std::string>> split = SplitSources(names);
  if (!split) return absl::InvalidArgumentError(absl::StrCat("'", name, "': a quoted name has no closing '\"'"));
  formula.names = *std::move(split);
  if (formula.kind == PointFormula::Kind::kHipCentre && (formula.names.size() < 3 || formula.names.size() > 4)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "'", name, "': hip_centre(...) takes the left and right anterior iliac spines, then one or two posterior "
        "pelvis markers (3 or 4 names), not ", formula.names.size()));
  }
  if (formula.kind == PointFormula::Kind::kPelvisFromHips && formula.names.size() != 3) {
    return absl::InvalidArgumentError(absl::StrCat("'", name, "': pelvis_from(...) takes the left hip, the right hip and "
                                                   "the chest (3 names), not ", formula.names.size()));
  }
  return formula;
}

// The hip joint centre of `side` (+1 left, -1 right) from the anterior
// iliac spines and the mean of the posterior markers (PointFormula::kHipCentre).
// The regression's millimetre constants are taken as fractions of a 230 mm
// pelvis width, which keeps the formula free of the rig's units. NaN for a
// pelvis without width or depth.
void HipJointCentre(const double lasi[3], const double rasi[3], const double posterior[3], double side,
                    float out[3]) {
  double mid[3], lateral[3], forward[3];
  for (int a = 0; a < 3; ++a) {
    mid[a] = 0.5 * (lasi[a] + rasi[a]);
    lateral[a] = lasi[a] - rasi[a];
    forward[a] = mid[a] - posterior[a];
  }
  auto dot = [](const double* u, const double* v) { return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]; };
  const double width = std::sqrt(dot(lateral, lateral));
  if (!(width > 0)) {
    out[0] = out[1] = out[2] = std::numeric_limits<float>::quiet_NaN();
    return;
  }
  for (double& v : lateral) v /= width;
  const double along = dot(forward, lateral);
  for (int a = 0; a < 3; ++a) forward[a] -= along * lateral[a];
  const double depth = std::sqrt(dot(forward, forward));
  if (!(depth > 0)) {
    out[0] = out[1] = out[2] = std::numeric_limits<float>::quiet_NaN();
    return;
  }
  for (double& v : forward) v /= depth;
  // forward x left = up.
  const double up[3] = {forward[1] * lateral[2] - forward[2] * lateral[1],
                        forward[2] * lateral[0] - forward[0] * lateral[2],
                        forward[0] * lateral[1] - forward[1] * lateral[0]};
  constexpr double kMillimetre = 1 / 230.0;  // of the pelvis width
  const double ahead = -0.24 * depth - 9.9 * kMillimetre * width;
  const double aside = side * (0.33 + 7.3 * kMillimetre) * width;
  const double above = -(0.30 + 10.9 * kMillimetre) * width;
  for (int a = 0; a < 3; ++a) {
    out[a] = static_cast<float>(mid[a] + ahead * forward[a] + aside * lateral[a] + above * up[a]);
  }
}

}  // namespace

const std::vector<std::string>& CanonicalPoints() {
  static const auto* points = new std::vector<std::string>{
      "pelvis",     "left_hip",   "right_hip", "left_knee",     "right_knee",     "left_ankle",
      "right_ankle", "left_toe",  "right_toe", "chest",         "neck",           "head",
      "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist"};
  return *points;
}

absl::StatusOr<SkeletonMap> ParseSkeletonMap(absl::string_view text, absl::string_view source) {
  SkeletonMap map;
  map.name = std::string(source);
  map.sources.resize(CanonicalPoints().size());
  std::vector<int> defined_on(CanonicalPoints().size(), 0);
  int line_number = 0;
  auto error = [&](const std::string& what) {
    return absl::InvalidArgumentError(absl::StrCat(source, ":", line_number, ": ", what));
  };
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    const bool comment = absl::StartsWith(absl::StripLeadingAsciiWhitespace(line), "#");
    if (comment) {
      if (map.description.empty() && line_number <= 2) {
        map.description = std::string(absl::StripAsciiWhitespace(absl::StripLeadingAsciiWhitespace(line).substr(1)));
      }
      continue;
    }
    if (size_t hash = line.find('#'); hash != absl::string_view::npos) line = line.substr(0, hash);
    line = absl::StripAsciiWhitespace(line);
    if (line.empty()) continue;
    if (size_t eq = line.find('='); eq != absl::string_view::npos) {
      const std::string point(absl::StripAsciiWhitespace(line.substr(0, eq)));
      const int index = CanonicalIndex(point);
      if (index < 0) {
        return error(absl::StrCat("'", point, "' is not a canonical point (", absl::StrJoin(CanonicalPoints(), ", "),
                                  ")"));
      }
      if (defined_on[index] != 0) {
        return error(absl::StrCat("'", point, "' is already given on line ", defined_on[index]));
      }
      int formula = 0;
      const std::vector<absl::string_view> formulas = SplitFormulas(line.substr(eq + 1));
      for (absl::string_view part : formulas) {
        ++formula;
        absl::StatusOr<PointFormula> parsed = ParseFormula(part, index);
        if (!parsed.ok()) return error(std::string(parsed.status().message()));
        if (parsed->names.empty()) {
          return error(formula == 1 && !absl::StrContains(line, '|')
                           ? absl::StrCat("'", point, "' has no joint or marker names after '='")
                           : absl::StrCat("'", point, "': formula ", formula, " of ", formulas.size(),
                                          " has no names"));
        }
        map.sources[index].push_back(*std::move(parsed));
      }
      defined_on[index] = line_number;
      continue;
    }
    std::vector<absl::string_view> words = absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    if (words[0] == "name" && words.size() == 2) {
      map.name = std::string(words[1]);
    } else if (words[0] == "up" && words.size() == 2) {
      const auto* found = std::find(std::begin(kAxisNames), std::end(kAxisNames), absl::AsciiStrToLower(words[1]));
      if (found == std::end(kAxisNames)) return error(absl::StrCat("up must be x, y, z, -x, -y, -z or auto, not '", words[1], "'"));
      map.up = static_cast<int>(found - std::begin(kAxisNames)) - 3;
    } else {
      return error(absl::StrCat("expected 'POINT = NAME...', 'name NAME' or 'up AXIS', got '", line, "'"));
    }
  }
  std::vector<std::string> missing;
  for (int i = 0; i < kLowerBodyPoints; ++i) {
    if (map.sources[i].empty()) missing.push_back(CanonicalPoints()[i]);
  }
  if (!missing.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(source, ": the map does not give ", absl::StrJoin(missing, ", "),
                                                   " (every map gives the lower body: pelvis, hips, knees, "
                                                   "ankles, toes)"));
  }
  return map;
}

std::string FormatFormula(const PointFormula& formula) {
  const bool function = formula.kind != PointFormula::Kind::kMean;
  std::string out;
  if (function) absl::StrAppend(&out, formula.kind == PointFormula::Kind::kHipCentre ? kHipCentre : kPelvisFrom, "(");
  for (size_t n = 0; n < formula.names.size(); ++n) {
    const std::string& name = formula.names[n];
    // Quoted where a bare name would read otherwise: blanks, or a mean's
    // first name that starts like a function (hip_centre(...)).
    const bool quoted = absl::StrContains(name, ' ') || absl::StrContains(name, '\t') ||
                        (!function && n == 0 && !FunctionOf(name).empty());
    absl::StrAppend(&out, n == 0 ? "" : " ", quoted ? absl::StrCat("\"", name, "\"") : name);
  }
  if (function) out.push_back(')');
  return out;
}

std::string FormatSkeletonMap(const SkeletonMap& map) {
  std::string out = absl::StrCat("name ", map.name, "\n");
  if (!map.description.empty()) out = absl::StrCat("# ", map.description, "\n", out);
  if (map.up != 0) absl::StrAppend(&out, "up ", kAxisNames[map.up + 3], "\n");
  for (size_t i = 0; i < map.sources.size(); ++i) {
    if (map.sources[i].empty()) continue;
    absl::StrAppend(&out, CanonicalPoints()[i], " =");
    for (size_t f = 0; f < map.sources[i].size(); ++f) {
      absl::StrAppend(&out, f > 0 ? " | " : " ", FormatFormula(map.sources[i][f]));
    }
    out.push_back('\n');
  }
  return out;
}

const std::vector<SkeletonMap>& BuiltInSkeletonMaps() {
  static const auto* maps = [] {
    auto* out = new std::vector<SkeletonMap>;
    for (const char* text : kBuiltInMaps) {
      auto map = ParseSkeletonMap(text, "built-in map");
      if (!map.ok()) std::abort();  // a bug in the table above; the unit test parses every one
      out->push_back(*std::move(map));
    }
    SkeletonMap identity{.name = "canonical", .description = "the canonical points by their own names"};
    for (const std::string& p : CanonicalPoints()) identity.sources.push_back({PointFormula{.names = {p}}});
    out->push_back(std::move(identity));
    return out;
  }();
  return *maps;
}

bool ChoosesMapAutomatically(absl::string_view spec) {
  spec = absl::StripAsciiWhitespace(spec);
  return spec.empty() || absl::EqualsIgnoreCase(spec, kAutoMapName);
}

absl::StatusOr<SkeletonMap> SkeletonMapFromSpec(absl::string_view spec, absl::string_view source) {
  for (const SkeletonMap& map : BuiltInSkeletonMaps()) {
    if (absl::EqualsIgnoreCase(map.name, absl::StripAsciiWhitespace(spec))) return map;
  }
  if (!absl::StrContains(spec, '=')) {
    std::vector<std::string> names;
    for (const SkeletonMap& map : BuiltInSkeletonMaps()) names.push_back(map.name);
    return absl::InvalidArgumentError(absl::StrCat(source, ": '", spec, "' is no built-in skeleton map (",
                                                   absl::StrJoin(names, ", "), "), not '", kAutoMapName,
                                                   "' and no map text"));
  }
  return ParseSkeletonMap(spec, source);
}

absl::StatusOr<BodyMapper> BodyMapper::Create(const std::vector<std::string>& joint_names,
                                              const std::vector<std::string>& unusable, const SkeletonMap* map,
                                              const std::vector<int>& parents) {
  absl::flat_hash_map<std::string, int> index;
  for (size_t i = 0; i < joint_names.size(); ++i) index.try_emplace(MatchKey(joint_names[i]), static_cast<int>(i));
  // One map resolved against the rig: per point, the formulas whose names it all has.
  struct Resolved {
    std::vector<std::vector<Formula>> sources;
    std::vector<int> lacking;  // lower-body points no formula gives
    std::vector<int> absent;   // upper-body points no formula gives
    int given() const {
      int n = 0;
      for (const auto& f : sources) n += !f.empty();
      return n;
    }
  };
  auto resolve = [&](const SkeletonMap& m) {
    Resolved r;
    r.sources.resize(m.sources.size());
    for (size_t p = 0; p < m.sources.size(); ++p) {
      for (size_t f = 0; f < m.sources[p].size(); ++f) {
        const PointFormula& formula = m.sources[p][f];
        std::vector<int> inputs;
        for (const std::string& name : formula.names) {
          auto it = index.find(MatchKey(name));
          if (it == index.end()) break;
          inputs.push_back(it->second);
        }
        if (inputs.size() == formula.names.size()) {
          r.sources[p].push_back({formula.kind, std::move(inputs), static_cast<int>(f)});
        }
      }
      if (r.sources[p].empty()) (static_cast<int>(p) < kLowerBodyPoints ? r.lacking : r.absent).push_back(static_cast<int>(p));
    }
    return r;
  };
  const SkeletonMap* best = map;
  SkeletonMap automatic;
  Resolved chosen;
  int best_exact = -1;
  if (map != nullptr) {
    chosen = resolve(*map);
  } else {
    for (const SkeletonMap& candidate : BuiltInSkeletonMaps()) {
      Resolved r = resolve(candidate);
      const int exact = ExactMatches(candidate, joint_names);
      // Fewest lower-body points lacking, then most points given; on a tie,
      // most names matched with their prefix too (mixamo over cmu).
      const bool better = best == nullptr || r.lacking.size() < chosen.lacking.size() ||
                          (r.lacking.size() == chosen.lacking.size() &&
                           (r.given() > chosen.given() || (r.given() == chosen.given() && exact > best_exact)));
      if (better) {
        best_exact = exact;
        best = &candidate;
        chosen = std::move(r);
      }
    }
    // The map found from the rig itself, where it places more than the best
    // built-in map (so named rigs keep their map's name); not looked for when
    // a built-in map gives every point.
    if (chosen.given() < static_cast<int>(CanonicalPoints().size())) {
      int auto_found = 0;
      absl::StatusOr<SkeletonMap> found = AutoSkeletonMap(joint_names, parents, &auto_found);
      const int given = kLowerBodyPoints - static_cast<int>(chosen.lacking.size());
      if (found.ok()) {
        automatic = *std::move(found);
        Resolved r = resolve(automatic);
        if (r.lacking.size() < chosen.lacking.size() ||
            (r.lacking.size() == chosen.lacking.size() && r.given() > chosen.given())) {
          best = &automatic;
          chosen = std::move(r);
        }
      } else if (!chosen.lacking.empty() &&
                 (auto_found > given || (auto_found == given && given > 0 && !parents.empty()))) {
        // The rig's joints are nearer the automatic map than any built-in one
        // (or as near, and it is a skeleton): its reasons are the ones to read.
        return absl::InvalidArgumentError(absl::StrCat("no skeleton map fits the rig's ", joint_names.size(),
                                                       " joint names: ", found.status().message()));
      }
    }
  }
  if (!chosen.lacking.empty()) {
    std::vector<std::string> parts;
    for (int p : chosen.lacking) {
      std::vector<std::string> wanted, why, closest;
      for (const PointFormula& formula : best->sources[p]) {
        for (const std::string& name : formula.names) {
          if (index.contains(MatchKey(name))) continue;
          if (std::find(wanted.begin(), wanted.end(), name) != wanted.end()) continue;
          wanted.push_back(name);
          for (const std::string& u : unusable) {
            if (MatchKey(u.substr(0, u.find(": "))) == MatchKey(name)) why.push_back(u);
          }
          // The rig's name nearest to the one wanted.
          const std::string* nearest = nullptr;
          int distance = 1 << 30;
          for (const std::string& have : joint_names) {
            // A name containing the one wanted (L_FLE_1 for L_FLE) is nearest of all.
            const std::string want = MatchKey(name), key = MatchKey(have);
            const int d = absl::StrContains(key, want) ? 0 : 1 + EditDistance(want, key);
            if (d < distance) distance = d, nearest = &have;
          }
          if (nearest != nullptr && std::find(closest.begin(), closest.end(), *nearest) == closest.end()) {
            closest.push_back(*nearest);
          }
        }
      }
      std::string part = absl::StrCat(CanonicalPoints()[p], " (needs ", absl::StrJoin(wanted, ", "));
      if (!why.empty()) absl::StrAppend(&part, "; ", absl::StrJoin(why, "; "));
      else if (!closest.empty()) absl::StrAppend(&part, "; closest: ", absl::StrJoin(closest, ", "));
      parts.push_back(part + ")");
    }
    // Every point for a near miss; for a rig no map fits, the first few.
    constexpr size_t kShown = 4;
    const size_t given = kLowerBodyPoints - chosen.lacking.size();
    std::string detail = absl::StrJoin(parts.begin(), parts.begin() + std::min(parts.size(), kShown), ", ");
    if (parts.size() > kShown) absl::StrAppend(&detail, " and ", parts.size() - kShown, " more");
    if (map == nullptr && given < kLowerBodyPoints / 2) {
      return absl::InvalidArgumentError(absl::StrCat(
          "no built-in skeleton map fits the rig's ", joint_names.size(), " joint names (the best, '", best->name,
          "', gives ", given, " of the ", kLowerBodyPoints, " lower-body points; it lacks ", detail,
          "); pass a map of your own (skeleton_map, dtfcn --skeleton_map FILE)"));
    }
    return absl::InvalidArgumentError(
        absl::StrCat("the rig cannot give ", chosen.lacking.size(), " lower-body point(s) with skeleton map '",
                     best->name, "'", map == nullptr ? " (the built-in map that matches it best)" : "", ": ",
                     detail));
  }
  BodyMapper mapper;
  mapper.map_name_ = best->name;
  mapper.map_ = *best;
  mapper.up_ = best->up;
  mapper.sources_ = std::move(chosen.sources);
  mapper.absent_ = std::move(chosen.absent);
  return mapper;
}

bool BodyMapper::UsesInputsFrom(int first) const {
  for (const auto& formulas : sources_) {
    for (const Formula& f : formulas) {
      if (std::any_of(f.inputs.begin(), f.inputs.end(), [&](int i) { return i >= first; })) return true;
    }
  }
  return false;
}

const PointFormula* BodyMapper::FirstFormula(int p) const {
  return sources_[p].empty() ? nullptr : &map_.sources[p][sources_[p].front().in_map];
}

std::vector<std::string> BodyMapper::absent_point_names() const {
  std::vector<std::string> names;
  for (int p : absent_) names.push_back(CanonicalPoints()[p]);
  return names;
}

void BodyMapper::RigPoints(const float* in, const uint8_t* present, float* p) const {
  constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
  for (size_t i = 0; i < sources_.size(); ++i) {
    // The first formula whose inputs all have data in this frame.
    const Formula* formula = nullptr;
    for (const Formula& f : sources_[i]) {
      if (present == nullptr ||
          std::all_of(f.inputs.begin(), f.inputs.end(), [&](int j) { return present[j] != 0; })) {
        formula = &f;
        break;
      }
    }
    if (formula == nullptr) {
      p[i * 3] = p[i * 3 + 1] = p[i * 3 + 2] = kNan;
      continue;
    }
    // The mean of the inputs from `first` on.
    auto mean = [&](size_t first, double out[3]) {
      out[0] = out[1] = out[2] = 0;
      for (size_t k = first; k < formula->inputs.size(); ++k) {
        for (int a = 0; a < 3; ++a) out[a] += in[formula->inputs[k] * 3 + a];
      }
      for (int a = 0; a < 3; ++a) out[a] /= static_cast<double>(formula->inputs.size() - first);
    };
    if (formula->kind == PointFormula::Kind::kPelvisFromHips) {
      // A third of the way from the hips' midpoint to the chest.
      for (int a = 0; a < 3; ++a) {
        const double mid = 0.5 * (in[formula->inputs[0] * 3 + a] + in[formula->inputs[1] * 3 + a]);
        p[i * 3 + a] = static_cast<float>(mid + kPelvisAlongTrunk * (in[formula->inputs[2] * 3 + a] - mid));
      }
      continue;
    }
    if (formula->kind == PointFormula::Kind::kHipCentre) {
      double lasi[3], rasi[3], posterior[3];
      for (int a = 0; a < 3; ++a) {
        lasi[a] = in[formula->inputs[0] * 3 + a];
        rasi[a] = in[formula->inputs[1] * 3 + a];
      }
      mean(2, posterior);
      HipJointCentre(lasi, rasi, posterior, static_cast<int>(i) == kLeftHip ? 1.0 : -1.0, p + i * 3);
      continue;
    }
    double centre[3];
    mean(0, centre);
    for (int a = 0; a < 3; ++a) p[i * 3 + a] = static_cast<float>(centre[a]);
  }
}

void BodyMapper::MapFrame(const float* in, const uint8_t* present, float* out) const {
  constexpr int kPoints = kNumCanonicalPoints;
  float p[3 * kPoints];
  RigPoints(in, present, p);
  auto point = [&](int index) { return p + index * 3; };
  auto distance = [](const float* a, const float* b) {
    return std::sqrt(double(a[0] - b[0]) * (a[0] - b[0]) + double(a[1] - b[1]) * (a[1] - b[1]) +
                     double(a[2] - b[2]) * (a[2] - b[2]));
  };
  int up = up_;
  if (up == 0) {
    // The axis along which the head (the pelvis, without one) is furthest from the feet.
    const float* top = std::isnan(point(kHead)[0]) ? point(kPelvis) : point(kHead);
    int best = 1;
    double best_value = 0;
    for (int a = 0; a < 3; ++a) {
      const double v = top[a] - 0.5 * (point(kLeftAnkle)[a] + point(kRightAnkle)[a]);
      if (std::abs(v) > std::abs(best_value)) best = a, best_value = v;
    }
    up = (best + 1) * (best_value < 0 ? -1 : 1);
  }
  // A proper rotation taking the up axis to +Y (the remaining turn about it
  // does not matter: the features take the heading from the hips):
  // out[a] = sign[a] * p[axis[a]].
  const float s = up < 0 ? -1.0f : 1.0f;
  int axis[3];
  float sign[3];
  switch (std::abs(up)) {
    case 1: axis[0] = 1, axis[1] = 0, axis[2] = 2, sign[0] = -s, sign[1] = s, sign[2] = 1; break;  // (-y, x, z)
    case 2: axis[0] = 0, axis[1] = 1, axis[2] = 2, sign[0] = s, sign[1] = s, sign[2] = 1; break;   // (x, y, z)
    default: axis[0] = 0, axis[1] = 2, axis[2] = 1, sign[0] = 1, sign[1] = s, sign[2] = -s; break; // (x, z, -y)
  }
  // NaN when a hip, knee or ankle is missing: then so is every point.
  const double leg = 0.5 * (distance(point(kLeftHip), point(kLeftKnee)) + distance(point(kLeftKnee), point(kLeftAnkle)) +
                            distance(point(kRightHip), point(kRightKnee)) +
                            distance(point(kRightKnee), point(kRightAnkle)));
  const double scale = std::isnan(leg) ? leg : leg > 1e-9 ? 1.0 / leg : 1.0;
  for (int i = 0; i < kPoints; ++i) {
    for (int a = 0; a < 3; ++a) out[i * 3 + a] = static_cast<float>(sign[a] * p[i * 3 + axis[a]] * scale);
  }
}

namespace {

// Per frame, which of the take's joints have data (not inside a gap).
std::vector<uint8_t> PresentMask(const Motion& motion) {
  std::vector<uint8_t> present(static_cast<size_t>(motion.num_frames) * motion.num_joints(), 1);
  for (const MotionGap& g : motion.gaps) {
    for (int64_t t = g.start; t < g.start + g.frames; ++t) present[t * motion.num_joints() + g.joint] = 0;
  }
  return present;
}

// Bridges point `p`'s runs of NaN in a [T, P, 3] take (linear between the
// frames around a run, held at the ends; the pelvis where the point never has
// data) and lists each run in `gaps`.
void BridgeGaps(int64_t frames, int P, int p, std::vector<float>* positions, std::vector<MotionGap>* gaps) {
  auto at = [&](int64_t t, int j) { return positions->data() + (t * P + j) * 3; };
  int64_t previous = -1;  // last frame with data
  for (int64_t t = 0; t <= frames; ++t) {
    if (t < frames && std::isnan(at(t, p)[0])) continue;
    if (t - previous > 1) {
      gaps->push_back({p, previous + 1, t - previous - 1});
      for (int64_t g = previous + 1; g < t; ++g) {
        for (int a = 0; a < 3; ++a) {
          float v;
          if (previous < 0 && t >= frames) v = at(g, 0)[a];  // never any data: the pelvis (itself bridged first)
          else if (previous < 0) v = at(t, p)[a];
          else if (t >= frames) v = at(previous, p)[a];
          else {
            const double w = double(g - previous) / double(t - previous);
            v = static_cast<float>((1 - w) * at(previous, p)[a] + w * at(t, p)[a]);
          }
          at(g, p)[a] = std::isnan(v) ? 0.0f : v;
        }
      }
    }
    previous = t;
  }
}

}  // namespace

absl::StatusOr<Motion> MapToCanonicalBody(const Motion& motion, const SkeletonMap* map, std::string* map_used) {
  // The End Sites are inputs after the joints (a foot without a toe joint ends in one).
  const int J = motion.num_joints();
  const Motion::EndSites& ends = motion.end_sites;
  const int E = motion.num_end_sites();
  std::vector<std::string> names = motion.joint_names;
  std::vector<int> parents = motion.parents;
  names.insert(names.end(), ends.names.begin(), ends.names.begin() + E);
  if (parents.size() == static_cast<size_t>(J)) parents.insert(parents.end(), ends.parents.begin(), ends.parents.begin() + E);
  ASSIGN_OR_RETURN(BodyMapper mapper, BodyMapper::Create(names, motion.unusable_joints, map, parents));
  Motion out;
  out.joint_names = CanonicalPoints();
  out.frame_rate = motion.frame_rate;
  out.num_frames = motion.num_frames;
  const int P = static_cast<int>(CanonicalPoints().size());
  out.positions.resize(motion.num_frames * P * 3);
  const std::vector<uint8_t> present = motion.gaps.empty() ? std::vector<uint8_t>() : PresentMask(motion);
  // A frame's joints and End Sites side by side, only where the map takes an End Site.
  const bool with_ends = E > 0 && mapper.UsesInputsFrom(J);
  std::vector<float> inputs(with_ends ? static_cast<size_t>(J + E) * 3 : 0);
  std::vector<uint8_t> inputs_present(with_ends && !present.empty() ? J + E : 0, 1);
  for (int64_t t = 0; t < motion.num_frames; ++t) {
    const float* in = motion.positions.data() + t * J * 3;
    const uint8_t* mask = present.empty() ? nullptr : present.data() + t * J;
    if (with_ends) {
      std::copy(in, in + J * 3, inputs.begin());
      std::copy(ends.positions.begin() + t * E * 3, ends.positions.begin() + (t + 1) * E * 3, inputs.begin() + J * 3);
      in = inputs.data();
      if (mask != nullptr) {
        std::copy(mask, mask + J, inputs_present.begin());
        mask = inputs_present.data();
      }
    }
    mapper.MapFrame(in, mask, out.positions.data() + t * P * 3);
  }
  for (int p = 0; p < P; ++p) BridgeGaps(out.num_frames, P, p, &out.positions, &out.gaps);
  if (map_used != nullptr) *map_used = mapper.map_name();
  return out;
}

absl::StatusOr<Motion> MapToModelBody(const Motion& motion, absl::string_view body,
                                      const std::vector<std::string>& model_joints, const SkeletonMap* map,
                                      std::string* map_used) {
  if (body != kCanonicalBody) return MapJoints(motion, model_joints);
  ASSIGN_OR_RETURN(Motion canonical, MapToCanonicalBody(motion, map, map_used));
  if (canonical.joint_names == model_joints) return canonical;  // the usual case: no reordering copy
  return MapJoints(canonical, model_joints);
}

absl::Status ResolveCanonicalGaps(Motion* canonical, bool upper_body_optional, std::vector<char>* no_data) {
  no_data->clear();
  const auto& points = CanonicalPoints();
  std::vector<std::string> absent;
  for (const MotionGap& g : canonical->gaps) {
    const auto it = std::find(points.begin(), points.end(), canonical->joint_names[g.joint]);
    const bool lower = it - points.begin() < kLowerBodyPoints;
    if (lower) {
      no_data->resize(canonical->num_frames, 0);
      std::fill_n(no_data->begin() + g.start, g.frames, 1);
    } else if (upper_body_optional) {
      float* p = canonical->positions.data() + (g.start * canonical->num_joints() + g.joint) * 3;
      for (int64_t t = 0; t < g.frames; ++t, p += canonical->num_joints() * 3) {
        p[0] = p[1] = p[2] = std::numeric_limits<float>::quiet_NaN();
      }
    } else if (g.frames == canonical->num_frames) {
      absent.push_back(canonical->joint_names[g.joint]);
    }
  }
  if (!absent.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "the take gives no ", absl::StrJoin(absent, ", "),
        " (a marker set without an upper body), and this model was trained on whole bodies only; train it "
        "again with training.upper_body_dropout > 0 (the default of dtfcn-trainer train --body ", kCanonicalBody,
        ")"));
  }
  return absl::OkStatus();
}

absl::Status CheckBodyName(absl::string_view body) {
  if (body.empty() || body == kCanonicalBody) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat("body must be empty (the data's own joints) or \"", kCanonicalBody, "\", not \"", body, "\""));
}

}  // namespace dtfcn

#include "model/encode/body.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "model/encode/encode.h"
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
# Vicon Plug-in Gait full-body marker set (hip from the iliac spines: the set has no trochanter marker)
up z
pelvis = LASI RASI LPSI RPSI
left_hip = LASI LPSI
right_hip = RASI RPSI
left_knee = LKNE
right_knee = RKNE
left_ankle = LANK
right_ankle = RANK
left_toe = LTOE
right_toe = RTOE
chest = STRN T10
neck = CLAV C7
head = LFHD RFHD LBHD RBHD
left_shoulder = LSHO
right_shoulder = RSHO
left_elbow = LELB
right_elbow = RELB
left_wrist = LWRA LWRB
right_wrist = RWRA RWRB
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

// Lower case, without a "Subject:" prefix.
std::string MatchKey(absl::string_view name) {
  if (size_t colon = name.rfind(':'); colon != absl::string_view::npos) name.remove_prefix(colon + 1);
  return absl::AsciiStrToLower(absl::StripAsciiWhitespace(name));
}

int EditDistance(absl::string_view a, absl::string_view b) {
  std::vector<int> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = static_cast<int>(j);
  for (size_t i = 1; i <= a.size(); ++i) {
    int diagonal = row[0];
    row[0] = static_cast<int>(i);
    for (size_t j = 1; j <= b.size(); ++j) {
      const int up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

// How many of the map's names the rig has exactly (ignoring case only).
int ExactMatches(const SkeletonMap& map, const std::vector<std::string>& joint_names) {
  int n = 0;
  for (const auto& names : map.sources) {
    for (const std::string& name : names) {
      n += std::any_of(joint_names.begin(), joint_names.end(),
                       [&](const std::string& j) { return absl::EqualsIgnoreCase(j, name); });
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
enum : int { kLeftHip = 1, kRightHip = 2, kLeftKnee = 3, kRightKnee = 4, kLeftAnkle = 5, kRightAnkle = 6, kHead = 11 };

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
      std::optional<std::vector<std::string>> names = SplitSources(line.substr(eq + 1));
      if (!names) return error(absl::StrCat("'", point, "': a quoted name has no closing '\"'"));
      if (names->empty()) return error(absl::StrCat("'", point, "' has no joint or marker names after '='"));
      map.sources[index] = *std::move(names);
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
  for (size_t i = 0; i < map.sources.size(); ++i) {
    if (map.sources[i].empty()) missing.push_back(CanonicalPoints()[i]);
  }
  if (!missing.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(source, ": the map does not give ", absl::StrJoin(missing, ", ")));
  }
  return map;
}

std::string FormatSkeletonMap(const SkeletonMap& map) {
  std::string out = absl::StrCat("name ", map.name, "\n");
  if (!map.description.empty()) out = absl::StrCat("# ", map.description, "\n", out);
  if (map.up != 0) absl::StrAppend(&out, "up ", kAxisNames[map.up + 3], "\n");
  for (size_t i = 0; i < map.sources.size(); ++i) {
    absl::StrAppend(&out, CanonicalPoints()[i], " =");
    for (const std::string& name : map.sources[i]) {
      absl::StrAppend(&out, " ", absl::StrContains(name, ' ') || absl::StrContains(name, '\t') ? absl::StrCat("\"", name, "\"") : name);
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
    for (const std::string& p : CanonicalPoints()) identity.sources.push_back({p});
    out->push_back(std::move(identity));
    return out;
  }();
  return *maps;
}

absl::StatusOr<SkeletonMap> SkeletonMapFromSpec(absl::string_view spec, absl::string_view source) {
  for (const SkeletonMap& map : BuiltInSkeletonMaps()) {
    if (absl::EqualsIgnoreCase(map.name, absl::StripAsciiWhitespace(spec))) return map;
  }
  if (!absl::StrContains(spec, '=')) {
    std::vector<std::string> names;
    for (const SkeletonMap& map : BuiltInSkeletonMaps()) names.push_back(map.name);
    return absl::InvalidArgumentError(absl::StrCat(source, ": '", spec, "' is no built-in skeleton map (",
                                                   absl::StrJoin(names, ", "), ") and no map text"));
  }
  return ParseSkeletonMap(spec, source);
}

absl::StatusOr<BodyMapper> BodyMapper::Create(const std::vector<std::string>& joint_names,
                                              const std::vector<std::string>& unusable, const SkeletonMap* map) {
  absl::flat_hash_map<std::string, int> index;
  for (size_t i = 0; i < joint_names.size(); ++i) index.try_emplace(MatchKey(joint_names[i]), static_cast<int>(i));
  // Resolves `m`; returns the canonical points it cannot give.
  auto resolve = [&](const SkeletonMap& m, std::vector<std::vector<int>>* sources) {
    std::vector<int> lacking;
    sources->assign(m.sources.size(), {});
    for (size_t p = 0; p < m.sources.size(); ++p) {
      for (const std::string& name : m.sources[p]) {
        auto it = index.find(MatchKey(name));
        if (it == index.end()) {
          lacking.push_back(static_cast<int>(p));
          break;
        }
        (*sources)[p].push_back(it->second);
      }
    }
    return lacking;
  };
  const SkeletonMap* best = map;
  std::vector<int> best_lacking;
  int best_exact = -1;
  BodyMapper mapper;
  if (map != nullptr) {
    best_lacking = resolve(*map, &mapper.sources_);
  } else {
    for (const SkeletonMap& candidate : BuiltInSkeletonMaps()) {
      std::vector<std::vector<int>> sources;
      std::vector<int> lacking = resolve(candidate, &sources);
      const int exact = ExactMatches(candidate, joint_names);
      // Fewest points lacking; on a tie, most names matched with their prefix too (mixamo over cmu).
      if (best == nullptr || lacking.size() < best_lacking.size() ||
          (lacking.size() == best_lacking.size() && exact > best_exact)) {
        best_exact = exact;
        best = &candidate;
        best_lacking = std::move(lacking);
        mapper.sources_ = std::move(sources);
      }
    }
  }
  if (!best_lacking.empty()) {
    std::vector<std::string> parts;
    for (int p : best_lacking) {
      std::vector<std::string> wanted, why, closest;
      for (const std::string& name : best->sources[p]) {
        if (index.contains(MatchKey(name))) continue;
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
        if (nearest != nullptr) closest.push_back(*nearest);
      }
      std::string part = absl::StrCat(CanonicalPoints()[p], " (needs ", absl::StrJoin(wanted, ", "));
      if (!why.empty()) absl::StrAppend(&part, "; ", absl::StrJoin(why, "; "));
      else if (!closest.empty()) absl::StrAppend(&part, "; closest: ", absl::StrJoin(closest, ", "));
      parts.push_back(part + ")");
    }
    // Every point for a near miss; for a rig no map fits, the first few.
    constexpr size_t kShown = 4;
    const size_t total = CanonicalPoints().size(), given = total - best_lacking.size();
    std::string detail = absl::StrJoin(parts.begin(), parts.begin() + std::min(parts.size(), kShown), ", ");
    if (parts.size() > kShown) absl::StrAppend(&detail, " and ", parts.size() - kShown, " more");
    if (map == nullptr && given < total / 2) {
      return absl::InvalidArgumentError(absl::StrCat(
          "no built-in skeleton map fits the rig's ", joint_names.size(), " joint names (the best, '", best->name,
          "', gives ", given, " of the ", total, " canonical points; it lacks ", detail,
          "); pass a map of your own (skeleton_map, dtfcn --skeleton_map FILE)"));
    }
    return absl::InvalidArgumentError(
        absl::StrCat("the rig cannot give ", best_lacking.size(), " canonical point(s) with skeleton map '",
                     best->name, "'", map == nullptr ? " (the built-in map that matches it best)" : "", ": ",
                     detail));
  }
  mapper.map_name_ = best->name;
  mapper.num_inputs_ = static_cast<int>(joint_names.size());
  mapper.up_ = best->up;
  return mapper;
}

void BodyMapper::MapFrame(const float* in, float* out) const {
  constexpr int kPoints = 18;
  float p[3 * kPoints];
  for (int i = 0; i < kPoints; ++i) {
    double sum[3] = {0, 0, 0};
    for (int j : sources_[i]) {
      for (int a = 0; a < 3; ++a) sum[a] += in[j * 3 + a];
    }
    for (int a = 0; a < 3; ++a) p[i * 3 + a] = static_cast<float>(sum[a] / sources_[i].size());
  }
  auto point = [&](int index) { return p + index * 3; };
  auto distance = [](const float* a, const float* b) {
    return std::sqrt(double(a[0] - b[0]) * (a[0] - b[0]) + double(a[1] - b[1]) * (a[1] - b[1]) +
                     double(a[2] - b[2]) * (a[2] - b[2]));
  };
  int up = up_;
  if (up == 0) {
    // The axis along which the head is furthest from the feet.
    const float* head = point(kHead);
    int best = 1;
    double best_value = 0;
    for (int a = 0; a < 3; ++a) {
      const double v = head[a] - 0.5 * (point(kLeftAnkle)[a] + point(kRightAnkle)[a]);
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
  const double leg = 0.5 * (distance(point(kLeftHip), point(kLeftKnee)) + distance(point(kLeftKnee), point(kLeftAnkle)) +
                            distance(point(kRightHip), point(kRightKnee)) +
                            distance(point(kRightKnee), point(kRightAnkle)));
  const double scale = leg > 1e-9 ? 1.0 / leg : 1.0;
  for (int i = 0; i < kPoints; ++i) {
    for (int a = 0; a < 3; ++a) out[i * 3 + a] = static_cast<float>(sign[a] * p[i * 3 + axis[a]] * scale);
  }
}

absl::StatusOr<Motion> MapToCanonicalBody(const Motion& motion, const SkeletonMap* map, std::string* map_used) {
  ASSIGN_OR_RETURN(BodyMapper mapper, BodyMapper::Create(motion.joint_names, motion.unusable_joints, map));
  Motion out;
  out.joint_names = CanonicalPoints();
  out.frame_rate = motion.frame_rate;
  out.num_frames = motion.num_frames;
  const int J = motion.num_joints();
  const int P = static_cast<int>(CanonicalPoints().size());
  out.positions.resize(motion.num_frames * P * 3);
  for (int64_t t = 0; t < motion.num_frames; ++t) {
    mapper.MapFrame(motion.positions.data() + t * J * 3, out.positions.data() + t * P * 3);
  }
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

absl::Status CheckBodyName(absl::string_view body) {
  if (body.empty() || body == kCanonicalBody) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat("body must be empty (the data's own joints) or \"", kCanonicalBody, "\", not \"", body, "\""));
}

}  // namespace dtfcn

#include "model/encode/auto_map.h"

#include <algorithm>
#include <array>
#include <cstdlib>
#include <cstring>
#include <cctype>
#include <optional>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "model/io/kinematics.h"
#include "model/util/edit_distance.h"
#include "model/util/status_macros.h"

namespace dtfcn {
namespace {

// What a joint's name says it is.
enum class Role { kNone, kPelvis, kHip, kKnee, kAnkle, kToe, kChest, kNeck, kHead, kShoulder, kElbow, kWrist };

bool Sided(Role r) {
  return r == Role::kHip || r == Role::kKnee || r == Role::kAnkle || r == Role::kToe || r == Role::kShoulder ||
         r == Role::kElbow || r == Role::kWrist;
}

// A segment's spellings; rank 0 is the most specific (a collar called
// "Shoulder" loses to an upper arm called "Arm").
struct Spelling {
  const char* key;
  Role role;
  int rank;
};
constexpr Spelling kSpellings[] = {
    {"pelvis", Role::kPelvis, 0}, {"hips", Role::kPelvis, 1}, {"root", Role::kPelvis, 3},
    {"upleg", Role::kHip, 0}, {"upperleg", Role::kHip, 0}, {"thigh", Role::kHip, 0}, {"femur", Role::kHip, 0},
    {"leg", Role::kKnee, 0}, {"lowerleg", Role::kKnee, 0}, {"shin", Role::kKnee, 0}, {"calf", Role::kKnee, 0},
    {"tibia", Role::kKnee, 0}, {"knee", Role::kKnee, 0}, {"shank", Role::kKnee, 0}, {"crus", Role::kKnee, 0},
    {"foot", Role::kAnkle, 0}, {"ankle", Role::kAnkle, 0},
    {"toebase", Role::kToe, 0}, {"toe", Role::kToe, 0}, {"toes", Role::kToe, 0}, {"ball", Role::kToe, 0},
    {"chest", Role::kChest, 0}, {"thorax", Role::kChest, 0}, {"upperchest", Role::kChest, 0},
    {"spine", Role::kChest, 1}, {"abdomen", Role::kChest, 2}, {"lowerback", Role::kChest, 2},
    {"upperback", Role::kChest, 2}, {"back", Role::kChest, 2}, {"torso", Role::kChest, 2},
    {"neck", Role::kNeck, 0}, {"lowerneck", Role::kNeck, 0}, {"upperneck", Role::kNeck, 1},
    {"head", Role::kHead, 0},
    {"arm", Role::kShoulder, 0}, {"upperarm", Role::kShoulder, 0}, {"shldr", Role::kShoulder, 0},
    {"humerus", Role::kShoulder, 0}, {"shoulder", Role::kShoulder, 1},
    {"forearm", Role::kElbow, 0}, {"lowerarm", Role::kElbow, 0}, {"radius", Role::kElbow, 0},
    {"ulna", Role::kElbow, 0}, {"elbow", Role::kElbow, 0},
    {"wrist", Role::kWrist, 0}, {"hand", Role::kWrist, 1},
};

// "hip" with a side is a hip joint (LeftHip); alone, the pelvis (Daz's hip).
constexpr int kHipAsPelvisRank = 2;
constexpr int kHipAsHipRank = 1;

const Spelling* FindSpelling(absl::string_view key) {
  for (const Spelling& s : kSpellings) {
    if (key == s.key) return &s;
  }
  return nullptr;
}

// A joint name taken apart.
struct NameParts {
  int side = 0;         // +1 left, -1 right, 0 none
  std::string key;      // the segment's words, lower case, without side and digits
  int number = -1;      // the last number in the name (Spine1: 1), -1 without
  Role role = Role::kNone;
  int rank = 0;
};

// Words at separators, case changes (lowerUpper, UPPERLower) and digits, in lower case.
std::vector<std::string> SplitWords(absl::string_view name) {
  std::vector<std::string> words;
  std::string word;
  auto flush = [&] {
    if (!word.empty()) words.push_back(absl::AsciiStrToLower(word));
    word.clear();
  };
  for (size_t i = 0; i < name.size(); ++i) {
    const unsigned char c = name[i];
    if (!std::isalnum(c)) {
      flush();
      continue;
    }
    if (!word.empty()) {
      const unsigned char prev = word.back();
      const bool next_lower = i + 1 < name.size() && std::islower(static_cast<unsigned char>(name[i + 1]));
      if ((std::isdigit(c) != 0) != (std::isdigit(prev) != 0) || (std::islower(prev) && std::isupper(c)) ||
          (std::isupper(prev) && std::isupper(c) && next_lower)) {
        flush();
      }
    }
    word.push_back(static_cast<char>(c));
  }
  flush();
  return words;
}

bool IsNumber(absl::string_view w) {
  return !w.empty() && std::all_of(w.begin(), w.end(), [](char c) { return absl::ascii_isdigit(static_cast<unsigned char>(c)); });
}

NameParts ParseName(absl::string_view name) {
  if (size_t cut = name.find_last_of(":|"); cut != absl::string_view::npos) name.remove_prefix(cut + 1);
  for (absl::string_view prefix : {"CC_Base_", "DEF-", "ORG-", "MCH-"}) {
    if (absl::StartsWithIgnoreCase(name, prefix)) name.remove_prefix(prefix.size());
  }
  std::vector<std::string> words = SplitWords(name);
  // A 3ds Max Biped's "Bip01" (or Bip001) prefix.
  if (words.size() >= 2 && words[0] == "bip" && IsNumber(words[1])) words.erase(words.begin(), words.begin() + 2);
  NameParts parts;
  std::vector<std::string> rest;
  for (const std::string& w : words) {
    if (parts.side == 0 && (w == "l" || w == "left")) parts.side = 1;
    else if (parts.side == 0 && (w == "r" || w == "right")) parts.side = -1;
    else if (IsNumber(w)) parts.number = std::atoi(w.substr(0, 6).c_str());
    else rest.push_back(w);
  }
  parts.key = absl::StrJoin(rest, "");
  // A side glued to the segment word: lfemur, leftfoot.
  if (parts.side == 0 && FindSpelling(parts.key) == nullptr) {
    for (const auto& [glued, side] : {std::pair{"left", 1}, {"right", -1}, {"l", 1}, {"r", -1}}) {
      if (absl::StartsWith(parts.key, glued) && FindSpelling(parts.key.substr(strlen(glued))) != nullptr) {
        parts.side = side;
        parts.key = parts.key.substr(strlen(glued));
        break;
      }
    }
  }
  if (parts.key == "hip") {
    parts.role = parts.side == 0 ? Role::kPelvis : Role::kHip;
    parts.rank = parts.side == 0 ? kHipAsPelvisRank : kHipAsHipRank;
  } else if (const Spelling* s = FindSpelling(parts.key); s != nullptr && Sided(s->role) == (parts.side != 0)) {
    parts.role = s->role;
    parts.rank = s->rank;
  }
  return parts;
}

class AutoMapper {
 public:
  AutoMapper(const std::vector<std::string>& names, const std::vector<int>& parents) : names_(names) {
    // A hierarchy with a cycle is no hierarchy (the callers refuse one; never loop here).
    if (parents.size() == names.size() && CheckParents(parents, names).ok()) parents_ = parents;
    for (const std::string& n : names) parts_.push_back(ParseName(n));
  }

  absl::StatusOr<SkeletonMap> Find(int* lower_body_found) {
    const int n_points = static_cast<int>(CanonicalPoints().size());
    chosen_.assign(n_points, -1);
    // The limbs first: the pelvis and chest come from where they meet.
    for (int side : {1, -1}) {
      const int s = side > 0 ? 0 : 1;  // offset of the right side's point
      RETURN_IF_ERROR(Pick(1 + s, Role::kHip, side, -1));
      RETURN_IF_ERROR(Pick(3 + s, Role::kKnee, side, chosen_[1 + s]));
      RETURN_IF_ERROR(Pick(5 + s, Role::kAnkle, side, chosen_[3 + s]));
      RETURN_IF_ERROR(Pick(7 + s, Role::kToe, side, chosen_[5 + s]));
      if (chosen_[7 + s] < 0) chosen_[7 + s] = FootEnd(chosen_[5 + s]);
      RETURN_IF_ERROR(Pick(12 + s, Role::kShoulder, side, -1));
      RETURN_IF_ERROR(Pick(14 + s, Role::kElbow, side, chosen_[12 + s]));
      RETURN_IF_ERROR(Pick(16 + s, Role::kWrist, side, chosen_[14 + s]));
    }
    const int meet = Meeting(chosen_[1], chosen_[2]);
    if (meet >= 0) chosen_[0] = meet;
    else RETURN_IF_ERROR(Pick(0, Role::kPelvis, 0, -1));
    RETURN_IF_ERROR(Pick(10, Role::kNeck, 0, chosen_[0]));
    RETURN_IF_ERROR(Pick(11, Role::kHead, 0, chosen_[10]));
    if (const int spine = SpineBelow(chosen_[10]); spine >= 0) chosen_[9] = spine;
    else RETURN_IF_ERROR(Pick(9, Role::kChest, 0, -1));

    std::vector<int> lacking;
    for (int p = 0; p < kLowerBodyPoints; ++p) {
      if (chosen_[p] < 0) lacking.push_back(p);
    }
    if (lower_body_found != nullptr) *lower_body_found = kLowerBodyPoints - static_cast<int>(lacking.size());
    if (!lacking.empty()) return Lacking(lacking);

    SkeletonMap map{.name = kAutoMapName, .description = "found from the rig's joint names and hierarchy"};
    map.sources.resize(n_points);
    // The pelvis from the hips and the chest, as the canonical body has it;
    // the rig's own root where there is no chest.
    if (chosen_[9] >= 0) {
      map.sources[0].push_back(PointFormula{.kind = PointFormula::Kind::kPelvisFromHips,
                                            .names = {names_[chosen_[1]], names_[chosen_[2]], names_[chosen_[9]]}});
    }
    for (int p = 0; p < n_points; ++p) {
      if (chosen_[p] >= 0) map.sources[p].push_back(PointFormula{.names = {names_[chosen_[p]]}});
    }
    return map;
  }

 private:
  bool HasHierarchy() const { return !parents_.empty(); }

  bool IsAncestor(int a, int b) const {  // a strictly above b
    for (int j = parents_[b]; j >= 0; j = parents_[j]) {
      if (j == a) return true;
    }
    return false;
  }

  // Point `point` from the joints of `role` and `side`: the best spelling;
  // several on one chain give the one nearest the root; with `below` >= 0,
  // only joints under it when there are any.
  absl::Status Pick(int point, Role role, int side, int below) {
    std::vector<int> candidates;
    int best = 1 << 30;
    for (size_t j = 0; j < parts_.size(); ++j) {
      if (parts_[j].role != role || parts_[j].side != side) continue;
      if (parts_[j].rank < best) best = parts_[j].rank, candidates.clear();
      if (parts_[j].rank == best) candidates.push_back(static_cast<int>(j));
    }
    if (candidates.empty()) return absl::OkStatus();
    if (HasHierarchy() && below >= 0) {
      std::vector<int> under;
      for (int c : candidates) {
        if (IsAncestor(below, c)) under.push_back(c);
      }
      if (!under.empty()) candidates = std::move(under);
    }
    int pick = candidates[0];
    for (size_t i = 1; i < candidates.size(); ++i) {
      const int c = candidates[i];
      if (HasHierarchy()) {
        if (IsAncestor(c, pick)) pick = c;
        else if (!IsAncestor(pick, c)) return Ambiguous(point, pick, c, "they lie on different chains");
      } else if (parts_[c].number < parts_[pick].number) {
        pick = c;
      } else if (parts_[c].number == parts_[pick].number) {
        return Ambiguous(point, pick, c, "the rig has no hierarchy to tell them apart");
      }
    }
    chosen_[point] = pick;
    return absl::OkStatus();
  }

  // A foot without a toe joint: its only child (a BVH End Site), or by name
  // "<foot>_end" without a hierarchy.
  int FootEnd(int ankle) const {
    if (ankle < 0) return -1;
    if (!HasHierarchy()) {
      for (size_t j = 0; j < names_.size(); ++j) {
        if (absl::EqualsIgnoreCase(names_[j], absl::StrCat(names_[ankle], kEndSiteSuffix))) return static_cast<int>(j);
      }
      return -1;
    }
    int child = -1;
    for (size_t j = 0; j < parents_.size(); ++j) {
      if (parents_[j] != ankle) continue;
      if (child >= 0) return -1;
      child = static_cast<int>(j);
    }
    return child;
  }

  // Where the two hips' chains meet (the pelvis), or -1.
  int Meeting(int left, int right) const {
    if (!HasHierarchy() || left < 0 || right < 0) return -1;
    for (int a = parents_[left]; a >= 0; a = parents_[a]) {
      if (a == right) return -1;
      if (IsAncestor(a, right)) return a;
    }
    return -1;
  }

  // The highest spine joint below the neck, or -1.
  int SpineBelow(int neck) const {
    if (!HasHierarchy() || neck < 0) return -1;
    for (int a = parents_[neck]; a >= 0 && a != chosen_[0]; a = parents_[a]) {
      if (parts_[a].role == Role::kChest) return a;
    }
    return -1;
  }

  absl::Status Ambiguous(int point, int a, int b, absl::string_view why) const {
    return absl::InvalidArgumentError(absl::StrCat(
        "the rig's ", CanonicalPoints()[point], " could be '", names_[a], "' or '", names_[b], "' (", why,
        "); pass a skeleton map that names one (skeleton_map, dtfcn --skeleton_map FILE)"));
  }

  absl::Status Lacking(const std::vector<int>& lacking) const {
    std::vector<std::string> parts;
    for (int p : lacking) {
      const Role role = p == 0 ? Role::kPelvis : std::array{Role::kHip, Role::kKnee, Role::kAnkle, Role::kToe}[(p - 1) / 2];
      const int side = p == 0 ? 0 : (p % 2 == 1 ? 1 : -1);
      std::vector<std::string> spellings;
      for (const Spelling& s : kSpellings) {
        if (s.role == role) spellings.push_back(s.key);
      }
      // The rig's names nearest to a spelling of the point: on its side, not
      // taken by another point; one that contains a spelling is nearest of all.
      std::vector<std::pair<int, int>> near;  // distance, joint
      for (size_t j = 0; j < parts_.size(); ++j) {
        if (parts_[j].side != side || parts_[j].key.empty()) continue;
        if (std::find(chosen_.begin(), chosen_.end(), static_cast<int>(j)) != chosen_.end()) continue;
        int d = 1 << 30;
        for (const std::string& s : spellings) {
          d = std::min(d, absl::StrContains(parts_[j].key, s) ? 0 : 1 + EditDistance(parts_[j].key, s));
        }
        near.push_back({d, static_cast<int>(j)});
      }
      std::sort(near.begin(), near.end());
      std::vector<std::string> closest;
      for (size_t k = 0; k < near.size() && k < 2; ++k) closest.push_back(names_[near[k].second]);
      std::string part = absl::StrCat(CanonicalPoints()[p], " (a joint named ", absl::StrJoin(spellings, "/"),
                                      side == 0 ? "" : side > 0 ? " with a left side" : " with a right side");
      if (p == 0) absl::StrAppend(&part, ", or where the legs meet");
      if (!closest.empty()) absl::StrAppend(&part, "; closest: ", absl::StrJoin(closest, ", "));
      parts.push_back(part + ")");
    }
    return absl::InvalidArgumentError(absl::StrCat("the automatic map finds no ", absl::StrJoin(parts, ", ")));
  }

  const std::vector<std::string>& names_;
  std::vector<int> parents_;
  std::vector<NameParts> parts_;
  std::vector<int> chosen_;
};

}  // namespace

absl::StatusOr<SkeletonMap> AutoSkeletonMap(const std::vector<std::string>& joint_names,
                                            const std::vector<int>& parents, int* lower_body_found) {
  int found = -1;
  absl::StatusOr<SkeletonMap> map = AutoMapper(joint_names, parents).Find(&found);
  // Stopped at a point two joints could be: the names fit, one choice is missing.
  if (found < 0) found = kLowerBodyPoints;
  if (lower_body_found != nullptr) *lower_body_found = found;
  return map;
}

}  // namespace dtfcn

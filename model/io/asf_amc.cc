#include "model/io/asf_amc.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <optional>
#include <system_error>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "model/io/kinematics.h"
#include "model/util/status_macros.h"

namespace dtfcn {
namespace {

using Vec = std::array<double, 3>;
using Mat = std::array<std::array<double, 3>, 3>;

// The text's lines, numbered from 1, without comments ('#' to the end) and
// surrounding blanks; blank lines are skipped.
class Lines {
 public:
  explicit Lines(absl::string_view text) : text_(text) {}
  // The next non-blank line, or false at the end.
  bool Next(absl::string_view* line) {
    while (pos_ < text_.size()) {
      size_t end = text_.find('\n', pos_);
      if (end == absl::string_view::npos) end = text_.size();
      absl::string_view raw = text_.substr(pos_, end - pos_);
      pos_ = end + 1;
      ++number_;
      if (size_t hash = raw.find('#'); hash != absl::string_view::npos) raw = raw.substr(0, hash);
      raw = absl::StripAsciiWhitespace(raw);
      if (!raw.empty()) {
        *line = raw;
        return true;
      }
    }
    return false;
  }
  // Steps back over the line Next() gave last (one step only).
  void Unread(absl::string_view line) {
    pos_ = static_cast<size_t>(line.data() - text_.data());
    --number_;
  }
  int64_t number() const { return number_; }

 private:
  absl::string_view text_;
  size_t pos_ = 0;
  int64_t number_ = 0;
};

bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

std::vector<absl::string_view> Words(absl::string_view line) {
  return absl::StrSplit(line, absl::ByAnyChar(" \t\r\f\v"), absl::SkipEmpty());
}

// A whole token as a finite number (from_chars takes no leading '+').
bool ParseDouble(absl::string_view token, double* out) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), *out);
  return ec == std::errc() && ptr == token.data() + token.size() && std::isfinite(*out);
}

bool ParseInt(absl::string_view token, int64_t* out) {
  if (token.empty()) return false;
  auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), *out);
  return ec == std::errc() && ptr == token.data() + token.size();
}

std::optional<AsfDof> ParseDof(absl::string_view token) {
  constexpr absl::string_view kNames[] = {"tx", "ty", "tz", "rx", "ry", "rz", "l"};
  for (int i = 0; i < 7; ++i) {
    if (absl::EqualsIgnoreCase(token, kNames[i])) return static_cast<AsfDof>(i);
  }
  return std::nullopt;
}

absl::string_view DofName(AsfDof dof) {
  constexpr absl::string_view kNames[] = {"tx", "ty", "tz", "rx", "ry", "rz", "l"};
  return kNames[static_cast<int>(dof)];
}

// "XYZ", "zyx", ...: each axis once.
std::optional<std::array<int, 3>> ParseAxisOrder(absl::string_view token) {
  if (token.size() != 3) return std::nullopt;
  std::array<int, 3> order;
  int seen = 0;
  for (int i = 0; i < 3; ++i) {
    const char c = absl::ascii_tolower(static_cast<unsigned char>(token[i]));
    if (c < 'x' || c > 'z' || (seen & (1 << (c - 'x')))) return std::nullopt;
    seen |= 1 << (c - 'x');
    order[i] = c - 'x';
  }
  return order;
}

Mat Identity() { return Mat{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}}; }

Mat Multiply(const Mat& a, const Mat& b) {
  Mat m{};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
  }
  return m;
}

Mat Transpose(const Mat& a) {
  Mat m;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m[i][j] = a[j][i];
  }
  return m;
}

Vec Apply(const Mat& m, const Vec& v) {
  return {m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2], m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
          m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2]};
}

// Rotation by `radians` about axis 0, 1 or 2 (column vectors).
Mat AxisRotation(int axis, double radians) {
  const double c = std::cos(radians), s = std::sin(radians);
  const int a = (axis + 1) % 3, b = (axis + 2) % 3;
  Mat m = Identity();
  m[a][a] = c, m[a][b] = -s, m[b][a] = s, m[b][b] = c;
  return m;
}

// The rotations about order[0], then order[1], then order[2].
Mat EulerRotation(const Vec& radians, const std::array<int, 3>& order) {
  Mat m = Identity();
  for (int axis : order) m = Multiply(AxisRotation(axis, radians[axis]), m);
  return m;
}

class AsfParser {
 public:
  AsfParser(absl::string_view text, absl::string_view source, const AsfAmcReadOptions& options)
      : lines_(text), source_(source), options_(options) {}

  absl::StatusOr<AsfSkeleton> Parse() {
    absl::string_view line;
    std::string section;
    while (lines_.Next(&line)) {
      if (line.front() == ':') {
        if (in_bone_) return ErrorAt(bones_.back().line, absl::StrCat("bone '", bones_.back().name, "' has no 'end'"));
        const std::vector<absl::string_view> words = Words(line);
        section = absl::AsciiStrToLower(words[0]);
        if (section == ":bonedata") have_bonedata_ = true;
        if (section == ":hierarchy") hierarchy_line_ = lines_.number();
        if (section == ":name" && words.size() > 1) {
          skeleton_.name = std::string(absl::StripAsciiWhitespace(line.substr(words[0].size())));
        }
        if (section == ":samples-per-second") {
          if (words.size() != 2 || !ParseDouble(words[1], &skeleton_.frame_rate) || !(skeleton_.frame_rate > 0)) {
            return Error(":samples-per-second takes one positive number");
          }
        }
        continue;
      }
      absl::Status status;
      if (section == ":units") status = Units(line);
      else if (section == ":root") status = Root(line);
      else if (section == ":bonedata") status = BoneData(line);
      else if (section == ":hierarchy") status = Hierarchy(line);
      else if (section.empty()) return Error(absl::StrCat("expected a section such as ':units' or ':bonedata', got '", Clip(line), "'"));
      // :version, :documentation and sections of other tools are free text.
      if (!status.ok()) return status;
    }
    if (!have_bonedata_) {
      return absl::InvalidArgumentError(absl::StrCat(
          source_, ":", hierarchy_line_ > 0 ? hierarchy_line_ : lines_.number(),
          ": the ASF has no :bonedata section (the bones' directions, lengths, axes and degrees of freedom)"));
    }
    if (hierarchy_line_ == 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(source_, ":", lines_.number(), ": the ASF has no :hierarchy section (which bone hangs from which)"));
    }
    if (in_bone_) return ErrorAt(bones_.back().line, absl::StrCat("bone '", bones_.back().name, "' has no 'end'"));
    return Order();
  }

 private:
  absl::Status Units(absl::string_view line) {
    const std::vector<absl::string_view> w = Words(line);
    if (w.size() != 2) return Error(absl::StrCat("expected 'mass N', 'length N' or 'angle deg|rad', got '", Clip(line), "'"));
    if (absl::EqualsIgnoreCase(w[0], "angle")) {
      if (absl::StartsWithIgnoreCase(w[1], "deg")) skeleton_.degrees = true;
      else if (absl::StartsWithIgnoreCase(w[1], "rad")) skeleton_.degrees = false;
      else return Error(absl::StrCat("angle must be deg or rad, not '", w[1], "'"));
    } else if (absl::EqualsIgnoreCase(w[0], "length") || absl::EqualsIgnoreCase(w[0], "mass")) {
      double v;
      if (!ParseDouble(w[1], &v) || !(v > 0)) return Error(absl::StrCat(w[0], " must be a positive number, not '", w[1], "'"));
      (absl::EqualsIgnoreCase(w[0], "length") ? skeleton_.length_unit : skeleton_.mass_unit) = v;
    }
    return absl::OkStatus();
  }

  absl::Status Root(absl::string_view line) {
    const std::vector<absl::string_view> w = Words(line);
    const std::string key = absl::AsciiStrToLower(w[0]);
    if (key == "order") {
      skeleton_.root_order.clear();
      int seen = 0;
      for (size_t i = 1; i < w.size(); ++i) {
        std::optional<AsfDof> dof = ParseDof(w[i]);
        if (!dof || *dof == AsfDof::kLength) return Error(absl::StrCat("root order: '", w[i], "' is not TX, TY, TZ, RX, RY or RZ"));
        if (seen & (1 << static_cast<int>(*dof))) return Error(absl::StrCat("root order lists ", w[i], " twice"));
        seen |= 1 << static_cast<int>(*dof);
        skeleton_.root_order.push_back(*dof);
      }
      have_root_order_ = true;
    } else if (key == "axis") {
      std::optional<std::array<int, 3>> order = w.size() == 2 ? ParseAxisOrder(w[1]) : std::nullopt;
      if (!order) return Error("root axis must be an order of X, Y and Z such as XYZ");
      skeleton_.root_axis_order = *order;
    } else if (key == "position" || key == "orientation") {
      RETURN_IF_ERROR(Three(w, key, key == "position" ? &skeleton_.root_position : &skeleton_.root_orientation));
    }
    return absl::OkStatus();
  }

  absl::Status BoneData(absl::string_view line) {
    const std::vector<absl::string_view> w = Words(line);
    const std::string key = absl::AsciiStrToLower(w[0]);
    if (key == "begin") {
      if (in_bone_) return Error(absl::StrCat("'begin' inside bone '", bones_.back().name, "' (no 'end' before it)"));
      if (static_cast<int>(bones_.size()) >= options_.max_bones) {
        return absl::ResourceExhaustedError(absl::StrCat(source_, ":", lines_.number(), ": more than ", options_.max_bones, " bones"));
      }
      in_bone_ = true;
      limits_pending_ = 0;
      bones_.push_back(AsfBone{.line = static_cast<int>(lines_.number())});
      have_ = {};
      return absl::OkStatus();
    }
    if (!in_bone_) return Error(absl::StrCat("expected 'begin' of a bone, got '", Clip(line), "'"));
    AsfBone& bone = bones_.back();
    if (limits_pending_ > 0 && line.front() == '(') return Limits(line, &bone);
    if (limits_pending_ > 0) {
      return Error(absl::StrCat("bone '", bone.name, "': ", limits_pending_, " more limits expected (one per dof)"));
    }
    if (key == "end") {
      in_bone_ = false;
      const char* missing = bone.name.empty() ? "name" : !have_.direction ? "direction" : !have_.length ? "length"
                          : !have_.axis ? "axis" : nullptr;
      if (missing != nullptr) {
        return ErrorAt(bone.line, absl::StrCat("bone ", bone.name.empty() ? "" : absl::StrCat("'", bone.name, "' "),
                                               "has no ", missing));
      }
      if (!names_.try_emplace(absl::AsciiStrToLower(bone.name), static_cast<int>(bones_.size()) - 1).second) {
        return ErrorAt(bone.line, absl::StrCat("a second bone named '", bone.name, "'"));
      }
      return absl::OkStatus();
    }
    if (key == "name") {
      if (w.size() != 2) return Error("a bone's name is one word");
      if (absl::EqualsIgnoreCase(w[1], "root")) return Error("'root' names the root; no bone may take it");
      bone.name = std::string(w[1]);
    } else if (key == "direction") {
      RETURN_IF_ERROR(Three(w, "direction", &bone.direction));
      const double norm = std::sqrt(bone.direction[0] * bone.direction[0] + bone.direction[1] * bone.direction[1] +
                                    bone.direction[2] * bone.direction[2]);
      // A zero direction is a zero-length bone; any other is made unit (files round them).
      if (norm > 0) for (double& v : bone.direction) v /= norm;
      have_.direction = true;
    } else if (key == "length") {
      if (w.size() != 2 || !ParseDouble(w[1], &bone.length) || bone.length < 0) {
        return Error(absl::StrCat("bone '", bone.name, "': length must be one number >= 0"));
      }
      have_.length = true;
    } else if (key == "axis") {
      std::optional<std::array<int, 3>> order = w.size() == 5 ? ParseAxisOrder(w[4]) : std::nullopt;
      if (!order) return Error(absl::StrCat("bone '", bone.name, "': expected 'axis AX AY AZ ORDER' (ORDER such as XYZ)"));
      RETURN_IF_ERROR(Three({w.begin(), w.begin() + 4}, "axis", &bone.axis));
      bone.axis_order = *order;
      have_.axis = true;
    } else if (key == "dof") {
      bone.dofs.clear();
      for (size_t i = 1; i < w.size(); ++i) {
        std::optional<AsfDof> dof = ParseDof(w[i]);
        if (!dof) return Error(absl::StrCat("bone '", bone.name, "': dof '", w[i], "' is not rx, ry, rz, tx, ty, tz or l"));
        if (std::find(bone.dofs.begin(), bone.dofs.end(), *dof) != bone.dofs.end()) {
          return Error(absl::StrCat("bone '", bone.name, "' lists dof ", w[i], " twice"));
        }
        bone.dofs.push_back(*dof);
      }
    } else if (key == "limits") {
      if (bone.dofs.empty()) return Error(absl::StrCat("bone '", bone.name, "': limits before its dof line"));
      limits_pending_ = static_cast<int>(bone.dofs.size());
      return Limits(absl::StripLeadingAsciiWhitespace(line.substr(w[0].size())), &bone);
    }
    // id, bodymass, cofmass and other tools' keys are not needed here.
    return absl::OkStatus();
  }

  // "(lo hi)" pairs, as many as remain on the line; a pair's bounds may be inf.
  absl::Status Limits(absl::string_view text, AsfBone* bone) {
    std::vector<double> values;
    for (absl::string_view token : absl::StrSplit(text, absl::ByAnyChar(" \t()"), absl::SkipEmpty())) {
      double v;
      if (absl::EqualsIgnoreCase(absl::StripPrefix(absl::StripPrefix(token, "-"), "+"), "inf")) {
        v = token.front() == '-' ? -INFINITY : INFINITY;
      } else if (!ParseDouble(token, &v)) {
        return Error(absl::StrCat("bone '", bone->name, "': limit '", token, "' is not a number"));
      }
      values.push_back(v);
    }
    if (values.size() % 2 != 0 || static_cast<int>(values.size() / 2) > limits_pending_) {
      return Error(absl::StrCat("bone '", bone->name, "': limits are (min max) pairs, one per dof (",
                                bone->dofs.size(), ")"));
    }
    for (size_t i = 0; i < values.size(); i += 2) bone->limits.push_back({values[i], values[i + 1]});
    limits_pending_ -= static_cast<int>(values.size() / 2);
    return absl::OkStatus();
  }

  absl::Status Hierarchy(absl::string_view line) {
    const std::vector<absl::string_view> w = Words(line);
    if (absl::EqualsIgnoreCase(w[0], "begin") || absl::EqualsIgnoreCase(w[0], "end")) return absl::OkStatus();
    if (!have_bonedata_) {
      return Error(absl::StrCat(":hierarchy names bone '", w.size() > 1 ? w[1] : w[0],
                                "', but the ASF has no :bonedata section before it"));
    }
    int parent = -1;
    if (!absl::EqualsIgnoreCase(w[0], "root")) {
      auto it = names_.find(absl::AsciiStrToLower(w[0]));
      if (it == names_.end()) return Error(absl::StrCat(":hierarchy names bone '", w[0], "', which :bonedata lacks"));
      parent = it->second;
    }
    if (w.size() < 2) return Error(absl::StrCat(":hierarchy line of '", w[0], "' names no children"));
    for (size_t i = 1; i < w.size(); ++i) {
      auto it = names_.find(absl::AsciiStrToLower(w[i]));
      if (it == names_.end()) return Error(absl::StrCat(":hierarchy names bone '", w[i], "', which :bonedata lacks"));
      if (parent_of_.contains(it->second)) {
        return Error(absl::StrCat("bone '", w[i], "' is given a second parent (its first on line ",
                                  parent_line_[it->second], ")"));
      }
      if (it->second == parent) return Error(absl::StrCat("bone '", w[i], "' is its own parent"));
      parent_of_[it->second] = parent;
      parent_line_[it->second] = lines_.number();
      children_[parent].push_back(it->second);
    }
    return absl::OkStatus();
  }

  // The bones in depth-first order from the root, parents as indices into it.
  absl::StatusOr<AsfSkeleton> Order() {
    std::vector<int> order;  // old indices
    std::vector<int> new_index(bones_.size(), -1);
    std::vector<int> stack = {-1};
    while (!stack.empty()) {
      const int b = stack.back();
      stack.pop_back();
      if (b >= 0) {
        new_index[b] = static_cast<int>(order.size());
        order.push_back(b);
      }
      auto it = children_.find(b);
      if (it == children_.end()) continue;
      for (auto c = it->second.rbegin(); c != it->second.rend(); ++c) {
        if (new_index[*c] >= 0) continue;  // unreachable: each bone has one parent
        stack.push_back(*c);
      }
    }
    for (size_t b = 0; b < bones_.size(); ++b) {
      if (new_index[b] < 0) {
        return ErrorAt(bones_[b].line, absl::StrCat("bone '", bones_[b].name,
                                                    "' does not hang from the root in :hierarchy (line ",
                                                    hierarchy_line_, ")"));
      }
    }
    if (!have_root_order_) {
      skeleton_.root_order = {AsfDof::kTx, AsfDof::kTy, AsfDof::kTz, AsfDof::kRx, AsfDof::kRy, AsfDof::kRz};
    }
    for (int b : order) {
      AsfBone bone = std::move(bones_[b]);
      const int parent = parent_of_[b];
      bone.parent = parent < 0 ? -1 : new_index[parent];
      skeleton_.bones.push_back(std::move(bone));
    }
    return std::move(skeleton_);
  }

  absl::Status Three(const std::vector<absl::string_view>& w, absl::string_view what, std::array<double, 3>* out) {
    if (w.size() != 4) return Error(absl::StrCat("expected '", what, " X Y Z'"));
    for (int i = 0; i < 3; ++i) {
      if (!ParseDouble(w[i + 1], &(*out)[i])) return Error(absl::StrCat(what, ": '", w[i + 1], "' is not a number"));
    }
    return absl::OkStatus();
  }

  static absl::string_view Clip(absl::string_view line) { return line.substr(0, 60); }
  absl::Status Error(absl::string_view what) const { return ErrorAt(lines_.number(), what); }
  absl::Status ErrorAt(int64_t line, absl::string_view what) const {
    return absl::InvalidArgumentError(absl::StrCat(source_, ":", line, ": ", what));
  }

  Lines lines_;
  std::string source_;
  AsfAmcReadOptions options_;
  AsfSkeleton skeleton_;
  std::vector<AsfBone> bones_;  // file order
  absl::flat_hash_map<std::string, int> names_;  // lower case -> file index
  absl::flat_hash_map<int, int> parent_of_;      // file index -> parent (-1 root)
  absl::flat_hash_map<int, int64_t> parent_line_;
  absl::flat_hash_map<int, std::vector<int>> children_;  // -1 = root
  bool have_bonedata_ = false;
  bool have_root_order_ = false;
  int64_t hierarchy_line_ = 0;
  bool in_bone_ = false;
  int limits_pending_ = 0;
  struct {
    bool direction = false, length = false, axis = false;
  } have_;
};

// Forward kinematics of one frame. `values` holds the root's then each bone's
// dof values (skeleton order), in the skeleton's angle unit.
class AmcKinematics {
 public:
  explicit AmcKinematics(const AsfSkeleton& s) : s_(s), scale_(s.degrees ? std::numbers::pi / 180 : 1.0) {
    auto axis_frame = [&](const Vec& angles, const std::array<int, 3>& order) {
      return EulerRotation({angles[0] * scale_, angles[1] * scale_, angles[2] * scale_}, order);
    };
    root_c_ = axis_frame(s.root_orientation, s.root_axis_order);
    for (const AsfBone& b : s.bones) {
      c_.push_back(axis_frame(b.axis, b.axis_order));
      has_children_.push_back(false);
      if (b.parent >= 0) has_children_[b.parent] = true;
    }
    for (size_t b = 0; b < s.bones.size(); ++b) {
      if (!has_children_[b]) leaves_.push_back(static_cast<int>(b));
    }
    world_.resize(s.bones.size());
    end_.resize(s.bones.size());
  }

  int num_joints() const { return 1 + static_cast<int>(s_.bones.size()); }
  const std::vector<int>& leaves() const { return leaves_; }

  // `root` has the root order's values, `bones[b]` bone b's dof values (or
  // null: its rest pose). The root and the bones' starts go to `out`, the
  // leaves' ends to `ends`.
  void Frame(const double* root, const std::vector<const double*>& bones, float* out, float* ends) {
    Vec root_t = s_.root_position;
    Vec root_angles{};
    std::array<int, 3> root_order{};
    int rotations = 0;
    for (size_t i = 0; i < s_.root_order.size(); ++i) {
      const int d = static_cast<int>(s_.root_order[i]);
      if (d < 3) root_t[d] += root[i];
      else root_angles[d - 3] = root[i] * scale_, root_order[rotations++] = d - 3;
    }
    Mat root_m = Identity();
    for (int r = 0; r < rotations; ++r) root_m = Multiply(AxisRotation(root_order[r], root_angles[root_order[r]]), root_m);
    const Mat root_world = Multiply(Multiply(root_c_, root_m), Transpose(root_c_));
    Put(0, root_t, out);
    for (size_t b = 0; b < s_.bones.size(); ++b) {
      const AsfBone& bone = s_.bones[b];
      const Mat& parent_world = bone.parent < 0 ? root_world : world_[bone.parent];
      Vec start = bone.parent < 0 ? root_t : end_[bone.parent];
      Mat m = Identity();
      Vec t{};
      double length = bone.length;
      for (size_t i = 0; i < bone.dofs.size(); ++i) {
        const double v = bones[b] == nullptr ? 0.0 : bones[b][i];
        const int d = static_cast<int>(bone.dofs[i]);
        if (d < 3) t[d] += v;
        else if (d < 6) m = Multiply(AxisRotation(d - 3, v * scale_), m);
        else length += v;
      }
      const Mat parent_c = Multiply(parent_world, c_[b]);
      if (t != Vec{}) {
        const Vec shift = Apply(parent_c, t);
        for (int a = 0; a < 3; ++a) start[a] += shift[a];
      }
      world_[b] = Multiply(Multiply(parent_c, m), Transpose(c_[b]));
      const Vec along = Apply(world_[b], bone.direction);
      for (int a = 0; a < 3; ++a) end_[b][a] = start[a] + length * along[a];
      Put(1 + static_cast<int>(b), start, out);
    }
    for (size_t k = 0; k < leaves_.size(); ++k) Put(static_cast<int>(k), end_[leaves_[k]], ends);
  }

 private:
  static void Put(int joint, const Vec& p, float* out) {
    for (int a = 0; a < 3; ++a) out[joint * 3 + a] = static_cast<float>(p[a]);
  }

  const AsfSkeleton& s_;
  double scale_;
  Mat root_c_;
  std::vector<Mat> c_;
  std::vector<bool> has_children_;
  std::vector<int> leaves_;
  std::vector<Mat> world_;
  std::vector<Vec> end_;
};

}  // namespace

int AsfSkeleton::FindBone(absl::string_view name) const {
  for (size_t b = 0; b < bones.size(); ++b) {
    if (absl::EqualsIgnoreCase(bones[b].name, name)) return static_cast<int>(b);
  }
  return -1;
}

absl::StatusOr<AsfSkeleton> ParseAsf(absl::string_view text, absl::string_view source,
                                     const AsfAmcReadOptions& options) {
  return AsfParser(text, source, options).Parse();
}

absl::StatusOr<Motion> ParseAmc(absl::string_view text, const AsfSkeleton& skeleton, absl::string_view source,
                                const AsfAmcReadOptions& options) {
  Lines lines(text);
  auto error = [&](absl::string_view what) {
    return absl::InvalidArgumentError(absl::StrCat(source, ":", lines.number(), ": ", what));
  };
  AmcKinematics kinematics(skeleton);
  Motion motion;
  motion.frame_rate = options.frame_rate > 0 ? options.frame_rate : skeleton.frame_rate;
  motion.joint_names.push_back("root");
  motion.parents.push_back(-1);
  for (const AsfBone& bone : skeleton.bones) {
    motion.joint_names.push_back(bone.name);
    motion.parents.push_back(bone.parent + 1);
  }
  for (int leaf : kinematics.leaves()) {
    std::string name = absl::StrCat(skeleton.bones[leaf].name, kEndSiteSuffix);
    while (skeleton.FindBone(name) >= 0) absl::StrAppend(&name, kEndSiteSuffix);
    motion.end_sites.names.push_back(std::move(name));
    motion.end_sites.parents.push_back(leaf + 1);
  }
  const int J = kinematics.num_joints();
  const int E = static_cast<int>(kinematics.leaves().size());

  // As spelt and in lower case; -1 = the root.
  absl::flat_hash_map<std::string, int> bone_index;
  bone_index["root"] = -1;
  for (size_t b = 0; b < skeleton.bones.size(); ++b) {
    bone_index.try_emplace(skeleton.bones[b].name, static_cast<int>(b));
    bone_index.try_emplace(absl::AsciiStrToLower(skeleton.bones[b].name), static_cast<int>(b));
  }

  bool fully_specified = false;
  absl::string_view line;
  // The header, up to the first frame number.
  while (lines.Next(&line)) {
    if (line.front() != ':') {
      lines.Unread(line);
      break;
    }
    const std::string key = absl::AsciiStrToUpper(Words(line)[0]);
    if (key == ":FULLY-SPECIFIED") fully_specified = true;
    if ((key == ":DEGREES" && !skeleton.degrees) || (key == ":RADIANS" && skeleton.degrees)) {
      return error(absl::StrCat(key, " disagrees with the skeleton's 'angle ", skeleton.degrees ? "deg" : "rad",
                                "' (:units of the ASF)"));
    }
  }

  std::vector<double> root(skeleton.root_order.size());
  std::vector<std::vector<double>> values(skeleton.bones.size());
  for (size_t b = 0; b < skeleton.bones.size(); ++b) values[b].resize(skeleton.bones[b].dofs.size());
  std::vector<const double*> given(skeleton.bones.size());
  std::vector<char> seen(skeleton.bones.size() + 1);
  int64_t frame_number = 0;
  int64_t frame_line = 0;
  bool in_frame = false;

  // Checks the frame just read and appends its positions.
  auto finish_frame = [&]() -> absl::Status {
    if (!seen[0]) {
      return absl::InvalidArgumentError(absl::StrCat(source, ":", frame_line, ": frame ", frame_number, " has no root line"));
    }
    if (fully_specified) {
      for (size_t b = 0; b < skeleton.bones.size(); ++b) {
        if (!seen[b + 1] && !skeleton.bones[b].dofs.empty()) {
          return absl::InvalidArgumentError(absl::StrCat(source, ":", frame_line, ": frame ", frame_number, " lacks bone '",
                                                         skeleton.bones[b].name, "' (the file is :FULLY-SPECIFIED)"));
        }
      }
    }
    for (size_t b = 0; b < skeleton.bones.size(); ++b) given[b] = seen[b + 1] ? values[b].data() : nullptr;
    motion.positions.resize(motion.positions.size() + static_cast<size_t>(J) * 3);
    motion.end_sites.positions.resize(motion.end_sites.positions.size() + static_cast<size_t>(E) * 3);
    kinematics.Frame(root.data(), given, motion.positions.data() + motion.num_frames * J * 3,
                     motion.end_sites.positions.data() + motion.num_frames * E * 3);
    ++motion.num_frames;
    return absl::OkStatus();
  };

  while (lines.Next(&line)) {
    int64_t number;
    if (ParseInt(line, &number)) {
      if (in_frame) RETURN_IF_ERROR(finish_frame());
      if (in_frame && number != frame_number + 1) {
        return error(absl::StrCat("frame ", number, " follows frame ", frame_number, " (frames are numbered in order)"));
      }
      if (motion.num_frames >= options.max_frames) {
        return absl::ResourceExhaustedError(absl::StrCat(source, ":", lines.number(), ": more than ", options.max_frames, " frames"));
      }
      frame_number = number;
      frame_line = lines.number();
      in_frame = true;
      std::fill(seen.begin(), seen.end(), 0);
      continue;
    }
    if (!in_frame) return error(absl::StrCat("expected a frame number, got '", line.substr(0, 60), "'"));
    const size_t blank = line.find_first_of(" \t");
    const absl::string_view name = line.substr(0, blank);
    // The name as the skeleton spells it (the usual case, no copy), else in any case.
    auto it = bone_index.find(name);
    if (it == bone_index.end()) it = bone_index.find(absl::AsciiStrToLower(name));
    if (it == bone_index.end()) {
      return error(absl::StrCat("bone '", name, "' is not in the skeleton"));
    }
    const int b = it->second;
    if (seen[b + 1]) return error(absl::StrCat("frame ", frame_number, " gives bone '", name, "' twice"));
    seen[b + 1] = 1;
    double* out = b < 0 ? root.data() : values[b].data();
    const size_t wanted = b < 0 ? root.size() : values[b].size();
    size_t n = 0;
    for (size_t i = name.size(); i < line.size();) {
      if (IsBlank(line[i])) {
        ++i;
        continue;
      }
      size_t j = i;
      while (j < line.size() && !IsBlank(line[j])) ++j;
      const absl::string_view token = line.substr(i, j - i);
      i = j;
      if (n == wanted) return error(absl::StrCat("bone '", name, "' has more than its ", wanted, " values"));
      if (!ParseDouble(token, &out[n])) return error(absl::StrCat("bone '", name, "': '", token.substr(0, 40), "' is not a number"));
      ++n;
    }
    if (n < wanted) {
      std::vector<std::string> dofs;
      for (AsfDof d : b < 0 ? skeleton.root_order : skeleton.bones[b].dofs) dofs.emplace_back(DofName(d));
      return error(absl::StrCat("bone '", name, "' has ", n, " of its ", wanted, " values (", absl::StrJoin(dofs, " "), ")"));
    }
  }
  if (in_frame) RETURN_IF_ERROR(finish_frame());
  if (motion.num_frames == 0) return absl::InvalidArgumentError(absl::StrCat(source, ": the AMC has no frames"));
  return motion;
}

absl::StatusOr<std::string> FindAsfFor(const std::string& amc_path) {
  namespace fs = std::filesystem;
  const fs::path path(amc_path);
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  const std::string stem = path.stem().string();
  const std::string subject = stem.substr(0, stem.find('_'));
  std::vector<std::string> asfs;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (!absl::EndsWithIgnoreCase(name, ".asf")) continue;
    if (absl::EqualsIgnoreCase(name, subject + ".asf") || absl::EqualsIgnoreCase(name, stem + ".asf")) {
      return it->path().string();
    }
    asfs.push_back(it->path().string());
  }
  if (asfs.size() == 1) return asfs[0];
  return absl::NotFoundError(absl::StrCat(
      amc_path, ": no skeleton for the take: looked for ", (dir / (subject + ".asf")).string(), " and found ",
      asfs.empty() ? "no .asf" : absl::StrCat(asfs.size(), " other .asf files"),
      " in its folder; name one with --asf FILE"));
}

}  // namespace dtfcn

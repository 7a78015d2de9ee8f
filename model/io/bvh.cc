#include "model/io/bvh.h"

#include <charconv>
#include <cmath>

#include "absl/container/flat_hash_set.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

namespace dtfcn {
namespace {

constexpr absl::string_view kChannelNames[] = {"Xposition", "Yposition", "Zposition",
                                              "Xrotation", "Yrotation", "Zrotation"};

std::optional<BvhChannel> ParseChannelName(absl::string_view token) {
  for (int i = 0; i < 6; ++i) {
    if (absl::EqualsIgnoreCase(token, kChannelNames[i])) return static_cast<BvhChannel>(i);
  }
  return std::nullopt;
}

// Parses a whole token as a finite number; no leading '+' in from_chars, so skip it.
template <typename T>
bool ParseNumber(absl::string_view token, T* out) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), *out);
  return ec == std::errc() && ptr == token.data() + token.size();
}

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

// Splits BVH text into whitespace-separated tokens, tracking line and column.
class Lexer {
 public:
  Lexer(absl::string_view text, absl::string_view source) : text_(text), source_(source) {}

  bool AtEnd() {
    SkipSpace();
    return pos_ >= text_.size();
  }

  // The next token; empty at end of input. Records where it started.
  absl::string_view Next() {
    SkipSpace();
    MarkToken();
    size_t start = pos_;
    while (pos_ < text_.size() && !IsSpace(text_[pos_]) && text_[pos_] != '\n') ++pos_;
    return text_.substr(start, pos_ - start);
  }

  // The rest of the current line, trimmed (joint names may contain spaces).
  absl::string_view RestOfLine() {
    while (pos_ < text_.size() && IsSpace(text_[pos_])) ++pos_;
    MarkToken();
    size_t start = pos_;
    while (pos_ < text_.size() && text_[pos_] != '\n') ++pos_;
    return absl::StripAsciiWhitespace(text_.substr(start, pos_ - start));
  }

  // Moves to the start of the next line.
  void SkipLine() {
    while (pos_ < text_.size() && text_[pos_] != '\n') ++pos_;
    if (pos_ < text_.size()) {
      ++pos_;
      NewLine();
    }
  }

  absl::Status Expect(absl::string_view keyword) {
    absl::string_view token = Next();
    if (token != keyword) return Error(absl::StrCat("expected '", keyword, "'", Got(token)));
    return absl::OkStatus();
  }

  template <typename T>
  absl::Status ExpectNumber(absl::string_view what, T* out) {
    absl::string_view token = Next();
    if (!ParseNumber(token, out)) {
      return Error(absl::StrCat("expected ", what, Got(token)));
    }
    if constexpr (std::is_floating_point_v<T>) {
      if (!std::isfinite(*out)) return Error(absl::StrCat(what, " is not finite: ", token));
    }
    return absl::OkStatus();
  }

  // Error at the start of the last token.
  absl::Status Error(absl::string_view message) const {
    return ErrorAt(token_line_, token_col_, message);
  }
  absl::Status ErrorAt(int64_t line, int64_t col, absl::string_view message) const {
    return absl::InvalidArgumentError(absl::StrCat(source_, ":", line, ":", col, ": ", message));
  }
  // A size over one of the BvhReadOptions limits: RESOURCE_EXHAUSTED.
  absl::Status LimitError(absl::string_view message) const { return LimitErrorAt(token_line_, token_col_, message); }
  absl::Status LimitErrorAt(int64_t line, int64_t col, absl::string_view message) const {
    return absl::ResourceExhaustedError(absl::StrCat(source_, ":", line, ":", col, ": ", message));
  }
  static std::string Got(absl::string_view token) {
    if (token.empty()) return ", got end of file";
    if (token.size() > 40) token = token.substr(0, 40);
    return absl::StrCat(", got '", token, "'");
  }

  // Direct access for the fast frame-row loop.
  absl::string_view text() const { return text_; }
  size_t pos() const { return pos_; }
  int64_t line() const { return line_; }
  const std::string& source() const { return source_; }

 private:
  void SkipSpace() {
    while (pos_ < text_.size()) {
      char c = text_[pos_];
      if (c == '\n') {
        ++pos_;
        NewLine();
      } else if (IsSpace(c)) {
        ++pos_;
      } else {
        break;
      }
    }
  }
  void NewLine() {
    ++line_;
    line_start_ = pos_;
  }
  void MarkToken() {
    token_line_ = line_;
    token_col_ = static_cast<int64_t>(pos_ - line_start_) + 1;
  }

  absl::string_view text_;
  std::string source_;
  size_t pos_ = 0;
  int64_t line_ = 1;
  size_t line_start_ = 0;
  int64_t token_line_ = 1;
  int64_t token_col_ = 1;
};

class Parser {
 public:
  Parser(absl::string_view text, absl::string_view source, const BvhReadOptions& options)
      : lex_(text, source), options_(options) {}

  absl::StatusOr<BvhClip> Parse() {
    RETURN_IF_ERROR(lex_.Expect("HIERARCHY"));
    while (true) {
      absl::string_view token = lex_.Next();
      if (token == "ROOT") {
        RETURN_IF_ERROR(ParseJoint(-1, 1));
      } else if (token == "MOTION") {
        break;
      } else {
        return lex_.Error(absl::StrCat(clip_.skeleton.joints.empty() ? "expected 'ROOT'"
                                                                     : "expected 'ROOT' or 'MOTION'",
                                       Lexer::Got(token)));
      }
    }
    if (clip_.skeleton.joints.empty()) return lex_.Error("MOTION before any ROOT joint");
    RETURN_IF_ERROR(ParseMotion());
    return std::move(clip_);
  }

 private:
  absl::Status ParseJoint(int parent, int depth) {
    if (depth > options_.max_depth) {
      return lex_.LimitError(absl::StrCat("hierarchy deeper than ", options_.max_depth, " joints"));
    }
    absl::string_view name = lex_.RestOfLine();
    bool brace_on_name_line = false;
    if (absl::EndsWith(name, "{")) {
      name.remove_suffix(1);
      name = absl::StripTrailingAsciiWhitespace(name);
      brace_on_name_line = true;
    }
    if (name.empty()) return lex_.Error("expected a joint name");
    if (name.find_first_of("{}") != absl::string_view::npos) {
      return lex_.Error(absl::StrCat("joint name '", name, "' contains a brace"));
    }
    if (!names_.insert(std::string(name)).second) {
      return lex_.Error(absl::StrCat("duplicate joint name '", name, "'"));
    }
    if (static_cast<int>(clip_.skeleton.joints.size()) >= options_.max_joints) {
      return lex_.LimitError(absl::StrCat("more than ", options_.max_joints, " joints"));
    }
    const int index = static_cast<int>(clip_.skeleton.joints.size());
    clip_.skeleton.joints.push_back(BvhJoint{.name = std::string(name), .parent = parent, .offset = {}, .channels = {}, .first_channel = 0, .end_site = std::nullopt});
    if (!brace_on_name_line) RETURN_IF_ERROR(lex_.Expect("{"));

    bool have_offset = false;
    bool have_channels = false;
    while (true) {
      absl::string_view token = lex_.Next();
      if (token == "OFFSET") {
        if (have_offset) return lex_.Error(absl::StrCat("second OFFSET in joint '", name, "'"));
        RETURN_IF_ERROR(ParseVec3(&clip_.skeleton.joints[index].offset));
        have_offset = true;
      } else if (token == "CHANNELS") {
        if (have_channels) {
          return lex_.Error(absl::StrCat("second CHANNELS in joint '", name, "'"));
        }
        RETURN_IF_ERROR(ParseChannels(index));
        have_channels = true;
      } else if (token == "JOINT") {
        RETURN_IF_ERROR(ParseJoint(index, depth + 1));
      } else if (token == "End") {
        RETURN_IF_ERROR(lex_.Expect("Site"));
        if (clip_.skeleton.joints[index].end_site.has_value()) {
          return lex_.Error(absl::StrCat("second End Site in joint '", name, "'"));
        }
        RETURN_IF_ERROR(lex_.Expect("{"));
        RETURN_IF_ERROR(lex_.Expect("OFFSET"));
        Vec3 site;
        RETURN_IF_ERROR(ParseVec3(&site));
        RETURN_IF_ERROR(lex_.Expect("}"));
        clip_.skeleton.joints[index].end_site = site;
      } else if (token == "}") {
        break;
      } else {
        return lex_.Error(absl::StrCat("expected OFFSET, CHANNELS, JOINT, End Site or '}' in joint '",
                                       name, "'", Lexer::Got(token)));
      }
    }
    if (!have_offset) return lex_.Error(absl::StrCat("joint '", name, "' has no OFFSET"));
    if (!have_channels) return lex_.Error(absl::StrCat("joint '", name, "' has no CHANNELS"));
    return absl::OkStatus();
  }

  absl::Status ParseVec3(Vec3* v) {
    for (int axis = 0; axis < 3; ++axis) {
      RETURN_IF_ERROR(lex_.ExpectNumber(absl::StrCat("OFFSET ", absl::string_view(&"XYZ"[axis], 1), " value"), &(*v)[axis]));
    }
    return absl::OkStatus();
  }

  absl::Status ParseChannels(int index) {
    BvhJoint& joint = clip_.skeleton.joints[index];
    int count = 0;
    RETURN_IF_ERROR(lex_.ExpectNumber("channel count", &count));
    if (count < 0 || count > 6) {
      return lex_.Error(absl::StrCat("channel count must be 0..6, got ", count));
    }
    joint.first_channel = clip_.skeleton.num_channels;
    uint32_t seen = 0;
    for (int i = 0; i < count; ++i) {
      absl::string_view token = lex_.Next();
      std::optional<BvhChannel> channel = ParseChannelName(token);
      if (!channel) {
        return lex_.Error(absl::StrCat("unknown channel name in joint '", joint.name,
                                       "' (expected Xposition..Zrotation)", Lexer::Got(token)));
      }
      const uint32_t bit = 1u << static_cast<int>(*channel);
      if (seen & bit) {
        return lex_.Error(absl::StrCat("channel ", token, " listed twice in joint '", joint.name, "'"));
      }
      seen |= bit;
      joint.channels.push_back(*channel);
    }
    clip_.skeleton.num_channels += count;
    return absl::OkStatus();
  }

  absl::Status ParseMotion() {
    // "Frames: N" (the colon may touch the number).
    absl::string_view token = lex_.Next();
    if (!absl::StartsWith(token, "Frames:")) {
      return lex_.Error(absl::StrCat("expected 'Frames:'", Lexer::Got(token)));
    }
    int64_t header_frames = 0;
    token.remove_prefix(7);
    if (token.empty()) token = lex_.Next();
    if (!ParseNumber(token, &header_frames) || header_frames < 0) {
      return lex_.Error(absl::StrCat("expected a non-negative frame count", Lexer::Got(token)));
    }
    if (header_frames > options_.max_frames) {
      return lex_.LimitError(absl::StrCat("Frames: ", header_frames, " exceeds the limit of ",
                                     options_.max_frames, " frames"));
    }
    const int channels = clip_.skeleton.num_channels;
    if (channels > 0 && header_frames > options_.max_values / channels) {
      return lex_.LimitError(absl::StrCat("Frames: ", header_frames, " x ", channels,
                                     " channels exceeds the limit of ", options_.max_values,
                                     " values"));
    }

    RETURN_IF_ERROR(lex_.Expect("Frame"));
    token = lex_.Next();
    if (!absl::StartsWith(token, "Time:")) {
      return lex_.Error(absl::StrCat("expected 'Time:'", Lexer::Got(token)));
    }
    token.remove_prefix(5);
    if (token.empty()) token = lex_.Next();
    double frame_time = 0;
    if (!ParseNumber(token, &frame_time) || !std::isfinite(frame_time)) {
      return lex_.Error(absl::StrCat("expected the frame time in seconds", Lexer::Got(token)));
    }
    if (frame_time <= 0) {
      return lex_.Error(absl::StrCat("frame time must be positive, got ", token));
    }
    clip_.frame_time = frame_time;
    // Frame rows start on the next line: values run on after the frame time
    // would otherwise be skipped with the rest of its line.
    if (const absl::string_view rest = lex_.RestOfLine(); !rest.empty()) {
      return lex_.Error(absl::StrCat("unexpected text after the frame time", Lexer::Got(rest)));
    }
    lex_.SkipLine();

    if (channels == 0) {
      // Rows of a channel-less skeleton are empty: trust the header.
      clip_.num_frames = header_frames;
      return absl::OkStatus();
    }
    // Reserve no more than the remaining text could hold (>= 2 bytes per value).
    const absl::string_view text = lex_.text();
    const int64_t remaining = static_cast<int64_t>(text.size() - lex_.pos());
    const int64_t plausible_frames = std::min<int64_t>(header_frames, remaining / (2 * channels) + 1);
    clip_.values.reserve(static_cast<size_t>(plausible_frames * channels));

    RETURN_IF_ERROR(ParseRows(header_frames));
    if (clip_.num_frames != header_frames) {
      clip_.warnings.push_back(absl::StrCat(lex_.source(), ": header says Frames: ", header_frames,
                                            " but the file has ", clip_.num_frames,
                                            " frame rows; using the rows"));
    }
    return absl::OkStatus();
  }

  absl::Status ParseRows(int64_t header_frames) {
    const absl::string_view text = lex_.text();
    const int channels = clip_.skeleton.num_channels;
    const char* const begin = text.data();
    const char* const end = begin + text.size();
    const char* p = begin + lex_.pos();
    int64_t line = lex_.line();
    while (p < end) {
      const char* eol = static_cast<const char*>(memchr(p, '\n', static_cast<size_t>(end - p)));
      if (eol == nullptr) eol = end;
      const char* line_start = p;
      int count = 0;
      while (true) {
        while (p < eol && IsSpace(*p)) ++p;
        if (p >= eol) break;
        if (count == channels) {
          return lex_.ErrorAt(line, p - line_start + 1,
                              absl::StrCat("frame ", clip_.num_frames, " has more than ", channels,
                                           " values (the hierarchy declares ", channels,
                                           " channels)"));
        }
        const char* number = p;
        if (*p == '+') ++p;
        float value;
        auto [next, ec] = std::from_chars(p, eol, value);
        // from_chars reports out-of-range floats (e.g. 1e99) as an error too.
        if (ec != std::errc() || (next < eol && !IsSpace(*next))) {
          const char* token_end = number;
          while (token_end < eol && !IsSpace(*token_end)) ++token_end;
          return lex_.ErrorAt(line, number - line_start + 1,
                              absl::StrCat("expected a number in frame ", clip_.num_frames, ", got '",
                                           absl::string_view(number, std::min<size_t>(40, token_end - number)),
                                           "'"));
        }
        if (!std::isfinite(value)) {
          return lex_.ErrorAt(line, number - line_start + 1,
                              absl::StrCat("non-finite value in frame ", clip_.num_frames, ", channel ",
                                           count));
        }
        clip_.values.push_back(value);
        ++count;
        p = next;
      }
      if (count != 0) {
        if (count != channels) {
          return lex_.ErrorAt(line, 1,
                              absl::StrCat("frame ", clip_.num_frames, " has ", count,
                                           " values, expected ", channels));
        }
        ++clip_.num_frames;
        if (clip_.num_frames > options_.max_frames ||
            clip_.num_frames * channels > options_.max_values) {
          return lex_.LimitErrorAt(line, 1, absl::StrCat("more than ", options_.max_frames,
                                                    " frames (or ", options_.max_values,
                                                    " values)"));
        }
      }
      p = eol + 1;
      ++line;
    }
    return absl::OkStatus();
  }

  Lexer lex_;
  BvhReadOptions options_;
  BvhClip clip_;
  absl::flat_hash_set<std::string> names_;
};

template <typename T>
void AppendNumber(std::string* out, T value) {
  char buf[64];
  auto [ptr, ec] = std::to_chars(buf, buf + sizeof(buf), value);
  out->append(buf, ptr);
}

void AppendIndent(std::string* out, int depth) { out->append(static_cast<size_t>(depth), '\t'); }

void AppendVec3(std::string* out, const Vec3& v) {
  for (int axis = 0; axis < 3; ++axis) {
    out->push_back(' ');
    AppendNumber(out, v[axis]);
  }
}

void WriteJoint(const BvhSkeleton& skeleton, const std::vector<std::vector<int>>& children,
                int index, int depth, std::string* out) {
  const BvhJoint& joint = skeleton.joints[index];
  AppendIndent(out, depth);
  absl::StrAppend(out, joint.parent < 0 ? "ROOT " : "JOINT ", joint.name, "\n");
  AppendIndent(out, depth);
  out->append("{\n");
  AppendIndent(out, depth + 1);
  out->append("OFFSET");
  AppendVec3(out, joint.offset);
  out->push_back('\n');
  AppendIndent(out, depth + 1);
  absl::StrAppend(out, "CHANNELS ", joint.channels.size());
  for (BvhChannel c : joint.channels) absl::StrAppend(out, " ", BvhChannelName(c));
  out->push_back('\n');
  for (int child : children[index]) WriteJoint(skeleton, children, child, depth + 1, out);
  if (joint.end_site) {
    AppendIndent(out, depth + 1);
    out->append("End Site\n");
    AppendIndent(out, depth + 1);
    out->append("{\n");
    AppendIndent(out, depth + 2);
    out->append("OFFSET");
    AppendVec3(out, *joint.end_site);
    out->push_back('\n');
    AppendIndent(out, depth + 1);
    out->append("}\n");
  }
  AppendIndent(out, depth);
  out->append("}\n");
}

}  // namespace

absl::string_view BvhChannelName(BvhChannel channel) {
  return kChannelNames[static_cast<int>(channel)];
}

int BvhSkeleton::FindJoint(absl::string_view name) const {
  for (size_t i = 0; i < joints.size(); ++i) {
    if (joints[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

absl::StatusOr<BvhClip> ParseBvh(absl::string_view text, absl::string_view source,
                                 const BvhReadOptions& options) {
  return Parser(text, source, options).Parse();
}

absl::StatusOr<BvhClip> ReadBvhFile(const std::string& path, const BvhReadOptions& options) {
  ASSIGN_OR_RETURN(std::string text, ReadFile(path));
  return ParseBvh(text, path, options);
}

std::string WriteBvh(const BvhClip& clip) {
  const BvhSkeleton& skeleton = clip.skeleton;
  std::vector<std::vector<int>> children(skeleton.joints.size());
  for (size_t i = 0; i < skeleton.joints.size(); ++i) {
    if (skeleton.joints[i].parent >= 0) children[skeleton.joints[i].parent].push_back(static_cast<int>(i));
  }
  std::string out = "HIERARCHY\n";
  for (size_t i = 0; i < skeleton.joints.size(); ++i) {
    if (skeleton.joints[i].parent < 0) WriteJoint(skeleton, children, static_cast<int>(i), 0, &out);
  }
  absl::StrAppend(&out, "MOTION\nFrames: ", clip.num_frames, "\nFrame Time: ");
  AppendNumber(&out, clip.frame_time);
  out.push_back('\n');
  out.reserve(out.size() + clip.values.size() * 8);
  const int channels = skeleton.num_channels;
  for (int64_t t = 0; t < clip.num_frames; ++t) {
    for (int c = 0; c < channels; ++c) {
      if (c > 0) out.push_back(' ');
      AppendNumber(&out, clip.values[t * channels + c]);
    }
    out.push_back('\n');
  }
  return out;
}

absl::Status WriteBvhFile(const std::string& path, const BvhClip& clip) {
  return WriteFileAtomically(path, WriteBvh(clip));
}

}  // namespace dtfcn

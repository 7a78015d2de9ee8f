#include "model/io/labels.h"

#include <algorithm>
#include <charconv>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

namespace dtfcn {
namespace {

bool HasWhitespace(absl::string_view s) {
  for (char c : s) {
    if (absl::ascii_isspace(static_cast<unsigned char>(c))) return true;
  }
  return false;
}

bool ParseInt64(absl::string_view s, int64_t* out) {
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), *out);
  return ec == std::errc() && ptr == s.data() + s.size();
}

// Calls fn(line_number, stripped_line) for each line that is not blank or a comment.
template <typename Fn>
absl::Status ForEachContentLine(absl::string_view text, Fn fn) {
  int64_t line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    line = absl::StripAsciiWhitespace(line);
    if (line.empty() || line.front() == '#') continue;
    RETURN_IF_ERROR(fn(line_number, line));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<LabelSet> LabelSet::Create(std::vector<std::string> names) {
  LabelSet set;
  if (names.empty()) return absl::InvalidArgumentError("label set is empty");
  for (size_t i = 0; i < names.size(); ++i) {
    const std::string& name = names[i];
    if (name.empty()) return absl::InvalidArgumentError(absl::StrCat("label ", i, " has an empty name"));
    if (HasWhitespace(name)) {
      return absl::InvalidArgumentError(absl::StrCat("label '", name, "' contains whitespace"));
    }
    if (!set.index_.emplace(name, static_cast<int>(i)).second) {
      return absl::InvalidArgumentError(absl::StrCat("label '", name, "' appears twice"));
    }
  }
  set.names_ = std::move(names);
  return set;
}

int LabelSet::Find(absl::string_view name) const {
  auto it = index_.find(name);
  return it == index_.end() ? -1 : it->second;
}

const std::vector<std::string>& PaperLabelNames() {
  static const auto* names = new std::vector<std::string>{
      "standing",        "left_step",     "right_step",       "begin_left_step",
      "end_left_step",   "begin_right_step", "end_right_step", "reach",
      "retrieve",        "turn"};
  return *names;
}

std::vector<LabeledSegment> FramesToSegments(std::span<const int> frame_labels) {
  std::vector<LabeledSegment> segments;
  for (size_t t = 0; t < frame_labels.size(); ++t) {
    if (segments.empty() || segments.back().label != frame_labels[t]) {
      segments.push_back({static_cast<int64_t>(t), static_cast<int64_t>(t) + 1, frame_labels[t]});
    } else {
      segments.back().end = static_cast<int64_t>(t) + 1;
    }
  }
  return segments;
}

int MostLikelyLabel(std::span<const float> probabilities) {
  int best = 0;
  for (int k = 1; k < static_cast<int>(probabilities.size()); ++k) {
    if (probabilities[k] > probabilities[best]) best = k;
  }
  return best;
}

std::optional<ScoredSegment> SegmentTracker::Add(int64_t frame, int label, float confidence) {
  std::optional<ScoredSegment> closed;
  opened_ = label != label_;
  if (opened_) {
    closed = Close(frame);
    label_ = label;
    start_ = frame;
  }
  confidence_sum_ += confidence;
  return closed;
}

std::optional<ScoredSegment> SegmentTracker::Close(int64_t end) {
  if (label_ < 0) return std::nullopt;
  ScoredSegment s{{start_, end, label_}, confidence_sum_ / static_cast<double>(std::max<int64_t>(end - start_, 1))};
  label_ = -1;
  confidence_sum_ = 0;
  return s;
}

std::vector<ScoredSegment> ScoredSegments(std::span<const int> labels, std::span<const float> confidence) {
  std::vector<ScoredSegment> segments;
  SegmentTracker tracker;
  for (size_t t = 0; t < labels.size(); ++t) {
    if (auto closed = tracker.Add(static_cast<int64_t>(t), labels[t], confidence[t])) segments.push_back(*closed);
  }
  if (auto last = tracker.Close(static_cast<int64_t>(labels.size()))) segments.push_back(*last);
  return segments;
}

absl::StatusOr<std::vector<int>> SegmentsToFrames(std::span<const LabeledSegment> segments,
                                                  int64_t num_frames, int num_labels) {
  std::vector<int> frames;
  frames.reserve(static_cast<size_t>(std::max<int64_t>(num_frames, 0)));
  int64_t next = 0;
  for (size_t i = 0; i < segments.size(); ++i) {
    const LabeledSegment& s = segments[i];
    if (s.start != next) {
      return absl::InvalidArgumentError(absl::StrCat(
          "segment ", i, " starts at frame ", s.start, " but the previous one ended at ", next,
          s.start > next ? " (gap)" : " (overlap)"));
    }
    if (s.end <= s.start) {
      return absl::InvalidArgumentError(
          absl::StrCat("segment ", i, " is empty or reversed: [", s.start, ", ", s.end, ")"));
    }
    if (s.end > num_frames) {
      return absl::InvalidArgumentError(absl::StrCat("segment ", i, " ends at frame ", s.end,
                                                     " past the recording's ", num_frames, " frames"));
    }
    if (s.label < 0 || s.label >= num_labels) {
      return absl::InvalidArgumentError(absl::StrCat("segment ", i, " has label index ", s.label,
                                                     " outside [0, ", num_labels, ")"));
    }
    frames.insert(frames.end(), static_cast<size_t>(s.end - s.start), s.label);
    next = s.end;
  }
  if (next != num_frames) {
    return absl::InvalidArgumentError(absl::StrCat("segments cover frames [0, ", next,
                                                   ") of a recording with ", num_frames, " frames"));
  }
  return frames;
}

absl::StatusOr<std::vector<LabeledSegment>> ParseSegmentsText(absl::string_view text,
                                                              absl::string_view source,
                                                              const LabelSet& labels) {
  std::vector<LabeledSegment> segments;
  RETURN_IF_ERROR(ForEachContentLine(text, [&](int64_t line_number, absl::string_view line) {
    std::vector<absl::string_view> fields =
        absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    auto error = [&](absl::string_view what) {
      return absl::InvalidArgumentError(absl::StrCat(source, ":", line_number, ": ", what));
    };
    if (fields.size() != 3) {
      return error(absl::StrCat("expected '<start> <end> <label>', got ", fields.size(), " fields"));
    }
    LabeledSegment segment;
    if (!ParseInt64(fields[0], &segment.start) || segment.start < 0) {
      return error(absl::StrCat("start frame '", fields[0], "' is not a non-negative integer"));
    }
    if (!ParseInt64(fields[1], &segment.end) || segment.end <= segment.start) {
      return error(absl::StrCat("end frame '", fields[1], "' is not an integer above the start"));
    }
    segment.label = labels.Find(fields[2]);
    if (segment.label < 0) return error(absl::StrCat("unknown label '", fields[2], "'"));
    segments.push_back(segment);
    return absl::OkStatus();
  }));
  return segments;
}

std::string FormatSegmentsText(std::span<const LabeledSegment> segments, const LabelSet& labels) {
  std::string out = "# start end label (end exclusive)\n";
  for (const LabeledSegment& s : segments) {
    absl::StrAppend(&out, s.start, " ", s.end, " ", labels.name(s.label), "\n");
  }
  return out;
}

absl::StatusOr<std::vector<int>> ParseFramesText(absl::string_view text, absl::string_view source,
                                                 const LabelSet& labels) {
  std::vector<int> frames;
  RETURN_IF_ERROR(ForEachContentLine(text, [&](int64_t line_number, absl::string_view line) {
    const int label = labels.Find(line);
    if (label < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(source, ":", line_number, ": unknown label '", line, "'"));
    }
    frames.push_back(label);
    return absl::OkStatus();
  }));
  return frames;
}

std::string FormatFramesText(std::span<const int> frame_labels, const LabelSet& labels) {
  std::string out;
  for (int label : frame_labels) absl::StrAppend(&out, labels.name(label), "\n");
  return out;
}

absl::StatusOr<std::vector<int>> ReadFrameLabelsFile(const std::string& path,
                                                     const LabelSet& labels, int64_t num_frames) {
  ASSIGN_OR_RETURN(std::string text, ReadFile(path, int64_t{1} << 30));
  std::vector<int> frames;
  if (absl::EndsWith(path, ".segments")) {
    ASSIGN_OR_RETURN(std::vector<LabeledSegment> segments, ParseSegmentsText(text, path, labels));
    auto expanded = SegmentsToFrames(segments, num_frames, labels.size());
    if (!expanded.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": ", expanded.status().message()));
    }
    frames = *std::move(expanded);
  } else if (absl::EndsWith(path, ".frames")) {
    ASSIGN_OR_RETURN(frames, ParseFramesText(text, path, labels));
    if (static_cast<int64_t>(frames.size()) != num_frames) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": has ", frames.size(),
                                                     " frame labels for a recording of ",
                                                     num_frames, " frames"));
    }
  } else {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": unknown label file type (expected .segments or .frames)"));
  }
  return frames;
}

}  // namespace dtfcn

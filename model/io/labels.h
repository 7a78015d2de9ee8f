// Label sets, per-frame labels, segment lists, and their text files.
//
// Two file formats, told apart by extension:
//   *.segments  one segment per line: "<start> <end> <label>", end exclusive,
//               frames at the recording's rate; must tile [0, T) in order.
//   *.frames    one label name per line, one line per frame.
// In both, blank lines and lines starting with '#' are ignored.
#ifndef DTFCN_MODEL_IO_LABELS_H_
#define DTFCN_MODEL_IO_LABELS_H_

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/string_view.h"
#include "absl/status/statusor.h"

namespace dtfcn {

// The label of segments of motion unlike a model's training data, which
// the server adds after the model's own labels (model/eval/novelty.h):
// reserved, so no dataset may use it (LoadDataset refuses it).
inline constexpr char kUnknownLabel[] = "unknown";
// The label of frames a take has no data for (a canonical-body model, a
// lower-body point missing: model/encode/body.h); reserved like kUnknownLabel.
inline constexpr char kNoDataLabel[] = "no_data";

// An ordered set of label names; a label's index is its class number.
class LabelSet {
 public:
  // Names must be non-empty, unique and without whitespace.
  static absl::StatusOr<LabelSet> Create(std::vector<std::string> names);
  LabelSet() = default;

  int size() const { return static_cast<int>(names_.size()); }
  const std::string& name(int index) const { return names_[index]; }
  const std::vector<std::string>& names() const { return names_; }
  // Class index of `name`, or -1.
  int Find(absl::string_view name) const;

 private:
  std::vector<std::string> names_;
  absl::flat_hash_map<std::string, int> index_;
};

// The ten labels of the paper, in class order.
const std::vector<std::string>& PaperLabelNames();

struct LabeledSegment {
  int64_t start = 0;  // first frame
  int64_t end = 0;    // one past the last frame
  int label = 0;      // class index
  bool operator==(const LabeledSegment&) const = default;
};

// Maximal runs of equal labels, in order.
std::vector<LabeledSegment> FramesToSegments(std::span<const int> frame_labels);

// The index of the largest of `probabilities` (the first of equal ones).
int MostLikelyLabel(std::span<const float> probabilities);

// A segment with the mean of its frames' confidences.
struct ScoredSegment {
  LabeledSegment span;
  double confidence = 0;
};

// Segments built frame by frame, as a live stream makes its labels final:
// the one definition of a segment and its confidence, shared with
// ScoredSegments for a whole take.
class SegmentTracker {
 public:
  // The next frame (frames come in order). If its label differs from the
  // open run's, that run ends here and is returned, and a new one opens.
  std::optional<ScoredSegment> Add(int64_t frame, int label, float confidence);
  // Whether the last Add opened a run.
  bool opened() const { return opened_; }
  // Ends the open run at `end` (one past its last frame); nullopt if none is open.
  std::optional<ScoredSegment> Close(int64_t end);

 private:
  int label_ = -1;  // of the open run; -1 when none is
  int64_t start_ = 0;
  double confidence_sum_ = 0;
  bool opened_ = false;
};

// The segments of a whole take with their confidences (labels and
// confidence per frame, of equal length).
std::vector<ScoredSegment> ScoredSegments(std::span<const int> labels, std::span<const float> confidence);
// Expands segments to per-frame labels; they must tile [0, num_frames).
absl::StatusOr<std::vector<int>> SegmentsToFrames(std::span<const LabeledSegment> segments,
                                                  int64_t num_frames, int num_labels);

// Parse / format the two file formats. `source` prefixes error messages
// ("<source>:<line>: ...").
absl::StatusOr<std::vector<LabeledSegment>> ParseSegmentsText(absl::string_view text,
                                                              absl::string_view source,
                                                              const LabelSet& labels);
std::string FormatSegmentsText(std::span<const LabeledSegment> segments, const LabelSet& labels);
absl::StatusOr<std::vector<int>> ParseFramesText(absl::string_view text, absl::string_view source,
                                                 const LabelSet& labels);
std::string FormatFramesText(std::span<const int> frame_labels, const LabelSet& labels);

// Reads a *.segments or *.frames file into per-frame labels for a recording
// of num_frames frames; the error names the file and line, or the length mismatch.
absl::StatusOr<std::vector<int>> ReadFrameLabelsFile(const std::string& path,
                                                     const LabelSet& labels, int64_t num_frames);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_IO_LABELS_H_

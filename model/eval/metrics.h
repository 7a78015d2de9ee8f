// Segmentation metrics with the definitions of MS-TCN's evaluation:
// frame accuracy; segmental edit score (1 - Levenshtein distance between the
// label sequences of the runs / the longer run count) x 100, averaged over
// sequences; F1@tau: each predicted run is matched to the unmatched
// ground-truth run of the same label with the highest IoU, a true positive
// when that IoU >= tau; counts are summed over the sequences of a split.
#ifndef DTFCN_MODEL_EVAL_METRICS_H_
#define DTFCN_MODEL_EVAL_METRICS_H_

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "dtfcn/v1/model.pb.h"

namespace dtfcn {

// Percentage of frames where pred == truth (100 for empty sequences).
double FrameAccuracy(std::span<const int> pred, std::span<const int> truth);
// Edit score in [0, 100]; two empty sequences score 100.
double EditScore(std::span<const int> pred, std::span<const int> truth);

// For each boundary of `truth` (a frame whose label differs from the one
// before), the distance in frames to the nearest boundary of `pred` (of any
// labels); -1 for each when `pred` has none. Equal lengths.
std::vector<int64_t> BoundaryOffsets(std::span<const int> pred, std::span<const int> truth);

struct MatchCounts {
  int64_t tp = 0, fp = 0, fn = 0;
  double F1() const;  // in [0, 100]; 0 when there is nothing to match
};
MatchCounts OverlapMatches(std::span<const int> pred, std::span<const int> truth, double iou_threshold);

inline constexpr std::array<double, 3> kOverlapThresholds = {0.10, 0.25, 0.50};

struct ClassScores {
  double precision = 0, recall = 0, f1 = 0;  // percentages
  int64_t support = 0;                       // frames of this class in the truth
};

struct SplitMetrics {
  double frame_accuracy = 0;
  double edit = 0;
  std::array<double, 3> f1{};  // at kOverlapThresholds
  int64_t frames = 0;
  int64_t sequences = 0;
};

// Accumulates the metrics of a split, one sequence at a time.
class MetricsAccumulator {
 public:
  explicit MetricsAccumulator(int num_classes);
  // pred and truth must have equal lengths and labels in [0, num_classes).
  void Add(std::span<const int> pred, std::span<const int> truth);

  SplitMetrics Summary() const;
  std::vector<ClassScores> PerClass() const;
  // confusion()[truth][pred] frame counts.
  const std::vector<std::vector<int64_t>>& confusion() const { return confusion_; }

 private:
  int num_classes_;
  int64_t correct_ = 0, frames_ = 0, sequences_ = 0;
  double edit_sum_ = 0;
  std::array<MatchCounts, 3> matches_{};
  std::vector<std::vector<int64_t>> confusion_;
};

// Confusion matrix and per-class scores as an aligned text table.
std::string FormatConfusion(const MetricsAccumulator& metrics, const std::vector<std::string>& names);

// The cross-validation table: per fold train/test accuracy and segment
// metrics, then mean and standard deviation.
std::string FormatCrossValidation(const v1::CrossValidation& cv);

// The proto form used in cards and reports.
v1::Metrics ToProto(const SplitMetrics& metrics, double loss);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_EVAL_METRICS_H_

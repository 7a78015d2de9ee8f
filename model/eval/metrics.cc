#include "model/eval/metrics.h"

#include <algorithm>

#include "absl/strings/str_format.h"
#include "model/eval/gait_table.h"
#include "model/io/labels.h"

namespace dtfcn {
namespace {

std::vector<int> RunLabels(std::span<const int> frames) {
  std::vector<int> labels;
  for (const LabeledSegment& s : FramesToSegments(frames)) labels.push_back(s.label);
  return labels;
}

size_t Levenshtein(const std::vector<int>& a, const std::vector<int>& b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

}  // namespace

double FrameAccuracy(std::span<const int> pred, std::span<const int> truth) {
  if (truth.empty()) return 100.0;
  int64_t correct = 0;
  for (size_t t = 0; t < truth.size(); ++t) correct += pred[t] == truth[t];
  return 100.0 * static_cast<double>(correct) / static_cast<double>(truth.size());
}

double EditScore(std::span<const int> pred, std::span<const int> truth) {
  const std::vector<int> p = RunLabels(pred), t = RunLabels(truth);
  const size_t longest = std::max(p.size(), t.size());
  if (longest == 0) return 100.0;
  return (1.0 - static_cast<double>(Levenshtein(p, t)) / static_cast<double>(longest)) * 100.0;
}

double MatchCounts::F1() const {
  const double precision = tp + fp > 0 ? static_cast<double>(tp) / static_cast<double>(tp + fp) : 0.0;
  const double recall = tp + fn > 0 ? static_cast<double>(tp) / static_cast<double>(tp + fn) : 0.0;
  return precision + recall > 0 ? 200.0 * precision * recall / (precision + recall) : 0.0;
}

std::vector<int64_t> BoundaryOffsets(std::span<const int> pred, std::span<const int> truth) {
  auto boundaries = [](std::span<const int> labels) {
    std::vector<int64_t> out;
    for (size_t t = 1; t < labels.size(); ++t) {
      if (labels[t] != labels[t - 1]) out.push_back(static_cast<int64_t>(t));
    }
    return out;
  };
  const std::vector<int64_t> p = boundaries(pred);
  std::vector<int64_t> offsets;
  for (int64_t b : boundaries(truth)) {
    int64_t best = -1;
    for (int64_t q : p) {
      if (best < 0 || std::abs(q - b) < best) best = std::abs(q - b);
    }
    offsets.push_back(best);
  }
  return offsets;
}

MatchCounts OverlapMatches(std::span<const int> pred, std::span<const int> truth, double iou_threshold) {
  const std::vector<LabeledSegment> p = FramesToSegments(pred), t = FramesToSegments(truth);
  std::vector<bool> used(t.size(), false);
  MatchCounts counts;
  for (const LabeledSegment& s : p) {
    double best_iou = 0;
    int best = -1;
    for (size_t g = 0; g < t.size(); ++g) {
      if (t[g].label != s.label) continue;
      const int64_t inter = std::min(s.end, t[g].end) - std::max(s.start, t[g].start);
      if (inter <= 0) continue;
      const int64_t uni = std::max(s.end, t[g].end) - std::min(s.start, t[g].start);
      const double iou = static_cast<double>(inter) / static_cast<double>(uni);
      if (iou > best_iou) {
        best_iou = iou;
        best = static_cast<int>(g);
      }
    }
    if (best >= 0 && best_iou >= iou_threshold && !used[best]) {
      ++counts.tp;
      used[best] = true;
    } else {
      ++counts.fp;
    }
  }
  counts.fn = static_cast<int64_t>(std::count(used.begin(), used.end(), false));
  return counts;
}

MetricsAccumulator::MetricsAccumulator(int num_classes)
    : num_classes_(num_classes), confusion_(num_classes, std::vector<int64_t>(num_classes, 0)) {}

void MetricsAccumulator::Add(std::span<const int> pred, std::span<const int> truth) {
  ++sequences_;
  frames_ += static_cast<int64_t>(truth.size());
  for (size_t t = 0; t < truth.size(); ++t) {
    correct_ += pred[t] == truth[t];
    ++confusion_[truth[t]][pred[t]];
  }
  edit_sum_ += EditScore(pred, truth);
  for (size_t i = 0; i < kOverlapThresholds.size(); ++i) {
    const MatchCounts m = OverlapMatches(pred, truth, kOverlapThresholds[i]);
    matches_[i].tp += m.tp;
    matches_[i].fp += m.fp;
    matches_[i].fn += m.fn;
  }
}

SplitMetrics MetricsAccumulator::Summary() const {
  SplitMetrics s;
  s.frames = frames_;
  s.sequences = sequences_;
  s.frame_accuracy = frames_ > 0 ? 100.0 * static_cast<double>(correct_) / static_cast<double>(frames_) : 100.0;
  s.edit = sequences_ > 0 ? edit_sum_ / static_cast<double>(sequences_) : 100.0;
  for (size_t i = 0; i < matches_.size(); ++i) s.f1[i] = matches_[i].F1();
  return s;
}

std::vector<ClassScores> MetricsAccumulator::PerClass() const {
  std::vector<ClassScores> scores(num_classes_);
  for (int k = 0; k < num_classes_; ++k) {
    int64_t predicted = 0, actual = 0;
    for (int o = 0; o < num_classes_; ++o) {
      predicted += confusion_[o][k];
      actual += confusion_[k][o];
    }
    const double tp = static_cast<double>(confusion_[k][k]);
    ClassScores& c = scores[k];
    c.support = actual;
    c.precision = predicted > 0 ? 100.0 * tp / static_cast<double>(predicted) : 0.0;
    c.recall = actual > 0 ? 100.0 * tp / static_cast<double>(actual) : 0.0;
    c.f1 = c.precision + c.recall > 0 ? 2 * c.precision * c.recall / (c.precision + c.recall) : 0.0;
  }
  return scores;
}

std::string FormatConfusion(const MetricsAccumulator& metrics, const std::vector<std::string>& names) {
  std::string out = absl::StrFormat("%-18s", "truth \\ predicted");
  for (size_t k = 0; k < names.size(); ++k) absl::StrAppendFormat(&out, " %6d", k);
  absl::StrAppendFormat(&out, " | %6s %6s %6s %7s\n", "prec", "recall", "F1", "frames");
  const std::vector<ClassScores> scores = metrics.PerClass();
  for (size_t k = 0; k < names.size(); ++k) {
    absl::StrAppendFormat(&out, "%2d %-15s", k, names[k].substr(0, 15));
    for (size_t o = 0; o < names.size(); ++o) absl::StrAppendFormat(&out, " %6d", metrics.confusion()[k][o]);
    absl::StrAppendFormat(&out, " | %6.1f %6.1f %6.1f %7d\n", scores[k].precision, scores[k].recall, scores[k].f1,
                          scores[k].support);
  }
  return out;
}

std::string FormatCrossValidation(const v1::CrossValidation& cv) {
  std::string out = absl::StrFormat("%-6s %9s %9s %7s %7s %7s %7s %8s\n", "fold", "train acc", "test acc", "edit",
                                    "F1@10", "F1@25", "F1@50", "seconds");
  auto row = [&](const std::string& name, const v1::Metrics& train, const v1::Metrics& test, double seconds) {
    absl::StrAppendFormat(&out, "%-6s %8.2f%% %8.2f%% %7.2f %7.2f %7.2f %7.2f %8.1f\n", name, train.frame_accuracy(),
                          test.frame_accuracy(), test.edit_score(), test.f1_at_10(), test.f1_at_25(), test.f1_at_50(),
                          seconds);
  };
  double total = 0;
  for (const v1::FoldResult& f : cv.folds()) {
    row(absl::StrFormat("%d", f.fold() + 1), f.train(), f.test(), f.seconds());
    total += f.seconds();
  }
  row("mean", cv.mean_train(), cv.mean_test(), total);
  absl::StrAppendFormat(&out, "%-6s %8.2f%% %8.2f%% %7.2f %7.2f %7.2f %7.2f\n", "std", cv.std_train().frame_accuracy(),
                        cv.std_test().frame_accuracy(), cv.std_test().edit_score(), cv.std_test().f1_at_10(),
                        cv.std_test().f1_at_25(), cv.std_test().f1_at_50());
  if (const v1::Calibration& c = cv.calibration(); c.temperature() > 0) {
    absl::StrAppendFormat(&out,
                          "calibration: temperature %.3f on %d held-out frames; expected calibration error %.2f%% -> "
                          "%.2f%% (%d bins), NLL %.4f -> %.4f\n",
                          c.temperature(), c.frames(), c.ece_before(), c.ece_after(), c.bins(), c.nll_before(),
                          c.nll_after());
  }
  if (const v1::NoveltyThresholds& n = cv.novelty(); n.frames() > 0 && n.has_unknown_fraction()) {
    absl::StrAppendFormat(&out,
                          "unknown motion: %s threshold at %.0f%% known on %d held-out frames; %.2f%% of them in "
                          "unknown runs (the unknown-motion alert's baseline)\n",
                          n.served_score(), 100 * n.known_fraction(), n.frames(), 100 * n.unknown_fraction());
  }
  if (!cv.gait().trial().empty()) {
    absl::StrAppend(&out, "\nreal walking trials of the test folds, ", FormatGaitTable(GaitTrialsOf(cv)));
  }
  if (cv.mean_provisional_size() > 0) {
    absl::StrAppendFormat(&out, "\nprovisional labels, mean over the test folds:\n%-8s %7s %9s %7s %7s\n", "delay",
                          "frames", "test acc", "edit", "F1@50");
    for (const v1::DelayedMetrics& d : cv.mean_provisional()) {
      absl::StrAppendFormat(&out, "%6.3f s %7d %8.2f%% %7.2f %7.2f\n", d.delay_seconds(), d.delay_frames(),
                            d.test().frame_accuracy(), d.test().edit_score(), d.test().f1_at_50());
    }
  }
  return out;
}

v1::Metrics ToProto(const SplitMetrics& m, double loss) {
  v1::Metrics p;
  p.set_frame_accuracy(m.frame_accuracy);
  p.set_edit_score(m.edit);
  p.set_f1_at_10(m.f1[0]);
  p.set_f1_at_25(m.f1[1]);
  p.set_f1_at_50(m.f1[2]);
  p.set_loss(loss);
  return p;
}

}  // namespace dtfcn

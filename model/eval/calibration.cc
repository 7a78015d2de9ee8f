#include "model/eval/calibration.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace dtfcn {

const std::vector<double>& CalibrationTemperatures() {
  static const auto* grid = [] {
    auto* g = new std::vector<double>;
    for (int k = -16; k <= 24; ++k) g->push_back(std::exp2(k / 8.0));
    return g;
  }();
  return *grid;
}

v1::CalibrationStats NewCalibrationStats() {
  v1::CalibrationStats stats;
  const std::vector<double>& grid = CalibrationTemperatures();
  const int cells = static_cast<int>(grid.size()) * kCalibrationBins;
  stats.mutable_temperatures()->Assign(grid.begin(), grid.end());
  stats.mutable_nll()->Resize(static_cast<int>(grid.size()), 0.0);
  stats.set_bins(kCalibrationBins);
  stats.mutable_bin_frames()->Resize(cells, 0.0);
  stats.mutable_bin_confidence()->Resize(cells, 0.0);
  stats.mutable_bin_correct()->Resize(cells, 0.0);
  return stats;
}

void AddCalibrationFrame(std::span<const float> logits, int label, v1::CalibrationStats* stats) {
  const int top = static_cast<int>(std::max_element(logits.begin(), logits.end()) - logits.begin());
  const double max_logit = logits[top];
  for (int t = 0; t < stats->temperatures_size(); ++t) {
    const double temperature = stats->temperatures(t);
    double sum = 0;  // of exp((z - max) / T): the top label's term is 1
    for (const float z : logits) sum += std::exp((z - max_logit) / temperature);
    const double log_sum = std::log(sum);
    stats->set_nll(t, stats->nll(t) + log_sum - (logits[label] - max_logit) / temperature);
    const double confidence = 1.0 / sum;
    const int bin = std::min(kCalibrationBins - 1, static_cast<int>(confidence * kCalibrationBins));
    const int cell = t * kCalibrationBins + bin;
    stats->set_bin_frames(cell, stats->bin_frames(cell) + 1);
    stats->set_bin_confidence(cell, stats->bin_confidence(cell) + confidence);
    stats->set_bin_correct(cell, stats->bin_correct(cell) + (top == label ? 1 : 0));
  }
  stats->set_frames(stats->frames() + 1);
}

absl::Status AddCalibrationStats(const v1::CalibrationStats& from, v1::CalibrationStats* into) {
  if (from.frames() == 0) return absl::OkStatus();
  if (into->frames() == 0 && into->temperatures_size() == 0) {
    *into = from;
    return absl::OkStatus();
  }
  if (from.temperatures_size() != into->temperatures_size() || from.bins() != into->bins() ||
      !std::equal(from.temperatures().begin(), from.temperatures().end(), into->temperatures().begin())) {
    return absl::InvalidArgumentError("calibration statistics on different temperature grids");
  }
  for (int t = 0; t < from.nll_size(); ++t) into->set_nll(t, into->nll(t) + from.nll(t));
  for (int c = 0; c < from.bin_frames_size(); ++c) {
    into->set_bin_frames(c, into->bin_frames(c) + from.bin_frames(c));
    into->set_bin_confidence(c, into->bin_confidence(c) + from.bin_confidence(c));
    into->set_bin_correct(c, into->bin_correct(c) + from.bin_correct(c));
  }
  into->set_frames(into->frames() + from.frames());
  return absl::OkStatus();
}

double ExpectedCalibrationError(const v1::CalibrationStats& stats, int t) {
  if (stats.frames() == 0) return 0;
  double error = 0;
  for (int b = 0; b < stats.bins(); ++b) {
    const int cell = t * stats.bins() + b;
    error += std::abs(stats.bin_correct(cell) - stats.bin_confidence(cell));  // = n * |acc - conf|
  }
  return 100.0 * error / static_cast<double>(stats.frames());
}

v1::Calibration FitTemperature(const v1::CalibrationStats& stats) {
  v1::Calibration fit;
  if (stats.frames() == 0 || stats.nll_size() == 0) return fit;
  const auto& nll = stats.nll();
  const int best = static_cast<int>(std::min_element(nll.begin(), nll.end()) - nll.begin());
  const auto one = std::find(stats.temperatures().begin(), stats.temperatures().end(), 1.0);
  const int unscaled = static_cast<int>(one - stats.temperatures().begin());
  const double frames = static_cast<double>(stats.frames());
  fit.set_temperature(stats.temperatures(best));
  fit.set_bins(stats.bins());
  fit.set_frames(stats.frames());
  fit.set_ece_after(ExpectedCalibrationError(stats, best));
  fit.set_nll_after(nll[best] / frames);
  if (one != stats.temperatures().end()) {
    fit.set_ece_before(ExpectedCalibrationError(stats, unscaled));
    fit.set_nll_before(nll[unscaled] / frames);
  }
  return fit;
}

void ClearFoldStatistics(v1::CrossValidation* cv) {
  for (v1::FoldResult& fold : *cv->mutable_folds()) {
    fold.clear_calibration_stats();
    fold.clear_novelty_stats();
  }
}

double SoftmaxTemperature(const v1::ModelCard& card) {
  const double t = card.cross_validation().calibration().temperature();
  return t > 0 ? t : 1.0;
}

}  // namespace dtfcn

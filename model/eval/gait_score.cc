#include "model/eval/gait_score.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <tuple>

#include "absl/strings/match.h"

namespace dtfcn {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Pairs of one foot, nearest first, each event in at most one pair; adds the
// matches at each tolerance and the errors at the largest to `score`.
void MatchFoot(const std::vector<double>& truth, const std::vector<double>& predicted, EventScore* score) {
  for (size_t k = 0; k < kGaitTolerances.size(); ++k) {
    std::vector<std::tuple<double, size_t, size_t>> pairs;  // |error|, true index, predicted index
    for (size_t i = 0; i < truth.size(); ++i) {
      for (size_t j = 0; j < predicted.size(); ++j) {
        const double d = std::abs(predicted[j] - truth[i]);
        if (d <= kGaitTolerances[k] + 1e-9) pairs.emplace_back(d, i, j);
      }
    }
    std::sort(pairs.begin(), pairs.end());
    std::vector<char> true_used(truth.size(), 0), predicted_used(predicted.size(), 0);
    for (const auto& [d, i, j] : pairs) {
      if (true_used[i] || predicted_used[j]) continue;
      true_used[i] = predicted_used[j] = 1;
      ++score->matched[k];
      if (k + 1 == kGaitTolerances.size()) score->errors_s.push_back(predicted[j] - truth[i]);
    }
  }
}

EventScore ScoreKind(const std::array<std::vector<double>, 2>& truth, const std::array<std::vector<double>, 2>& predicted,
                     double span_begin, double span_end) {
  EventScore score;
  for (int foot = 0; foot < 2; ++foot) {
    std::vector<double> inside;
    for (double t : predicted[foot]) {
      if (t >= span_begin && t <= span_end) inside.push_back(t);
    }
    score.truth += static_cast<int64_t>(truth[foot].size());
    score.predicted += static_cast<int64_t>(inside.size());
    MatchFoot(truth[foot], inside, &score);
  }
  return score;
}

std::vector<double> AbsErrors(const std::vector<double>& errors) {
  std::vector<double> out;
  for (double e : errors) out.push_back(std::abs(e));
  return out;
}

}  // namespace

void EventScore::Add(const EventScore& other) {
  truth += other.truth;
  predicted += other.predicted;
  for (size_t k = 0; k < matched.size(); ++k) matched[k] += other.matched[k];
  errors_s.insert(errors_s.end(), other.errors_s.begin(), other.errors_s.end());
}

double EventScore::Recall(int tolerance) const {
  return truth > 0 ? static_cast<double>(matched[tolerance]) / static_cast<double>(truth) : kNaN;
}

double EventScore::Precision(int tolerance) const {
  return predicted > 0 ? static_cast<double>(matched[tolerance]) / static_cast<double>(predicted) : kNaN;
}

double EventScore::MedianAbsError() const {
  std::vector<double> a = AbsErrors(errors_s);
  if (a.empty()) return kNaN;
  std::sort(a.begin(), a.end());
  const size_t n = a.size();
  return n % 2 == 1 ? a[n / 2] : 0.5 * (a[n / 2 - 1] + a[n / 2]);
}

double EventScore::MeanAbsError() const {
  const std::vector<double> a = AbsErrors(errors_s);
  return a.empty() ? kNaN : std::accumulate(a.begin(), a.end(), 0.0) / static_cast<double>(a.size());
}

double EventScore::Bias() const {
  return errors_s.empty() ? kNaN
                          : std::accumulate(errors_s.begin(), errors_s.end(), 0.0) / static_cast<double>(errors_s.size());
}

void GaitScore::Add(const GaitScore& other) {
  strikes.Add(other.strikes);
  offs.Add(other.offs);
}

GaitScore ScoreGait(const FootEvents& truth, const FootEvents& predicted) {
  double first = std::numeric_limits<double>::infinity(), last = -first;
  for (const auto* kind : {&truth.strikes, &truth.offs}) {
    for (const std::vector<double>& times : *kind) {
      for (double t : times) first = std::min(first, t), last = std::max(last, t);
    }
  }
  const double widen = kGaitTolerances.back();
  return {ScoreKind(truth.strikes, predicted.strikes, first - widen, last + widen),
          ScoreKind(truth.offs, predicted.offs, first - widen, last + widen)};
}

FootEvents StrikesFromLabels(const std::vector<int>& labels, const std::vector<std::string>& label_names,
                             double time_of_first_frame, double rate) {
  // The foot whose step a label names: 0 left, 1 right, -1 none.
  std::vector<int> foot_of(label_names.size(), -1);
  for (size_t k = 0; k < label_names.size(); ++k) {
    if (absl::StrContains(label_names[k], "left_step")) foot_of[k] = 0;
    if (absl::StrContains(label_names[k], "right_step")) foot_of[k] = 1;
  }
  FootEvents out;
  for (size_t t = 1; t < labels.size(); ++t) {
    const int before = labels[t - 1], now = labels[t];
    if (before < 0 || now < 0 || before == now) continue;
    if (static_cast<size_t>(before) >= foot_of.size()) continue;
    const int foot = foot_of[static_cast<size_t>(before)];
    if (foot >= 0) out.strikes[foot].push_back(time_of_first_frame + static_cast<double>(t) / rate);
  }
  return out;
}

}  // namespace dtfcn

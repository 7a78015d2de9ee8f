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

// The foot whose step each label names ("left_step", "begin_left_step", ...): 0 left, 1 right, -1 none.
std::vector<int> FootOfLabels(const std::vector<std::string>& label_names) {
  std::vector<int> foot_of(label_names.size(), -1);
  for (size_t k = 0; k < label_names.size(); ++k) {
    if (absl::StrContains(label_names[k], "left_step")) foot_of[k] = 0;
    if (absl::StrContains(label_names[k], "right_step")) foot_of[k] = 1;
  }
  return foot_of;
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

double Median(std::vector<double> values) {
  if (values.empty()) return kNaN;
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 == 1 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

double EventScore::MedianAbsError() const { return Median(AbsErrors(errors_s)); }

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

FootEvents StrikesFromProbabilities(const std::vector<float>& probabilities, const std::vector<char>& no_data,
                                    const std::vector<std::string>& label_names, double time_of_first_frame,
                                    double rate, double source_rate) {
  const std::vector<int> foot_of = FootOfLabels(label_names);
  const int64_t k = static_cast<int64_t>(label_names.size());
  const int64_t frames = k > 0 ? static_cast<int64_t>(probabilities.size()) / k : 0;
  std::vector<int> labels(static_cast<size_t>(frames));
  for (int64_t t = 0; t < frames; ++t) {
    const float* row = probabilities.data() + t * k;
    labels[t] = static_cast<int>(std::max_element(row, row + k) - row);
    if (static_cast<size_t>(t) < no_data.size() && no_data[t]) labels[t] = -1;
  }
  // A label's weight in frame t, its foot's step labels summed.
  auto weight = [&](int label, int64_t t) {
    const float* row = probabilities.data() + t * k;
    if (foot_of[label] < 0) return static_cast<double>(row[label]);
    double sum = 0;
    for (int64_t j = 0; j < k; ++j) sum += foot_of[j] == foot_of[label] ? row[j] : 0.0f;
    return sum;
  };
  FootEvents out;
  for (int64_t t = 1; t < frames; ++t) {
    const int before = labels[t - 1], now = labels[t];
    if (before < 0 || now < 0 || before == now) continue;
    const int foot = foot_of[before];
    if (foot < 0 || foot_of[now] == foot) continue;
    // Where the foot's step gives way: its margin over the next label, from
    // frame t - 1 to frame t, crosses zero (half-way if it does not).
    const double was = weight(before, t - 1) - weight(now, t - 1), is = weight(before, t) - weight(now, t);
    const double crossing = was > 0 && is < 0 ? was / (was - is) : 0.5;
    out.strikes[foot].push_back(time_of_first_frame + (static_cast<double>(t - 1) + crossing) / rate +
                                0.5 / source_rate);
  }
  return out;
}

}  // namespace dtfcn

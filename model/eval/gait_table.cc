#include "model/eval/gait_table.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace dtfcn {
namespace {

constexpr double kMs = 1000.0;

// "R16 R50 P50 median bias" of one kind of event ("-" for a figure without its counts).
std::string Figures(const v1::GaitEventMetrics& e) {
  if (e.truth() == 0) return absl::StrFormat("%-30s", "(none marked)");
  const auto share = [](double x) { return std::isnan(x) ? std::string("-") : absl::StrFormat("%.2f", x); };
  const auto ms = [](double x) { return std::isnan(x) ? std::string("-") : absl::StrFormat("%.0f", x); };
  return absl::StrFormat("%4s %4s %4s %6s %6s   ", share(e.recall_16ms()), share(e.recall_50ms()),
                         share(e.precision_50ms()), ms(e.median_abs_error_ms()), ms(e.bias_ms()));
}

void AppendRows(const v1::GaitTrialMetrics& t, std::string* out) {
  const std::string events = absl::StrFormat("%d+%d", t.model_strikes().truth(), t.zeni_offs().truth());
  // The model's step labels mark strikes only.
  absl::StrAppendFormat(out, "%-44s %-7s %-6s %s %s\n", t.trial(), events, "model", Figures(t.model_strikes()),
                        "(not predicted)");
  absl::StrAppendFormat(out, "%-44s %-7s %-6s %s %s\n", "", "", "hybrid", Figures(t.hybrid_strikes()),
                        "(not predicted)");
  absl::StrAppendFormat(out, "%-44s %-7s %-6s %s %s\n", "", "", "Zeni", Figures(t.zeni_strikes()),
                        Figures(t.zeni_offs()));
}

}  // namespace

v1::GaitEventMetrics ToProto(const EventScore& score) {
  v1::GaitEventMetrics m;
  m.set_truth(score.truth);
  m.set_predicted(score.predicted);
  m.set_matched_16ms(score.matched[0]);
  m.set_matched_50ms(score.matched[1]);
  for (double e : score.errors_s) m.add_errors_ms(kMs * e);
  m.set_recall_16ms(score.Recall(0));
  m.set_recall_50ms(score.Recall(1));
  m.set_precision_16ms(score.Precision(0));
  m.set_precision_50ms(score.Precision(1));
  m.set_median_abs_error_ms(kMs * score.MedianAbsError());
  m.set_mean_abs_error_ms(kMs * score.MeanAbsError());
  m.set_bias_ms(kMs * score.Bias());
  return m;
}

EventScore FromProto(const v1::GaitEventMetrics& m) {
  EventScore score;
  score.truth = m.truth();
  score.predicted = m.predicted();
  score.matched = {m.matched_16ms(), m.matched_50ms()};
  for (double e : m.errors_ms()) score.errors_s.push_back(e / kMs);
  return score;
}

v1::GaitTrialMetrics GaitTrialToProto(const std::string& trial, const GaitTrialScores& scores,
                                      const GaitTrialEvents& events) {
  v1::GaitTrialMetrics t;
  t.set_trial(trial);
  *t.mutable_model_strikes() = ToProto(scores.model.strikes);
  *t.mutable_zeni_strikes() = ToProto(scores.zeni.strikes);
  *t.mutable_zeni_offs() = ToProto(scores.zeni.offs);
  *t.mutable_hybrid_strikes() = ToProto(scores.hybrid.strikes);
  auto times = [](const std::array<std::vector<double>, 2>& feet, v1::FootEventTimes* out) {
    out->mutable_left_s()->Add(feet[0].begin(), feet[0].end());
    out->mutable_right_s()->Add(feet[1].begin(), feet[1].end());
  };
  times(events.lab.strikes, t.mutable_lab_strikes());
  times(events.lab.offs, t.mutable_lab_offs());
  times(events.model.strikes, t.mutable_model_strike_times());
  times(events.zeni.strikes, t.mutable_zeni_strike_times());
  times(events.zeni.offs, t.mutable_zeni_off_times());
  times(events.hybrid.strikes, t.mutable_hybrid_strike_times());
  return t;
}

std::vector<const v1::GaitTrialMetrics*> GaitTrialsOf(const v1::CrossValidation& cv) {
  std::vector<const v1::GaitTrialMetrics*> trials;
  for (const v1::FoldResult& f : cv.folds()) {
    for (const v1::GaitTrialMetrics& t : f.gait_trials()) trials.push_back(&t);
  }
  return trials;
}

v1::GaitTrialMetrics PoolGaitTrials(const std::vector<const v1::GaitTrialMetrics*>& trials) {
  EventScore model, zeni_strikes, zeni_offs, hybrid;
  for (const v1::GaitTrialMetrics* t : trials) {
    model.Add(FromProto(t->model_strikes()));
    hybrid.Add(FromProto(t->hybrid_strikes()));
    zeni_strikes.Add(FromProto(t->zeni_strikes()));
    zeni_offs.Add(FromProto(t->zeni_offs()));
  }
  v1::GaitTrialMetrics pooled;
  pooled.set_trial(absl::StrCat("pooled (", trials.size(), " trials)"));
  *pooled.mutable_model_strikes() = ToProto(model);
  *pooled.mutable_zeni_strikes() = ToProto(zeni_strikes);
  *pooled.mutable_zeni_offs() = ToProto(zeni_offs);
  *pooled.mutable_hybrid_strikes() = ToProto(hybrid);
  return pooled;
}

std::string FormatGaitTable(const std::vector<const v1::GaitTrialMetrics*>& trials) {
  std::string out =
      "gait events against the lab's: matched one-to-one per foot; R16/R50 recall at +-16/+-50 ms, P50 precision "
      "at +-50 ms inside the labelled span; median |error| and bias (negative: early) in ms of the pairs at +-50 ms\n";
  absl::StrAppendFormat(&out, "%-44s %-7s %-6s %-30s %s\n", "trial", "events", "by",
                        "strikes: R16  R50  P50 median bias", "foot-offs: R16  R50  P50 median bias");
  for (const v1::GaitTrialMetrics* t : trials) AppendRows(*t, &out);
  if (trials.size() > 1) AppendRows(PoolGaitTrials(trials), &out);
  return out;
}

}  // namespace dtfcn

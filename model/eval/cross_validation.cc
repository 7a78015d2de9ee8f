#include "model/eval/cross_validation.h"

#include <torch/torch.h>

#include <cmath>

#include "absl/strings/str_cat.h"
#include "model/encode/body.h"
#include "model/eval/calibration.h"
#include "model/eval/evaluate.h"
#include "model/eval/gait_table.h"
#include "model/eval/gait_trials.h"
#include "model/eval/novelty.h"
#include "model/train/fine_tune.h"
#include "model/util/status_macros.h"

namespace dtfcn {
namespace {

// RunFold without its outermost exception boundary.
absl::StatusOr<v1::FoldResult> TrainAndEvaluateFold(const Dataset& dataset, const TrainOptions& options, int fold,
                                                    const ProgressCallback& progress, ModelBundle* bundle) {
  ASSIGN_OR_RETURN(const FoldData d, PrepareFold(dataset, options, fold));
  ASSIGN_OR_RETURN(TrainedFold trained, TrainFold(d, dataset, progress));
  ASSIGN_OR_RETURN(v1::FoldResult result, EvaluateFold(d, dataset, &trained.bundle, trained.seconds));
  if (bundle != nullptr) {
    *bundle = std::move(trained.bundle);
  } else {
    RETURN_IF_ERROR(ScoreGaitTrialsOfFold(dataset, d.test, std::move(trained.bundle), &result));
  }
  return result;
}

}  // namespace

absl::StatusOr<v1::FoldResult> RunFold(const Dataset& dataset, const TrainOptions& options, int fold,
                                       const ProgressCallback& progress, ModelBundle* bundle) {
  // The epoch loop and the evaluation catch LibTorch's errors with their own
  // messages; this catches the rest (data preparation, the card), so no
  // exception of model code reaches a service's thread.
  try {
    if (!options.init_from.empty() && options.parent == nullptr) {
      TrainOptions adopted = options;
      Dataset aligned = dataset;
      RETURN_IF_ERROR(AdoptParent(&adopted, &aligned));
      return RunFold(aligned, adopted, fold, progress, bundle);
    }
    if (options.body == kCanonicalBody) {
      TrainOptions completed = options;
      RETURN_IF_ERROR(CompleteTrainOptions(&completed));
      const bool upper_body_optional = completed.training.upper_body_dropout() > 0;
      ASSIGN_OR_RETURN(const Dataset canonical, OnCanonicalBody(dataset, upper_body_optional));
      TrainOptions mapped = options;
      if (options.replay != nullptr) {
        ASSIGN_OR_RETURN(Dataset replay, OnCanonicalBody(*options.replay, upper_body_optional));
        mapped.replay = std::make_shared<const Dataset>(std::move(replay));
      }
      return TrainAndEvaluateFold(canonical, mapped, fold, progress, bundle);
    }
    RETURN_IF_ERROR(CheckOneSkeleton(dataset));
    return TrainAndEvaluateFold(dataset, options, fold, progress, bundle);
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("training failed: ", e.what_without_backtrace()));
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("training failed: ", e.what()));
  }
}

void AggregateFolds(v1::CrossValidation* cv) {
  auto aggregate = [&](auto get, v1::Metrics* mean, v1::Metrics* stddev) {
    using Field = double (v1::Metrics::*)() const;
    using Setter = void (v1::Metrics::*)(double);
    const std::pair<Field, Setter> fields[] = {
        {&v1::Metrics::frame_accuracy, &v1::Metrics::set_frame_accuracy},
        {&v1::Metrics::edit_score, &v1::Metrics::set_edit_score},
        {&v1::Metrics::f1_at_10, &v1::Metrics::set_f1_at_10},
        {&v1::Metrics::f1_at_25, &v1::Metrics::set_f1_at_25},
        {&v1::Metrics::f1_at_50, &v1::Metrics::set_f1_at_50},
        {&v1::Metrics::loss, &v1::Metrics::set_loss}};
    const int n = cv->folds_size();
    if (n == 0) return;
    for (const auto& [field, setter] : fields) {
      double sum = 0, sq = 0;
      for (const v1::FoldResult& f : cv->folds()) sum += (get(f).*field)();
      const double m = sum / n;
      for (const v1::FoldResult& f : cv->folds()) sq += ((get(f).*field)() - m) * ((get(f).*field)() - m);
      (mean->*setter)(m);
      (stddev->*setter)(std::sqrt(sq / n));
    }
  };
  aggregate([](const v1::FoldResult& f) -> const v1::Metrics& { return f.train(); }, cv->mutable_mean_train(),
            cv->mutable_std_train());
  aggregate([](const v1::FoldResult& f) -> const v1::Metrics& { return f.test(); }, cv->mutable_mean_test(),
            cv->mutable_std_test());
  // Temperature scaling on every fold's held-out frames; not fitted if a
  // fold with test takes has no statistics (a result of an older release).
  cv->clear_calibration();
  v1::CalibrationStats pooled;
  bool complete = true;
  for (const v1::FoldResult& f : cv->folds()) {
    complete = complete && (f.test_sequences().empty() || f.calibration_stats().frames() > 0);
    complete = complete && AddCalibrationStats(f.calibration_stats(), &pooled).ok();
  }
  if (complete) *cv->mutable_calibration() = FitTemperature(pooled);
  // Novelty thresholds likewise, over every fold's held-out scores.
  cv->clear_novelty();
  std::vector<const v1::NoveltyStats*> novelty;
  bool scored = true;
  for (const v1::FoldResult& f : cv->folds()) {
    if (f.test_sequences().empty()) continue;
    scored = scored && f.novelty_stats().frames() > 0;
    novelty.push_back(&f.novelty_stats());
  }
  if (scored && !novelty.empty()) {
    if (auto thresholds = FitNoveltyThresholds(novelty, kKnownFraction); thresholds.ok()) {
      *cv->mutable_novelty() = *std::move(thresholds);
    }
  }
  // Real walking trials of every fold, pooled.
  cv->clear_gait();
  const std::vector<const v1::GaitTrialMetrics*> trials = GaitTrialsOf(*cv);
  if (!trials.empty()) *cv->mutable_gait() = PoolGaitTrials(trials);
  // Provisional labels: the same delays in every fold (one TrainingParams).
  cv->clear_mean_provisional();
  int delays = cv->folds_size() > 0 ? cv->folds(0).provisional_size() : 0;
  for (const v1::FoldResult& f : cv->folds()) delays = std::min(delays, f.provisional_size());
  for (int i = 0; i < delays; ++i) {
    v1::DelayedMetrics* mean = cv->add_mean_provisional();
    mean->set_delay_seconds(cv->folds(0).provisional(i).delay_seconds());
    mean->set_delay_frames(cv->folds(0).provisional(i).delay_frames());
    v1::Metrics unused_std;
    aggregate([i](const v1::FoldResult& f) -> const v1::Metrics& { return f.provisional(i).test(); },
              mean->mutable_test(), &unused_std);
  }
}

absl::StatusOr<CrossValidationOutcome> RunCrossValidation(const Dataset& dataset, const TrainOptions& raw_options,
                                                          const ProgressCallback& progress) {
  TrainOptions options = raw_options;
  Dataset aligned;
  const Dataset* data = &dataset;
  if (!options.init_from.empty() && options.parent == nullptr) {  // adopted once for every fold
    aligned = dataset;
    RETURN_IF_ERROR(AdoptParent(&options, &aligned));
    data = &aligned;
  }
  RETURN_IF_ERROR(CompleteTrainOptions(&options));
  CrossValidationOutcome outcome;
  for (int fold = 0; fold < options.training.folds(); ++fold) {
    ASSIGN_OR_RETURN(v1::FoldResult result, RunFold(*data, options, fold, progress));
    *outcome.cross_validation.add_folds() = std::move(result);
  }
  AggregateFolds(&outcome.cross_validation);
  if (options.training.final_fit()) {
    ModelBundle bundle;
    RETURN_IF_ERROR(RunFold(*data, options, -1, progress, &bundle).status());
    *bundle.card.mutable_cross_validation() = outcome.cross_validation;
    ClearFoldStatistics(bundle.card.mutable_cross_validation());
    outcome.final_model = std::move(bundle);
  }
  return outcome;
}

}  // namespace dtfcn

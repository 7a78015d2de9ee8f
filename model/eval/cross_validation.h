// k-fold cross-validation: each fold trained (model/train) and then
// evaluated (evaluate.h), the folds pooled, and the final fit.
#ifndef DTFCN_MODEL_EVAL_CROSS_VALIDATION_H_
#define DTFCN_MODEL_EVAL_CROSS_VALIDATION_H_

#include <optional>

#include "absl/status/statusor.h"
#include "dtfcn/v1/model.pb.h"
#include "model/io/dataset.h"
#include "model/package/package.h"
#include "model/train/train.h"

namespace dtfcn {

// Trains on every sequence not in the fold's test block and evaluates both
// splits. `fold` = -1 trains on all sequences (the final fit) and evaluates
// on the training data. If `bundle` is set, the trained model is returned there.
absl::StatusOr<v1::FoldResult> RunFold(const Dataset& dataset, const TrainOptions& options, int fold,
                                       const ProgressCallback& progress, ModelBundle* bundle = nullptr);

// Mean and population standard deviation of the folds' metrics.
void AggregateFolds(v1::CrossValidation* cv);

struct CrossValidationOutcome {
  v1::CrossValidation cross_validation;
  std::optional<ModelBundle> final_model;  // when training.final_fit
};

// Runs every fold, then the final fit if asked. The final model's card has
// the architecture, labels, joints, rate, normalisation, training
// parameters, CV metrics and dataset fingerprint filled in.
absl::StatusOr<CrossValidationOutcome> RunCrossValidation(const Dataset& dataset, const TrainOptions& options,
                                                          const ProgressCallback& progress);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_EVAL_CROSS_VALIDATION_H_

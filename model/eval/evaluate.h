// A trained network's figures on labelled takes: a fold's on its own
// training and test takes (with the statistics its card and the
// cross-validation pool: calibration, novelty, provisional labels), and a
// published model's on any dataset (`dtfcn-trainer eval`).
#ifndef DTFCN_MODEL_EVAL_EVALUATE_H_
#define DTFCN_MODEL_EVAL_EVALUATE_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "dtfcn/v1/model.pb.h"
#include "model/eval/metrics.h"
#include "model/io/dataset.h"
#include "model/package/package.h"
#include "model/train/train.h"

namespace dtfcn {

// The fold's metrics on its training and test takes; fits the novelty model
// of `trained`'s card on its training frames and gathers the test takes'
// calibration and novelty statistics, and the provisional labels' metrics
// at training.provisional_delay_seconds (run by the streaming engine).
absl::StatusOr<v1::FoldResult> EvaluateFold(const FoldData& fold, const Dataset& dataset, ModelBundle* trained,
                                            double training_seconds);

struct EvaluateOptions {
  // Canonical-body models: every take's upper body (chest .. wrists) marked
  // absent, as a lower-body marker set gives it; what that costs is the
  // difference to the same evaluation without it.
  bool without_upper_body = false;
};

// Evaluates a bundle on sequences of a dataset (all when `indices` is empty).
absl::StatusOr<MetricsAccumulator> EvaluateBundle(const ModelBundle& bundle, const Dataset& dataset,
                                                  const std::vector<int>& indices,
                                                  const EvaluateOptions& options = {});

// How well a bundle's novelty scores tell frames of classes it never saw
// from those it knows, on a labelled dataset: a class is novel if the model
// has no label of its name or it is in `novel_labels`. Per novel class and
// score (NoveltyScoreNames()): AUROC and the false-positive rate at 95 %
// true positives. With the served score, its threshold and runs of
// options.min_unknown_frames (UnknownRun; 0 = the server's run length): the frames
// flagged `unknown`, and the accuracy on known frames without and with
// flagging (a flagged frame counts as wrong).
struct NoveltyReport {
  float threshold = 0;         // the one flagged with
  float pooled_threshold = 0;  // the folds' own (the served one is scaled to the model)
  int min_unknown_frames = 0;
  std::vector<std::string> scores, novel_classes;
  std::vector<std::vector<double>> auroc, fpr_at_95;  // [novel class][score]
  int64_t known_frames = 0, known_flagged = 0;
  std::vector<int64_t> novel_frames, novel_flagged;  // [novel class]
  double known_accuracy = 0, known_accuracy_flagged = 0;  // percent
};
struct NoveltyEvalOptions {
  int min_unknown_frames = 0;     // frames above the threshold before unknown; 0: as served
  int window = 1;                 // trailing mean of the scores over this many frames
  bool pooled_threshold = false;  // flag with the folds' pooled threshold, not the served one
};
absl::StatusOr<NoveltyReport> EvaluateNovelty(const ModelBundle& bundle, const Dataset& dataset,
                                              const std::vector<std::string>& novel_labels,
                                              const NoveltyEvalOptions& options = {});

}  // namespace dtfcn

#endif  // DTFCN_MODEL_EVAL_EVALUATE_H_

// Training and k-fold cross-validation of the segmentation networks.
//
// Non-randomised k-fold CV as in the paper: fold i tests on the i-th
// contiguous block of sequences (dataset order) and trains on the rest.
// Normalisation is fitted on each fold's training sequences only. Sequences
// of a batch are zero-padded and masked, so padding affects neither the loss
// nor the metrics. Each fold checkpoints after every epoch (weights,
// optimiser state, RNG state) and resumes from its checkpoint to exactly the
// result of an uninterrupted run.
#ifndef DTFCN_MODEL_TRAIN_TRAIN_H_
#define DTFCN_MODEL_TRAIN_TRAIN_H_

#include <atomic>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "dtfcn/v1/model.pb.h"
#include "model/encode/encode.h"
#include "model/eval/metrics.h"
#include "model/io/dataset.h"
#include "model/package/package.h"

namespace dtfcn {

enum class LabelNoise {
  kFrameFlips,      // the chosen fraction of frames get a different random label
  kBoundaryJitter,  // every boundary moves by up to the fraction of its shorter neighbour
};

struct TrainOptions {
  // name and hyper-parameters; num_joints and num_classes come from the data.
  v1::ArchitectureConfig architecture;
  // epochs, batch_size, learning_rate, weight_decay, seed, folds,
  // label_noise, smoothing_weight, threads, final_fit. Zero = default.
  v1::TrainingParams training;
  LabelNoise noise_kind = LabelNoise::kFrameFlips;
  BodyFrame body_frame = BodyFrame::kBodyFrame;
  // Frame rate to train at (the data is resampled); 0 = the dataset's.
  double frame_rate = 0;
  // Per-fold checkpoints go here when set; a run finds and resumes them.
  std::string checkpoint_dir;
  // "" = the dataset's own joints; kCanonicalBody = every take mapped onto
  // the canonical body by the built-in skeleton map that fits it (the card records it).
  std::string body;
  // When set and true, training stops before its next batch: the epoch in
  // progress is dropped (the checkpoint stays that of the last whole epoch,
  // so a run again resumes exactly) and RunFold returns CANCELLED.
  const std::atomic<bool>* interrupt = nullptr;
};

// training.upper_body_dropout when unset and the body is canonical: a
// quarter of the takes of each epoch train as lower-body marker sets.
inline constexpr float kDefaultUpperBodyDropout = 0.25f;

// Fills zero fields with defaults (100 epochs, batch 4, lr 1e-3, 7 folds,
// 2 threads, seed 1, upper_body_dropout above) and checks ranges;
// INVALID_ARGUMENT naming the field.
absl::Status CompleteTrainOptions(TrainOptions* options);

struct EpochReport {
  int fold = 0;   // 0-based; == folds for the final fit
  int folds = 0;
  int epoch = 0;  // 1-based
  int epochs = 0;
  double loss = 0;
  double accuracy = 0;  // on the (possibly noisy) training labels, percent
  double seconds = 0;
  bool resumed = false;  // restored from a checkpoint, not trained now
};
// Return false to stop the run (it then fails with CANCELLED).
using ProgressCallback = std::function<bool(const EpochReport&)>;

// "fold 2/7 epoch 3/100 loss 0.4321 acc 87.65% 1.23s" ("final fit" for the
// final fit; " (from checkpoint)" when resumed): the one epoch line of the
// service log, run-fold and local training.
std::string FormatEpochLine(const EpochReport& report);

// Corrupted copy of a training sequence's labels (deterministic for `seed`).
// kFrameFlips changes exactly round(fraction x T) frames to another label.
std::vector<int> ApplyLabelNoise(const std::vector<int>& labels, double fraction, LabelNoise kind, int num_classes,
                                 uint64_t seed);

// The test sequence indices of `fold` of `folds` over n sequences.
std::vector<int> FoldTestSequences(int n, int folds, int fold);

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

// Converts evaluation results to the proto form used in cards and reports.
v1::Metrics ToProto(const SplitMetrics& metrics, double loss);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_TRAIN_TRAIN_H_

// Training one fold of the segmentation networks (cross-validation, which
// trains and then evaluates every fold, is model/eval/cross_validation.h).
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
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "dtfcn/v1/model.pb.h"
#include "model/encode/encode.h"
#include "model/io/dataset.h"
#include "model/package/package.h"
#include "model/util/random.h"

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
  // Fine-tuning (fine_tune.h): the published package (REPO/NAME/VERSION)
  // whose weights training starts from; empty = fresh random weights.
  std::string init_from;
  // That package, loaded by AdoptParent, which also made the fields above
  // the parent's; its weights and normalisation are the starting point.
  std::shared_ptr<const ModelBundle> parent;
  // Fine-tuning: takes every fold also trains on (never tests on), e.g. some
  // of the parent's own data, so that the model keeps the motions the new
  // data lacks. AdoptParent maps its labels onto the parent's too.
  std::shared_ptr<const Dataset> replay;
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

// The frames of a take one training pass uses.
struct FrameWindow {
  int64_t first = 0, frames = 0;
};
// With probability `share` (training.crop_share), a random window of half
// to all of a take's `frames` (any start); else the whole take.
FrameWindow TrainingWindow(int64_t frames, double share, Rng& rng);

// The test sequence indices of `fold` of `folds` over n sequences.
std::vector<int> FoldTestSequences(int n, int folds, int fold);

// A take encoded for the network, at the training rate.
struct EncodedTake {
  std::vector<float> image;  // the motion image [3, joints, frames], row-major
  int joints = 0;
  int64_t frames = 0;
  std::vector<int> labels;  // clean labels, one per frame
};

// OK when every take can be resampled to `rate` (CheckResampling); else
// INVALID_ARGUMENT naming the take.
absl::Status CheckDatasetResampling(const Dataset& dataset, double rate);
// The takes `indices` of the dataset, resampled to `rate`.
std::vector<Motion> Resampled(const Dataset& dataset, const std::vector<int>& indices, double rate);
// `motions` are the takes `indices`, already at `rate`; encoded with `stats`.
std::vector<EncodedTake> EncodeTakes(const Dataset& dataset, const std::vector<int>& indices,
                                     const std::vector<Motion>& motions, const NormalizationStats& stats, double rate);

// A take on the canonical body as training and evaluation read it: its gaps
// resolved as the server resolves them (ResolveCanonicalGaps: upper-body gaps
// absent for a model that takes that, refused when absent throughout for one
// that does not), and its frames without data at either end cut off, labels
// with them. Frames without data inside the take stay bridged.
absl::Status ResolveTrainingGaps(bool upper_body_optional, LabeledSequence* seq);
// The dataset with every take mapped onto the canonical body; errors name the take.
absl::StatusOr<Dataset> OnCanonicalBody(const Dataset& dataset, bool upper_body_optional);

// One fold's data, ready to train on: completed options, the split, the
// normalisation fitted on the training takes, encoded takes, noisy labels.
struct FoldData {
  TrainOptions options;  // completed, with the architecture sized for the dataset
  int fold = 0;          // -1: the final fit on everything
  double rate = 0;       // the training frame rate
  std::vector<int> train, test;  // sequence indices
  NormalizationStats stats;
  // train_set: the training takes, then options.replay's (fine-tuning).
  std::vector<EncodedTake> train_set, test_set;
  std::vector<std::vector<int>> train_labels;  // with label noise; test and replay labels stay clean
  // Per training take, the train_set indices of its variants (augment.h): the
  // take first, then its mirror image and time-stretched copies when asked.
  // An epoch trains on one of each.
  std::vector<std::vector<int>> train_variants;
};
// `dataset` has one skeleton (or is on the canonical body already).
absl::StatusOr<FoldData> PrepareFold(const Dataset& dataset, const TrainOptions& options, int fold);

// A fold's trained network with the card that describes it (architecture,
// labels, joints, rate, normalisation, training parameters, dataset), and
// the seconds its epochs took.
struct TrainedFold {
  ModelBundle bundle;
  double seconds = 0;
};
// Trains the fold's network, resuming from and writing the fold's checkpoint
// where options.checkpoint_dir is set; CANCELLED when `progress` or
// options.interrupt stops it; INTERNAL for LibTorch's errors.
absl::StatusOr<TrainedFold> TrainFold(const FoldData& fold, const Dataset& dataset, const ProgressCallback& progress);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_TRAIN_TRAIN_H_

// Per-frame novelty: how unlike the training data a frame is, by signals
// other than how low the classifier's top probability is (a confident wrong
// answer is the failure to catch). Higher scores are more novel.
//
//   mahalanobis   min over classes of the Mahalanobis distance of the last
//                 hidden layer to the class mean, one covariance shared by
//                 the classes, fitted on the training frames (Lee et al. 2018)
//   energy        -T log sum exp(logits / T) (Liu et al. 2020)
//   input_range   how far the frame's encoded input lies outside the [0, 1]
//                 box its training normalisation maps the training data to
//   max_softmax   1 - the top probability: the baseline the others must beat
//
// Thresholds come from held-out folds (NoveltyStats quantiles); a run of
// frames above the threshold becomes `unknown` (UnknownRun).
#ifndef DTFCN_MODEL_EVAL_NOVELTY_H_
#define DTFCN_MODEL_EVAL_NOVELTY_H_

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "dtfcn/v1/model.pb.h"
#include "model/io/labels.h"

namespace dtfcn {

// The scores above, in that order (the index of a score in NoveltyStats).
const std::vector<std::string>& NoveltyScoreNames();
enum NoveltyScoreIndex { kMahalanobisScore = 0, kEnergyScore, kInputRangeScore, kMaxSoftmaxScore, kNumNoveltyScores };
// The one the server flags `unknown` frames with, chosen on the benchmark in
// model/README.md ("Unknown motion").
inline constexpr char kServedNoveltyScore[] = "mahalanobis";
// Held-out frames the threshold lets pass as known.
inline constexpr double kKnownFraction = 0.95;

// Accumulates hidden vectors by class, then fits the shared-covariance
// Gaussian. Sums in double; a small ridge keeps the covariance invertible.
class GaussianFit {
 public:
  explicit GaussianFit(int num_classes) : num_classes_(num_classes), counts_(num_classes, 0) {}
  // The first vector sets the width; labels outside [0, num_classes) are skipped.
  void Add(std::span<const float> hidden, int label);
  int64_t frames() const { return frames_; }
  // INVALID_ARGUMENT without frames.
  absl::StatusOr<v1::NoveltyModel> Fit() const;

 private:
  int num_classes_, channels_ = 0;
  int64_t frames_ = 0;
  std::vector<int64_t> counts_;   // [K]
  std::vector<double> sums_;      // [K][C]
  std::vector<double> scatter_;   // [C][C], sum of h h^T
};

// The Mahalanobis score of a fitted model, frame by frame.
class MahalanobisScorer {
 public:
  // INVALID_ARGUMENT if the model's sizes do not fit `channels`.
  static absl::StatusOr<MahalanobisScorer> Create(const v1::NoveltyModel& model, int channels);
  int channels() const { return channels_; }
  // `hidden`: `channels` floats of one frame. Uses no allocation.
  float Score(const float* hidden, float* scratch) const;  // scratch: `channels` floats

 private:
  int channels_ = 0;
  std::vector<float> whitening_;  // [C][C] lower triangular
  std::vector<float> means_;      // [classes][C]
};

// Scores of logits of one frame at temperature `temperature` (> 0).
float EnergyScore(std::span<const float> logits, double temperature);
float MaxSoftmaxScore(std::span<const float> logits, double temperature);
// Summed distance of the encoded features outside [0, 1].
float InputRangeScore(std::span<const float> column);

// Quantiles of each score's frame values (scores[i] for NoveltyScoreNames()[i]).
v1::NoveltyStats SummarizeNoveltyScores(const std::vector<std::vector<float>>& scores);
// Every score's threshold at `known_fraction` over the folds' pooled
// frames (each fold's quantiles weighted by its frames); where every fold
// has its served_train_quantile, the served score's served_scale; where
// every fold has its served_unknown_fraction, the held-out unknown fraction,
// each fold at the threshold its own model would serve. INVALID_ARGUMENT if
// the folds disagree on the scores or have no frames.
absl::StatusOr<v1::NoveltyThresholds> FitNoveltyThresholds(std::span<const v1::NoveltyStats* const> folds,
                                                            double known_fraction);
// The `fraction` quantile of `values` (linear between order statistics); 0 if empty.
float ScoreQuantile(std::vector<float> values, double fraction);
// The served score's kKnownFraction quantile over a model's own training
// frames (`scores` as for SummarizeNoveltyScores): NoveltyModel.train_quantile
// and NoveltyStats.served_train_quantile.
float ServedTrainQuantile(const std::vector<std::vector<float>>& scores);

// Fills stats->served_unknown_fraction: with each quantile of the served
// score as the threshold, the fraction of the frames that UnknownRun with
// `min_frames` flags. `scores` and `stats` as for SummarizeNoveltyScores;
// the frames are takes one after another, take i ending before take_ends[i].
void AddServedUnknownFractions(const std::vector<std::vector<float>>& scores, std::span<const size_t> take_ends,
                               int min_frames, v1::NoveltyStats* stats);
// The served score's pooled threshold; false if the thresholds do not name it.
bool ServedThreshold(const v1::NoveltyThresholds& thresholds, float* threshold);
// The threshold a model with this training-frame quantile serves:
// served_scale x train_quantile, or the pooled threshold where either is 0.
float ScaledThreshold(const v1::NoveltyThresholds& thresholds, float pooled, float train_quantile);

// Replaces each value by the mean of it and the `window` - 1 before it (fewer
// at the start): a causal smoothing of a take's scores. window <= 1: no change.
void TrailingMean(int window, std::vector<float>* values);

// Area under the ROC curve of telling novel frames from known ones by score
// (ties count half), and the fraction of known frames flagged at the
// threshold that flags `tpr` of the novel ones.
double Auroc(std::span<const float> known, std::span<const float> novel);
double FalsePositiveRateAt(std::span<const float> known, std::span<const float> novel, double tpr);

// Frame t is unknown once the score has been above the threshold for
// `min_frames` frames in a row, t included: causal, so a stream decides
// each frame the moment its score is known, exactly as Segment does.
class UnknownRun {
 public:
  UnknownRun(float threshold, int min_frames) : threshold_(threshold), min_frames_(min_frames < 1 ? 1 : min_frames) {}
  bool Next(float score) {
    run_ = score > threshold_ ? run_ + 1 : 0;
    return run_ >= min_frames_;
  }

 private:
  float threshold_;
  int min_frames_;
  int64_t run_ = 0;
};

// Unknown frames form segments labelled kUnknownLabel (model/io/labels.h),
// after the model's own labels.
// How long the served score must stay above its threshold before frames are
// unknown, and that in frames at a model rate (at least 1).
inline constexpr double kMinUnknownSeconds = 0.5;
int MinUnknownFrames(double model_rate);

// How a version flags unknown frames: its served score, threshold (scaled
// to the model, ScaledThreshold) and run length; `pooled_threshold` is the
// folds' own, for comparison.
struct ServedNovelty {
  MahalanobisScorer scorer;
  float threshold = 0;
  float pooled_threshold = 0;
  int min_frames = 1;
};
// nullopt for a card without a novelty model or thresholds (trained before
// novelty scores, or without held-out folds); INVALID_ARGUMENT if they do
// not fit together.
absl::StatusOr<std::optional<ServedNovelty>> ServedNoveltyOf(const v1::ModelCard& card);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_EVAL_NOVELTY_H_

#include "model/eval/evaluate.h"

#include <torch/torch.h>

#include <atomic>
#include <limits>
#include <span>
#include <thread>

#include "absl/strings/str_cat.h"
#include "model/encode/body.h"
#include "model/eval/calibration.h"
#include "model/eval/novelty.h"
#include "model/nets/networks.h"
#include "model/stream/stream_engine.h"
#include "model/util/crash_point.h"
#include "model/util/status_macros.h"

namespace dtfcn {
namespace {

using torch::Tensor;

// A view of the take's motion image, [3, J, T] (no copy).
Tensor ImageOf(const EncodedTake& e) {
  return torch::from_blob(const_cast<float*>(e.image.data()), {3, e.joints, e.frames}, torch::kFloat32);
}

// What Evaluate also gathers, where asked.
struct EvaluationExtras {
  v1::CalibrationStats* calibration = nullptr;
  // The last hidden layer's vectors by class, under these labels (one vector per example).
  GaussianFit* gaussian = nullptr;
  const std::vector<std::vector<int>>* gaussian_labels = nullptr;
  // Every frame's novelty scores, [score][frame] (NoveltyScoreNames() order).
  const MahalanobisScorer* scorer = nullptr;
  std::vector<std::vector<float>>* novelty_scores = nullptr;
  // Where each example's frames end in novelty_scores.
  std::vector<size_t>* take_ends = nullptr;
};

// Every novelty score of every frame of one take.
void AddNoveltyScores(const EncodedTake& e, const Tensor& logits, const Tensor& hidden, const MahalanobisScorer& scorer,
                      std::vector<std::vector<float>>* scores) {
  scores->resize(kNumNoveltyScores);
  const Tensor h = hidden[0].transpose(0, 1).contiguous();           // [T, C]
  const Tensor z = logits[0].transpose(0, 1).contiguous();           // [T, K]
  const Tensor x = ImageOf(e).reshape({-1, e.frames}).transpose(0, 1).contiguous();  // [T, 3J]
  const int64_t c = h.size(1), k = z.size(1), f = x.size(1);
  std::vector<float> scratch(c);
  for (int64_t t = 0; t < h.size(0); ++t) {
    const std::span<const float> frame_logits(z.data_ptr<float>() + t * k, k);
    (*scores)[kMahalanobisScore].push_back(scorer.Score(h.data_ptr<float>() + t * c, scratch.data()));
    (*scores)[kEnergyScore].push_back(EnergyScore(frame_logits, 1.0));
    (*scores)[kInputRangeScore].push_back(InputRangeScore({x.data_ptr<float>() + t * f, static_cast<size_t>(f)}));
    (*scores)[kMaxSoftmaxScore].push_back(MaxSoftmaxScore(frame_logits, 1.0));
  }
}

// Per-sequence evaluation, each sequence alone (no padding), in eval mode;
// also the mean loss and the extras, where asked.
MetricsAccumulator Evaluate(Network& net, const std::vector<EncodedTake>& examples, int num_classes, double* loss,
                            const EvaluationExtras& extras = {}) {
  torch::NoGradGuard no_grad;
  net.module()->eval();
  MetricsAccumulator metrics(num_classes);
  double loss_sum = 0;
  int64_t frames = 0;
  for (size_t i = 0; i < examples.size(); ++i) {
    const EncodedTake& e = examples[i];
    Tensor hidden;
    const bool wants_hidden = extras.gaussian != nullptr || extras.novelty_scores != nullptr;
    const Tensor image = ImageOf(e).unsqueeze(0);
    Tensor logits = wants_hidden ? net.ForwardWithHidden(image, Tensor(), &hidden) : net.Forward(image, Tensor());
    Tensor y = torch::tensor(std::vector<int64_t>(e.labels.begin(), e.labels.end()), torch::kLong).unsqueeze(0);
    loss_sum += torch::nn::functional::cross_entropy(logits, y,
                                                     torch::nn::functional::CrossEntropyFuncOptions().reduction(torch::kSum))
                    .item<double>();
    frames += static_cast<int64_t>(e.labels.size());
    Tensor pred = logits.argmax(1)[0].to(torch::kInt32).contiguous();
    std::vector<int> p(pred.data_ptr<int>(), pred.data_ptr<int>() + pred.numel());
    metrics.Add(p, e.labels);
    if (extras.calibration != nullptr) {
      const Tensor rows = logits[0].transpose(0, 1).contiguous();  // [T, K]
      const float* z = rows.data_ptr<float>();
      for (size_t t = 0; t < e.labels.size(); ++t) {
        AddCalibrationFrame(std::span<const float>(z + t * num_classes, num_classes), e.labels[t], extras.calibration);
      }
    }
    if (extras.gaussian != nullptr) {
      const Tensor rows = hidden[0].transpose(0, 1).contiguous();  // [T, C]
      const std::vector<int>& labels = (*extras.gaussian_labels)[i];
      const int64_t c = rows.size(1);
      for (size_t t = 0; t < labels.size(); ++t) {
        extras.gaussian->Add({rows.data_ptr<float>() + t * c, static_cast<size_t>(c)}, labels[t]);
      }
    }
    if (extras.novelty_scores != nullptr) {
      AddNoveltyScores(e, logits, hidden, *extras.scorer, extras.novelty_scores);
      if (extras.take_ends != nullptr) extras.take_ends->push_back(extras.novelty_scores->front().size());
    }
  }
  if (loss != nullptr) *loss = frames > 0 ? loss_sum / static_cast<double>(frames) : 0;
  return metrics;
}

// Test metrics of the labels a stream hands out before they are final, at
// each of TrainingParams.provisional_delay_seconds: the fold's model run by
// the streaming engine over each test take, frame by frame.
absl::Status EvaluateProvisional(const FoldData& d, const Dataset& dataset, const ModelBundle& trained,
                                 v1::FoldResult* result) {
  const auto& seconds = d.options.training.provisional_delay_seconds();
  if (seconds.empty() || d.test.empty()) return absl::OkStatus();
  ASSIGN_OR_RETURN(const std::shared_ptr<const StreamingModel> model, StreamingModel::Create(trained));
  std::vector<int64_t> delays;
  for (const double s : seconds) delays.push_back(WholeFrames(s, d.rate));
  const std::vector<Motion> motions = Resampled(dataset, d.test, d.rate);
  // The engine's per-frame products are small: intra-op threads only wait
  // on each other there (7x slower at 2 threads). One thread per product, as
  // the server runs it, and the takes side by side instead.
  const int threads = d.options.training.threads();
  SetIntraOpThreads(1);
  std::vector<absl::StatusOr<std::vector<std::vector<int>>>> per_take(motions.size());
  std::atomic<size_t> next{0};
  std::vector<std::thread> workers;
  for (int w = 0; w < threads; ++w) {
    workers.emplace_back([&] {
      for (size_t i; (i = next++) < motions.size();) per_take[i] = LabelsAtDelays(model, motions[i], delays);
    });
  }
  for (std::thread& w : workers) w.join();
  SetIntraOpThreads(threads);
  std::vector<MetricsAccumulator> metrics(delays.size(), MetricsAccumulator(dataset.labels.size()));
  for (size_t i = 0; i < motions.size(); ++i) {
    RETURN_IF_ERROR(per_take[i].status());
    for (size_t k = 0; k < delays.size(); ++k) metrics[k].Add((*per_take[i])[k], d.test_set[i].labels);
  }
  for (size_t k = 0; k < delays.size(); ++k) {
    v1::DelayedMetrics* delayed = result->add_provisional();
    delayed->set_delay_seconds(seconds[static_cast<int>(k)]);
    delayed->set_delay_frames(delays[k]);
    *delayed->mutable_test() = ToProto(metrics[k].Summary(), 0);
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<v1::FoldResult> EvaluateFold(const FoldData& d, const Dataset& dataset, ModelBundle* trained,
                                            double training_seconds) {
  v1::FoldResult result;
  result.set_fold(d.fold);
  Network& net = *trained->network;
  const int num_classes = dataset.labels.size();
  try {
    ThrowPoint("fold.evaluate");
    double train_loss = 0, test_loss = 0;
    // The Gaussian is fitted under the labels the network was trained with.
    GaussianFit gaussian(num_classes);
    const MetricsAccumulator train_metrics = Evaluate(
        net, d.train_set, num_classes, &train_loss, {.gaussian = &gaussian, .gaussian_labels = &d.train_labels});
    *result.mutable_train() = ToProto(train_metrics.Summary(), train_loss);
    ASSIGN_OR_RETURN(*trained->card.mutable_novelty(), gaussian.Fit());
    ASSIGN_OR_RETURN(const MahalanobisScorer scorer,
                     MahalanobisScorer::Create(trained->card.novelty(), trained->card.novelty().hidden_channels()));
    // How the model's own training frames score: the scale its threshold is set on.
    std::vector<std::vector<float>> train_scores;
    Evaluate(net, d.train_set, num_classes, nullptr, {.scorer = &scorer, .novelty_scores = &train_scores});
    trained->card.mutable_novelty()->set_train_quantile(ServedTrainQuantile(train_scores));
    if (!d.test_set.empty()) {
      std::vector<std::vector<float>> scores;
      std::vector<size_t> take_ends;
      *result.mutable_calibration_stats() = NewCalibrationStats();
      const MetricsAccumulator test_metrics = Evaluate(net, d.test_set, num_classes, &test_loss,
                                                       {.calibration = result.mutable_calibration_stats(),
                                                        .scorer = &scorer,
                                                        .novelty_scores = &scores,
                                                        .take_ends = &take_ends});
      *result.mutable_novelty_stats() = SummarizeNoveltyScores(scores);
      AddServedUnknownFractions(scores, take_ends, MinUnknownFrames(d.rate), result.mutable_novelty_stats());
      result.mutable_novelty_stats()->set_served_train_quantile(trained->card.novelty().train_quantile());
      *result.mutable_test() = ToProto(test_metrics.Summary(), test_loss);
      RETURN_IF_ERROR(EvaluateProvisional(d, dataset, *trained, &result));
    }
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("evaluation failed: ", e.what_without_backtrace()));
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("evaluation failed: ", e.what()));
  }
  for (int i : d.test) result.add_test_sequences(i);
  result.set_seconds(training_seconds);
  return result;
}

namespace {

// The sequences `indices` (all when empty) on the bundle's body, at its rate,
// encoded with its normalisation; labels stay the dataset's.
absl::StatusOr<std::vector<EncodedTake>> BundleExamples(const ModelBundle& bundle, const Dataset& dataset,
                                                    const std::vector<int>& indices,
                                                    const EvaluateOptions& options = {}) {
  if (options.without_upper_body && bundle.card.body() != kCanonicalBody) {
    return absl::InvalidArgumentError("without_upper_body is for models of the canonical body");
  }
  std::vector<int> chosen = indices;
  if (chosen.empty()) {
    for (size_t i = 0; i < dataset.sequences.size(); ++i) chosen.push_back(static_cast<int>(i));
  }
  const std::vector<std::string> joints(bundle.card.joint_names().begin(), bundle.card.joint_names().end());
  Dataset mapped;
  mapped.frame_rate = dataset.frame_rate;
  mapped.labels = dataset.labels;
  std::vector<int> positions;
  for (int i : chosen) {
    LabeledSequence seq = dataset.sequences[i];
    ASSIGN_OR_RETURN(seq.motion, MapToModelBody(seq.motion, bundle.card.body(), joints, nullptr));
    if (bundle.card.body() == kCanonicalBody) {
      const bool upper_body_optional = bundle.card.training().upper_body_dropout() > 0;
      if (absl::Status s = ResolveTrainingGaps(upper_body_optional, &seq); !s.ok()) {
        return absl::InvalidArgumentError(absl::StrCat(seq.motion_path, ": ", s.message()));
      }
    }
    if (options.without_upper_body) {
      Motion& m = seq.motion;
      for (int j = 0; j < m.num_joints(); ++j) {
        const auto& points = CanonicalPoints();
        if (std::find(points.begin(), points.begin() + kLowerBodyPoints, m.joint_names[j]) !=
            points.begin() + kLowerBodyPoints) {
          continue;
        }
        for (int64_t t = 0; t < m.num_frames; ++t) {
          float* p = m.positions.data() + (t * m.num_joints() + j) * 3;
          p[0] = p[1] = p[2] = std::numeric_limits<float>::quiet_NaN();
        }
      }
    }
    positions.push_back(static_cast<int>(mapped.sequences.size()));
    mapped.sequences.push_back(std::move(seq));
  }
  const double rate = bundle.card.frame_rate();
  RETURN_IF_ERROR(CheckDatasetResampling(mapped, rate));
  return EncodeTakes(mapped, positions, Resampled(mapped, positions, rate), bundle.stats, rate);
}

}  // namespace

absl::StatusOr<MetricsAccumulator> EvaluateBundle(const ModelBundle& bundle, const Dataset& dataset,
                                                  const std::vector<int>& indices, const EvaluateOptions& options) {
  if (dataset.labels.names() !=
      std::vector<std::string>(bundle.card.label_names().begin(), bundle.card.label_names().end())) {
    return absl::InvalidArgumentError("the dataset's label names differ from the model's");
  }
  ASSIGN_OR_RETURN(const std::vector<EncodedTake> examples, BundleExamples(bundle, dataset, indices, options));
  try {
    return Evaluate(*bundle.network, examples, bundle.card.label_names_size(), nullptr);
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("evaluation failed: ", e.what_without_backtrace()));
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("evaluation failed: ", e.what()));
  }
}

absl::StatusOr<NoveltyReport> EvaluateNovelty(const ModelBundle& bundle, const Dataset& dataset,
                                              const std::vector<std::string>& novel_labels,
                                              const NoveltyEvalOptions& options) {
  // Dataset class -> model class, or -1 for a novel one (unknown to the model, or named).
  const std::vector<std::string> model_labels(bundle.card.label_names().begin(), bundle.card.label_names().end());
  NoveltyReport report;
  report.scores = NoveltyScoreNames();
  std::vector<int> to_model(dataset.labels.size(), -1), to_novel(dataset.labels.size(), -1);
  for (int c = 0; c < dataset.labels.size(); ++c) {
    const std::string& name = dataset.labels.names()[c];
    const auto known = std::find(model_labels.begin(), model_labels.end(), name);
    const bool named = std::find(novel_labels.begin(), novel_labels.end(), name) != novel_labels.end();
    if (known != model_labels.end() && !named) {
      to_model[c] = static_cast<int>(known - model_labels.begin());
    } else {
      to_novel[c] = static_cast<int>(report.novel_classes.size());
      report.novel_classes.push_back(name);
    }
  }
  for (const std::string& name : novel_labels) {
    if (std::find(dataset.labels.names().begin(), dataset.labels.names().end(), name) == dataset.labels.names().end()) {
      return absl::InvalidArgumentError(absl::StrCat("the dataset has no label '", name, "'"));
    }
  }
  ASSIGN_OR_RETURN(const std::optional<ServedNovelty> served_novelty, ServedNoveltyOf(bundle.card));
  if (!served_novelty) {
    return absl::FailedPreconditionError(
        "the model has no novelty model or threshold (trained before novelty scores, or without held-out folds)");
  }
  report.pooled_threshold = served_novelty->pooled_threshold;
  report.threshold = options.pooled_threshold ? served_novelty->pooled_threshold : served_novelty->threshold;
  report.min_unknown_frames = options.min_unknown_frames > 0 ? options.min_unknown_frames : served_novelty->min_frames;
  ASSIGN_OR_RETURN(const std::vector<EncodedTake> examples, BundleExamples(bundle, dataset, {}));
  std::vector<std::vector<float>> known(kNumNoveltyScores);
  std::vector<std::vector<std::vector<float>>> novel(report.novel_classes.size(),
                                                     std::vector<std::vector<float>>(kNumNoveltyScores));
  report.novel_frames.assign(report.novel_classes.size(), 0);
  report.novel_flagged.assign(report.novel_classes.size(), 0);
  const int served = static_cast<int>(std::find(report.scores.begin(), report.scores.end(), kServedNoveltyScore) -
                                      report.scores.begin());
  int64_t known_right = 0, known_right_flagged = 0;
  try {
    torch::NoGradGuard no_grad;
    for (const EncodedTake& e : examples) {
      Tensor hidden;
      const Tensor logits = bundle.network->ForwardWithHidden(ImageOf(e).unsqueeze(0), Tensor(), &hidden);
      std::vector<std::vector<float>> scores;
      AddNoveltyScores(e, logits, hidden, served_novelty->scorer, &scores);
      for (std::vector<float>& s : scores) TrailingMean(options.window, &s);
      const Tensor pred = logits.argmax(1)[0].to(torch::kInt32).contiguous();
      UnknownRun run(report.threshold, report.min_unknown_frames);
      for (size_t t = 0; t < e.labels.size(); ++t) {
        const bool unknown = run.Next(scores[served][t]);
        const int c = e.labels[t];
        if (to_model[c] >= 0) {
          ++report.known_frames;
          report.known_flagged += unknown;
          const bool right = pred.data_ptr<int>()[t] == to_model[c];
          known_right += right;
          known_right_flagged += right && !unknown;
          for (int s = 0; s < kNumNoveltyScores; ++s) known[s].push_back(scores[s][t]);
        } else {
          ++report.novel_frames[to_novel[c]];
          report.novel_flagged[to_novel[c]] += unknown;
          for (int s = 0; s < kNumNoveltyScores; ++s) novel[to_novel[c]][s].push_back(scores[s][t]);
        }
      }
    }
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("evaluation failed: ", e.what_without_backtrace()));
  }
  if (report.known_frames == 0) return absl::InvalidArgumentError("the dataset has no frames of a known class");
  report.known_accuracy = 100.0 * known_right / report.known_frames;
  report.known_accuracy_flagged = 100.0 * known_right_flagged / report.known_frames;
  for (size_t n = 0; n < report.novel_classes.size(); ++n) {
    report.auroc.emplace_back();
    report.fpr_at_95.emplace_back();
    for (int s = 0; s < kNumNoveltyScores; ++s) {
      report.auroc.back().push_back(Auroc(known[s], novel[n][s]));
      report.fpr_at_95.back().push_back(FalsePositiveRateAt(known[s], novel[n][s], 0.95));
    }
  }
  return report;
}

}  // namespace dtfcn

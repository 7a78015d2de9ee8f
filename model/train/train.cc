#include "model/train/train.h"

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <optional>
#include <span>
#include <sstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "model/encode/body.h"
#include "model/encode/encode.h"
#include "model/eval/calibration.h"
#include "model/eval/novelty.h"
#include "model/stream/stream_engine.h"
#include "model/util/clock.h"
#include "model/util/crash_point.h"
#include "model/util/file_util.h"
#include "model/util/random.h"
#include "model/util/sha256.h"
#include "model/util/status_macros.h"
#include "model/util/version.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;
using torch::Tensor;

constexpr int64_t kIgnore = -100;  // label of padded frames

// One sequence at the training rate, ready for the network.
struct Example {
  Tensor image;             // [3, J, T]
  std::vector<int> labels;  // clean labels at the training rate
};

double TrainingRate(const Dataset& dataset, const TrainOptions& options) {
  return options.frame_rate > 0 ? options.frame_rate : dataset.frame_rate;
}

// The sequences `indices` of the dataset at the training rate.
std::vector<Motion> Resampled(const Dataset& dataset, const std::vector<int>& indices, double rate) {
  std::vector<Motion> motions;
  motions.reserve(indices.size());
  for (int i : indices) motions.push_back(ResampleMotion(dataset.sequences[i].motion, rate));
  return motions;
}

// `motions` are the sequences `indices`, already at `rate`.
std::vector<Example> Encode(const Dataset& dataset, const std::vector<int>& indices, const std::vector<Motion>& motions,
                            const NormalizationStats& stats, double rate) {
  std::vector<Example> examples;
  examples.reserve(indices.size());
  for (size_t k = 0; k < indices.size(); ++k) {
    MotionImage image = EncodeMotion(motions[k], stats);
    Example e;
    e.image = torch::from_blob(image.data.data(), {3, image.joints, image.frames}, torch::kFloat32).clone();
    e.labels = ResampleLabels(dataset.sequences[indices[k]].labels, dataset.frame_rate, rate, motions[k].num_frames);
    examples.push_back(std::move(e));
  }
  return examples;
}

absl::StatusOr<NormalizationStats> FitStats(const std::vector<Motion>& motions, const std::vector<std::string>& joints,
                                            const TrainOptions& options) {
  std::vector<const Motion*> pointers;
  for (const Motion& m : motions) pointers.push_back(&m);
  ASSIGN_OR_RETURN(NormalizationStats layout, DefaultStatsLayout(joints, options.body_frame));
  return FitNormalization(pointers, std::move(layout));
}

}  // namespace

std::vector<int> ApplyLabelNoise(const std::vector<int>& labels, double fraction, LabelNoise kind, int num_classes,
                                 uint64_t seed) {
  Rng rng(seed);
  std::vector<int> out = labels;
  if (fraction <= 0 || labels.empty()) return out;
  if (kind == LabelNoise::kFrameFlips) {
    const int64_t flips = std::llround(fraction * static_cast<double>(labels.size()));
    std::vector<int> order(labels.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
    rng.Shuffle(order);
    for (int64_t i = 0; i < flips; ++i) {
      const int t = order[i];
      out[t] = (labels[t] + rng.UniformInt(1, num_classes - 1)) % num_classes;  // always a different label
    }
    return out;
  }
  // Boundary jitter: move each boundary by up to fraction x its shorter neighbour.
  const std::vector<LabeledSegment> segments = FramesToSegments(labels);
  for (size_t s = 1; s < segments.size(); ++s) {
    const int64_t shorter = std::min(segments[s - 1].end - segments[s - 1].start, segments[s].end - segments[s].start);
    const int reach = static_cast<int>(std::floor(fraction * static_cast<double>(shorter)));
    if (reach == 0) continue;
    const int64_t shift = rng.UniformInt(-reach, reach);
    const int64_t boundary = segments[s].start;
    for (int64_t t = std::min(boundary, boundary + shift); t < std::max(boundary, boundary + shift); ++t) {
      out[t] = shift > 0 ? segments[s - 1].label : segments[s].label;
    }
  }
  return out;
}

namespace {

struct Batch {
  Tensor x, mask, y;
};

// `absent_upper` (per member, or empty): members whose upper body is marked
// absent (kAbsentFeature on the rows after the lower body), as a lower-body
// marker set gives it.
Batch Collate(const std::vector<Example>& examples, const std::vector<std::vector<int>>& labels,
              const std::vector<int>& members, const std::vector<char>& absent_upper = {}) {
  int64_t longest = 0;
  for (int m : members) longest = std::max(longest, examples[m].image.size(2));
  const int64_t n = static_cast<int64_t>(members.size()), j = examples[members[0]].image.size(1);
  Batch b{torch::zeros({n, 3, j, longest}), torch::zeros({n, 1, longest}), torch::full({n, longest}, kIgnore, torch::kLong)};
  for (int64_t i = 0; i < n; ++i) {
    const Example& e = examples[members[i]];
    const int64_t t = e.image.size(2);
    b.x[i].narrow(2, 0, t).copy_(e.image);
    if (!absent_upper.empty() && absent_upper[i]) {
      b.x[i].narrow(1, kLowerBodyPoints, j - kLowerBodyPoints).narrow(2, 0, t).fill_(kAbsentFeature);
    }
    b.mask[i].narrow(1, 0, t).fill_(1.0);
    const std::vector<int>& y = labels[members[i]];
    b.y[i].narrow(0, 0, t).copy_(torch::tensor(std::vector<int64_t>(y.begin(), y.end()), torch::kLong));
  }
  return b;
}

// MS-TCN's truncated MSE over neighbouring log-probabilities, on real frames.
Tensor SmoothingLoss(const Tensor& logits, const Tensor& mask) {
  const int64_t t = logits.size(2);
  if (t < 2) return torch::zeros({}, logits.options());
  Tensor lp = torch::log_softmax(logits, 1);
  Tensor diff = lp.narrow(2, 1, t - 1) - lp.narrow(2, 0, t - 1).detach();
  Tensor mse = torch::clamp(diff * diff, 0, 16);
  Tensor pairs = mask.narrow(2, 1, t - 1) * mask.narrow(2, 0, t - 1);
  return (mse * pairs).sum() / (pairs.sum() * logits.size(1)).clamp_min(1);
}

// What a checkpoint must agree with to be resumed.
std::string CheckpointSignature(const TrainOptions& options, const Dataset& dataset, int fold) {
  return Sha256Hex(absl::StrCat(options.architecture.SerializeAsString(), "|", options.training.SerializeAsString(),
                                "|", static_cast<int>(options.noise_kind), "|", static_cast<int>(options.body_frame), "|",
                                options.frame_rate, "|", options.body, "|", dataset.fingerprint, "|", fold))
      .substr(0, 15);
}

std::string CheckpointPath(const TrainOptions& options, int fold) {
  return (fs::path(options.checkpoint_dir) / (fold < 0 ? std::string("final.pt") : absl::StrCat("fold_", fold, ".pt")))
      .string();
}

struct History {
  std::vector<double> loss, accuracy, seconds;
};

absl::Status SaveCheckpoint(const std::string& path, const std::string& signature, torch::nn::Module& module,
                            torch::optim::Optimizer& optimizer, at::Generator& rng, int epoch, const History& history) {
  std::ostringstream bytes;
  try {
    torch::serialize::OutputArchive archive, model, optim;
    module.save(model);
    optimizer.save(optim);
    archive.write("model", model);
    archive.write("optimizer", optim);
    archive.write("epoch", torch::tensor(static_cast<int64_t>(epoch)));
    archive.write("signature", torch::tensor(static_cast<int64_t>(std::stoll(signature, nullptr, 16))));
    {
      std::lock_guard<std::mutex> lock(rng.mutex());
      archive.write("rng", rng.get_state());
    }
    archive.write("loss", torch::tensor(history.loss, torch::kDouble));
    archive.write("accuracy", torch::tensor(history.accuracy, torch::kDouble));
    archive.write("seconds", torch::tensor(history.seconds, torch::kDouble));
    archive.save_to(bytes);
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("cannot write checkpoint ", path, ": ", e.what_without_backtrace()));
  }
  return WriteFileAtomically(path, bytes.str());
}

std::vector<double> ToVector(const Tensor& t) {
  Tensor c = t.to(torch::kDouble).contiguous();
  return std::vector<double>(c.data_ptr<double>(), c.data_ptr<double>() + c.numel());
}

// Returns the last finished epoch (0 when there is no checkpoint).
absl::StatusOr<int> LoadCheckpoint(const std::string& path, const std::string& signature, torch::nn::Module& module,
                                   torch::optim::Optimizer& optimizer, at::Generator& rng, History* history) {
  if (std::error_code ec; !fs::exists(path, ec)) return 0;
  try {
    torch::serialize::InputArchive archive, model, optim;
    archive.load_from(path);
    Tensor stored;
    archive.read("signature", stored);
    if (stored.item<int64_t>() != std::stoll(signature, nullptr, 16)) {
      return absl::FailedPreconditionError(
          absl::StrCat("checkpoint ", path, " was made with other options or data; delete it to start over"));
    }
    archive.read("model", model);
    archive.read("optimizer", optim);
    module.load(model);
    optimizer.load(optim);
    Tensor epoch, rng_state, loss, accuracy, seconds;
    archive.read("epoch", epoch);
    archive.read("rng", rng_state);
    archive.read("loss", loss);
    archive.read("accuracy", accuracy);
    archive.read("seconds", seconds);
    {
      std::lock_guard<std::mutex> lock(rng.mutex());
      rng.set_state(rng_state);
    }
    history->loss = ToVector(loss);
    history->accuracy = ToVector(accuracy);
    history->seconds = ToVector(seconds);
    return static_cast<int>(epoch.item<int64_t>());
  } catch (const c10::Error& e) {
    return absl::DataLossError(absl::StrCat("cannot read checkpoint ", path, ": ", e.what_without_backtrace()));
  }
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
void AddNoveltyScores(const Example& e, const Tensor& logits, const Tensor& hidden, const MahalanobisScorer& scorer,
                      std::vector<std::vector<float>>* scores) {
  scores->resize(kNumNoveltyScores);
  const Tensor h = hidden[0].transpose(0, 1).contiguous();           // [T, C]
  const Tensor z = logits[0].transpose(0, 1).contiguous();           // [T, K]
  const Tensor x = e.image.reshape({-1, e.image.size(2)}).transpose(0, 1).contiguous();  // [T, 3J]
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
MetricsAccumulator Evaluate(Network& net, const std::vector<Example>& examples, int num_classes, double* loss,
                            const EvaluationExtras& extras = {}) {
  torch::NoGradGuard no_grad;
  net.module()->eval();
  MetricsAccumulator metrics(num_classes);
  double loss_sum = 0;
  int64_t frames = 0;
  for (size_t i = 0; i < examples.size(); ++i) {
    const Example& e = examples[i];
    Tensor hidden;
    const bool wants_hidden = extras.gaussian != nullptr || extras.novelty_scores != nullptr;
    Tensor logits = wants_hidden ? net.ForwardWithHidden(e.image.unsqueeze(0), Tensor(), &hidden)
                                 : net.Forward(e.image.unsqueeze(0), Tensor());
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

}  // namespace

std::string FormatEpochLine(const EpochReport& r) {
  const std::string fold = r.fold == r.folds ? std::string("final fit") : absl::StrFormat("fold %d/%d", r.fold + 1, r.folds);
  return absl::StrFormat("%s epoch %d/%d loss %.4f acc %.2f%% %.2fs%s", fold, r.epoch, r.epochs, r.loss, r.accuracy,
                         r.seconds, r.resumed ? " (from checkpoint)" : "");
}

absl::Status CompleteTrainOptions(TrainOptions* o) {
  ASSIGN_OR_RETURN(const Architecture* architecture, FindArchitecture(o->architecture.name()));
  o->architecture.set_name(architecture->name);
  v1::TrainingParams& t = o->training;
  if (t.epochs() == 0) t.set_epochs(100);
  if (t.batch_size() == 0) t.set_batch_size(4);
  if (t.learning_rate() == 0) t.set_learning_rate(1e-3f);
  if (t.folds() == 0) t.set_folds(7);
  if (t.threads() == 0) t.set_threads(2);
  if (t.seed() == 0) t.set_seed(1);
  if (t.max_grad_norm() == 0) t.set_max_grad_norm(1.0f);
  if (t.epochs() < 1 || t.epochs() > 100000) return absl::InvalidArgumentError("training.epochs must be 1..100000");
  if (t.batch_size() < 1 || t.batch_size() > 4096) return absl::InvalidArgumentError("training.batch_size must be 1..4096");
  if (!(t.learning_rate() > 0) || t.learning_rate() > 1) return absl::InvalidArgumentError("training.learning_rate must be in (0, 1]");
  if (t.weight_decay() < 0 || t.weight_decay() > 1) return absl::InvalidArgumentError("training.weight_decay must be in [0, 1]");
  if (t.folds() < 2 || t.folds() > 100) return absl::InvalidArgumentError("training.folds must be 2..100");
  if (t.label_noise() < 0 || t.label_noise() > 1) return absl::InvalidArgumentError("training.label_noise must be in [0, 1]");
  if (t.smoothing_weight() < 0 || t.smoothing_weight() > 10) return absl::InvalidArgumentError("training.smoothing_weight must be in [0, 10]");
  if (t.threads() < 1 || t.threads() > 256) return absl::InvalidArgumentError("training.threads must be 1..256");
  if (o->frame_rate < 0 || !std::isfinite(o->frame_rate)) return absl::InvalidArgumentError("frame_rate must be >= 0");
  for (const double delay : t.provisional_delay_seconds()) {
    if (!(delay >= 0 && delay <= 3600)) {
      return absl::InvalidArgumentError(
          absl::StrCat("training.provisional_delay_seconds must be in [0, 3600] s, got ", delay));
    }
  }
  RETURN_IF_ERROR(CheckBodyName(o->body));
  if (!t.has_upper_body_dropout() && o->body == kCanonicalBody) t.set_upper_body_dropout(kDefaultUpperBodyDropout);
  if (!(t.upper_body_dropout() >= 0 && t.upper_body_dropout() < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("training.upper_body_dropout must be in [0, 1), got ", t.upper_body_dropout()));
  }
  if (t.upper_body_dropout() > 0 && o->body != kCanonicalBody) {
    return absl::InvalidArgumentError(absl::StrCat("training.upper_body_dropout is for the canonical body (--body ",
                                                   kCanonicalBody, "); this model keeps its own skeleton"));
  }
  return absl::OkStatus();
}

std::vector<int> FoldTestSequences(int n, int folds, int fold) {
  std::vector<int> test;
  const int begin = static_cast<int>(int64_t{n} * fold / folds);
  const int end = static_cast<int>(int64_t{n} * (fold + 1) / folds);
  for (int i = begin; i < end; ++i) test.push_back(i);
  return test;
}

v1::Metrics ToProto(const SplitMetrics& m, double loss) {
  v1::Metrics p;
  p.set_frame_accuracy(m.frame_accuracy);
  p.set_edit_score(m.edit);
  p.set_f1_at_10(m.f1[0]);
  p.set_f1_at_25(m.f1[1]);
  p.set_f1_at_50(m.f1[2]);
  p.set_loss(loss);
  return p;
}

namespace {

// RunFold without its outermost exception boundary.
// One fold's data, ready to train on: completed options, the split, the
// normalisation fitted on the training takes, encoded examples, noisy labels.
struct FoldData {
  TrainOptions options;  // completed, with the architecture sized for the dataset
  int fold = 0;          // -1: the final fit on everything
  double rate = 0;       // the training frame rate
  std::vector<int> train, test;  // sequence indices
  NormalizationStats stats;
  std::vector<Example> train_set, test_set;
  std::vector<std::vector<int>> train_labels;  // with label noise; test labels stay clean
};

absl::StatusOr<FoldData> PrepareFold(const Dataset& dataset, const TrainOptions& raw_options, int fold) {
  FoldData d;
  d.fold = fold;
  d.options = raw_options;
  RETURN_IF_ERROR(CompleteTrainOptions(&d.options));
  const v1::TrainingParams& tp = d.options.training;
  const int n = static_cast<int>(dataset.sequences.size());
  if (n == 0) return absl::InvalidArgumentError("dataset has no sequences");
  if (fold >= 0 && n < tp.folds()) {
    return absl::InvalidArgumentError(absl::StrCat(n, " sequences cannot make ", tp.folds(), " folds"));
  }
  if (fold >= tp.folds()) return absl::InvalidArgumentError(absl::StrCat("fold ", fold, " >= folds ", tp.folds()));
  if (fold >= 0) d.test = FoldTestSequences(n, tp.folds(), fold);
  for (int i = 0; i < n; ++i) {
    if (std::find(d.test.begin(), d.test.end(), i) == d.test.end()) d.train.push_back(i);
  }

  v1::ArchitectureConfig& arch = d.options.architecture;
  arch.set_num_joints(dataset.sequences.front().motion.num_joints());
  arch.set_num_classes(dataset.labels.size());
  d.rate = TrainingRate(dataset, d.options);
  if (absl::Status s = CheckResampling(dataset.frame_rate, d.rate); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("the dataset's ", s.message()));
  }
  RETURN_IF_ERROR(ResolveLookaheadBudget(&arch, d.rate));
  RETURN_IF_ERROR(CompleteArchitecture(&arch));
  if (tp.provisional_delay_seconds_size() > 0) {
    ASSIGN_OR_RETURN(const Architecture* a, FindArchitecture(arch.name()));
    if (!a->streams) {
      return absl::InvalidArgumentError(absl::StrCat(
          "provisional labels (training.provisional_delay_seconds) are scored for architectures that stream; ",
          arch.name(), " does not"));
    }
  }
  const std::vector<Motion> train_motions = Resampled(dataset, d.train, d.rate);
  ASSIGN_OR_RETURN(d.stats, FitStats(train_motions, dataset.sequences.front().motion.joint_names, d.options));
  d.train_set = Encode(dataset, d.train, train_motions, d.stats, d.rate);
  d.test_set = Encode(dataset, d.test, Resampled(dataset, d.test, d.rate), d.stats, d.rate);
  // Noisy labels are drawn once per fold and sequence.
  for (size_t i = 0; i < d.train_set.size(); ++i) {
    d.train_labels.push_back(ApplyLabelNoise(
        d.train_set[i].labels, tp.label_noise(), d.options.noise_kind, dataset.labels.size(),
        Rng::For(tp.seed(), 0x401e, static_cast<uint64_t>(fold + 1), d.train[i]).Next()));
  }
  return d;
}

struct EpochTotals {
  double loss = 0, accuracy = 0;  // per real frame; accuracy in percent
};

bool Interrupted(const TrainOptions& options) {
  return options.interrupt != nullptr && options.interrupt->load(std::memory_order_relaxed);
}

// One pass over the training set in this epoch's shuffled order; nullopt if
// options.interrupt stopped it between two batches.
std::optional<EpochTotals> TrainOneEpoch(const FoldData& d, int epoch, Network& net,
                                         torch::optim::Optimizer& optimizer) {
  const v1::TrainingParams& tp = d.options.training;
  torch::nn::Module& module = *net.module();
  module.train();
  std::vector<int> order(d.train_set.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  Rng::For(tp.seed(), 0x5b0f, static_cast<uint64_t>(d.fold + 1), static_cast<uint64_t>(epoch)).Shuffle(order);
  double loss_sum = 0;
  int64_t frames = 0, correct = 0;
  // Canonical body: a share of the takes, drawn anew each epoch, without their upper body.
  const bool drop_upper = d.options.body == kCanonicalBody && tp.upper_body_dropout() > 0;
  Rng dropout_rng = Rng::For(tp.seed(), 0xab5e, static_cast<uint64_t>(d.fold + 1), static_cast<uint64_t>(epoch));
  for (size_t b = 0; b < order.size(); b += tp.batch_size()) {
    if (Interrupted(d.options)) return std::nullopt;
    PausePoint("fold.batch");  // the fault tests' slow batch
    std::vector<int> members(order.begin() + b, order.begin() + std::min(order.size(), b + tp.batch_size()));
    std::vector<char> absent_upper;
    if (drop_upper) {
      for (size_t i = 0; i < members.size(); ++i) absent_upper.push_back(dropout_rng.Chance(tp.upper_body_dropout()));
    }
    Batch batch = Collate(d.train_set, d.train_labels, members, absent_upper);
    Tensor logits = net.Forward(batch.x, batch.mask);
    Tensor loss = torch::nn::functional::cross_entropy(
        logits, batch.y, torch::nn::functional::CrossEntropyFuncOptions().ignore_index(kIgnore));
    if (tp.smoothing_weight() > 0) loss = loss + tp.smoothing_weight() * SmoothingLoss(logits, batch.mask);
    optimizer.zero_grad();
    loss.backward();
    if (tp.max_grad_norm() > 0) torch::nn::utils::clip_grad_norm_(module.parameters(), tp.max_grad_norm());
    optimizer.step();
    const int64_t real = batch.mask.sum().item<int64_t>();
    loss_sum += loss.item<double>() * static_cast<double>(real);
    frames += real;
    correct += (logits.argmax(1) == batch.y).sum().item<int64_t>();
  }
  return EpochTotals{loss_sum / static_cast<double>(frames),
                     100.0 * static_cast<double>(correct) / static_cast<double>(frames)};
}

// The epoch loop: resumes from the fold's checkpoint, saves one after every
// epoch, reports each epoch. CANCELLED when `progress` says stop.
absl::Status TrainEpochs(const FoldData& d, const Dataset& dataset, Network& net, at::Generator& rng,
                         const ProgressCallback& progress, History* history) {
  const v1::TrainingParams& tp = d.options.training;
  torch::nn::Module& module = *net.module();
  torch::optim::Adam optimizer(module.parameters(),
                               torch::optim::AdamOptions(tp.learning_rate()).weight_decay(tp.weight_decay()));
  const int report_fold = d.fold < 0 ? tp.folds() : d.fold;  // EpochReport: the final fit is fold == folds
  const bool checkpoints = !d.options.checkpoint_dir.empty();
  const std::string path = CheckpointPath(d.options, d.fold);
  const std::string signature = CheckpointSignature(d.options, dataset, d.fold);
  int done = 0;
  if (checkpoints) {
    std::error_code ec;
    fs::create_directories(d.options.checkpoint_dir, ec);
    ASSIGN_OR_RETURN(done, LoadCheckpoint(path, signature, module, optimizer, rng, history));
    if (done > 0 && progress) {
      progress({report_fold, tp.folds(), done, tp.epochs(), history->loss.back(), history->accuracy.back(),
                history->seconds.back(), /*resumed=*/true});
    }
  }
  try {
    for (int epoch = done + 1; epoch <= tp.epochs(); ++epoch) {
      const auto start = std::chrono::steady_clock::now();
      const std::optional<EpochTotals> trained = TrainOneEpoch(d, epoch, net, optimizer);
      if (!trained.has_value()) {
        return absl::CancelledError(absl::StrCat("stopped during epoch ", epoch));
      }
      const EpochTotals& totals = *trained;
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      history->loss.push_back(totals.loss);
      history->accuracy.push_back(totals.accuracy);
      history->seconds.push_back(seconds);
      if (checkpoints) RETURN_IF_ERROR(SaveCheckpoint(path, signature, module, optimizer, rng, epoch, *history));
      if (progress && !progress({report_fold, tp.folds(), epoch, tp.epochs(), totals.loss, totals.accuracy, seconds,
                                 false})) {
        return absl::CancelledError(absl::StrCat("stopped after epoch ", epoch));
      }
      CrashPoint("fold.epoch_done");  // pass N: the N-th epoch this process trained, checkpointed and reported
    }
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("training failed: ", e.what_without_backtrace()));
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("training failed: ", e.what()));
  }
  return absl::OkStatus();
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

// Metrics of the trained model on its training and test takes; the novelty
// model fitted on its training frames goes into its card.
absl::StatusOr<v1::FoldResult> EvaluateFold(const FoldData& d, const Dataset& dataset, ModelBundle* trained,
                                            const History& history) {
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
  double total_seconds = 0;
  for (double s : history.seconds) total_seconds += s;
  result.set_seconds(total_seconds);
  return result;
}

// The trained network and the card that describes it, as a package holds them.
void FillBundle(const FoldData& d, const Dataset& dataset, std::unique_ptr<Network> net, ModelBundle* bundle) {
  bundle->card.Clear();
  v1::ModelCard& card = bundle->card;
  *card.mutable_architecture() = d.options.architecture;
  for (const std::string& name : dataset.labels.names()) card.add_label_names(name);
  for (const std::string& name : dataset.sequences.front().motion.joint_names) card.add_joint_names(name);
  card.set_frame_rate(d.rate);
  card.set_body(d.options.body);
  StatsToProto(d.stats, card.mutable_normalization());
  *card.mutable_training() = d.options.training;
  card.set_dataset_fingerprint(dataset.fingerprint);
  card.set_dataset_name(dataset.name);
  (*card.mutable_library_versions())["libtorch"] = TORCH_VERSION;
  (*card.mutable_library_versions())["dtfcn"] = ProductVersion();
  card.set_created_at(NowRfc3339());
  bundle->stats = d.stats;
  net->module()->eval();
  bundle->network = std::move(net);
}

// A take on the canonical body as training and evaluation read it: its gaps
// resolved as the server resolves them (ResolveCanonicalGaps: upper-body gaps
// absent for a model that takes that, refused when absent throughout for one
// that does not), and its frames without data at either end cut off, labels
// with them. Frames without data inside the take stay bridged.
absl::Status ResolveTrainingGaps(bool upper_body_optional, LabeledSequence* seq) {
  std::vector<char> no_data;
  RETURN_IF_ERROR(ResolveCanonicalGaps(&seq->motion, upper_body_optional, &no_data));
  if (no_data.empty()) return absl::OkStatus();
  const auto first = std::find(no_data.begin(), no_data.end(), 0);
  if (first == no_data.end()) return absl::InvalidArgumentError("no frame gives the lower body");
  const int64_t begin = first - no_data.begin();
  const int64_t end = no_data.rend() - std::find(no_data.rbegin(), no_data.rend(), 0);
  Motion& m = seq->motion;
  const int64_t per_frame = int64_t{m.num_joints()} * 3;
  m.positions = std::vector<float>(m.positions.begin() + begin * per_frame, m.positions.begin() + end * per_frame);
  std::vector<MotionGap> gaps;
  for (MotionGap g : m.gaps) {
    const int64_t from = std::max(g.start, begin), to = std::min(g.start + g.frames, end);
    if (to > from) gaps.push_back({g.joint, from - begin, to - from});
  }
  m.gaps = std::move(gaps);
  m.num_frames = end - begin;
  if (static_cast<int64_t>(seq->labels.size()) >= end) {
    seq->labels = std::vector<int>(seq->labels.begin() + begin, seq->labels.begin() + end);
  }
  return absl::OkStatus();
}

// The dataset with every take mapped onto the canonical body; errors name the take.
absl::StatusOr<Dataset> OnCanonicalBody(const Dataset& dataset, bool upper_body_optional) {
  Dataset out;
  out.name = dataset.name;
  out.root = dataset.root;
  out.labels = dataset.labels;
  out.frame_rate = dataset.frame_rate;
  out.fingerprint = dataset.fingerprint;
  for (const LabeledSequence& seq : dataset.sequences) {
    LabeledSequence mapped;
    mapped.name = seq.name;
    mapped.motion_path = seq.motion_path;
    mapped.labels_path = seq.labels_path;
    mapped.labels = seq.labels;
    auto motion = MapToCanonicalBody(seq.motion, nullptr);
    if (!motion.ok()) return absl::InvalidArgumentError(absl::StrCat(seq.motion_path, ": ", motion.status().message()));
    mapped.motion = *std::move(motion);
    if (absl::Status s = ResolveTrainingGaps(upper_body_optional, &mapped); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(seq.motion_path, ": ", s.message()));
    }
    out.sequences.push_back(std::move(mapped));
  }
  return out;
}

absl::StatusOr<v1::FoldResult> RunFoldOrThrow(const Dataset& dataset, const TrainOptions& options, int fold,
                                              const ProgressCallback& progress, ModelBundle* bundle) {
  ASSIGN_OR_RETURN(const FoldData d, PrepareFold(dataset, options, fold));
  SetIntraOpThreads(d.options.training.threads());
  const uint64_t fold_seed = d.options.training.seed() * 1000 + static_cast<uint64_t>(fold + 1);
  // The weights come from a generator of the fold's own (the same values as
  // LibTorch's global one seeded alike), so concurrent folds neither wait on
  // each other nor move each other's draws.
  ASSIGN_OR_RETURN(std::unique_ptr<Network> net, CreateNetwork(d.options.architecture));
  {
    at::Generator init = at::make_generator<at::CPUGeneratorImpl>(fold_seed);
    InitializeWeights(*net, init);
  }
  // Dropout draws from the fold's own generator, saved in its checkpoints.
  at::Generator rng = at::make_generator<at::CPUGeneratorImpl>(fold_seed);
  const ScopedDropoutGenerator use_rng(&rng);
  History history;
  RETURN_IF_ERROR(TrainEpochs(d, dataset, *net, rng, progress, &history));
  ModelBundle trained;
  FillBundle(d, dataset, std::move(net), &trained);
  ASSIGN_OR_RETURN(v1::FoldResult result, EvaluateFold(d, dataset, &trained, history));
  if (bundle != nullptr) *bundle = std::move(trained);
  return result;
}

}  // namespace

absl::StatusOr<v1::FoldResult> RunFold(const Dataset& dataset, const TrainOptions& options, int fold,
                                       const ProgressCallback& progress, ModelBundle* bundle) {
  // The epoch loop and the evaluation catch LibTorch's errors with their own
  // messages; this catches the rest (data preparation, the card), so no
  // exception of model code reaches a service's thread.
  try {
    if (options.body == kCanonicalBody) {
      TrainOptions completed = options;
      RETURN_IF_ERROR(CompleteTrainOptions(&completed));
      ASSIGN_OR_RETURN(const Dataset canonical,
                       OnCanonicalBody(dataset, completed.training.upper_body_dropout() > 0));
      return RunFoldOrThrow(canonical, options, fold, progress, bundle);
    }
    RETURN_IF_ERROR(CheckOneSkeleton(dataset));
    return RunFoldOrThrow(dataset, options, fold, progress, bundle);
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
  RETURN_IF_ERROR(CompleteTrainOptions(&options));
  CrossValidationOutcome outcome;
  for (int fold = 0; fold < options.training.folds(); ++fold) {
    ASSIGN_OR_RETURN(v1::FoldResult result, RunFold(dataset, options, fold, progress));
    *outcome.cross_validation.add_folds() = std::move(result);
  }
  AggregateFolds(&outcome.cross_validation);
  if (options.training.final_fit()) {
    ModelBundle bundle;
    RETURN_IF_ERROR(RunFold(dataset, options, -1, progress, &bundle).status());
    *bundle.card.mutable_cross_validation() = outcome.cross_validation;
    ClearFoldStatistics(bundle.card.mutable_cross_validation());
    outcome.final_model = std::move(bundle);
  }
  return outcome;
}

namespace {

// The sequences `indices` (all when empty) on the bundle's body, at its rate,
// encoded with its normalisation; labels stay the dataset's.
absl::StatusOr<std::vector<Example>> BundleExamples(const ModelBundle& bundle, const Dataset& dataset,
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
  if (absl::Status s = CheckResampling(dataset.frame_rate, rate); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("the dataset's ", s.message()));
  }
  return Encode(mapped, positions, Resampled(mapped, positions, rate), bundle.stats, rate);
}

}  // namespace

absl::StatusOr<MetricsAccumulator> EvaluateBundle(const ModelBundle& bundle, const Dataset& dataset,
                                                  const std::vector<int>& indices, const EvaluateOptions& options) {
  if (dataset.labels.names() !=
      std::vector<std::string>(bundle.card.label_names().begin(), bundle.card.label_names().end())) {
    return absl::InvalidArgumentError("the dataset's label names differ from the model's");
  }
  ASSIGN_OR_RETURN(const std::vector<Example> examples, BundleExamples(bundle, dataset, indices, options));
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
  ASSIGN_OR_RETURN(const std::vector<Example> examples, BundleExamples(bundle, dataset, {}));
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
    for (const Example& e : examples) {
      Tensor hidden;
      const Tensor logits = bundle.network->ForwardWithHidden(e.image.unsqueeze(0), Tensor(), &hidden);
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

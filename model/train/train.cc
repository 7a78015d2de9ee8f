#include "model/train/train.h"

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <optional>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "model/encode/body.h"
#include "model/nets/networks.h"
#include "model/train/checkpoint.h"
#include "model/train/fine_tune.h"
#include "model/util/clock.h"
#include "model/util/crash_point.h"
#include "model/util/random.h"
#include "model/util/status_macros.h"
#include "model/util/version.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;
using torch::Tensor;

constexpr int64_t kIgnore = -100;  // label of padded frames

// A view of the take's motion image, [3, J, T] (no copy).
Tensor ImageOf(const EncodedTake& e) {
  return torch::from_blob(const_cast<float*>(e.image.data()), {3, e.joints, e.frames}, torch::kFloat32);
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
// `windows` (per member, or empty: whole takes): the frames each member trains on.
Batch Collate(const std::vector<EncodedTake>& examples, const std::vector<std::vector<int>>& labels,
              const std::vector<int>& members, const std::vector<char>& absent_upper = {},
              const std::vector<FrameWindow>& windows = {}) {
  int64_t longest = 0;
  for (size_t i = 0; i < members.size(); ++i) {
    longest = std::max(longest, windows.empty() ? examples[members[i]].frames : windows[i].frames);
  }
  const int64_t n = static_cast<int64_t>(members.size()), j = examples[members[0]].joints;
  Batch b{torch::zeros({n, 3, j, longest}), torch::zeros({n, 1, longest}), torch::full({n, longest}, kIgnore, torch::kLong)};
  for (int64_t i = 0; i < n; ++i) {
    const EncodedTake& e = examples[members[i]];
    const int64_t from = windows.empty() ? 0 : windows[i].first;
    const int64_t t = windows.empty() ? e.frames : windows[i].frames;
    b.x[i].narrow(2, 0, t).copy_(ImageOf(e).narrow(2, from, t));
    if (!absent_upper.empty() && absent_upper[i]) {
      b.x[i].narrow(1, kLowerBodyPoints, j - kLowerBodyPoints).narrow(2, 0, t).fill_(kAbsentFeature);
    }
    b.mask[i].narrow(1, 0, t).fill_(1.0);
    const std::vector<int>& y = labels[members[i]];
    b.y[i].narrow(0, 0, t).copy_(torch::tensor(std::vector<int64_t>(y.begin() + from, y.begin() + from + t), torch::kLong));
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
  if (!(t.crop_share() >= 0 && t.crop_share() <= 1)) {
    return absl::InvalidArgumentError(absl::StrCat("training.crop_share must be in [0, 1], got ", t.crop_share()));
  }
  if (!(t.time_stretch() == 0 || (t.time_stretch() > 1 && t.time_stretch() <= 2))) {
    return absl::InvalidArgumentError(
        absl::StrCat("training.time_stretch must be 0 (off) or in (1, 2], got ", t.time_stretch()));
  }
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
  // A fine-tuning's body is its parent's, known once AdoptParent has run (and completes the options again).
  const bool body_from_parent = o->body.empty() && !o->init_from.empty();
  if (t.mirror_takes() && o->body != kCanonicalBody && !body_from_parent) {
    return absl::InvalidArgumentError(absl::StrCat("training.mirror_takes is for the canonical body (--body ",
                                                   kCanonicalBody, "), whose points name their side"));
  }
  return absl::OkStatus();
}

FrameWindow TrainingWindow(int64_t frames, double share, Rng& rng) {
  if (frames < 2 || !rng.Chance(share)) return {0, frames};
  const int64_t length = rng.UniformInt(static_cast<int>((frames + 1) / 2), static_cast<int>(frames));
  return {rng.UniformInt(0, static_cast<int>(frames - length)), length};
}

std::vector<int> FoldTestSequences(int n, int folds, int fold) {
  std::vector<int> test;
  const int begin = static_cast<int>(int64_t{n} * fold / folds);
  const int end = static_cast<int>(int64_t{n} * (fold + 1) / folds);
  for (int i = begin; i < end; ++i) test.push_back(i);
  return test;
}

namespace {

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
  // One variant of each take (augment.h), in a shuffled order.
  std::vector<int> order;
  Rng variant_rng = Rng::For(tp.seed(), 0x7a41, static_cast<uint64_t>(d.fold + 1), static_cast<uint64_t>(epoch));
  for (const std::vector<int>& variants : d.train_variants) {
    order.push_back(variants[variant_rng.UniformInt(0, static_cast<int>(variants.size()) - 1)]);
  }
  Rng::For(tp.seed(), 0x5b0f, static_cast<uint64_t>(d.fold + 1), static_cast<uint64_t>(epoch)).Shuffle(order);
  double loss_sum = 0;
  int64_t frames = 0, correct = 0;
  // Canonical body: a share of the takes, drawn anew each epoch, without their upper body.
  const bool drop_upper = d.options.body == kCanonicalBody && tp.upper_body_dropout() > 0;
  Rng dropout_rng = Rng::For(tp.seed(), 0xab5e, static_cast<uint64_t>(d.fold + 1), static_cast<uint64_t>(epoch));
  Rng crop_rng = Rng::For(tp.seed(), 0xc409, static_cast<uint64_t>(d.fold + 1), static_cast<uint64_t>(epoch));
  for (size_t b = 0; b < order.size(); b += tp.batch_size()) {
    if (Interrupted(d.options)) return std::nullopt;
    PausePoint("fold.batch");  // the fault tests' slow batch
    std::vector<int> members(order.begin() + b, order.begin() + std::min(order.size(), b + tp.batch_size()));
    std::vector<char> absent_upper;
    if (drop_upper) {
      for (size_t i = 0; i < members.size(); ++i) absent_upper.push_back(dropout_rng.Chance(tp.upper_body_dropout()));
    }
    std::vector<FrameWindow> windows;
    if (tp.crop_share() > 0) {
      for (int m : members) windows.push_back(TrainingWindow(d.train_set[m].frames, tp.crop_share(), crop_rng));
    }
    Batch batch = Collate(d.train_set, d.train_labels, members, absent_upper, windows);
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
                         const ProgressCallback& progress, TrainingHistory* history) {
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
  if (d.options.parent != nullptr) *card.mutable_fine_tuned_from() = ParentOf(d.options);
  if (d.options.replay != nullptr) {
    card.set_notes(absl::StrCat("fine-tuned with the takes of ", d.options.replay->name, " (sha256:",
                                d.options.replay->fingerprint, ") replayed in every epoch"));
  }
  (*card.mutable_library_versions())["libtorch"] = TORCH_VERSION;
  (*card.mutable_library_versions())["dtfcn"] = ProductVersion();
  card.set_created_at(NowRfc3339());
  bundle->stats = d.stats;
  net->module()->eval();
  bundle->network = std::move(net);
}

}  // namespace

absl::StatusOr<TrainedFold> TrainFold(const FoldData& d, const Dataset& dataset, const ProgressCallback& progress) {
  SetIntraOpThreads(d.options.training.threads());
  const uint64_t fold_seed = d.options.training.seed() * 1000 + static_cast<uint64_t>(d.fold + 1);
  // The weights come from a generator of the fold's own (the same values as
  // LibTorch's global one seeded alike), so concurrent folds neither wait on
  // each other nor move each other's draws.
  ASSIGN_OR_RETURN(std::unique_ptr<Network> net, CreateNetwork(d.options.architecture));
  if (d.options.parent != nullptr) {
    RETURN_IF_ERROR(CopyWeights(*d.options.parent->network, *net));  // fine-tuning
  } else {
    at::Generator init = at::make_generator<at::CPUGeneratorImpl>(fold_seed);
    InitializeWeights(*net, init);
  }
  // Dropout draws from the fold's own generator, saved in its checkpoints.
  at::Generator rng = at::make_generator<at::CPUGeneratorImpl>(fold_seed);
  const ScopedDropoutGenerator use_rng(&rng);
  TrainingHistory history;
  RETURN_IF_ERROR(TrainEpochs(d, dataset, *net, rng, progress, &history));
  TrainedFold trained;
  FillBundle(d, dataset, std::move(net), &trained.bundle);
  for (double s : history.seconds) trained.seconds += s;
  return trained;
}

}  // namespace dtfcn

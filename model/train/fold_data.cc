// One fold's data: the split, the takes at the training rate and on the
// model's body, the normalisation fitted on the training takes, encoded takes
// and noisy labels.
#include <algorithm>
#include <iterator>

#include "absl/strings/str_cat.h"
#include "model/encode/body.h"
#include "model/nets/networks.h"
#include "model/train/augment.h"
#include "model/train/train.h"
#include "model/util/random.h"
#include "model/util/status_macros.h"

namespace dtfcn {
std::vector<Motion> Resampled(const Dataset& dataset, const std::vector<int>& indices, double rate) {
  std::vector<Motion> motions;
  motions.reserve(indices.size());
  for (int i : indices) motions.push_back(ResampleMotion(dataset.sequences[i].motion, rate));
  return motions;
}

std::vector<EncodedTake> EncodeTakes(const Dataset& dataset, const std::vector<int>& indices,
                                     const std::vector<Motion>& motions, const NormalizationStats& stats, double rate) {
  std::vector<EncodedTake> examples;
  examples.reserve(indices.size());
  for (size_t k = 0; k < indices.size(); ++k) {
    MotionImage image = EncodeMotion(motions[k], stats);
    EncodedTake e;
    e.joints = image.joints;
    e.frames = image.frames;
    e.image = std::move(image.data);
    const LabeledSequence& seq = dataset.sequences[indices[k]];
    e.labels = ResampleLabels(seq.labels, seq.motion.frame_rate, rate, motions[k].num_frames);
    examples.push_back(std::move(e));
  }
  return examples;
}

absl::Status CheckDatasetResampling(const Dataset& dataset, double rate) {
  for (const LabeledSequence& seq : dataset.sequences) {
    if (absl::Status s = CheckResampling(seq.motion.frame_rate, rate); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(seq.motion_path, ": ", s.message()));
    }
  }
  return absl::OkStatus();
}

namespace {

double TrainingRate(const Dataset& dataset, const TrainOptions& options) {
  return options.frame_rate > 0 ? options.frame_rate : dataset.frame_rate;
}

absl::StatusOr<NormalizationStats> FitStats(const std::vector<Motion>& motions, const std::vector<std::string>& joints,
                                            const TrainOptions& options) {
  std::vector<const Motion*> pointers;
  for (const Motion& m : motions) pointers.push_back(&m);
  ASSIGN_OR_RETURN(NormalizationStats layout, DefaultStatsLayout(joints, options.body_frame));
  return FitNormalization(pointers, std::move(layout));
}

// The variants of every training take so far (motions[i] is train_set[i]'s
// motion at the training rate), appended to the training set with their
// labels (and noisy labels) made to match, and train_variants listing them.
void AddVariants(const std::vector<Motion>& motions, const std::vector<std::string>& label_names,
                 const NormalizationStats& stats, FoldData* d) {
  const v1::TrainingParams& tp = d->options.training;
  const std::vector<int> other_side = MirroredLabelIndex(label_names);
  auto mirrored = [&](std::vector<int> labels) {
    for (int& label : labels) {
      if (label >= 0 && label < static_cast<int>(other_side.size())) label = other_side[label];
    }
    return labels;
  };
  auto add = [&](const Motion& motion, std::vector<int> labels, std::vector<int> noisy, std::vector<int>* variants) {
    MotionImage image = EncodeMotion(motion, stats);
    EncodedTake e;
    e.joints = image.joints;
    e.frames = image.frames;
    e.image = std::move(image.data);
    e.labels = std::move(labels);
    variants->push_back(static_cast<int>(d->train_set.size()));
    d->train_set.push_back(std::move(e));
    d->train_labels.push_back(std::move(noisy));
  };
  const std::vector<double> factors = StretchFactors(tp.time_stretch());
  const size_t takes = motions.size();
  d->train_variants.assign(takes, {});
  for (size_t i = 0; i < takes; ++i) {
    std::vector<int>& variants = d->train_variants[i];
    variants.push_back(static_cast<int>(i));
    std::vector<Motion> stretched;  // kept for their mirror images
    for (const double f : factors) {
      stretched.push_back(StretchedMotion(motions[i], f));
      const int64_t frames = stretched.back().num_frames;
      auto resampled = [&](const std::vector<int>& labels) {
        return ResampleLabels(labels, d->rate, d->rate * f, frames);
      };
      add(stretched.back(), resampled(d->train_set[i].labels), resampled(d->train_labels[i]), &variants);
    }
    if (tp.mirror_takes()) {
      const size_t unmirrored = variants.size();
      for (size_t v = 0; v < unmirrored; ++v) {
        const int k = variants[v];
        const Motion& motion = v == 0 ? motions[i] : stretched[v - 1];
        add(MirroredMotion(motion), mirrored(d->train_set[k].labels), mirrored(d->train_labels[k]), &variants);
      }
    }
  }
}

}  // namespace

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
  RETURN_IF_ERROR(CheckDatasetResampling(dataset, d.rate));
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
  std::vector<Motion> train_motions = Resampled(dataset, d.train, d.rate);
  if (d.options.parent != nullptr) {
    d.stats = d.options.parent->stats;  // fine-tuning: the inputs the parent's weights know
  } else {
    std::vector<Motion> fitted = train_motions;
    if (tp.mirror_takes()) {  // the mirror images are inputs too
      for (const Motion& m : train_motions) fitted.push_back(MirroredMotion(m));
    }
    ASSIGN_OR_RETURN(d.stats, FitStats(fitted, dataset.sequences.front().motion.joint_names, d.options));
  }
  d.train_set = EncodeTakes(dataset, d.train, train_motions, d.stats, d.rate);
  d.test_set = EncodeTakes(dataset, d.test, Resampled(dataset, d.test, d.rate), d.stats, d.rate);
  // Noisy labels are drawn once per fold and sequence.
  for (size_t i = 0; i < d.train_set.size(); ++i) {
    d.train_labels.push_back(ApplyLabelNoise(
        d.train_set[i].labels, tp.label_noise(), d.options.noise_kind, dataset.labels.size(),
        Rng::For(tp.seed(), 0x401e, static_cast<uint64_t>(fold + 1), d.train[i]).Next()));
  }
  if (d.options.replay != nullptr) {  // fine-tuning: trained on in every fold, never tested
    const Dataset& replay = *d.options.replay;
    RETURN_IF_ERROR(CheckDatasetResampling(replay, d.rate));
    std::vector<int> all(replay.sequences.size());
    for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
    std::vector<Motion> replay_motions = Resampled(replay, all, d.rate);
    for (EncodedTake& e : EncodeTakes(replay, all, replay_motions, d.stats, d.rate)) {
      if (e.joints != d.options.architecture.num_joints()) {
        return absl::InvalidArgumentError(absl::StrCat("replay dataset ", replay.name, " has ", e.joints,
                                                       " joints; the model takes ", d.options.architecture.num_joints()));
      }
      d.train_labels.push_back(e.labels);  // clean: the parent's own labels
      d.train_set.push_back(std::move(e));
    }
    std::move(replay_motions.begin(), replay_motions.end(), std::back_inserter(train_motions));
  }
  AddVariants(train_motions, dataset.labels.names(), d.stats, &d);
  return d;
}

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

}  // namespace dtfcn

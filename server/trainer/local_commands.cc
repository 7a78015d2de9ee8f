#include "server/trainer/local_commands.h"

#include <string>
#include <vector>

#include <cmath>
#include <filesystem>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "google/protobuf/util/json_util.h"
#include "model/eval/cross_validation.h"
#include "model/eval/evaluate.h"
#include "model/eval/gait_table.h"
#include "model/eval/gait_trials.h"
#include "model/eval/novelty.h"
#include "model/io/dataset.h"
#include "model/io/motion_file.h"
#include "model/package/servable.h"
#include "model/train/fine_tune.h"
#include "model/train/train.h"
#include "model/train/train_flags.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

ABSL_FLAG(std::string, data, "",
          "train, eval: dataset folder (manifest.json + BVH/C3D + labels); eval also takes one .c3d file whose "
          "heel-strike events are the ground truth (gait_steps rule, model/io/gait.h), or a folder of C3D trials "
          "with foot events (no manifest.json): their gait table, the model beside the Zeni rule");
ABSL_FLAG(std::string, out, "", "train: model folder REPO/NAME to publish the final fit to");
ABSL_FLAG(std::string, model, "", "eval: model package folder (REPO/NAME/VERSION)");
ABSL_FLAG(std::string, noise_kind, "flip", "train: label noise kind, flip or jitter");
ABSL_FLAG(std::string, body_frame, "body", "train: normalisation frame, body or root");
ABSL_FLAG(double, train_fps, 0.0, "train: frame rate to train at (0 = the dataset's)");
ABSL_FLAG(bool, final_fit, false, "train: also fit on all data (implied by --out)");
ABSL_FLAG(std::string, checkpoint_dir, "", "train: per-fold checkpoints; a rerun resumes from them");
ABSL_FLAG(std::string, results, "",
          "train: write the cross-validation results as JSON here; eval on gait trials: the gait table's figures");
ABSL_FLAG(std::string, replay_data, "",
          "train, with --init_from: a dataset folder whose takes every fold also trains on (never tests on), e.g. "
          "some of the parent's own data, so that the fine-tuned model keeps the motions the new data lacks");
ABSL_FLAG(bool, quiet, false, "train: print only the last epoch of each fold");
ABSL_FLAG(bool, without_upper_body, false,
          "eval: mark every take's upper body absent, as a lower-body marker set gives it (canonical-body models)");
ABSL_FLAG(bool, novelty, false,
          "eval: score novelty instead: labels of the dataset the model lacks (and --novel_labels) are motion it "
          "never saw; prints AUROC and FPR at 95% TPR per score and novel class, the frames flagged unknown and "
          "the accuracy on known frames with and without flagging");
ABSL_FLAG(std::vector<std::string>, novel_labels, {}, "eval: labels the model has but never saw (implies --novelty)");
ABSL_FLAG(int, min_unknown_frames, 0,
          "eval: frames above the novelty threshold in a row before they are unknown (0 = as the server does: 0.5 s "
          "at the model's rate)");
ABSL_FLAG(int, novelty_window, 1, "eval: trailing mean of the novelty scores over this many frames");
ABSL_FLAG(bool, pooled_threshold, false,
          "eval: flag with the folds' pooled novelty threshold instead of the served one (scaled to the model)");

namespace dtfcn::server {
namespace {

absl::StatusOr<TrainOptions> TrainOptionsFromFlags(int threads) {
  TrainOptions t;
  t.architecture = ArchitectureFromFlags();
  t.training = TrainingFromFlags();
  t.training.set_threads(threads);
  t.training.set_final_fit(absl::GetFlag(FLAGS_final_fit) || !absl::GetFlag(FLAGS_out).empty());
  t.frame_rate = absl::GetFlag(FLAGS_train_fps);
  t.checkpoint_dir = absl::GetFlag(FLAGS_checkpoint_dir);
  t.body = BodyFromFlags();
  t.init_from = InitFromFlag();
  const std::string noise = absl::GetFlag(FLAGS_noise_kind), frame = absl::GetFlag(FLAGS_body_frame);
  if (noise != "flip" && noise != "jitter") return absl::InvalidArgumentError("--noise_kind must be flip or jitter");
  if (frame != "body" && frame != "root") return absl::InvalidArgumentError("--body_frame must be body or root");
  t.noise_kind = noise == "flip" ? LabelNoise::kFrameFlips : LabelNoise::kBoundaryJitter;
  t.body_frame = frame == "body" ? BodyFrame::kBodyFrame : BodyFrame::kRootRelative;
  // Checked now, before the data is read; a fine-tuning is completed once it
  // has its parent's architecture (RunLocalTrain).
  TrainOptions completed = t;
  RETURN_IF_ERROR(CompleteTrainOptions(&completed));
  return t.init_from.empty() ? completed : t;
}

absl::Status WriteJson(const google::protobuf::Message& message, const std::string& path, std::ostream& out) {
  std::string json;
  google::protobuf::util::JsonPrintOptions print;
  print.add_whitespace = true;
  print.preserve_proto_field_names = true;
  if (!google::protobuf::util::MessageToJsonString(message, &json, print).ok()) {
    return absl::InternalError("cannot print the results as JSON");
  }
  RETURN_IF_ERROR(WriteFileAtomically(path, json));
  out << "results written to " << path << "\n";
  return absl::OkStatus();
}

}  // namespace

absl::Status RunLocalTrain(int threads, int fold, std::ostream& out) {
  const std::string data_dir = absl::GetFlag(FLAGS_data), publish_dir = absl::GetFlag(FLAGS_out);
  if (data_dir.empty()) return absl::InvalidArgumentError("train needs --data DIR");
  ASSIGN_OR_RETURN(TrainOptions train, TrainOptionsFromFlags(threads));
  ASSIGN_OR_RETURN(Dataset dataset, LoadDataset(data_dir));
  if (const std::string replay = absl::GetFlag(FLAGS_replay_data); !replay.empty()) {
    ASSIGN_OR_RETURN(Dataset loaded, LoadDataset(replay));
    train.replay = std::make_shared<const Dataset>(std::move(loaded));
  }
  RETURN_IF_ERROR(AdoptParent(&train, &dataset));
  RETURN_IF_ERROR(CompleteTrainOptions(&train));
  out << absl::StreamFormat("training %s on %s: %d sequences, %d frames, %d folds x %d epochs, %d threads%s\n",
                            train.architecture.name(), dataset.name, dataset.sequences.size(), dataset.num_frames(),
                            train.training.folds(), train.training.epochs(), train.training.threads(),
                            train.init_from.empty() ? "" : absl::StrCat(", from ", train.init_from));
  const bool quiet = absl::GetFlag(FLAGS_quiet);
  ProgressCallback progress = [&](const EpochReport& r) {
    if (!quiet || r.epoch == r.epochs || r.resumed) out << FormatEpochLine(r) << std::endl;
    return true;
  };
  if (fold >= 0) {
    if (fold >= train.training.folds()) {
      return absl::InvalidArgumentError(absl::StrCat("--fold must be 0..", train.training.folds() - 1));
    }
    ASSIGN_OR_RETURN(v1::FoldResult result, RunFold(dataset, train, fold, progress));
    v1::CrossValidation cv;
    *cv.add_folds() = result;
    AggregateFolds(&cv);
    out << "\n" << FormatCrossValidation(cv);
    return absl::OkStatus();
  }
  ASSIGN_OR_RETURN(CrossValidationOutcome outcome, RunCrossValidation(dataset, train, progress));
  out << "\n" << FormatCrossValidation(outcome.cross_validation);
  if (const std::string path = absl::GetFlag(FLAGS_results); !path.empty()) {
    RETURN_IF_ERROR(WriteJson(outcome.cross_validation, path, out));
  }
  if (!publish_dir.empty() && outcome.final_model) {
    ASSIGN_OR_RETURN(int64_t version, PublishPackage(publish_dir, *outcome.final_model));
    const v1::ModelCard& card = outcome.final_model->card;
    out << absl::StreamFormat("published %s/%d (%d parameters, lookahead %d frames at %.1f Hz)\n", publish_dir,
                              version, card.architecture().parameter_count(), card.architecture().lookahead_frames(),
                              card.frame_rate());
  }
  return absl::OkStatus();
}

int64_t CountBoundaries(const std::vector<int>& labels) {
  int64_t n = 0;
  for (size_t t = 1; t < labels.size(); ++t) n += labels[t] != labels[t - 1];
  return n;
}

namespace {

// Real trials against their lab's foot events, the model beside the Zeni
// rule (model/eval/gait_score.h); a trial that cannot be scored is named and
// skipped. With --results, the table's figures go there as JSON.
absl::Status PrintGaitTable(const Servable& servable, const std::string& package_dir,
                            const std::vector<std::string>& trials, const std::string& folder, std::ostream& out) {
  v1::GaitEvaluation evaluation;
  evaluation.set_model(package_dir);
  for (const std::string& path : trials) {
    const std::string name = folder.empty() ? std::filesystem::path(path).filename().string()
                                            : std::filesystem::relative(path, folder).string();
    auto score = ScoreGaitTrial(servable, path);
    if (!score.ok()) {
      evaluation.add_not_scored(absl::StrCat(name, ": ", score.status().message()));
      continue;
    }
    *evaluation.add_trials() = GaitTrialToProto(name, score->scores, score->events);
  }
  std::vector<const v1::GaitTrialMetrics*> rows;
  for (const v1::GaitTrialMetrics& t : evaluation.trials()) rows.push_back(&t);
  *evaluation.mutable_pooled() = PoolGaitTrials(rows);
  out << FormatGaitTable(rows);
  for (const std::string& line : evaluation.not_scored()) out << "not scored: " << line << "\n";
  if (const std::string path = absl::GetFlag(FLAGS_results); !path.empty()) {
    RETURN_IF_ERROR(WriteJson(evaluation, path, out));
  }
  return absl::OkStatus();
}

}  // namespace

// A C3D take scored against its own heel-strike events: frame metrics and
// how far (ms) each true step boundary is from the nearest predicted one.
absl::Status EvalAgainstGaitEvents(ModelBundle bundle, const std::string& package_dir, const std::string& path,
                                   std::ostream& out) {
  ASSIGN_OR_RETURN(const LabelSet labels,
                   LabelSet::Create({bundle.card.label_names().begin(), bundle.card.label_names().end()}));
  ASSIGN_OR_RETURN(const std::vector<int> truth, GaitStepLabelsOfFile(path, labels));
  ASSIGN_OR_RETURN(const Motion motion, ReadMotionFile(path));
  ASSIGN_OR_RETURN(std::unique_ptr<Servable> servable, Servable::Create(std::move(bundle)));
  ASSIGN_OR_RETURN(FrameOutputs predicted, servable->Segment(motion, false));
  const std::vector<int> frame_labels = predicted.labels;  // every frame, for the segment list
  const std::vector<float> frame_confidence = predicted.confidence;
  // Frames without data (the lower body lost) are no finding of the model's: left out of the score.
  std::vector<int> scored_truth = truth;
  int64_t without_data = 0;
  if (!predicted.no_data.empty()) {
    std::vector<int> kept_labels, kept_truth;
    std::vector<float> kept_confidence;
    for (size_t t = 0; t < predicted.labels.size(); ++t) {
      if (predicted.no_data[t]) {
        ++without_data;
        continue;
      }
      kept_labels.push_back(predicted.labels[t]);
      kept_confidence.push_back(predicted.confidence[t]);
      kept_truth.push_back(truth[t]);
    }
    predicted.labels = std::move(kept_labels);
    predicted.confidence = std::move(kept_confidence);
    scored_truth = std::move(kept_truth);
  }
  MetricsAccumulator metrics(labels.size());
  metrics.Add(predicted.labels, scored_truth);
  const SplitMetrics s = metrics.Summary();
  out << absl::StreamFormat("%s on %s (%d frames at %.3f Hz, %.2f s; ground truth: heel strike to heel strike, "
                            "skeleton map %s)\n",
                            package_dir, path, motion.num_frames, motion.frame_rate,
                            motion.num_frames / motion.frame_rate, predicted.skeleton_map.empty() ? "none" : predicted.skeleton_map);
  if (without_data > 0) out << absl::StreamFormat("%d frames without data (no lower body) left out\n", without_data);
  out << absl::StreamFormat("frame accuracy %.2f%%  edit %.2f  F1@10 %.2f  F1@25 %.2f  F1@50 %.2f\n", s.frame_accuracy,
                            s.edit, s.f1[0], s.f1[1], s.f1[2]);
  const std::vector<int64_t> offsets = BoundaryOffsets(predicted.labels, scored_truth);
  std::string each;
  double sum = 0, worst = 0;
  for (int64_t o : offsets) {
    const double ms = o < 0 ? -1 : 1000.0 * static_cast<double>(o) / motion.frame_rate;
    absl::StrAppend(&each, each.empty() ? "" : ", ", o < 0 ? std::string("none") : absl::StrFormat("%.0f", ms));
    sum += ms;
    worst = std::max(worst, ms);
  }
  if (!offsets.empty() && offsets[0] >= 0) {
    out << absl::StreamFormat("step boundaries: %d true, %d predicted; error to the nearest predicted: mean %.0f ms, "
                              "max %.0f ms (each: %s)\n",
                              offsets.size(), CountBoundaries(predicted.labels), sum / offsets.size(),
                              worst, each);
  } else {
    out << absl::StreamFormat("step boundaries: %d true, none predicted\n", offsets.size());
  }
  std::string sequence;
  for (const ScoredSegment& seg : ScoredSegments(frame_labels, frame_confidence)) {
    absl::StrAppend(&sequence, sequence.empty() ? "" : " ", labels.name(seg.span.label), "@",
                    absl::StrFormat("%.3f", (motion.num_frames ? seg.span.start : 0) / motion.frame_rate));
  }
  out << "predicted: " << sequence << "\n\n";
  out << FormatConfusion(metrics, labels.names());
  out << "\n";
  return PrintGaitTable(*servable, package_dir, {path}, "", out);
}

// Every C3D trial with foot events under `folder`: the gait table alone.
absl::Status EvalGaitFolder(ModelBundle bundle, const std::string& package_dir, const std::string& folder,
                            std::ostream& out) {
  ASSIGN_OR_RETURN(const std::vector<std::string> trials, GaitTrialsIn(folder));
  if (trials.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(folder, " has no manifest.json (not a dataset) and no C3D file with foot events under it"));
  }
  ASSIGN_OR_RETURN(std::unique_ptr<Servable> servable, Servable::Create(std::move(bundle)));
  out << package_dir << " on " << trials.size() << " trials under " << folder << "\n";
  return PrintGaitTable(*servable, package_dir, trials, folder, out);
}

namespace {

// The novelty benchmark's table for one model and dataset.
absl::Status EvalNovelty(const ModelBundle& bundle, const Dataset& dataset, const std::vector<std::string>& novel,
                         int min_unknown_frames, std::ostream& out) {
  ASSIGN_OR_RETURN(const NoveltyReport r,
                   EvaluateNovelty(bundle, dataset, novel,
                                   {.min_unknown_frames = min_unknown_frames,
                                    .window = absl::GetFlag(FLAGS_novelty_window),
                                    .pooled_threshold = absl::GetFlag(FLAGS_pooled_threshold)}));
  out << absl::StreamFormat(
      "novelty on %s: %d known frames; served score %s, threshold %.4g (the folds' pooled %.4g), runs of %d frame(s)\n",
      dataset.name, r.known_frames, kServedNoveltyScore, r.threshold, r.pooled_threshold, r.min_unknown_frames);
  out << absl::StreamFormat("%-12s %8s", "novel class", "frames");
  for (const std::string& score : r.scores) out << absl::StreamFormat("  %-19s", score + " AUROC/FPR95");
  out << "  flagged\n";
  for (size_t n = 0; n < r.novel_classes.size(); ++n) {
    if (r.novel_frames[n] == 0) continue;
    out << absl::StreamFormat("%-12s %8d", r.novel_classes[n], r.novel_frames[n]);
    for (size_t s = 0; s < r.scores.size(); ++s) {
      out << absl::StreamFormat("  %6.3f / %-10.3f", r.auroc[n][s], r.fpr_at_95[n][s]);
    }
    out << absl::StreamFormat("  %6.2f%%\n", 100.0 * r.novel_flagged[n] / r.novel_frames[n]);
  }
  const v1::NoveltyThresholds& heldout = bundle.card.cross_validation().novelty();
  out << absl::StreamFormat(
      "known frames flagged unknown: %.2f%% (held-out folds: %s); accuracy on known frames %.2f%%, with flagging "
      "%.2f%%\n",
      100.0 * r.known_flagged / r.known_frames,
      heldout.has_unknown_fraction() ? absl::StrFormat("%.2f%%", 100 * heldout.unknown_fraction()) : "not measured",
      r.known_accuracy, r.known_accuracy_flagged);
  return absl::OkStatus();
}

}  // namespace

absl::Status RunLocalEval(int threads, std::ostream& out) {
  const std::string package_dir = absl::GetFlag(FLAGS_model), data_dir = absl::GetFlag(FLAGS_data);
  if (package_dir.empty() || data_dir.empty()) {
    return absl::InvalidArgumentError("usage: dtfcn-trainer eval --model REPO/NAME/VERSION --data DIR");
  }
  SetIntraOpThreads(threads);
  ASSIGN_OR_RETURN(ModelBundle bundle, LoadPackage(package_dir));
  if (MotionFormatOf(data_dir).value_or(MotionFormat::kBvh) == MotionFormat::kC3d) {
    return EvalAgainstGaitEvents(std::move(bundle), package_dir, data_dir, out);
  }
  if (std::error_code ec; std::filesystem::is_directory(data_dir, ec) &&
                          !std::filesystem::exists(std::filesystem::path(data_dir) / "manifest.json", ec)) {
    return EvalGaitFolder(std::move(bundle), package_dir, data_dir, out);
  }
  ASSIGN_OR_RETURN(Dataset dataset, LoadDataset(data_dir));
  const std::vector<std::string> novel = absl::GetFlag(FLAGS_novel_labels);
  if (absl::GetFlag(FLAGS_novelty) || !novel.empty()) {
    return EvalNovelty(bundle, dataset, novel, absl::GetFlag(FLAGS_min_unknown_frames), out);
  }
  const bool without_upper_body = absl::GetFlag(FLAGS_without_upper_body);
  ASSIGN_OR_RETURN(MetricsAccumulator metrics,
                   EvaluateBundle(bundle, dataset, {}, {.without_upper_body = without_upper_body}));
  const SplitMetrics s = metrics.Summary();
  out << absl::StreamFormat("%s on %s (%d sequences, %d frames%s)\n", package_dir, dataset.name, s.sequences, s.frames,
                            without_upper_body ? ", upper body absent" : "");
  out << absl::StreamFormat("frame accuracy %.2f%%  edit %.2f  F1@10 %.2f  F1@25 %.2f  F1@50 %.2f\n\n",
                            s.frame_accuracy, s.edit, s.f1[0], s.f1[1], s.f1[2]);
  out << FormatConfusion(metrics, dataset.labels.names());
  return absl::OkStatus();
}

}  // namespace dtfcn::server

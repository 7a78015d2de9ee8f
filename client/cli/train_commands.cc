#include "client/cli/train_commands.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "google/protobuf/util/json_util.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

namespace dtfcn::cli {

std::string FormatCrossValidation(const v1::CrossValidation& cv) {
  std::string out = absl::StrFormat("%-6s %9s %9s %7s %7s %7s %7s %8s\n", "fold", "train acc", "test acc", "edit",
                                    "F1@10", "F1@25", "F1@50", "seconds");
  auto row = [&](const std::string& name, const v1::Metrics& train, const v1::Metrics& test, double seconds) {
    absl::StrAppendFormat(&out, "%-6s %8.2f%% %8.2f%% %7.2f %7.2f %7.2f %7.2f %8.1f\n", name, train.frame_accuracy(),
                          test.frame_accuracy(), test.edit_score(), test.f1_at_10(), test.f1_at_25(), test.f1_at_50(),
                          seconds);
  };
  double total = 0;
  for (const v1::FoldResult& f : cv.folds()) {
    row(absl::StrCat(f.fold() + 1), f.train(), f.test(), f.seconds());
    total += f.seconds();
  }
  row("mean", cv.mean_train(), cv.mean_test(), total);
  absl::StrAppendFormat(&out, "%-6s %8.2f%% %8.2f%% %7.2f %7.2f %7.2f %7.2f\n", "std", cv.std_train().frame_accuracy(),
                        cv.std_test().frame_accuracy(), cv.std_test().edit_score(), cv.std_test().f1_at_10(),
                        cv.std_test().f1_at_25(), cv.std_test().f1_at_50());
  return out;
}

absl::Status RunTrain(const TrainCommandOptions& options, std::ostream& out) {
  if (options.data_dir.empty()) return absl::InvalidArgumentError("--data DIR is required");
  TrainOptions train = options.train;
  RETURN_IF_ERROR(CompleteTrainOptions(&train));
  if (!options.publish_dir.empty()) train.training.set_final_fit(true);
  ASSIGN_OR_RETURN(Dataset dataset, LoadDataset(options.data_dir));
  out << absl::StreamFormat("training %s on %s: %d sequences, %d frames, %d folds x %d epochs, %d threads\n",
                            train.architecture.name().empty() ? "dtfcn" : train.architecture.name(), dataset.name,
                            dataset.sequences.size(), dataset.num_frames(), train.training.folds(),
                            train.training.epochs(), train.training.threads());
  ProgressCallback progress = [&](const EpochReport& r) {
    const bool last = r.epoch == r.epochs;
    if (!options.quiet_epochs || last || r.resumed) {
      const std::string fold = r.fold == r.folds ? std::string("final") : absl::StrFormat("%d/%d", r.fold + 1, r.folds);
      out << absl::StreamFormat("fold %s epoch %d/%d loss %.4f acc %.2f%% %.2fs%s\n", fold, r.epoch, r.epochs, r.loss,
                                r.accuracy, r.seconds, r.resumed ? " (resumed from checkpoint)" : "");
      out.flush();
    }
    return true;
  };
  if (options.only_fold > 0) {
    if (options.only_fold > train.training.folds()) {
      return absl::InvalidArgumentError(absl::StrCat("--fold must be 1..", train.training.folds()));
    }
    ASSIGN_OR_RETURN(v1::FoldResult fold, RunFold(dataset, train, options.only_fold - 1, progress));
    v1::CrossValidation cv;
    *cv.add_folds() = fold;
    AggregateFolds(&cv);
    out << "\n" << FormatCrossValidation(cv);
    return absl::OkStatus();
  }
  ASSIGN_OR_RETURN(CrossValidationOutcome outcome, RunCrossValidation(dataset, train, progress));
  out << "\n" << FormatCrossValidation(outcome.cross_validation);
  if (!options.results_json.empty()) {
    std::string json;
    google::protobuf::util::JsonPrintOptions print;
    print.add_whitespace = true;
    print.preserve_proto_field_names = true;
    (void)google::protobuf::util::MessageToJsonString(outcome.cross_validation, &json, print);
    RETURN_IF_ERROR(WriteFileAtomically(options.results_json, json));
    out << "results written to " << options.results_json << "\n";
  }
  if (!options.publish_dir.empty() && outcome.final_model) {
    ASSIGN_OR_RETURN(int64_t version, PublishPackage(options.publish_dir, *outcome.final_model));
    out << absl::StreamFormat("published %s/%d (%d parameters, lookahead %d frames at %.1f Hz)\n", options.publish_dir,
                              version, outcome.final_model->card.architecture().parameter_count(),
                              outcome.final_model->card.architecture().lookahead_frames(),
                              outcome.final_model->card.frame_rate());
  }
  return absl::OkStatus();
}

absl::Status RunEval(const std::string& package_dir, const std::string& data_dir, std::ostream& out) {
  if (package_dir.empty() || data_dir.empty()) return absl::InvalidArgumentError("usage: dtfcn eval --model PKG --data DIR");
  ASSIGN_OR_RETURN(ModelBundle bundle, LoadPackage(package_dir));
  ASSIGN_OR_RETURN(Dataset dataset, LoadDataset(data_dir));
  ASSIGN_OR_RETURN(MetricsAccumulator metrics, EvaluateBundle(bundle, dataset, {}));
  const SplitMetrics s = metrics.Summary();
  out << absl::StreamFormat("%s on %s (%d sequences, %d frames)\n", package_dir, dataset.name, s.sequences, s.frames);
  out << absl::StreamFormat("frame accuracy %.2f%%  edit %.2f  F1@10 %.2f  F1@25 %.2f  F1@50 %.2f\n\n",
                            s.frame_accuracy, s.edit, s.f1[0], s.f1[1], s.f1[2]);
  out << FormatConfusion(metrics, dataset.labels.names());
  return absl::OkStatus();
}

}  // namespace dtfcn::cli

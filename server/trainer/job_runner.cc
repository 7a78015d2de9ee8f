#include "server/trainer/job_runner.h"

#include <algorithm>
#include <filesystem>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "model/encode/body.h"
#include "model/eval/calibration.h"
#include "model/io/dataset.h"
#include "model/nets/networks.h"
#include "model/package/package.h"
#include "model/train/fine_tune.h"
#include "model/util/crash_point.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

namespace dtfcn::server {
namespace {

namespace fs = std::filesystem;

TrainOptions OptionsOf(const v1::JobSpec& spec, const JobEnvironment& env) {
  TrainOptions options;
  options.architecture = spec.architecture();
  options.training = spec.training();
  options.training.set_threads(env.threads);
  options.checkpoint_dir = env.checkpoint_dir;
  options.body = spec.body();
  options.interrupt = env.interrupt;
  options.init_from = ParentPackageOf(env.model_repository, spec);
  return options;
}

absl::Status CheckPublishPolicy(const v1::PublishPolicy& p) {
  if (p.min_accuracy() < 0 || p.min_accuracy() > 100) {
    return absl::InvalidArgumentError("spec.publish.min_accuracy must be a percentage in [0, 100]");
  }
  return absl::OkStatus();
}

// The card of spec.init_from; NOT_FOUND naming it when the repository lacks it.
absl::StatusOr<v1::ModelCard> ParentCard(const std::string& model_repository, const v1::JobSpec& spec) {
  const std::string path = (fs::path(ParentPackageOf(model_repository, spec)) / kModelCardFile).string();
  auto json = ReadFile(path);
  if (!json.ok()) {
    return absl::NotFoundError(absl::StrCat("spec.init_from '", spec.init_from(),
                                            "': the trainer's model repository has no such version"));
  }
  return CardFromJson(*json, path);
}

// init_from is NAME/VERSION: a model folder of the repository and a version number.
absl::Status CheckInitFromName(absl::string_view init_from) {
  const size_t slash = init_from.find('/');
  const absl::string_view name = init_from.substr(0, slash);
  const absl::string_view version = slash == absl::string_view::npos ? "" : init_from.substr(slash + 1);
  int64_t number = 0;
  if (slash == absl::string_view::npos || !absl::SimpleAtoi(version, &number) || number < 1 ||
      version.find_first_not_of("0123456789") != absl::string_view::npos) {
    return absl::InvalidArgumentError(absl::StrCat("spec.init_from '", init_from,
                                                   "' must be NAME/VERSION of the trainer's model repository, e.g. "
                                                   "walks/3"));
  }
  return CheckFolderName("spec.init_from's model name", name);
}

std::optional<v1::ModelCard> LatestCard(const std::string& model_dir) {
  const std::vector<int64_t> versions = ListVersions(model_dir);
  if (versions.empty()) return std::nullopt;
  const std::string path = (fs::path(model_dir) / std::to_string(versions.back()) / kModelCardFile).string();
  auto json = ReadFile(path);
  if (!json.ok()) return std::nullopt;
  auto card = CardFromJson(*json, path);
  if (!card.ok()) return std::nullopt;
  return *card;
}

// Where `path` really is (symlinks resolved) must be inside `root`: a dataset
// named by a caller may not reach files elsewhere through a link.
absl::Status CheckResolvesInside(const fs::path& root, const fs::path& path, absl::string_view what) {
  std::error_code ec;
  const fs::path real_root = fs::canonical(root, ec);
  if (ec) return absl::FailedPreconditionError(absl::StrCat("the trainer's data root ", root.string(), ": ", ec.message()));
  const fs::path real = fs::weakly_canonical(path, ec);
  if (ec) return absl::NotFoundError(absl::StrCat(what, ": ", ec.message()));
  const fs::path inside = real.lexically_relative(real_root);
  if (inside.empty() || *inside.begin() == "..") {
    return absl::PermissionDeniedError(
        absl::StrCat(what, " resolves to ", real.string(), ", outside the trainer's data root (through a symlink)"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status CheckFolderName(absl::string_view field, absl::string_view name) {
  if (name.empty()) return absl::InvalidArgumentError(absl::StrCat(field, " is empty"));
  if (name.size() > 100) return absl::InvalidArgumentError(absl::StrCat(field, " is longer than 100 characters"));
  if (name.front() == '.') {
    return absl::InvalidArgumentError(absl::StrCat(field, " '", name, "' may not start with '.' (hidden names are the trainer's)"));
  }
  for (char c : name) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-')) {
      return absl::InvalidArgumentError(absl::StrCat(field, " '", name,
                                                     "' may only hold letters, digits, '.', '_' and '-' (it names a "
                                                     "folder directly under the root)"));
    }
  }
  return absl::OkStatus();
}

absl::Status CompleteJobSpec(const std::string& data_root, v1::JobSpec* spec) {
  RETURN_IF_ERROR(CheckFolderName("spec.dataset", spec->dataset()));
  RETURN_IF_ERROR(CheckFolderName("spec.model_name", spec->model_name()));
  const fs::path dir = fs::path(data_root) / spec->dataset();
  if (std::error_code ec; !fs::exists(dir / kManifestFileName, ec)) {
    return absl::NotFoundError(absl::StrCat("no dataset '", spec->dataset(), "' under the trainer's data root"));
  }
  if (!spec->init_from().empty()) {
    // The architecture is the parent's: checked against it (CheckParent) when the job is submitted.
    RETURN_IF_ERROR(CheckInitFromName(spec->init_from()));
    TrainOptions options;
    options.training = spec->training();
    options.body = spec->body();
    options.init_from = spec->init_from();
    RETURN_IF_ERROR(CompleteTrainOptions(&options));
    *spec->mutable_training() = options.training;
    return CheckPublishPolicy(spec->publish());
  }
  if (spec->architecture().name().empty()) spec->mutable_architecture()->set_name(kDefaultArchitecture);
  TrainOptions options;
  options.architecture = spec->architecture();
  options.training = spec->training();
  options.body = spec->body();
  RETURN_IF_ERROR(CompleteTrainOptions(&options));
  // The architecture is checked against a dataset-sized config at run time;
  // here its name and widths are checked with placeholder sizes.
  v1::ArchitectureConfig probe = options.architecture;
  probe.set_num_joints(31);
  probe.set_num_classes(2);
  // A budget in seconds is checked at a placeholder 60 Hz; the run converts
  // it at the dataset's training rate.
  RETURN_IF_ERROR(ResolveLookaheadBudget(&probe, 60));
  RETURN_IF_ERROR(CompleteArchitecture(&probe));
  *spec->mutable_training() = options.training;
  return CheckPublishPolicy(spec->publish());
}

std::string ParentPackageOf(const std::string& model_repository, const v1::JobSpec& spec) {
  return spec.init_from().empty() ? std::string() : (fs::path(model_repository) / spec.init_from()).string();
}

absl::Status CheckParent(const std::string& model_repository, const v1::JobSpec& spec,
                         const std::vector<std::string>& labels) {
  if (spec.init_from().empty()) return absl::OkStatus();
  ASSIGN_OR_RETURN(const v1::ModelCard card, ParentCard(model_repository, spec));
  return CheckParentFits(card, spec.init_from(), spec.architecture(), spec.body(), labels);
}

v1::Dataset DatasetSummary(const std::string& name, const Dataset& dataset) {
  v1::Dataset d;
  d.set_name(name);
  d.set_num_sequences(static_cast<int32_t>(dataset.sequences.size()));
  d.set_num_frames(dataset.num_frames());
  d.set_fingerprint(dataset.fingerprint);
  for (const std::string& label : dataset.labels.names()) d.add_label_names(label);
  if (!dataset.sequences.empty()) d.set_num_joints(dataset.sequences.front().motion.num_joints());
  d.set_frame_rate(dataset.frame_rate);
  return d;
}

PublishDecision DecidePublish(const v1::PublishPolicy& policy, const v1::CrossValidation& cv,
                              const std::optional<v1::ModelCard>& latest) {
  const double accuracy = cv.mean_test().frame_accuracy();
  switch (policy.mode()) {
    case v1::PublishPolicy::ALWAYS:
      return {true, "publish policy ALWAYS"};
    case v1::PublishPolicy::IF_BETTER: {
      if (accuracy < policy.min_accuracy()) {
        return {false, absl::StrFormat("mean CV test accuracy %.2f%% is below the policy's minimum %.2f%%", accuracy,
                                       policy.min_accuracy())};
      }
      if (latest.has_value()) {
        const double current = latest->cross_validation().mean_test().frame_accuracy();
        if (accuracy < current + policy.min_improvement()) {
          return {false, absl::StrFormat("mean CV test accuracy %.2f%% does not beat version %d's %.2f%% by %.2f points",
                                         accuracy, latest->version(), current, policy.min_improvement())};
        }
        return {true, absl::StrFormat("mean CV test accuracy %.2f%% beats version %d's %.2f%% by %.2f points or more",
                                      accuracy, latest->version(), current, policy.min_improvement())};
      }
      return {true, absl::StrFormat("mean CV test accuracy %.2f%% reaches the minimum %.2f%%; first version", accuracy,
                                    policy.min_accuracy())};
    }
    default:
      return {false, "publish policy NEVER"};
  }
}

absl::StatusOr<Dataset> LoadDatasetUnderRoot(const std::string& data_root, const std::string& name) {
  const fs::path dir = fs::path(data_root) / name;
  const std::string what = absl::StrCat("dataset '", name, "'");
  RETURN_IF_ERROR(CheckResolvesInside(data_root, dir, what));
  ASSIGN_OR_RETURN(const v1::DatasetManifest manifest, ReadManifest(dir.string()));
  for (const auto& seq : manifest.sequences()) {
    for (const std::string& file : {seq.motion(), seq.labels()}) {
      RETURN_IF_ERROR(CheckResolvesInside(data_root, dir / file, absl::StrCat(what, " file ", file)));
    }
  }
  return LoadDataset(dir.string());
}

absl::StatusOr<Dataset> LoadJobDataset(const JobEnvironment& env, const v1::JobSpec& spec) {
  ASSIGN_OR_RETURN(Dataset dataset, LoadDatasetUnderRoot(env.data_root, spec.dataset()));
  if (dataset.sequences.size() < static_cast<size_t>(spec.training().folds())) {
    return absl::InvalidArgumentError(absl::StrCat("dataset '", spec.dataset(), "' has ", dataset.sequences.size(),
                                                   " sequences, fewer than spec.training.folds = ",
                                                   spec.training().folds()));
  }
  return dataset;
}

absl::StatusOr<v1::FoldResult> RunJobFold(const JobEnvironment& env, const Dataset& dataset, const v1::JobSpec& spec,
                                          int fold, const ProgressCallback& on_epoch) {
  if (fold < 0 || fold >= spec.training().folds()) {
    return absl::InvalidArgumentError(absl::StrCat("fold ", fold, " is not in 0..", spec.training().folds() - 1));
  }
  return RunFold(dataset, OptionsOf(spec, env), fold, on_epoch);
}

absl::Status CheckModelBudget(const std::string& model_repository, const v1::JobSpec& spec, int num_joints,
                              int num_labels, int64_t max_parameters) {
  if (!spec.init_from().empty()) {
    ASSIGN_OR_RETURN(const v1::ModelCard parent, ParentCard(model_repository, spec));
    return CheckParameterBudget(parent.architecture(), max_parameters, kMaxModelParametersFlag);
  }
  v1::ArchitectureConfig probe = spec.architecture();
  probe.set_num_joints(spec.body() == kCanonicalBody ? static_cast<int>(CanonicalPoints().size()) : num_joints);
  probe.set_num_classes(std::max(num_labels, 2));
  probe.clear_max_lookahead_seconds();  // moves padding, not weights
  probe.clear_max_lookahead_frames();
  RETURN_IF_ERROR(CompleteArchitecture(&probe));
  return CheckParameterBudget(probe, max_parameters, kMaxModelParametersFlag);
}

absl::Status FinishJob(const JobEnvironment& env, const Dataset& dataset, v1::Job* job, const JobHooks& hooks) {
  const ProgressCallback& on_epoch = hooks.on_epoch;
  const v1::JobSpec& spec = job->spec();
  v1::CrossValidation* cv = job->mutable_cross_validation();
  if (cv->folds_size() != spec.training().folds()) {
    return absl::FailedPreconditionError(absl::StrCat("job ", job->id(), " has ", cv->folds_size(), " of ",
                                                      spec.training().folds(), " fold results"));
  }
  AggregateFolds(cv);
  job->set_dataset_fingerprint(dataset.fingerprint);
  const std::string model_dir = (fs::path(env.model_repository) / spec.model_name()).string();
  const std::optional<v1::ModelCard> latest = LatestCard(model_dir);
  if (latest.has_value() && !job->id().empty() && latest->job_id() == job->id()) {
    // A run of this job that published and stopped before it could record it.
    job->set_published(true);
    job->set_published_version(latest->version());
    job->set_publish_reason("published by an earlier run of this job");
    return absl::OkStatus();
  }
  const PublishDecision decision = DecidePublish(spec.publish(), *cv, latest);
  job->set_publish_reason(decision.reason);
  if (!decision.publish && !spec.training().final_fit()) return absl::OkStatus();
  ModelBundle bundle;
  RETURN_IF_ERROR(RunFold(dataset, OptionsOf(spec, env), -1, on_epoch, &bundle).status());
  if (!decision.publish) return absl::OkStatus();
  if (hooks.may_publish && !hooks.may_publish()) return absl::CancelledError("stopped before publishing");
  bundle.card.set_model_name(spec.model_name());
  *bundle.card.mutable_cross_validation() = *cv;
  ClearFoldStatistics(bundle.card.mutable_cross_validation());  // the fit is kept
  bundle.card.set_dataset_fingerprint(dataset.fingerprint);
  bundle.card.set_job_id(job->id());
  ASSIGN_OR_RETURN(const int64_t version, PublishPackage(model_dir, bundle));
  job->set_published(true);
  job->set_published_version(version);
  PausePoint("job.published");  // the fault tests' window between publishing and recording it
  return absl::OkStatus();
}

absl::Status RunJob(const JobEnvironment& env, v1::Job* job, const JobHooks& hooks) {
  ASSIGN_OR_RETURN(const Dataset dataset, LoadJobDataset(env, job->spec()));
  // Again here: a job queued under a larger budget, before a restart.
  const int joints = dataset.sequences.empty() ? 0 : dataset.sequences.front().motion.num_joints();
  RETURN_IF_ERROR(
      CheckModelBudget(env.model_repository, job->spec(), joints, dataset.labels.size(), env.max_model_parameters));
  v1::CrossValidation* cv = job->mutable_cross_validation();
  for (int fold = cv->folds_size(); fold < job->spec().training().folds(); ++fold) {
    ASSIGN_OR_RETURN(v1::FoldResult result, RunJobFold(env, dataset, job->spec(), fold, hooks.on_epoch));
    *cv->add_folds() = std::move(result);
    AggregateFolds(cv);
    if (hooks.on_progress) hooks.on_progress(*job);
  }
  return FinishJob(env, dataset, job, hooks);
}

}  // namespace dtfcn::server

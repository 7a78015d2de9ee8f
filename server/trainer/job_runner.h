// One training job, start to end, without gRPC: validate the spec, run (or
// resume) its cross-validation folds, decide whether to publish, fit the
// final model and publish it into the model repository.
#ifndef DTFCN_SERVER_TRAINER_JOB_RUNNER_H_
#define DTFCN_SERVER_TRAINER_JOB_RUNNER_H_

#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "dtfcn/v1/trainer.pb.h"
#include "model/eval/cross_validation.h"
#include "model/train/train.h"

namespace dtfcn::server {

// A dataset or model name: 1-100 characters of [A-Za-z0-9._-], not
// starting with '.', so that it can only name a visible folder directly
// under its root.
// INVALID_ARGUMENT naming `field` otherwise.
absl::Status CheckFolderName(absl::string_view field, absl::string_view name);

// Checks a submitted spec and fills its defaults (TrainingParams as
// CompleteTrainOptions; architecture "dtfcn", unless the job fine-tunes a
// parent, init_from NAME/VERSION, whose architecture it keeps): the dataset must be a folder
// with a manifest under `data_root` (NOT_FOUND otherwise), names safe,
// hyper-parameters in range (INVALID_ARGUMENT naming the field).
absl::Status CompleteJobSpec(const std::string& data_root, v1::JobSpec* spec);

// What ListDatasets and UploadDataset report of a loaded dataset.
v1::Dataset DatasetSummary(const std::string& name, const Dataset& dataset);

struct PublishDecision {
  bool publish = false;
  std::string reason;
};
// `latest` is the card of the model's current latest version, if any.
PublishDecision DecidePublish(const v1::PublishPolicy& policy, const v1::CrossValidation& cv,
                              const std::optional<v1::ModelCard>& latest);

struct JobEnvironment {
  std::string data_root;
  std::string model_repository;
  std::string checkpoint_dir;  // this job's; folds resume from it
  int threads = 2;
  // Largest model a job may train (0 = no limit); RESOURCE_EXHAUSTED above it.
  int64_t max_model_parameters = 0;
  // Set: training stops before its next batch (TrainOptions::interrupt).
  const std::atomic<bool>* interrupt = nullptr;
};

struct JobHooks {
  // After every epoch; return false to stop (the job then ends CANCELLED).
  ProgressCallback on_epoch;
  // After every fold result is added to the job and at the end: persist it.
  std::function<void(const v1::Job&)> on_progress;
  // Asked once, right before a version is published: false (a cancel came)
  // ends the job CANCELLED with nothing published. Publication is the commit
  // point: once this said true, the job succeeds whatever comes after.
  std::function<bool()> may_publish;
};

// The flag an operator raises when a spec is over the parameter budget.
inline constexpr char kMaxModelParametersFlag[] = "--max_model_parameters";
// Its default: 20 M parameters, 320 MiB of weights, gradients and Adam state.
inline constexpr int64_t kDefaultMaxModelParameters = 20'000'000;

// The architecture `spec` trains on `dataset`, completed, checked against
// `max_parameters` (CheckParameterBudget; 0 = no limit). Builds nothing.
// A fine-tuning (spec.init_from) is checked with its parent's architecture.
absl::Status CheckModelBudget(const std::string& model_repository, const v1::JobSpec& spec, int num_joints,
                              int num_labels, int64_t max_parameters);

// spec.init_from's package folder in the repository ("" when unset).
std::string ParentPackageOf(const std::string& model_repository, const v1::JobSpec& spec);
// A fine-tuning's parent against the spec and its dataset's labels: NOT_FOUND
// when the repository has no such version; INVALID_ARGUMENT (CheckParentFits)
// when the spec's architecture or body, or a label, disagrees with it. OK
// without init_from.
absl::Status CheckParent(const std::string& model_repository, const v1::JobSpec& spec,
                         const std::vector<std::string>& labels);

// Loads <data_root>/<name>; PERMISSION_DENIED if the folder or a file it lists
// resolves (through a symlink) outside the data root.
absl::StatusOr<Dataset> LoadDatasetUnderRoot(const std::string& data_root, const std::string& name);

// The job's dataset (LoadDatasetUnderRoot), checked against its spec (enough
// sequences for the folds).
absl::StatusOr<Dataset> LoadJobDataset(const JobEnvironment& env, const v1::JobSpec& spec);

// One fold of a job: an independent unit that resumes from its checkpoint
// in env.checkpoint_dir, so running it again after an interruption gives
// the same result.
absl::StatusOr<v1::FoldResult> RunJobFold(const JobEnvironment& env, const Dataset& dataset, const v1::JobSpec& spec,
                                          int fold, const ProgressCallback& on_epoch);

// After every fold: aggregates them, decides whether to publish, fits the
// final model when it is published (or final_fit asks) and publishes it.
// Fills the job's cross_validation means, published, published_version and publish_reason.
absl::Status FinishJob(const JobEnvironment& env, const Dataset& dataset, v1::Job* job, const JobHooks& hooks);

// Runs `job` (spec completed) to its end: folds already in
// job->cross_validation() are kept, a fold in progress resumes from its
// checkpoint, so a job interrupted at any point and run again ends exactly
// as if it had never stopped. Leaves the state to the caller.
absl::Status RunJob(const JobEnvironment& env, v1::Job* job, const JobHooks& hooks);

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_TRAINER_JOB_RUNNER_H_

// A job as files on shared storage, so that its folds can run as separate
// processes or pods (one Kubernetes Indexed Job pod per fold):
//
//   <job_dir>/spec.json          dtfcn.v1.JobSpec as JSON (the job id is the folder name)
//   <job_dir>/fold_<i>.json      dtfcn.v1.FoldResult of fold i, written atomically when done
//   <job_dir>/checkpoints/       per-epoch checkpoints, so a killed fold resumes
//   <job_dir>/result.json        dtfcn.v1.Job after aggregation and publication
//
// Both steps are idempotent: a fold already done returns its result, and an
// aggregated job returns its result without publishing again.
#ifndef DTFCN_SERVER_TRAINER_JOB_FOLDER_H_
#define DTFCN_SERVER_TRAINER_JOB_FOLDER_H_

#include <string>

#include "absl/status/statusor.h"
#include "dtfcn/v1/trainer.pb.h"
#include "model/eval/cross_validation.h"
#include "model/train/train.h"

namespace dtfcn::server {

struct JobFolder {
  std::string job_dir;
  std::string data_root;
  std::string model_repository;  // aggregation only
  int threads = 2;
};

// Runs fold `fold` (0-based) of the job, or returns its stored result.
absl::StatusOr<v1::FoldResult> RunFoldUnit(const JobFolder& folder, int fold, const ProgressCallback& on_epoch);

// Combines every fold's result, then decides, fits and publishes as the
// trainer service does. FAILED_PRECONDITION naming the folds still missing.
absl::StatusOr<v1::Job> AggregateJob(const JobFolder& folder, const ProgressCallback& on_epoch);

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_TRAINER_JOB_FOLDER_H_

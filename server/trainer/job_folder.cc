#include "server/trainer/job_folder.h"

#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "google/protobuf/util/json_util.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"
#include "server/trainer/job_runner.h"

namespace dtfcn::server {
namespace {

namespace fs = std::filesystem;

template <typename Message>
absl::StatusOr<Message> ReadJson(const fs::path& path) {
  ASSIGN_OR_RETURN(std::string json, ReadFile(path.string()));
  Message message;
  if (auto s = google::protobuf::util::JsonStringToMessage(json, &message); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(path.string(), ": ", s.ToString()));
  }
  return message;
}

absl::Status WriteJson(const fs::path& path, const google::protobuf::Message& message) {
  std::string json;
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  options.preserve_proto_field_names = true;
  (void)google::protobuf::util::MessageToJsonString(message, &json, options);
  return WriteFileAtomically(path.string(), json);
}

fs::path FoldPath(const JobFolder& folder, int fold) { return fs::path(folder.job_dir) / absl::StrCat("fold_", fold, ".json"); }

absl::StatusOr<v1::JobSpec> ReadSpec(const JobFolder& folder) {
  ASSIGN_OR_RETURN(v1::JobSpec spec, ReadJson<v1::JobSpec>(fs::path(folder.job_dir) / "spec.json"));
  RETURN_IF_ERROR(CompleteJobSpec(folder.data_root, &spec));
  return spec;
}

JobEnvironment EnvironmentOf(const JobFolder& folder) {
  return {.data_root = folder.data_root,
          .model_repository = folder.model_repository,
          .checkpoint_dir = (fs::path(folder.job_dir) / "checkpoints").string(),
          .threads = folder.threads};
}

}  // namespace

absl::StatusOr<v1::FoldResult> RunFoldUnit(const JobFolder& folder, int fold, const ProgressCallback& on_epoch) {
  if (std::error_code ec; fs::exists(FoldPath(folder, fold), ec)) return ReadJson<v1::FoldResult>(FoldPath(folder, fold));
  ASSIGN_OR_RETURN(const v1::JobSpec spec, ReadSpec(folder));
  const JobEnvironment env = EnvironmentOf(folder);
  ASSIGN_OR_RETURN(const Dataset dataset, LoadJobDataset(env, spec));
  ASSIGN_OR_RETURN(v1::FoldResult result, RunJobFold(env, dataset, spec, fold, on_epoch));
  RETURN_IF_ERROR(WriteJson(FoldPath(folder, fold), result));
  return result;
}

absl::StatusOr<v1::Job> AggregateJob(const JobFolder& folder, const ProgressCallback& on_epoch) {
  const fs::path result_path = fs::path(folder.job_dir) / "result.json";
  if (std::error_code ec; fs::exists(result_path, ec)) return ReadJson<v1::Job>(result_path);
  v1::Job job;
  job.set_id(fs::path(folder.job_dir).filename().string());
  ASSIGN_OR_RETURN(*job.mutable_spec(), ReadSpec(folder));
  std::vector<std::string> missing;
  for (int fold = 0; fold < job.spec().training().folds(); ++fold) {
    if (std::error_code ec; !fs::exists(FoldPath(folder, fold), ec)) {
      missing.push_back(absl::StrCat(fold));
      continue;
    }
    ASSIGN_OR_RETURN(*job.mutable_cross_validation()->add_folds(), ReadJson<v1::FoldResult>(FoldPath(folder, fold)));
  }
  if (!missing.empty()) {
    return absl::FailedPreconditionError(
        absl::StrCat("job ", job.id(), " lacks the results of fold(s) ", absl::StrJoin(missing, ", ")));
  }
  const JobEnvironment env = EnvironmentOf(folder);
  ASSIGN_OR_RETURN(const Dataset dataset, LoadJobDataset(env, job.spec()));
  RETURN_IF_ERROR(FinishJob(env, dataset, &job, JobHooks{.on_epoch = on_epoch}));
  job.set_state(v1::Job::SUCCEEDED);
  RETURN_IF_ERROR(WriteJson(result_path, job));
  return job;
}

}  // namespace dtfcn::server

// dtfcn-trainer: cross-validation jobs as a gRPC service; publishes model
// versions into the repository dtfcn-server watches.
//
//   dtfcn-trainer --data_root DIR --model_repository DIR [--state_dir DIR]
//                 [--port 8501] [--metrics_port 9091] [--tls_cert F --tls_key F [--tls_client_ca F]]
//   dtfcn-trainer run-fold --job_dir DIR --data_root DIR [--fold I]
//   dtfcn-trainer aggregate --job_dir DIR --data_root DIR --model_repository DIR
//   dtfcn-trainer train --data DIR [--arch dtfcn] [--folds 7] [--epochs 100] [--out REPO/NAME] [--fold I]
//   dtfcn-trainer eval --model REPO/NAME/VERSION --data DIR
//
// train and eval run here, without the service (local_commands.h).
//
// run-fold and aggregate are the job's units for running beyond one machine
// (see job_folder.h): --fold defaults to $JOB_COMPLETION_INDEX, as a
// Kubernetes Indexed Job sets it.
//
// Jobs live in <state_dir>/jobs.db (SQLite) with their checkpoints beside
// it: after a restart, or kill -9, queued jobs stay queued and a running one
// resumes from its last epoch. SIGTERM: dtfcn.v1.Trainer health goes
// NOT_SERVING, new calls get UNAVAILABLE, the running job stops before its
// next batch (it resumes from its last epoch at the next start), watches end
// with UNAVAILABLE, calls still running get --drain_seconds, exit 0.
#include <cstdlib>
#include <iostream>
#include <memory>
#include <string>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"
#include "absl/synchronization/mutex.h"
#include "model/train/train_flags.h"
#include "grpcpp/ext/proto_server_reflection_plugin.h"
#include "grpcpp/grpcpp.h"
#include "grpcpp/health_check_service_interface.h"
#include "model/util/file_util.h"
#include "model/util/log_line.h"
#include "model/util/status_macros.h"
#include "server/common/help.h"
#include "server/common/metrics.h"
#include "server/common/stop_signal.h"
#include "server/common/tls_flags.h"
#include "server/common/work_pool.h"
#include "server/trainer/dataset_upload.h"
#include "server/trainer/job_folder.h"
#include "server/trainer/job_manager.h"
#include "server/trainer/job_runner.h"
#include "server/trainer/local_commands.h"
#include "server/trainer/trainer_service.h"

ABSL_FLAG(std::string, data_root, "", "folder of dataset folders, each with a manifest.json (required)");
ABSL_FLAG(std::string, model_repository, "", "model repository to publish versions into (required)");
ABSL_FLAG(std::string, state_dir, "", "job database and checkpoints (default: <data_root>/.dtfcn-trainer)");
ABSL_FLAG(std::string, host, "127.0.0.1", "address to listen on (0.0.0.0 for all interfaces)");
ABSL_FLAG(int, port, 8501, "gRPC port; 0 picks a free one (it is logged)");
ABSL_FLAG(int, metrics_port, 9091, "Prometheus /metrics port; 0 picks a free one");
ABSL_FLAG(int, max_concurrent_jobs, 1, "jobs running at once; the rest wait in submission order");
ABSL_FLAG(int, threads, 2, "LibTorch threads shared by the running jobs (train, eval: of that run)");
ABSL_FLAG(int, max_upload_mb, 4096, "largest dataset UploadDataset accepts, MiB");
ABSL_FLAG(int64_t, max_model_parameters, dtfcn::server::kDefaultMaxModelParameters,
          "largest model a job may ask for, in parameters (training holds 16 bytes each); 0 = no limit");
ABSL_FLAG(int, job_threads, 2, "threads answering job calls (Get, List, Cancel, Watch: the job store)");
ABSL_FLAG(int, dataset_threads, 2, "threads checking datasets (Submit, ListDatasets) and writing uploads");
ABSL_FLAG(int, max_queued_calls, 256, "calls waiting for a thread, per kind, before RESOURCE_EXHAUSTED");
ABSL_FLAG(double, drain_seconds, 10, "on SIGTERM: grace period for running calls; the rest are cancelled");
ABSL_FLAG(bool, deadlock_detection, false,
          "check every lock acquisition against the lock order seen so far and abort on a cycle (tests)");
ABSL_FLAG(std::string, job_dir, "", "run-fold/aggregate: the job's folder on shared storage (spec.json inside)");
ABSL_FLAG(int, fold, -1, "run-fold: 0-based fold, -1 = $JOB_COMPLETION_INDEX; train: only this fold, -1 = all");
ABSL_FLAG(std::string, auth_token_file, "",
          "file holding a bearer token; when set, SubmitJob, CancelJob and UploadDataset need it");

namespace dtfcn::server {
namespace {

constexpr char kReadyService[] = "dtfcn.v1.Trainer";

absl::Status Run() {
  JobManagerOptions options;
  options.data_root = absl::GetFlag(FLAGS_data_root);
  options.model_repository = absl::GetFlag(FLAGS_model_repository);
  options.state_dir = absl::GetFlag(FLAGS_state_dir);
  if (options.data_root.empty()) return absl::InvalidArgumentError("--data_root DIR is required");
  if (options.model_repository.empty()) return absl::InvalidArgumentError("--model_repository DIR is required");
  if (options.state_dir.empty()) options.state_dir = options.data_root + "/.dtfcn-trainer";
  options.max_concurrent_jobs = absl::GetFlag(FLAGS_max_concurrent_jobs);
  options.threads = absl::GetFlag(FLAGS_threads);
  options.max_model_parameters = absl::GetFlag(FLAGS_max_model_parameters);
  if (options.max_model_parameters < 0) return absl::InvalidArgumentError("--max_model_parameters must be >= 0");
  if (absl::GetFlag(FLAGS_max_upload_mb) < 1) return absl::InvalidArgumentError("--max_upload_mb must be at least 1");
  if (absl::GetFlag(FLAGS_job_threads) < 1 || absl::GetFlag(FLAGS_dataset_threads) < 1) {
    return absl::InvalidArgumentError("--job_threads and --dataset_threads must be at least 1");
  }
  std::string token;
  if (const std::string file = absl::GetFlag(FLAGS_auth_token_file); !file.empty()) {
    ASSIGN_OR_RETURN(token, ReadFile(file));
    token = std::string(absl::StripAsciiWhitespace(token));
    if (token.empty()) return absl::InvalidArgumentError(absl::StrCat("--auth_token_file ", file, " is empty"));
  }
  ASSIGN_OR_RETURN(auto credentials, ServerCredentialsFromFiles(TlsFilesFromFlags()));
  const std::string host = absl::GetFlag(FLAGS_host);
  ASSIGN_OR_RETURN(std::unique_ptr<ServerMetrics> metrics,
                   ServerMetrics::Create(absl::StrCat(host, ":", absl::GetFlag(FLAGS_metrics_port)), "dtfcn-trainer"));
  if (const int stale = RemoveStaleUploads(options.data_root); stale > 0) {
    LogLine(std::cout, absl::StrCat("dtfcn-trainer: removed ", stale, " unfinished upload(s) of an earlier run"));
  }
  ASSIGN_OR_RETURN(std::unique_ptr<JobManager> jobs, JobManager::Create(options, &metrics->registry()));
  // Job-store reads and writes, dataset checks and upload writes: never on a gRPC thread.
  const int max_queued = absl::GetFlag(FLAGS_max_queued_calls);
  auto escaped = [m = metrics.get()](const char*) { m->RecordInternalError("work pool"); };
  auto job_pool = std::make_unique<WorkPool>(absl::GetFlag(FLAGS_job_threads), max_queued, 0, escaped);
  auto dataset_pool = std::make_unique<WorkPool>(absl::GetFlag(FLAGS_dataset_threads), max_queued, 0, escaped);
  TrainerService service(jobs.get(), {.jobs = job_pool.get(), .datasets = dataset_pool.get()}, metrics.get(), token,
                         options.data_root, int64_t{absl::GetFlag(FLAGS_max_upload_mb)} * 1024 * 1024);

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort(absl::StrCat(host, ":", absl::GetFlag(FLAGS_port)), credentials, &port);
  builder.RegisterService(&service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (server == nullptr || port == 0) {
    return absl::UnavailableError(absl::StrCat("cannot listen on ", host, ":", absl::GetFlag(FLAGS_port)));
  }
  // "" says the process is alive, dtfcn.v1.Trainer that it takes calls (proto/README.md).
  grpc::HealthCheckServiceInterface* health = server->GetHealthCheckService();
  health->SetServingStatus(true);
  health->SetServingStatus(kReadyService, true);
  metrics->SetReady(true);
  LogLine(std::cout, absl::StrCat("dtfcn-trainer listening on ", host, ":", port, ", metrics on ", host, ":",
                                  metrics->port(), "/metrics, datasets from ", options.data_root, ", publishing to ",
                                  options.model_repository));
  while (!WaitForStopSignal(absl::Milliseconds(200))) {
  }
  // Stop accepting, end every watch with UNAVAILABLE and ask the running
  // job to stop before its next batch (it resumes from its last epoch at the
  // next start), all without waiting; then let the calls still running finish
  // until the deadline, which cancels the rest. The deadline bounds the whole
  // shutdown: the job's worker is joined after it, one batch later at most.
  const double drain_seconds = absl::GetFlag(FLAGS_drain_seconds);
  health->SetServingStatus(kReadyService, false);
  metrics->SetReady(false);
  service.StartDraining();
  LogLine(std::cout, absl::StrCat("dtfcn-trainer: stopping (calls get up to ", drain_seconds, " s)"));
  jobs->BeginStop();
  server->Shutdown(std::chrono::system_clock::now() +
                   std::chrono::milliseconds(static_cast<int64_t>(drain_seconds * 1000)));
  server->Wait();
  jobs->Stop();
  job_pool.reset();  // every call has ended, so nothing of theirs is queued
  dataset_pool.reset();
  jobs.reset();
  LogLine(std::cout, "dtfcn-trainer: stopped");
  return absl::OkStatus();
}

// Prints epochs as the service's log does.
bool PrintEpoch(const EpochReport& r) {
  std::cout << FormatEpochLine(r) << std::endl;
  return true;
}

absl::Status RunUnit(const std::string& command) {
  JobFolder folder{.job_dir = absl::GetFlag(FLAGS_job_dir),
                   .data_root = absl::GetFlag(FLAGS_data_root),
                   .model_repository = absl::GetFlag(FLAGS_model_repository),
                   .threads = absl::GetFlag(FLAGS_threads)};
  if (folder.job_dir.empty()) return absl::InvalidArgumentError(absl::StrCat(command, " needs --job_dir DIR"));
  if (folder.data_root.empty()) return absl::InvalidArgumentError(absl::StrCat(command, " needs --data_root DIR"));
  if (command == "run-fold") {
    int fold = absl::GetFlag(FLAGS_fold);
    if (fold < 0) {
      const char* index = std::getenv("JOB_COMPLETION_INDEX");
      if (index == nullptr || !absl::SimpleAtoi(index, &fold)) {
        return absl::InvalidArgumentError("run-fold needs --fold I or $JOB_COMPLETION_INDEX");
      }
    }
    ASSIGN_OR_RETURN(v1::FoldResult result, RunFoldUnit(folder, fold, PrintEpoch));
    std::cout << "fold " << fold + 1 << " done: test accuracy " << result.test().frame_accuracy() << "%" << std::endl;
    return absl::OkStatus();
  }
  if (folder.model_repository.empty()) return absl::InvalidArgumentError("aggregate needs --model_repository DIR");
  ASSIGN_OR_RETURN(v1::Job job, AggregateJob(folder, PrintEpoch));
  std::cout << "job " << job.id() << ": mean test accuracy " << job.cross_validation().mean_test().frame_accuracy()
            << "%; " << (job.published() ? absl::StrCat("published version ", job.published_version(), " (")
                                         : std::string("not published ("))
            << job.publish_reason() << ")" << std::endl;
  return absl::OkStatus();
}

}  // namespace
}  // namespace dtfcn::server

namespace {

constexpr char kUsage[] =
    "usage: dtfcn-trainer --data_root DIR --model_repository DIR [--port 8501]   the service\n"
    "  dtfcn-trainer run-fold|aggregate --job_dir DIR ...   one unit of a job on shared storage\n"
    "  dtfcn-trainer train --data DIR [--arch A] [--folds 7] [--epochs 100] [--out REPO/NAME]   local cross-validation\n"
    "  dtfcn-trainer eval --model REPO/NAME/VERSION --data DIR   metrics of a package on a dataset\n"
    "'dtfcn-trainer COMMAND --help' prints a command's flags.\n";

// `dtfcn-trainer [COMMAND] --help`: the service's flags, or the command's.
std::string Help(const std::string& command) {
  using dtfcn::server::FlagList;
  constexpr char kMain[] = "server/trainer/trainer_main.cc";
  constexpr char kLocal[] = "server/trainer/local_commands.cc";
  if (command == "train") {
    return absl::StrCat("usage: dtfcn-trainer train --data DIR [flags]\n  cross-validation here, without the service\n\n",
                        FlagList({dtfcn::kTrainFlagsFile, kLocal}, {"threads", "fold"}, "eval:"));
  }
  if (command == "eval") {
    return absl::StrCat("usage: dtfcn-trainer eval --model REPO/NAME/VERSION --data DIR [flags]\n"
                        "  a package's metrics on a dataset\n\n",
                        FlagList({kLocal}, {"threads"}, "train:"));
  }
  if (command == "run-fold" || command == "aggregate") {
    return absl::StrCat("usage: dtfcn-trainer ", command, " --job_dir DIR --data_root DIR [flags]\n\n",
                        FlagList({}, {"job_dir", "data_root", "model_repository", "fold", "threads"}));
  }
  return absl::StrCat(kUsage, "\nThe service's ", FlagList({kMain, dtfcn::server::kTlsFlagsFile}));
}

}  // namespace

int main(int argc, char** argv) {
  if (dtfcn::server::HelpAsked(argc, argv)) {
    std::cout << Help(dtfcn::server::CommandOf(argc, argv));
    return 0;
  }
  absl::SetProgramUsageMessage(kUsage);
  const std::vector<char*> args = absl::ParseCommandLine(argc, argv);
  absl::Status status;
  if (args.size() > 1) {
    const std::string command = args[1];
    if (command == "run-fold" || command == "aggregate") {
      status = dtfcn::server::RunUnit(command);
    } else if (command == "train") {
      status = dtfcn::server::RunLocalTrain(absl::GetFlag(FLAGS_threads), absl::GetFlag(FLAGS_fold), std::cout);
    } else if (command == "eval") {
      status = dtfcn::server::RunLocalEval(absl::GetFlag(FLAGS_threads), std::cout);
    } else {
      status = absl::InvalidArgumentError(
          absl::StrCat("unknown command '", command, "' (run-fold, aggregate, train, eval)"));
    }
  } else {
    absl::SetMutexDeadlockDetectionMode(absl::GetFlag(FLAGS_deadlock_detection) ? absl::OnDeadlockCycle::kAbort
                                                                                : absl::OnDeadlockCycle::kIgnore);
    dtfcn::server::InstallStopSignalHandlers();
    status = dtfcn::server::Run();
  }
  if (!status.ok()) dtfcn::LogLine(std::cerr, absl::StrCat("dtfcn-trainer: ", status.message()));
  std::cout.flush();
  std::cerr.flush();
  std::_Exit(status.ok() ? 0 : 1);
}

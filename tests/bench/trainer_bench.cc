// Service overhead of dtfcn-trainer: one cross-validation run in process
// (RunCrossValidation, what `dtfcn train` does) and the same job submitted
// to a real dtfcn-trainer on loopback, same run, same threads.
//
//   build/tests/bench/trainer_bench --data_root DIR --dataset NAME [--folds 7] [--epochs 100]
//   build/tests/bench/trainer_bench --data_root DIR --dataset NAME --list_datasets 50
//
// Prints both wall times and their ratio. The paper's setting is the
// 70-sequence synthetic dataset (`dtfcn synth --sequences 70 --seed 1`).
// With --list_datasets N: N copies of the dataset (hard links) under a fresh
// data root; the time of loading them all in process, of the trainer's first
// ListDatasets (each parsed and hashed once) and of the next ones (summaries).
#include <signal.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <thread>

#include "absl/flags/flag.h"
#include "dtfcn/v1/trainer.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "model/io/dataset.h"
#include "model/eval/cross_validation.h"
#include "model/train/train.h"
#include "tests/integration/server_process.h"

ABSL_FLAG(std::string, data_root, "", "folder holding the dataset folder");
ABSL_FLAG(std::string, dataset, "", "dataset folder name under --data_root");
ABSL_FLAG(int, folds, 7, "cross-validation folds");
ABSL_FLAG(int, epochs, 100, "epochs per fold");
ABSL_FLAG(int, threads, 2, "LibTorch threads");
ABSL_FLAG(int, list_datasets, 0, "measure ListDatasets over this many copies of the dataset instead");

namespace dtfcn {
namespace {

using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;

double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

int ListDatasetsBench(const fs::path& source, int copies) {
  const fs::path work = fs::temp_directory_path() / "trainer_bench_list";
  fs::remove_all(work);
  fs::create_directories(work / "data");
  for (int i = 0; i < copies; ++i) {
    fs::copy(source, work / "data" / ("copy_" + std::to_string(i)), fs::copy_options::recursive |
                                                                       fs::copy_options::create_hard_links);
  }
  const auto a = Clock::now();
  for (int i = 0; i < copies; ++i) {
    if (!LoadDataset((work / "data" / ("copy_" + std::to_string(i))).string()).ok()) return 1;
  }
  const double in_process = SecondsSince(a);
  testing::ServerProcess trainer({DTFCN_TRAINER_BINARY, "--data_root", (work / "data").string(), "--model_repository",
                                  (work / "repo").string(), "--port", "0", "--metrics_port", "0"});
  if (!trainer.started()) return std::fprintf(stderr, "trainer did not start:\n%s\n", trainer.output().c_str()), 1;
  auto stub = v1::Trainer::NewStub(grpc::CreateChannel(trainer.address(), grpc::InsecureChannelCredentials()));
  auto list = [&] {
    grpc::ClientContext ctx;
    v1::ListDatasetsResponse response;
    const grpc::Status s = stub->ListDatasets(&ctx, v1::ListDatasetsRequest(), &response);
    return s.ok() ? response.datasets_size() : -1;
  };
  const auto b = Clock::now();
  const int listed = list();
  const double first = SecondsSince(b);
  constexpr int kCalls = 20;
  const auto c = Clock::now();
  for (int i = 0; i < kCalls; ++i) {
    if (list() != copies) return std::fprintf(stderr, "ListDatasets did not list every copy\n"), 1;
  }
  const double next = SecondsSince(c) / kCalls;
  stub.reset();
  trainer.Stop(SIGTERM);
  fs::remove_all(work);
  if (listed != copies) return std::fprintf(stderr, "first ListDatasets listed %d of %d\n", listed, copies), 1;
  std::printf("%d datasets (copies of %s)\n", copies, source.filename().c_str());
  std::printf("load every one in process:           %9.1f ms\n", 1e3 * in_process);
  std::printf("first ListDatasets (loads, summary): %9.1f ms\n", 1e3 * first);
  std::printf("next ListDatasets (summaries), mean: %9.2f ms  (%.0fx faster than loading)\n", 1e3 * next,
              in_process / next);
  return 0;
}

int Main() {
  const std::string root = absl::GetFlag(FLAGS_data_root), name = absl::GetFlag(FLAGS_dataset);
  if (root.empty() || name.empty()) return std::fprintf(stderr, "--data_root and --dataset are required\n"), 2;
  if (const int copies = absl::GetFlag(FLAGS_list_datasets); copies > 0) {
    return ListDatasetsBench(fs::path(root) / name, copies);
  }
  v1::JobSpec spec;
  spec.set_dataset(name);
  spec.set_model_name("bench");
  spec.mutable_architecture()->set_name("dtfcn");
  spec.mutable_training()->set_folds(absl::GetFlag(FLAGS_folds));
  spec.mutable_training()->set_epochs(absl::GetFlag(FLAGS_epochs));
  spec.mutable_publish()->set_mode(v1::PublishPolicy::NEVER);

  // (a) In process.
  auto dataset = LoadDataset((fs::path(root) / name).string());
  if (!dataset.ok()) return std::fprintf(stderr, "%s\n", dataset.status().ToString().c_str()), 1;
  TrainOptions options;
  options.architecture = spec.architecture();
  options.training = spec.training();
  options.training.set_threads(absl::GetFlag(FLAGS_threads));
  const auto a = Clock::now();
  auto outcome = RunCrossValidation(*dataset, options, nullptr);
  const double direct = std::chrono::duration<double>(Clock::now() - a).count();
  if (!outcome.ok()) return std::fprintf(stderr, "%s\n", outcome.status().ToString().c_str()), 1;

  // (b) Through dtfcn-trainer.
  const fs::path work = fs::temp_directory_path() / "trainer_bench";
  fs::remove_all(work);
  testing::ServerProcess trainer({DTFCN_TRAINER_BINARY, "--data_root", root, "--model_repository",
                                  (work / "repo").string(), "--state_dir", (work / "state").string(), "--port", "0",
                                  "--metrics_port", "0", "--threads", std::to_string(absl::GetFlag(FLAGS_threads))});
  if (!trainer.started()) return std::fprintf(stderr, "trainer did not start:\n%s\n", trainer.output().c_str()), 1;
  auto stub = v1::Trainer::NewStub(grpc::CreateChannel(trainer.address(), grpc::InsecureChannelCredentials()));
  const auto b = Clock::now();
  v1::Job job;
  {
    grpc::ClientContext ctx;
    v1::SubmitJobRequest request;
    *request.mutable_spec() = spec;
    if (!stub->SubmitJob(&ctx, request, &job).ok()) return std::fprintf(stderr, "SubmitJob failed\n"), 1;
  }
  while (job.state() < v1::Job::SUCCEEDED) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    grpc::ClientContext ctx;
    v1::GetJobRequest request;
    request.set_id(job.id());
    stub->GetJob(&ctx, request, &job);
  }
  const double served = std::chrono::duration<double>(Clock::now() - b).count();
  stub.reset();
  trainer.Stop(SIGTERM);
  fs::remove_all(work);
  if (job.state() != v1::Job::SUCCEEDED) return std::fprintf(stderr, "job failed: %s\n", job.error().c_str()), 1;
  std::printf("%d-fold x %d-epoch DTFCN cross-validation on %s (%zu sequences), %d threads\n", spec.training().folds(),
              spec.training().epochs(), name.c_str(), dataset->sequences.size(), absl::GetFlag(FLAGS_threads));
  std::printf("in process (RunCrossValidation): %8.1f s, mean test accuracy %.2f%%\n", direct,
              outcome->cross_validation.mean_test().frame_accuracy());
  std::printf("dtfcn-trainer job:               %8.1f s, mean test accuracy %.2f%%\n", served,
              job.cross_validation().mean_test().frame_accuracy());
  std::printf("service overhead: %+.1f %%\n", 100 * (served / direct - 1));
  return 0;
}

}  // namespace

int ProgramMain() { return Main(); }  // flags_main.cc parses the flags first

}  // namespace dtfcn

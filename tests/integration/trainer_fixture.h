// What the dtfcn-trainer tests share (trainer_server_test, trainer_faults_test):
// a suite folder under the test temp dir with the dataset "small" (6
// synthetic takes of 240-360 frames, made by the real `dtfcn synth`), a
// folder per test, a trainer started on loopback, and job calls over its stub.
// Header-only: each test binary includes it once.
#ifndef DTFCN_TESTS_INTEGRATION_TRAINER_FIXTURE_H_
#define DTFCN_TESTS_INTEGRATION_TRAINER_FIXTURE_H_

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "dtfcn/v1/trainer.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "tests/integration/server_process.h"

namespace dtfcn::testing {

class TrainerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::filesystem::path(std::filesystem::path(::testing::TempDir()) /
                                      ::testing::UnitTest::GetInstance()->current_test_suite()->name());
    std::filesystem::remove_all(*root_);
    std::filesystem::create_directories(*root_ / "data");
    const std::string synth = std::string(DTFCN_CLI_BINARY) + " synth --out " + (*root_ / "data" / "small").string() +
                              " --sequences 6 --seed 3 --min_frames 240 --max_frames 360 >/dev/null";
    ASSERT_EQ(std::system(synth.c_str()), 0);
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*root_);
    delete root_;
    root_ = nullptr;
  }
  void SetUp() override {
    dir_ = *root_ / ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }

  // The trainer's command line on the suite's data root and `repo` / `state`, plus `extra` flags.
  static std::vector<std::string> TrainerArgvOn(const std::filesystem::path& repo, const std::filesystem::path& state,
                                                const std::vector<std::string>& extra) {
    std::vector<std::string> argv = {DTFCN_TRAINER_BINARY, "--data_root", (*root_ / "data").string(),
                                     "--model_repository", repo.string(), "--state_dir", state.string(),
                                     "--port", "0", "--metrics_port", "0", "--deadlock_detection"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    return argv;
  }

  // That trainer, started; `env` ("NAME=VALUE", e.g. a DTFCN_CRASH_AT point)
  // is set for it alone. The stub talks to it once it listens.
  std::unique_ptr<ServerProcess> StartTrainerOn(const std::filesystem::path& repo, const std::filesystem::path& state,
                                                const std::vector<std::string>& extra = {},
                                                const std::string& env = "") {
    std::vector<std::string> argv = TrainerArgvOn(repo, state, extra);
    if (!env.empty()) argv.insert(argv.begin(), {"/usr/bin/env", env});
    auto p = std::make_unique<ServerProcess>(argv);
    if (p->started()) {
      stub_ = v1::Trainer::NewStub(grpc::CreateChannel(p->address(), grpc::InsecureChannelCredentials()));
    }
    return p;
  }

  // A job on "small": 2 folds of a narrow DTFCN, published as "walker".
  static v1::JobSpec SmallSpec(int epochs, int channels, uint64_t seed,
                               v1::PublishPolicy::Mode mode = v1::PublishPolicy::ALWAYS) {
    v1::JobSpec spec;
    spec.set_dataset("small");
    spec.set_model_name("walker");
    spec.mutable_architecture()->set_name("dtfcn");
    spec.mutable_architecture()->set_channels(channels);
    spec.mutable_training()->set_folds(2);
    spec.mutable_training()->set_epochs(epochs);
    spec.mutable_training()->set_seed(seed);
    spec.mutable_publish()->set_mode(mode);
    return spec;
  }

  grpc::Status Submit(const v1::JobSpec& spec, v1::Job* job, const std::string& token = "") {
    grpc::ClientContext ctx;
    if (!token.empty()) ctx.AddMetadata("authorization", "Bearer " + token);
    v1::SubmitJobRequest request;
    *request.mutable_spec() = spec;
    return stub_->SubmitJob(&ctx, request, job);
  }

  // The job as the trainer has it (5 s deadline); false if it did not answer.
  bool TryGet(const std::string& id, v1::Job* job) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    v1::GetJobRequest request;
    request.set_id(id);
    if (stub_->GetJob(&ctx, request, job).ok()) return true;
    job->Clear();
    return false;
  }

  // Polls the job until `done` holds (an unanswered poll sees an empty job),
  // or `seconds` pass: jobs here take seconds, more under the sanitizers.
  v1::Job WaitUntil(const std::string& id, const std::function<bool(const v1::Job&)>& done, double seconds = 600) {
    v1::Job job;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < deadline) {
      TryGet(id, &job);
      if (done(job)) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return job;
  }
  static bool Ended(const v1::Job& j) { return j.state() >= v1::Job::SUCCEEDED; }

  static inline std::filesystem::path* root_ = nullptr;
  std::filesystem::path dir_;
  std::unique_ptr<v1::Trainer::Stub> stub_;
};

}  // namespace dtfcn::testing

#endif  // DTFCN_TESTS_INTEGRATION_TRAINER_FIXTURE_H_

// dtfcn-trainer under faults, on the real binaries: kill -9 at 20 moments
// across one job (random moments during training, and named crash points
// inside checkpoint writes and the publish, see model/util/crash_point.h),
// and a model repository that runs out of space while publishing.
#include <signal.h>
#include <sys/mount.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <set>
#include <thread>

#include "dtfcn/v1/trainer.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "model/package/package.h"
#include "tests/integration/server_process.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

class TrainerFaultsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(fs::path(::testing::TempDir()) / "trainer_faults_test");
    fs::remove_all(*root_);
    fs::create_directories(*root_ / "data");
    const std::string synth = std::string(DTFCN_CLI_BINARY) + " synth --out " + (*root_ / "data" / "small").string() +
                              " --sequences 6 --seed 3 --min_frames 240 --max_frames 360 >/dev/null";
    ASSERT_EQ(std::system(synth.c_str()), 0);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
  }
  void SetUp() override {
    dir_ = *root_ / ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }

  // A trainer on `repo` and `state`; `crash_at` sets DTFCN_CRASH_AT for it alone.
  std::unique_ptr<testing::ServerProcess> StartTrainer(const fs::path& repo, const fs::path& state,
                                                       const std::string& crash_at = "") {
    std::vector<std::string> argv = {DTFCN_TRAINER_BINARY, "--data_root", (*root_ / "data").string(),
                                     "--model_repository", repo.string(), "--state_dir", state.string(),
                                     "--port", "0", "--metrics_port", "0"};
    if (!crash_at.empty()) argv.insert(argv.begin(), {"/usr/bin/env", "DTFCN_CRASH_AT=" + crash_at});
    auto p = std::make_unique<testing::ServerProcess>(argv);
    if (p->started()) {
      stub_ = v1::Trainer::NewStub(grpc::CreateChannel(p->address(), grpc::InsecureChannelCredentials()));
    }
    return p;
  }

  static v1::JobSpec Spec(int epochs) {
    v1::JobSpec spec;
    spec.set_dataset("small");
    spec.set_model_name("walker");
    spec.mutable_architecture()->set_name("dtfcn");
    spec.mutable_architecture()->set_channels(32);
    spec.mutable_training()->set_folds(2);
    spec.mutable_training()->set_epochs(epochs);
    spec.mutable_training()->set_seed(11);
    spec.mutable_publish()->set_mode(v1::PublishPolicy::ALWAYS);
    return spec;
  }
  grpc::Status Submit(const v1::JobSpec& spec, v1::Job* job) {
    grpc::ClientContext ctx;
    v1::SubmitJobRequest request;
    *request.mutable_spec() = spec;
    return stub_->SubmitJob(&ctx, request, job);
  }
  // The job, or an empty one if the trainer does not answer (it may just have died).
  v1::Job Get(const std::string& id) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    v1::GetJobRequest request;
    request.set_id(id);
    v1::Job job;
    if (!stub_->GetJob(&ctx, request, &job).ok()) job.Clear();
    return job;
  }
  v1::Job WaitUntil(const std::string& id, const std::function<bool(const v1::Job&)>& done, double seconds = 300) {
    v1::Job job;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < deadline) {
      job = Get(id);
      if (done(job)) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return job;
  }
  static bool Ended(const v1::Job& j) { return j.state() >= v1::Job::SUCCEEDED; }

  static fs::path* root_;
  fs::path dir_;
  std::unique_ptr<v1::Trainer::Stub> stub_;
};
fs::path* TrainerFaultsTest::root_ = nullptr;

// Watches a model folder the whole time: every numbered version that ever
// appears must be a complete package that loads, from the first moment it
// is visible (a half-written version would be served or refused).
class VersionWatcher {
 public:
  explicit VersionWatcher(fs::path model_dir) : model_dir_(std::move(model_dir)), thread_([this] { Run(); }) {}
  ~VersionWatcher() { Stop(); }
  void Stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  std::set<int64_t> seen() const { return seen_; }
  const std::vector<std::string>& problems() const { return problems_; }

 private:
  void Run() {
    while (!stop_) {
      for (int64_t v : ListVersions(model_dir_.string())) {
        if (seen_.contains(v)) continue;
        seen_.insert(v);
        const fs::path dir = model_dir_ / std::to_string(v);
        if (auto bundle = LoadPackage(dir.string()); !bundle.ok()) {
          problems_.push_back(dir.string() + ": " + std::string(bundle.status().message()));
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }
  fs::path model_dir_;
  std::atomic<bool> stop_{false};
  std::set<int64_t> seen_;
  std::vector<std::string> problems_;
  std::thread thread_;
};

TEST_F(TrainerFaultsTest, TwentyKillsAcrossAJobPublishExactlyOneCompleteVersion) {
  constexpr int kEpochs = 30, kFolds = 2;
  constexpr int kUnits = (kFolds + 1) * kEpochs;  // two folds and the final fit, in epochs
  const v1::JobSpec spec = Spec(kEpochs);

  // Reference: the same job uninterrupted.
  v1::Job reference;
  {
    auto trainer = StartTrainer(dir_ / "reference_repo", dir_ / "reference_state");
    ASSERT_TRUE(trainer->started()) << trainer->output();
    v1::Job job;
    ASSERT_TRUE(Submit(spec, &job).ok());
    reference = WaitUntil(job.id(), Ended);
    ASSERT_EQ(reference.state(), v1::Job::SUCCEEDED) << reference.error();
    stub_.reset();
  }

  const fs::path repo = dir_ / "repo", state = dir_ / "state";
  fs::create_directories(repo / "walker");
  VersionWatcher watcher(repo / "walker");
  std::string id;
  {
    auto trainer = StartTrainer(repo, state);
    ASSERT_TRUE(trainer->started()) << trainer->output();
    v1::Job job;
    ASSERT_TRUE(Submit(spec, &job).ok());
    id = job.id();
    stub_.reset();
    ASSERT_EQ(trainer->Stop(SIGKILL), 128 + SIGKILL);  // the first kill: right after the submission
  }

  // The other 19: 12 at random moments of training (a progress point, then a
  // random part of an epoch), 4 inside checkpoint writes, 3 inside the publish.
  std::mt19937 rng(20261214);
  std::vector<int> targets;
  for (int i = 0; i < 12; ++i) targets.push_back(std::uniform_int_distribution<int>(1, kUnits - 10)(rng));
  std::sort(targets.begin(), targets.end());
  std::vector<std::string> faults;
  for (int t : targets) faults.push_back(std::to_string(t));
  faults.insert(faults.begin() + 2, "write_file.partial:2");
  faults.insert(faults.begin() + 5, "write_file.before_rename:3");
  faults.insert(faults.begin() + 9, "write_file.partial:1");
  faults.insert(faults.begin() + 13, "write_file.before_rename:1");
  faults.insert(faults.end(), {"package.weights_saved", "publish.before_rename", "publish.after_rename"});
  ASSERT_EQ(faults.size(), 19u);

  int kills = 1;
  for (const std::string& fault : faults) {
    SCOPED_TRACE("fault " + fault);
    const bool crash_point = !std::isdigit(static_cast<unsigned char>(fault[0]));
    auto trainer = StartTrainer(repo, state, crash_point ? fault : "");
    if (crash_point) {
      // Dies by itself at the point (possibly before it even listens).
      ASSERT_EQ(trainer->WaitForExit(300), 128 + SIGKILL) << trainer->output();
    } else {
      ASSERT_TRUE(trainer->started()) << trainer->output();
      const int target = std::stoi(fault);
      const v1::Job at = WaitUntil(id, [&](const v1::Job& j) {
        return Ended(j) || j.progress().fold() * kEpochs + j.progress().epoch() >= target;
      });
      ASSERT_FALSE(Ended(at)) << "the job ended before its kill at epoch unit " << target;
      std::this_thread::sleep_for(std::chrono::milliseconds(std::uniform_int_distribution<int>(0, 40)(rng)));
      stub_.reset();
      ASSERT_EQ(trainer->Stop(SIGKILL), 128 + SIGKILL);
    }
    ++kills;
    const std::vector<int64_t> versions = ListVersions((repo / "walker").string());
    const bool publish_done = fault == "publish.after_rename";
    EXPECT_EQ(versions.size(), publish_done ? 1u : 0u) << "after " << fault;
  }
  EXPECT_EQ(kills, 20);

  auto trainer = StartTrainer(repo, state);
  ASSERT_TRUE(trainer->started()) << trainer->output();
  const v1::Job done = WaitUntil(id, Ended);
  watcher.Stop();
  ASSERT_EQ(done.state(), v1::Job::SUCCEEDED) << done.error() << trainer->output();
  EXPECT_TRUE(done.published());
  EXPECT_EQ(done.published_version(), 1);
  EXPECT_EQ(ListVersions((repo / "walker").string()), std::vector<int64_t>{1}) << "exactly one new version";
  EXPECT_EQ(watcher.seen(), std::set<int64_t>{1});
  EXPECT_TRUE(watcher.problems().empty()) << watcher.problems().front();
  // The interrupted job trained to the same result as the uninterrupted one.
  ASSERT_EQ(done.cross_validation().folds_size(), kFolds);
  for (int f = 0; f < kFolds; ++f) {
    EXPECT_EQ(done.cross_validation().folds(f).test().frame_accuracy(),
              reference.cross_validation().folds(f).test().frame_accuracy()) << "fold " << f;
    EXPECT_EQ(done.cross_validation().folds(f).train().loss(), reference.cross_validation().folds(f).train().loss())
        << "fold " << f;
  }
  auto card = LoadPackage((repo / "walker" / "1").string());
  ASSERT_OK(card);
  EXPECT_EQ(card->card.job_id(), id);
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0);
}

TEST_F(TrainerFaultsTest, ARepositoryOutOfSpaceFailsTheJobAndPublishesNothing) {
  const fs::path repo = dir_ / "full_repo";
  fs::create_directories(repo);
  // Room for the folders, not for the weights of a 32-channel DTFCN (~90 KB).
  if (::mount("tmpfs", repo.c_str(), "tmpfs", 0, "size=16k") != 0) {
    GTEST_SKIP() << "cannot mount a small tmpfs here (" << std::strerror(errno) << "); needs root";
  }
  struct Unmount {
    fs::path path;
    ~Unmount() { ::umount2(path.c_str(), MNT_DETACH); }
  } unmount{repo};

  auto trainer = StartTrainer(repo, dir_ / "state");
  ASSERT_TRUE(trainer->started()) << trainer->output();
  v1::Job job;
  ASSERT_TRUE(Submit(Spec(2), &job).ok());
  const v1::Job done = WaitUntil(job.id(), Ended);
  EXPECT_EQ(done.state(), v1::Job::FAILED);
  EXPECT_NE(done.error().find("No space left on device"), std::string::npos) << done.error();
  EXPECT_FALSE(done.published());
  // Nothing of the attempt is left: no version, no temporary folder.
  std::vector<std::string> left;
  for (const auto& e : fs::recursive_directory_iterator(repo)) left.push_back(e.path().lexically_relative(repo).string());
  EXPECT_EQ(left, std::vector<std::string>{"walker"});
  // The trainer itself is unharmed.
  EXPECT_EQ(Get(job.id()).state(), v1::Job::FAILED);
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0);
}

}  // namespace
}  // namespace dtfcn

// dtfcn-trainer under faults, on the real binaries: kill -9 at 20 moments
// across one job (random moments during training, and named crash points
// inside checkpoint writes and the publish, see model/util/crash_point.h),
// a model repository that runs out of space while publishing, SIGTERM
// while jobs are watched and uploads hang, an exception inside model code,
// and calls that must not wait for a slow dataset check.
#include <signal.h>
#include <sys/mount.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <thread>

#include "dtfcn/v1/trainer.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "model/package/package.h"
#include "model/util/file_util.h"
#include "tests/integration/server_process.h"
#include "tests/integration/trainer_fixture.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

class TrainerFaultsTest : public testing::TrainerTest {
 protected:
  // A trainer on `repo` and `state`; `crash_at` sets DTFCN_CRASH_AT for it
  // alone ("DTFCN_THROW_AT=..." sets that variable instead).
  std::unique_ptr<testing::ServerProcess> StartTrainer(const fs::path& repo, const fs::path& state,
                                                       const std::string& crash_at = "",
                                                       const std::vector<std::string>& extra = {}) {
    const std::string env = crash_at.empty() || crash_at.starts_with("DTFCN_") ? crash_at : "DTFCN_CRASH_AT=" + crash_at;
    return StartTrainerOn(repo, state, extra, env);
  }
  static v1::JobSpec Spec(int epochs) { return SmallSpec(epochs, /*channels=*/32, /*seed=*/11); }
  // The job, or an empty one if the trainer does not answer (it may just have died).
  v1::Job Get(const std::string& id) {
    v1::Job job;
    TryGet(id, &job);
    return job;
  }
};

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
  // Every fold's calibration statistics survived the kills: the temperature
  // is fitted on all held-out frames, as in the uninterrupted run.
  const v1::Calibration& calibration = card->card.cross_validation().calibration();
  EXPECT_GT(calibration.temperature(), 0);
  EXPECT_EQ(calibration.temperature(), reference.cross_validation().calibration().temperature());
  EXPECT_EQ(calibration.frames(), reference.cross_validation().calibration().frames());
  EXPECT_EQ(done.cross_validation().folds(0).calibration_stats().frames(), 0) << "clients get the fit alone";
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

// Opens WatchJob on `id` and keeps reading on a thread of its own.
class WatchCall {
 public:
  WatchCall(v1::Trainer::Stub* stub, const std::string& id) {
    v1::WatchJobRequest request;
    request.set_id(id);
    ctx_.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(300));
    reader_ = stub->WatchJob(&ctx_, request);
    thread_ = std::thread([this] {
      v1::JobEvent e;
      while (reader_->Read(&e)) {
        absl::MutexLock lock(&mu_);
        events_.push_back(e);
      }
      grpc::Status status = reader_->Finish();
      absl::MutexLock lock(&mu_);
      status_ = status;
      done_ = true;
    });
  }
  ~WatchCall() {
    ctx_.TryCancel();
    if (thread_.joinable()) thread_.join();
  }
  // Waits until an event satisfies `pred` (false after 300 s or if the call ended first).
  bool WaitForEvent(const std::function<bool(const v1::JobEvent&)>& pred) {
    absl::MutexLock lock(&mu_);
    auto seen = [&] {
      for (const v1::JobEvent& e : events_) {
        if (pred(e)) return true;
      }
      return done_;
    };
    mu_.AwaitWithTimeout(absl::Condition(&seen), absl::Seconds(300));
    for (const v1::JobEvent& e : events_) {
      if (pred(e)) return true;
    }
    return false;
  }
  // Waits for the call to end; its status.
  grpc::Status Wait() {
    if (thread_.joinable()) thread_.join();
    absl::MutexLock lock(&mu_);
    return status_;
  }
  std::vector<v1::JobEvent> events() {
    absl::MutexLock lock(&mu_);
    return events_;
  }

 private:
  grpc::ClientContext ctx_;
  std::unique_ptr<grpc::ClientReader<v1::JobEvent>> reader_;
  absl::Mutex mu_;
  std::vector<v1::JobEvent> events_ ABSL_GUARDED_BY(mu_);
  grpc::Status status_ ABSL_GUARDED_BY(mu_);
  bool done_ ABSL_GUARDED_BY(mu_) = false;
  std::thread thread_;
};

TEST_F(TrainerFaultsTest, SigtermWhileJobsAreWatchedDrainsAndTheJobResumes) {
  const fs::path repo = dir_ / "repo", state = dir_ / "state";
  // Wide enough that an epoch lasts long past the moment SIGTERM arrives.
  v1::JobSpec spec = Spec(40);
  spec.mutable_architecture()->set_channels(512);
  std::string id;
  {
    auto trainer = StartTrainer(repo, state);
    ASSERT_TRUE(trainer->started()) << trainer->output();
    v1::Job job;
    ASSERT_TRUE(Submit(spec, &job).ok());
    id = job.id();
    WatchCall first(stub_.get(), id), second(stub_.get(), id);
    for (WatchCall* w : {&first, &second}) {
      ASSERT_TRUE(w->WaitForEvent([](const v1::JobEvent& e) { return e.job().progress().epoch() >= 1; }));
    }
    ::kill(trainer->pid(), SIGTERM);
    ASSERT_TRUE(trainer->WaitForOutput("dtfcn-trainer: stopping")) << trainer->output();
    // Calls that arrive during the drain are refused, none is served by a stopping manager.
    grpc::ClientContext get_ctx, list_ctx;
    v1::GetJobRequest get;
    get.set_id(id);
    v1::Job got;
    const grpc::Status get_status = stub_->GetJob(&get_ctx, get, &got);
    v1::ListJobsResponse listed;
    const grpc::Status list_status = stub_->ListJobs(&list_ctx, v1::ListJobsRequest(), &listed);
    WatchCall late(stub_.get(), id);
    const grpc::Status late_status = late.Wait();
    // The drain does not wait for the job, so gRPC's Shutdown() may have
    // begun: it refuses a call racing it with UNAVAILABLE or CANCELLED.
    for (const auto& [what, s] : {std::pair{"GetJob", get_status}, {"ListJobs", list_status}, {"WatchJob", late_status}}) {
      EXPECT_TRUE(s.error_code() == grpc::StatusCode::UNAVAILABLE || s.error_code() == grpc::StatusCode::CANCELLED)
          << what << ": " << s.error_code() << " " << s.error_message();
    }
    // Both watches end at once with UNAVAILABLE saying the job resumes (the
    // drain does not wait for the job); the job records its interruption.
    for (WatchCall* w : {&first, &second}) {
      const grpc::Status s = w->Wait();
      EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE) << s.error_message();
      EXPECT_NE(s.error_message().find("resumes when it starts again"), std::string::npos) << s.error_message();
      ASSERT_FALSE(w->events().empty());
    }
    stub_.reset();
    EXPECT_EQ(trainer->WaitForExit(60), 0) << trainer->output();
    EXPECT_NE(trainer->output().find("interrupted by shutdown (stopped"), std::string::npos) << trainer->output();
  }
  // The next start picks the job up where it stopped.
  auto trainer = StartTrainer(repo, state);
  ASSERT_TRUE(trainer->started()) << trainer->output();
  const v1::Job resumed = WaitUntil(id, [](const v1::Job& j) { return j.state() == v1::Job::RUNNING || Ended(j); });
  EXPECT_EQ(resumed.state(), v1::Job::RUNNING);
  EXPECT_GE(resumed.progress().epoch(), 1);
  grpc::ClientContext ctx;
  v1::CancelJobRequest cancel;
  cancel.set_id(id);
  v1::Job cancelled;
  ASSERT_TRUE(stub_->CancelJob(&ctx, cancel, &cancelled).ok());
  EXPECT_EQ(WaitUntil(id, Ended).state(), v1::Job::CANCELLED);
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0);
}

// SIGTERM while an epoch runs much longer than --drain_seconds (every batch
// paused 2 s, 3 batches an epoch): the trainer exits within the drain and one
// batch, not at the epoch's end; the job resumes from its last whole epoch.
TEST_F(TrainerFaultsTest, SigtermDuringAnEpochLongerThanTheDrainExitsWithinTheDrain) {
  const fs::path repo = dir_ / "repo", state = dir_ / "state";
  v1::JobSpec spec = Spec(2);
  spec.mutable_training()->set_batch_size(1);
  std::string id;
  {
    auto trainer = StartTrainer(repo, state, "DTFCN_PAUSE_AT=fold.batch:2", {"--drain_seconds", "1"});
    ASSERT_TRUE(trainer->started()) << trainer->output();
    v1::Job job;
    ASSERT_TRUE(Submit(spec, &job).ok());
    id = job.id();
    WaitUntil(id, [](const v1::Job& j) { return j.state() == v1::Job::RUNNING; });
    std::this_thread::sleep_for(std::chrono::milliseconds(500));  // inside the epoch's first batch
    const auto sent = std::chrono::steady_clock::now();
    ::kill(trainer->pid(), SIGTERM);
    stub_.reset();
    EXPECT_EQ(trainer->WaitForExit(60), 0) << trainer->output();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - sent).count();
    // An epoch is 6 s; the drain (1 s) plus the batch in progress (2 s) is the bound.
    EXPECT_LT(seconds, 4.5) << "the trainer waited for the epoch: " << trainer->output();
    EXPECT_NE(trainer->output().find("interrupted by shutdown (stopped during epoch 1)"), std::string::npos)
        << trainer->output();
  }
  // The next start, without the pause, runs the job to its end from its checkpoints.
  auto trainer = StartTrainer(repo, state);
  ASSERT_TRUE(trainer->started()) << trainer->output();
  const v1::Job ended = WaitUntil(id, Ended);
  EXPECT_EQ(ended.state(), v1::Job::SUCCEEDED) << ended.error();
  EXPECT_TRUE(ended.published());
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0);
}

// A cancel that lands after the job published (held in the window between
// publishing and recording it) is refused: publication is the commit point,
// and the job is SUCCEEDED with its version, never "cancelled; nothing
// published" while the version is live.
TEST_F(TrainerFaultsTest, ACancelWhileTheJobPublishesIsRefusedAndTheJobSucceeds) {
  const fs::path repo = dir_ / "repo", state = dir_ / "state";
  auto trainer = StartTrainer(repo, state, "DTFCN_PAUSE_AT=job.published:3");
  ASSERT_TRUE(trainer->started()) << trainer->output();
  v1::Job job;
  ASSERT_TRUE(Submit(Spec(1), &job).ok());
  for (int i = 0; i < 3000 && ListVersions((repo / "walker").string()).empty(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(ListVersions((repo / "walker").string()), std::vector<int64_t>{1}) << trainer->output();
  grpc::ClientContext ctx;
  v1::CancelJobRequest cancel;
  cancel.set_id(job.id());
  v1::Job answer;
  const grpc::Status refused = stub_->CancelJob(&ctx, cancel, &answer);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << refused.error_message();
  EXPECT_NE(refused.error_message().find("is publishing its version"), std::string::npos) << refused.error_message();
  const v1::Job ended = WaitUntil(job.id(), Ended);
  EXPECT_EQ(ended.state(), v1::Job::SUCCEEDED) << ended.error();
  EXPECT_TRUE(ended.published());
  EXPECT_EQ(ended.published_version(), 1);
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0);
}

// A spec whose network would need gigabytes is refused by its parameter
// count before anything is built: RESOURCE_EXHAUSTED naming the budget's
// flag, and the trainer's peak memory stays that of an idle trainer.
TEST_F(TrainerFaultsTest, AModelOverTheParameterBudgetIsRefusedWithoutAllocatingIt) {
  auto trainer = StartTrainer(dir_ / "repo", dir_ / "state");
  ASSERT_TRUE(trainer->started()) << trainer->output();
  v1::JobSpec huge = Spec(1);
  huge.mutable_architecture()->set_name("ed_tcn");
  huge.mutable_architecture()->set_channels(1024);
  huge.mutable_architecture()->set_kernel_width(101);
  v1::Job job;
  const grpc::Status s = Submit(huge, &job);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  EXPECT_NE(s.error_message().find("--max_model_parameters"), std::string::npos) << s.error_message();
  std::ifstream proc_status(absl::StrCat("/proc/", trainer->pid(), "/status"));  // its size reads as 0
  long peak_kib = -1;
  for (std::string line; std::getline(proc_status, line);) {
    if (line.starts_with("VmHWM:")) peak_kib = std::strtol(line.c_str() + 6, nullptr, 10);
  }
  ASSERT_GT(peak_kib, 0) << "no VmHWM in /proc/" << trainer->pid() << "/status";
  EXPECT_LT(peak_kib, 1024 * 1024) << "peak RSS " << peak_kib << " KiB (ed_tcn 1024x101 is ~0.6 G parameters)";
  // A spec within the budget is taken.
  v1::Job small;
  EXPECT_TRUE(Submit(Spec(1), &small).ok());
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0);
}

TEST_F(TrainerFaultsTest, AHangingUploadNeitherBlocksShutdownNorLeavesItsStagingFolder) {
  const fs::path repo = dir_ / "repo", state = dir_ / "state", data = *root_ / "data";
  // What an earlier trainer killed mid-upload left behind.
  fs::create_directories(data / ".upload-lost-0123456789abcdef" / "takes");
  auto trainer = StartTrainer(repo, state, "", {"--drain_seconds", "1"});
  ASSERT_TRUE(trainer->started()) << trainer->output();
  EXPECT_FALSE(fs::exists(data / ".upload-lost-0123456789abcdef")) << "stale staging folders go at start";
  EXPECT_NE(trainer->output().find("removed 1 unfinished upload"), std::string::npos) << trainer->output();

  // A client sends a header and a little of a file, then nothing, and never closes.
  grpc::ClientContext ctx;
  v1::Dataset dataset;
  auto writer = stub_->UploadDataset(&ctx, &dataset);
  v1::UploadDatasetRequest header;
  header.mutable_header()->set_name("hanging");
  for (const char* path : {"manifest.json", "takes/a.bvh"}) {
    v1::DatasetFile* f = header.mutable_header()->add_files();
    f->set_path(path);
    f->set_size_bytes(100);
    f->set_sha256(std::string(64, '0'));
  }
  ASSERT_TRUE(writer->Write(header));
  v1::UploadDatasetRequest chunk;
  chunk.mutable_chunk()->set_file(0);
  chunk.mutable_chunk()->set_data("{ \"name\": ");
  ASSERT_TRUE(writer->Write(chunk));
  auto staging = [&] {
    std::vector<std::string> found;
    for (const std::string& name : SubfolderNames(data.string())) {
      if (name.starts_with(".upload-")) found.push_back(name);
    }
    return found;
  };
  for (int i = 0; i < 500 && staging().empty(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_EQ(staging().size(), 1u) << "the upload is in progress";

  // SIGTERM: the drain deadline cancels the upload, the trainer exits, nothing is left.
  EXPECT_EQ(trainer->Stop(SIGTERM, 30), 0) << trainer->output();
  EXPECT_TRUE(staging().empty());
  EXPECT_FALSE(writer->Finish().ok());
}

TEST_F(TrainerFaultsTest, AnExceptionInModelCodeFailsTheJobAndTheTrainerGoesOn) {
  auto trainer = StartTrainer(dir_ / "repo", dir_ / "state", "DTFCN_THROW_AT=fold.evaluate");
  ASSERT_TRUE(trainer->started()) << trainer->output();
  v1::Job job;
  ASSERT_TRUE(Submit(Spec(2), &job).ok());
  const v1::Job failed = WaitUntil(job.id(), Ended);
  EXPECT_EQ(failed.state(), v1::Job::FAILED);
  EXPECT_NE(failed.error().find("evaluation failed: injected fault at fold.evaluate"), std::string::npos)
      << failed.error();
  EXPECT_FALSE(failed.published());
  // Only the first pass throws: the same process runs the next job to its end.
  ASSERT_TRUE(Submit(Spec(2), &job).ok());
  EXPECT_EQ(WaitUntil(job.id(), Ended).state(), v1::Job::SUCCEEDED);
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0);
}

TEST_F(TrainerFaultsTest, CallsAreAnsweredWhileALargeDatasetIsChecked) {
  // 8 sequences of CMU 01_01 (2 MB each, hard links of one copy): checking them takes seconds.
  constexpr int kTakes = 8;
  const fs::path big = *root_ / "data" / "big";
  fs::remove_all(big);
  fs::create_directories(big);
  fs::copy_file(DTFCN_CMU_BVH("01_01.bvh"), big / "take.bvh");
  ASSERT_OK(WriteFileAtomically((big / "take.segments").string(), "0 2752 walk\n"));
  std::string manifest = R"({"name": "big", "labelNames": ["walk", "stand"], "frameRate": 120.0048, "sequences": [)";
  for (int i = 0; i < kTakes; ++i) {
    const std::string stem = "take" + std::to_string(i);
    fs::create_hard_link(big / "take.bvh", big / (stem + ".bvh"));
    fs::create_hard_link(big / "take.segments", big / (stem + ".segments"));
    absl::StrAppend(&manifest, i > 0 ? ", " : "", R"({"motion": ")", stem, R"(.bvh", "labels": ")", stem,
                    R"(.segments"})");
  }
  ASSERT_OK(WriteFileAtomically((big / "manifest.json").string(), manifest + "]}"));

  auto trainer = StartTrainer(dir_ / "repo", dir_ / "state");
  ASSERT_TRUE(trainer->started()) << trainer->output();
  // A long job keeps the worker busy, so the large one only waits in the queue.
  v1::Job small;
  ASSERT_TRUE(Submit(Spec(1000), &small).ok());
  // Six submissions of the large dataset at once: more than gRPC has
  // callback threads, and more than the trainer's dataset threads.
  constexpr int kSubmissions = 6;
  std::atomic<int> pending{kSubmissions};
  std::vector<grpc::Status> statuses(kSubmissions);
  std::vector<v1::Job> queued(kSubmissions);
  std::vector<std::thread> submits;
  for (int i = 0; i < kSubmissions; ++i) {
    submits.emplace_back([&, i] {
      v1::JobSpec spec = Spec(1);
      spec.set_dataset("big");
      statuses[i] = Submit(spec, &queued[i]);
      --pending;
    });
  }
  // Every GetJob sent while the submissions are being checked is answered
  // before they are, each in far less time than a check takes.
  int answered_during = 0;
  double slowest = 0;
  while (pending > 0) {
    const auto start = std::chrono::steady_clock::now();
    const v1::Job got = Get(small.id());
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (pending > 0) {
      ASSERT_EQ(got.id(), small.id());
      ++answered_during;
      slowest = std::max(slowest, seconds);
    }
  }
  for (std::thread& t : submits) t.join();
  for (const grpc::Status& s : statuses) EXPECT_TRUE(s.ok()) << s.error_message();
  EXPECT_GE(answered_during, 3) << "GetJob calls answered while the large datasets were checked";
  std::printf("GetJob during %d concurrent checks of a %d-take dataset: %d answered, slowest %.1f ms\n",
              kSubmissions, kTakes, answered_during, slowest * 1000);
  queued.push_back(small);
  for (const v1::Job& job : queued) {
    grpc::ClientContext ctx;
    v1::CancelJobRequest cancel;
    cancel.set_id(job.id());
    v1::Job cancelled;
    EXPECT_TRUE(stub_->CancelJob(&ctx, cancel, &cancelled).ok()) << job.id();
  }
  EXPECT_EQ(WaitUntil(small.id(), Ended).state(), v1::Job::CANCELLED);
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0);
}

}  // namespace
}  // namespace dtfcn

// dtfcn-trainer end to end: the real binary on loopback, real gRPC, a small
// synthetic dataset; a real dtfcn-server picks up what the trainer publishes.
#include <signal.h>

#include <cstdlib>
#include <filesystem>
#include <thread>

#include "dtfcn/v1/segmenter.grpc.pb.h"
#include "dtfcn/v1/trainer.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "google/protobuf/util/json_util.h"
#include "gtest/gtest.h"
#include "model/io/dataset.h"
#include "model/util/crash_point.h"
#include "model/package/package.h"
#include "model/util/sha256.h"
#include "model/util/file_util.h"
#include "tests/integration/server_process.h"
#include "tests/integration/trainer_fixture.h"
#include "tests/unit/status_testing.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

pid_t Spawn(std::vector<std::string> argv, const fs::path& log) { return testing::SpawnProcess(argv, log.string()); }
int Wait(pid_t pid) { return testing::WaitProcess(pid); }

// The trainer on this test's repo/ and state/ folders.
class TrainerServerTest : public testing::TrainerTest {
 protected:
  void SetUp() override {
    TrainerTest::SetUp();
    fs::create_directories(dir_ / "repo");
  }

  // The trainer's command line for this test's folders, plus `extra`.
  std::vector<std::string> TrainerArgv(const std::vector<std::string>& extra) const {
    return TrainerArgvOn(dir_ / "repo", dir_ / "state", extra);
  }

  // `env` ("NAME=VALUE", e.g. a DTFCN_CRASH_AT point) is set for this trainer alone.
  std::unique_ptr<testing::ServerProcess> StartTrainer(std::vector<std::string> extra = {}, const std::string& env = "") {
    auto p = StartTrainerOn(dir_ / "repo", dir_ / "state", extra, env);
    EXPECT_TRUE(p->started()) << p->output();
    return p;
  }

  // A job small enough for CI: 6 short takes, 2 folds, a few epochs of a narrow DTFCN.
  static v1::JobSpec SmallSpec(int epochs, v1::PublishPolicy::Mode mode = v1::PublishPolicy::ALWAYS) {
    return TrainerTest::SmallSpec(epochs, /*channels=*/16, /*seed=*/7, mode);
  }

  v1::Job Get(const std::string& id) {
    v1::Job job;
    EXPECT_TRUE(TryGet(id, &job)) << "GetJob " << id;
    return job;
  }
  // Watches a job to its end; returns the events.
  std::vector<v1::JobEvent> Watch(const std::string& id, grpc::Status* status) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(300));
    v1::WatchJobRequest request;
    request.set_id(id);
    auto reader = stub_->WatchJob(&ctx, request);
    std::vector<v1::JobEvent> events;
    v1::JobEvent e;
    while (reader->Read(&e)) events.push_back(e);
    *status = reader->Finish();
    return events;
  }
};

TEST_F(TrainerServerTest, JobRunsPublishesAndTheServerAnswersWithTheNewVersion) {
  auto server = std::make_unique<testing::ServerProcess>(std::vector<std::string>{
      DTFCN_SERVER_BINARY, "--model_repository", (dir_ / "repo").string(), "--port", "0", "--metrics_port", "0",
      "--repository_poll_seconds", "0.2"});
  ASSERT_TRUE(server->started()) << server->output();
  auto trainer = StartTrainer();
  v1::Job job;
  grpc::Status s = Submit(SmallSpec(3), &job);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(job.state(), v1::Job::QUEUED);
  EXPECT_EQ(job.dataset_fingerprint().size(), 64u);
  grpc::Status watch;
  const std::vector<v1::JobEvent> events = Watch(job.id(), &watch);
  ASSERT_TRUE(watch.ok()) << watch.error_message();
  ASSERT_FALSE(events.empty());
  const v1::Job& last = events.back().job();
  ASSERT_EQ(last.state(), v1::Job::SUCCEEDED) << last.error();
  int epoch_events = 0;
  for (const auto& e : events) epoch_events += e.message().find(" epoch ") != std::string::npos;
  EXPECT_EQ(epoch_events, 3 * 3) << "two folds and the final fit, three epochs each";
  EXPECT_EQ(last.cross_validation().folds_size(), 2);
  EXPECT_GT(last.cross_validation().mean_test().frame_accuracy(), 0);
  EXPECT_TRUE(last.published());
  EXPECT_EQ(last.published_version(), 1);
  EXPECT_EQ(ListVersions((dir_ / "repo" / "walker").string()), std::vector<int64_t>{1});
  auto card = CardFromJson(*ReadFile((dir_ / "repo" / "walker" / "1" / kModelCardFile).string()), "card");
  ASSERT_OK(card);
  EXPECT_EQ(card->job_id(), job.id());
  EXPECT_EQ(card->dataset_fingerprint(), job.dataset_fingerprint());
  EXPECT_EQ(card->cross_validation().folds_size(), 2);

  // The running dtfcn-server picks the version up by itself and answers with it.
  auto segmenter = v1::Segmenter::NewStub(grpc::CreateChannel(server->address(), grpc::InsecureChannelCredentials()));
  v1::SegmentRequest request;
  request.set_model("walker");
  request.mutable_motion()->set_bvh(*ReadFile(DTFCN_CMU_BVH("01_01.bvh")));
  v1::SegmentResponse response;
  grpc::Status answer;
  for (int i = 0; i < 100; ++i) {
    grpc::ClientContext ctx;
    answer = segmenter->Segment(&ctx, request, &response);
    if (answer.ok()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(answer.ok()) << answer.error_message();
  EXPECT_EQ(response.version(), 1);
  EXPECT_EQ(response.frame_labels_size(), 2752);
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0) << trainer->output();
}

// JobSpec.init_from: a job starts from a version the trainer published,
// keeps its architecture (the spec leaves it unset), and the new card names
// the parent and its data. A parent that is not there, a malformed name, or
// a spec that asks for another architecture is refused at submission.
TEST_F(TrainerServerTest, AJobFineTunesAPublishedVersion) {
  auto trainer = StartTrainer();
  v1::Job parent;
  ASSERT_TRUE(Submit(SmallSpec(1), &parent).ok());
  grpc::Status watch;
  ASSERT_EQ(Watch(parent.id(), &watch).back().job().state(), v1::Job::SUCCEEDED);
  v1::JobSpec spec = SmallSpec(1);
  spec.clear_architecture();
  spec.set_model_name("walker_tuned");
  spec.set_init_from("walker/1");
  v1::Job job;
  grpc::Status s = Submit(spec, &job);
  ASSERT_TRUE(s.ok()) << s.error_message();
  const std::vector<v1::JobEvent> events = Watch(job.id(), &watch);
  ASSERT_TRUE(watch.ok()) << watch.error_message();
  ASSERT_EQ(events.back().job().state(), v1::Job::SUCCEEDED) << events.back().job().error();
  auto card = CardFromJson(*ReadFile((dir_ / "repo" / "walker_tuned" / "1" / kModelCardFile).string()), "card");
  ASSERT_OK(card);
  auto parent_card = CardFromJson(*ReadFile((dir_ / "repo" / "walker" / "1" / kModelCardFile).string()), "card");
  ASSERT_OK(parent_card);
  EXPECT_EQ(card->fine_tuned_from().package(), (dir_ / "repo" / "walker" / "1").string());
  EXPECT_EQ(card->fine_tuned_from().model_name(), "walker");
  EXPECT_EQ(card->fine_tuned_from().version(), 1);
  EXPECT_EQ(card->fine_tuned_from().dataset_fingerprint(), parent_card->dataset_fingerprint());
  EXPECT_EQ(card->architecture().channels(), 16);
  EXPECT_EQ(card->normalization().SerializeAsString(), parent_card->normalization().SerializeAsString());

  const std::pair<std::string, grpc::StatusCode> refusals[] = {
      {"walker/9", grpc::StatusCode::NOT_FOUND},
      {"walker", grpc::StatusCode::INVALID_ARGUMENT},
      {"../walker/1", grpc::StatusCode::INVALID_ARGUMENT}};
  for (const auto& [init_from, code] : refusals) {
    spec.set_init_from(init_from);
    s = Submit(spec, &job);
    EXPECT_EQ(s.error_code(), code) << init_from << ": " << s.error_message();
    EXPECT_NE(s.error_message().find("init_from"), std::string::npos) << s.error_message();
  }
  spec.set_init_from("walker/1");
  spec.mutable_architecture()->set_channels(32);
  s = Submit(spec, &job);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("architecture.channels is 32 but the parent walker/1 has 16"), std::string::npos)
      << s.error_message();
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0) << trainer->output();
}

TEST_F(TrainerServerTest, PublishGateBothWays) {
  auto trainer = StartTrainer();
  v1::JobSpec strict = SmallSpec(2, v1::PublishPolicy::IF_BETTER);
  strict.mutable_publish()->set_min_accuracy(100);  // never reached in two epochs
  v1::JobSpec lenient = SmallSpec(2, v1::PublishPolicy::IF_BETTER);
  v1::Job a, b;
  ASSERT_TRUE(Submit(strict, &a).ok());
  ASSERT_TRUE(Submit(lenient, &b).ok());
  auto finished = [](const v1::Job& j) { return j.state() >= v1::Job::SUCCEEDED; };
  a = WaitUntil(a.id(), finished);
  b = WaitUntil(b.id(), finished);
  ASSERT_EQ(a.state(), v1::Job::SUCCEEDED) << a.error();
  EXPECT_FALSE(a.published());
  EXPECT_NE(a.publish_reason().find("below the policy's minimum 100.00%"), std::string::npos) << a.publish_reason();
  ASSERT_EQ(b.state(), v1::Job::SUCCEEDED) << b.error();
  EXPECT_TRUE(b.published());
  EXPECT_NE(b.publish_reason().find("first version"), std::string::npos) << b.publish_reason();
  EXPECT_EQ(ListVersions((dir_ / "repo" / "walker").string()), std::vector<int64_t>{1});
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0);
}

// Every batch is paused 1 s (3 batches an epoch), so the cancel, sent right
// after epoch 1 is reported, lands inside epoch 2: the job must stop there,
// before its next batch, not at the epoch's end.
TEST_F(TrainerServerTest, CancelStopsWithinAnEpochAndPublishesNothing) {
  if (!FaultPointsBuiltIn()) GTEST_SKIP() << "needs the fault points of a -DDTFCN_FAULT_POINTS=ON build";
  auto trainer = StartTrainer({}, "DTFCN_PAUSE_AT=fold.batch:1");
  v1::Job job;
  v1::JobSpec spec = SmallSpec(50);
  spec.mutable_training()->set_batch_size(1);
  ASSERT_TRUE(Submit(spec, &job).ok());
  v1::Job running = WaitUntil(job.id(), [](const v1::Job& j) { return j.progress().epoch() >= 1; });
  ASSERT_EQ(running.state(), v1::Job::RUNNING);
  grpc::ClientContext ctx;
  v1::CancelJobRequest cancel;
  cancel.set_id(job.id());
  v1::Job answer;
  ASSERT_TRUE(stub_->CancelJob(&ctx, cancel, &answer).ok());
  const v1::Job ended = WaitUntil(job.id(), [](const v1::Job& j) { return j.state() == v1::Job::CANCELLED; });
  EXPECT_EQ(ended.state(), v1::Job::CANCELLED);
  EXPECT_EQ(ended.progress().epoch(), running.progress().epoch()) << "an epoch completed after the cancel";
  EXPECT_TRUE(trainer->WaitForOutput("cancelled (stopped during epoch")) << trainer->output();
  EXPECT_FALSE(ended.published());
  EXPECT_TRUE(ListVersions((dir_ / "repo" / "walker").string()).empty());
  // Cancelling a job that has ended is refused, except repeating a cancel.
  grpc::ClientContext again;
  EXPECT_TRUE(stub_->CancelJob(&again, cancel, &answer).ok());
  // Watches of the ended job, many at once: each gets the job's end and OK.
  // (A watch of an ended job can finish before its subscription returns;
  // the reactor was once freed under it, and the trainer died.)
  constexpr int kWatchers = 48;
  std::vector<std::vector<v1::JobEvent>> events(kWatchers);
  std::vector<grpc::Status> statuses(kWatchers);
  std::vector<std::thread> watchers;
  for (int i = 0; i < kWatchers; ++i) watchers.emplace_back([&, i] { events[i] = Watch(job.id(), &statuses[i]); });
  for (std::thread& t : watchers) t.join();
  for (int i = 0; i < kWatchers; ++i) {
    EXPECT_TRUE(statuses[i].ok()) << statuses[i].error_message();
    ASSERT_EQ(events[i].size(), 1u) << "watcher " << i;
    EXPECT_EQ(events[i][0].job().state(), v1::Job::CANCELLED);
  }
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0) << trainer->output();
}

// Epochs per fold of the jobs that are killed part-way and resumed.
constexpr int kResumableEpochs = 8;

TEST_F(TrainerServerTest, KilledMidJobResumesToTheSameResult) {
  if (!FaultPointsBuiltIn()) GTEST_SKIP() << "needs the fault points of a -DDTFCN_FAULT_POINTS=ON build";
  v1::JobSpec spec = SmallSpec(kResumableEpochs, v1::PublishPolicy::NEVER);
  spec.mutable_training()->set_folds(3);
  // Reference: the same job, uninterrupted, on a trainer of its own.
  v1::Job reference;
  {
    auto trainer = StartTrainer({"--state_dir", (dir_ / "reference_state").string()});
    v1::Job job;
    ASSERT_TRUE(Submit(spec, &job).ok());
    reference = WaitUntil(job.id(), [](const v1::Job& j) { return j.state() >= v1::Job::SUCCEEDED; });
    ASSERT_EQ(reference.state(), v1::Job::SUCCEEDED) << reference.error();
    stub_.reset();
  }
  // kill -9 in the middle of the second fold: right after its third epoch's checkpoint.
  auto trainer = StartTrainer({}, "DTFCN_CRASH_AT=fold.epoch_done:" + std::to_string(kResumableEpochs + 3));
  v1::Job job;
  ASSERT_TRUE(Submit(spec, &job).ok());
  stub_.reset();
  ASSERT_EQ(trainer->WaitForExit(600), 128 + SIGKILL) << trainer->output();
  const std::string epochs = "/" + std::to_string(kResumableEpochs) + " ";
  ASSERT_NE(trainer->output().find("fold 2/3 epoch 3" + epochs), std::string::npos) << trainer->output();
  ASSERT_EQ(trainer->output().find("fold 2/3 epoch 4" + epochs), std::string::npos) << trainer->output();
  trainer = StartTrainer();
  const v1::Job resumed = WaitUntil(job.id(), [](const v1::Job& j) { return j.state() >= v1::Job::SUCCEEDED; });
  ASSERT_EQ(resumed.state(), v1::Job::SUCCEEDED) << resumed.error() << trainer->output();
  ASSERT_EQ(resumed.cross_validation().folds_size(), 3);
  EXPECT_NE(trainer->output().find("requeued after a restart"), std::string::npos) << trainer->output();
  EXPECT_NE(trainer->output().find("(from checkpoint)"), std::string::npos) << "the second fold resumed, not restarted\n" << trainer->output();
  EXPECT_EQ(trainer->output().find("fold 1/3 epoch"), std::string::npos) << "the first fold was not trained again";
  for (int f = 0; f < 3; ++f) {
    const v1::FoldResult& a = resumed.cross_validation().folds(f);
    const v1::FoldResult& b = reference.cross_validation().folds(f);
    EXPECT_EQ(a.test().frame_accuracy(), b.test().frame_accuracy()) << "fold " << f;
    EXPECT_EQ(a.train().loss(), b.train().loss()) << "fold " << f;
    EXPECT_EQ(a.test().edit_score(), b.test().edit_score()) << "fold " << f;
  }
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0);
}

// The same three-fold job as KilledMidJobResumesToTheSameResult.
v1::JobSpec ResumableSpec() {
  v1::JobSpec spec;
  spec.set_dataset("small");
  spec.set_model_name("walker");
  spec.mutable_architecture()->set_name("dtfcn");
  spec.mutable_architecture()->set_channels(16);
  spec.mutable_training()->set_folds(3);
  spec.mutable_training()->set_epochs(kResumableEpochs);
  spec.mutable_training()->set_seed(7);
  spec.mutable_publish()->set_mode(v1::PublishPolicy::ALWAYS);
  // On the canonical body, so the spec's body travels through the service, the
  // per-fold processes and their checkpoints (the other jobs use the dataset's joints).
  spec.set_body("canonical");
  return spec;
}

TEST_F(TrainerServerTest, FoldsAsSeparateProcessesEqualTheService) {
  if (!FaultPointsBuiltIn()) GTEST_SKIP() << "needs the fault points of a -DDTFCN_FAULT_POINTS=ON build";
  v1::Job reference;
  {
    auto trainer = StartTrainer({"--model_repository", (dir_ / "reference_repo").string()});
    v1::Job job;
    ASSERT_TRUE(Submit(ResumableSpec(), &job).ok());
    reference = WaitUntil(job.id(), [](const v1::Job& j) { return j.state() >= v1::Job::SUCCEEDED; });
    ASSERT_EQ(reference.state(), v1::Job::SUCCEEDED) << reference.error();
    stub_.reset();
  }
  const fs::path job_dir = dir_ / "shared" / "job-distributed";
  fs::create_directories(job_dir);
  std::string json;
  ASSERT_TRUE(google::protobuf::util::MessageToJsonString(ResumableSpec(), &json).ok());
  ASSERT_OK(WriteFileAtomically((job_dir / "spec.json").string(), json));
  auto unit = [&](const std::string& command, int fold) {
    std::vector<std::string> argv = {DTFCN_TRAINER_BINARY, command, "--job_dir", job_dir.string(), "--data_root",
                                     (*root_ / "data").string(), "--model_repository", (dir_ / "repo").string()};
    if (fold >= 0) argv.push_back("--fold=" + std::to_string(fold));
    return argv;
  };
  // Fold 1 is killed part-way (right after its third epoch's checkpoint) and run again.
  const fs::path log1 = dir_ / "fold1.log";
  std::vector<std::string> doomed = unit("run-fold", 1);
  doomed.insert(doomed.begin(), {"/usr/bin/env", "DTFCN_CRASH_AT=fold.epoch_done:3"});
  EXPECT_EQ(Wait(Spawn(doomed, log1)), 128 + SIGKILL);
  const std::string epochs = "/" + std::to_string(kResumableEpochs) + " ";
  EXPECT_NE(ReadFile(log1.string()).value_or("").find("epoch 3" + epochs), std::string::npos);
  EXPECT_EQ(ReadFile(log1.string()).value_or("").find("epoch 4" + epochs), std::string::npos);
  EXPECT_FALSE(fs::exists(job_dir / "fold_1.json")) << "killed before the fold ended";
  EXPECT_EQ(Wait(Spawn(unit("aggregate", -1), dir_ / "early.log")), 1) << "aggregation needs every fold";
  EXPECT_NE(ReadFile((dir_ / "early.log").string()).value_or("").find("lacks the results of fold(s) 0, 1, 2"),
            std::string::npos);
  for (int fold : {0, 1, 2}) {
    const fs::path log = dir_ / ("fold" + std::to_string(fold) + "_again.log");
    ASSERT_EQ(Wait(Spawn(unit("run-fold", fold), log)), 0) << ReadFile(log.string()).value_or("");
    if (fold == 1) {
      EXPECT_NE(ReadFile(log.string())->find("(from checkpoint)"), std::string::npos) << *ReadFile(log.string());
    }
  }
  // A fold already done is not trained again.
  ASSERT_EQ(Wait(Spawn(unit("run-fold", 0), dir_ / "fold0_third.log")), 0);
  EXPECT_EQ(ReadFile((dir_ / "fold0_third.log").string())->find(" epoch "), std::string::npos);
  ASSERT_EQ(Wait(Spawn(unit("aggregate", -1), dir_ / "aggregate.log")), 0)
      << ReadFile((dir_ / "aggregate.log").string()).value_or("");
  auto result = ReadFile((job_dir / "result.json").string());
  ASSERT_OK(result);
  v1::Job distributed;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(*result, &distributed).ok());
  ASSERT_EQ(distributed.cross_validation().folds_size(), 3);
  for (int f = 0; f < 3; ++f) {
    EXPECT_EQ(distributed.cross_validation().folds(f).test().frame_accuracy(),
              reference.cross_validation().folds(f).test().frame_accuracy());
    EXPECT_EQ(distributed.cross_validation().folds(f).train().loss(), reference.cross_validation().folds(f).train().loss());
  }
  EXPECT_EQ(distributed.cross_validation().mean_test().frame_accuracy(),
            reference.cross_validation().mean_test().frame_accuracy());
  EXPECT_TRUE(distributed.published());
  EXPECT_EQ(ListVersions((dir_ / "repo" / "walker").string()), std::vector<int64_t>{1});
  auto card = CardFromJson(*ReadFile((dir_ / "repo" / "walker" / "1" / kModelCardFile).string()), "card");
  ASSERT_OK(card);
  EXPECT_EQ(card->body(), "canonical");
  EXPECT_EQ(card->joint_names_size(), 18);
  // Aggregating again publishes nothing new.
  ASSERT_EQ(Wait(Spawn(unit("aggregate", -1), dir_ / "aggregate2.log")), 0);
  EXPECT_EQ(ListVersions((dir_ / "repo" / "walker").string()), std::vector<int64_t>{1});
}

TEST_F(TrainerServerTest, BadSpecsAndTokensAreRefused) {
  const fs::path token_file = dir_ / "token";
  ASSERT_OK(WriteFileAtomically(token_file.string(), "s3cret\n"));
  auto trainer = StartTrainer({"--auth_token_file", token_file.string()});
  v1::Job job;
  grpc::Status s = Submit(SmallSpec(1), &job);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED) << s.error_message();
  EXPECT_EQ(Submit(SmallSpec(1), &job, "wrong").error_code(), grpc::StatusCode::UNAUTHENTICATED);

  v1::JobSpec escape = SmallSpec(1);
  escape.set_dataset("../small");
  s = Submit(escape, &job, "s3cret");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("spec.dataset"), std::string::npos) << s.error_message();
  v1::JobSpec missing = SmallSpec(1);
  missing.set_dataset("nothing_here");
  EXPECT_EQ(Submit(missing, &job, "s3cret").error_code(), grpc::StatusCode::NOT_FOUND);
  v1::JobSpec arch = SmallSpec(1);
  arch.mutable_architecture()->set_name("transformer");
  s = Submit(arch, &job, "s3cret");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("transformer"), std::string::npos) << s.error_message();
  v1::JobSpec epochs = SmallSpec(1);
  epochs.mutable_training()->set_epochs(-3);
  s = Submit(epochs, &job, "s3cret");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("epochs"), std::string::npos) << s.error_message();
  v1::JobSpec body = SmallSpec(1);
  body.set_body("cmu");
  s = Submit(body, &job, "s3cret");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("body must be empty"), std::string::npos) << s.error_message();
  v1::JobSpec folds = SmallSpec(1);
  folds.mutable_training()->set_folds(9);  // 6 sequences
  s = Submit(folds, &job, "s3cret");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("fewer than"), std::string::npos) << s.error_message();

  // A dataset whose label file does not match its recording: refused at submission, naming the file.
  const fs::path broken = *root_ / "data" / "mismatched";
  fs::remove_all(broken);
  fs::copy(*root_ / "data" / "small", broken, fs::copy_options::recursive);
  std::string segments = *ReadFile((broken / "seq_001.segments").string());
  segments = segments.substr(0, segments.rfind('\n', segments.size() - 2) + 1);  // drop the last segment
  ASSERT_OK(WriteFileAtomically((broken / "seq_001.segments").string(), segments));
  v1::JobSpec mismatched = SmallSpec(1);
  mismatched.set_dataset("mismatched");
  s = Submit(mismatched, &job, "s3cret");
  fs::remove_all(broken);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("seq_001.segments"), std::string::npos) << s.error_message();

  // Dataset names stay under the data root: absolute, and through symlinks.
  v1::JobSpec absolute = SmallSpec(1);
  absolute.set_dataset((*root_ / "data" / "small").string());
  s = Submit(absolute, &job, "s3cret");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
  EXPECT_NE(s.error_message().find("may only hold letters"), std::string::npos) << s.error_message();
  const fs::path outside = dir_ / "outside";  // a valid dataset, not under the data root
  fs::copy(*root_ / "data" / "small", outside, fs::copy_options::recursive);
  fs::create_directory_symlink(outside, *root_ / "data" / "linked_folder");
  fs::copy(*root_ / "data" / "small", *root_ / "data" / "linked_file", fs::copy_options::recursive);
  fs::remove(*root_ / "data" / "linked_file" / "seq_002.bvh");
  fs::create_symlink(outside / "seq_002.bvh", *root_ / "data" / "linked_file" / "seq_002.bvh");
  for (const std::string name : {"linked_folder", "linked_file"}) {
    v1::JobSpec linked = SmallSpec(1);
    linked.set_dataset(name);
    s = Submit(linked, &job, "s3cret");
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << name << ": " << s.error_message();
    EXPECT_NE(s.error_message().find("outside the trainer's data root"), std::string::npos) << s.error_message();
  }
  EXPECT_NE(s.error_message().find("file seq_002.bvh resolves to " + (outside / "seq_002.bvh").string()),
            std::string::npos) << s.error_message();
  {
    grpc::ClientContext datasets_ctx;
    v1::ListDatasetsResponse datasets;
    ASSERT_TRUE(stub_->ListDatasets(&datasets_ctx, v1::ListDatasetsRequest(), &datasets).ok());
    EXPECT_EQ(datasets.datasets_size(), 1) << "linked datasets are not listed either";
  }
  fs::remove(*root_ / "data" / "linked_folder");
  fs::remove_all(*root_ / "data" / "linked_file");

  grpc::ClientContext ctx;
  v1::GetJobRequest unknown;
  unknown.set_id("job-none");
  EXPECT_EQ(stub_->GetJob(&ctx, unknown, &job).error_code(), grpc::StatusCode::NOT_FOUND);
  grpc::ClientContext list_ctx;
  v1::ListJobsResponse list;
  ASSERT_TRUE(stub_->ListJobs(&list_ctx, v1::ListJobsRequest(), &list).ok());
  EXPECT_EQ(list.jobs_size(), 0) << "nothing refused was stored";
  grpc::ClientContext datasets_ctx;
  v1::ListDatasetsResponse datasets;
  ASSERT_TRUE(stub_->ListDatasets(&datasets_ctx, v1::ListDatasetsRequest(), &datasets).ok());
  ASSERT_EQ(datasets.datasets_size(), 1);
  EXPECT_EQ(datasets.datasets(0).name(), "small");
  EXPECT_EQ(datasets.datasets(0).num_sequences(), 6);
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0);
}

// TLS, then mutual TLS with the bearer token on top, to the real trainer;
// the CLI over the same mTLS channel.
TEST_F(TrainerServerTest, TlsAndMutualTlsWithTheToken) {
  ASSERT_TRUE(testing::MakeTestCertificates(dir_.string())) << "openssl failed";
  auto path = [&](const char* name) { return (dir_ / name).string(); };
  auto file = [&](const char* name) { return *ReadFile(path(name)); };
  grpc::SslCredentialsOptions trusting;
  trusting.pem_root_certs = file("ca.pem");
  grpc::SslCredentialsOptions with_cert = trusting;
  with_cert.pem_private_key = file("client.key");
  with_cert.pem_cert_chain = file("client.pem");
  auto list_datasets = [](const std::shared_ptr<grpc::ChannelCredentials>& credentials, int port) {
    auto stub = v1::Trainer::NewStub(grpc::CreateChannel("127.0.0.1:" + std::to_string(port), credentials));
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    v1::ListDatasetsResponse response;
    return stub->ListDatasets(&ctx, v1::ListDatasetsRequest(), &response);
  };
  const std::vector<std::string> tls = {"--tls_cert", path("server.pem"), "--tls_key", path("server.key")};
  {
    auto trainer = StartTrainer(tls);
    ASSERT_TRUE(trainer->started());
    const grpc::Status ok = list_datasets(grpc::SslCredentials(trusting), trainer->port());
    EXPECT_TRUE(ok.ok()) << ok.error_message();
    const grpc::Status plain = list_datasets(grpc::InsecureChannelCredentials(), trainer->port());
    EXPECT_EQ(plain.error_code(), grpc::StatusCode::UNAVAILABLE) << "plaintext is refused: " << plain.error_message();
    stub_.reset();
    EXPECT_EQ(trainer->Stop(SIGTERM), 0);
  }

  ASSERT_OK(WriteFileAtomically(path("token"), "s3cret\n"));
  std::vector<std::string> mtls = tls;
  mtls.insert(mtls.end(), {"--tls_client_ca", path("ca.pem"), "--auth_token_file", path("token")});
  auto trainer = StartTrainer(mtls);
  ASSERT_TRUE(trainer->started());
  EXPECT_FALSE(list_datasets(grpc::SslCredentials(trusting), trainer->port()).ok())
      << "a client without a certificate is refused";
  const grpc::Status ok = list_datasets(grpc::SslCredentials(with_cert), trainer->port());
  EXPECT_TRUE(ok.ok()) << ok.error_message();
  stub_ = v1::Trainer::NewStub(grpc::CreateChannel(trainer->address(), grpc::SslCredentials(with_cert)));
  v1::Job job;
  EXPECT_EQ(Submit(SmallSpec(1), &job).error_code(), grpc::StatusCode::UNAUTHENTICATED)
      << "a certificate does not replace the token";
  const grpc::Status submitted = Submit(SmallSpec(1, v1::PublishPolicy::NEVER), &job, "s3cret");
  ASSERT_TRUE(submitted.ok()) << submitted.error_message();

  // The CLI with the same CA and client certificate lists the job; without its certificate it fails.
  const std::string cli = std::string(DTFCN_CLI_BINARY) + " train list --trainer " + trainer->address() +
                          " --tls_ca " + path("ca.pem");
  const std::string listed = path("cli_list.txt");
  EXPECT_EQ(std::system((cli + " --tls_cert " + path("client.pem") + " --tls_key " + path("client.key") + " >" +
                         listed + " 2>&1").c_str()),
            0)
      << file("cli_list.txt");
  EXPECT_NE(file("cli_list.txt").find(job.id()), std::string::npos) << file("cli_list.txt");
  EXPECT_NE(std::system((cli + " >" + listed + " 2>&1").c_str()), 0) << file("cli_list.txt");
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0);

  // Half a TLS configuration is a start-up error naming the flags.
  for (const auto& [flags, message] : std::vector<std::pair<std::vector<std::string>, std::string>>{
           {{"--tls_cert", path("server.pem")}, "--tls_cert and --tls_key go together"},
           {{"--tls_client_ca", path("ca.pem")}, "--tls_client_ca needs --tls_cert and --tls_key"},
           {{"--tls_cert", path("missing.pem"), "--tls_key", path("server.key")}, "--tls_cert: "}}) {
    testing::ServerProcess bad(TrainerArgv(flags));
    EXPECT_FALSE(bad.started());
    EXPECT_NE(bad.output().find(message), std::string::npos) << bad.output();
  }
}

// Streams the files of `dir` as one upload; `corrupt` changes one byte of the
// file at that index after its checksum was taken.
grpc::Status Upload(v1::Trainer::Stub* stub, const fs::path& dir, const std::string& name, v1::Dataset* out,
                    int corrupt = -1, const std::string& bad_path = "") {
  std::vector<std::pair<std::string, std::string>> files;  // path, content
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    if (entry.is_regular_file()) files.emplace_back(fs::relative(entry.path(), dir).string(), *ReadFile(entry.path().string()));
  }
  std::sort(files.begin(), files.end());
  v1::UploadDatasetRequest header;
  header.mutable_header()->set_name(name);
  for (const auto& [path, content] : files) {
    v1::DatasetFile* f = header.mutable_header()->add_files();
    f->set_path(path);
    f->set_size_bytes(static_cast<int64_t>(content.size()));
    f->set_sha256(Sha256Hex(content));
  }
  if (!bad_path.empty()) header.mutable_header()->mutable_files(0)->set_path(bad_path);
  grpc::ClientContext ctx;
  auto writer = stub->UploadDataset(&ctx, out);
  writer->Write(header);
  for (size_t i = 0; i < files.size(); ++i) {
    std::string content = files[i].second;
    if (static_cast<int>(i) == corrupt) content[content.size() / 2] ^= 1;
    for (size_t at = 0; at < content.size(); at += 65536) {
      v1::UploadDatasetRequest chunk;
      chunk.mutable_chunk()->set_file(static_cast<int>(i));
      chunk.mutable_chunk()->set_data(content.substr(at, 65536));
      if (!writer->Write(chunk)) break;
    }
  }
  writer->WritesDone();
  return writer->Finish();
}

TEST_F(TrainerServerTest, UploadsAreCheckedAndAppearWhole) {
  const fs::path data = dir_ / "data";
  fs::create_directories(data);
  auto trainer = StartTrainer({"--data_root", data.string()});
  const fs::path source = *root_ / "data" / "small";
  v1::Dataset uploaded;
  grpc::Status s = Upload(stub_.get(), source, "uploaded", &uploaded);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(uploaded.num_sequences(), 6);
  auto original = LoadDataset(source.string());
  ASSERT_OK(original);
  EXPECT_EQ(uploaded.fingerprint(), original->fingerprint) << "the same files, byte for byte";
  EXPECT_EQ(Upload(stub_.get(), source, "uploaded", &uploaded).error_code(), grpc::StatusCode::ALREADY_EXISTS);

  s = Upload(stub_.get(), source, "broken", &uploaded, /*corrupt=*/2);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::DATA_LOSS);
  EXPECT_NE(s.error_message().find("sha256"), std::string::npos) << s.error_message();
  s = Upload(stub_.get(), source, "escape", &uploaded, -1, "../outside.bvh");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("relative path inside the dataset"), std::string::npos) << s.error_message();
  s = Upload(stub_.get(), source, "../up", &uploaded);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  // Nothing of the refused uploads is left behind.
  std::vector<std::string> left;
  for (const auto& entry : fs::directory_iterator(data)) left.push_back(entry.path().filename().string());
  std::sort(left.begin(), left.end());
  EXPECT_EQ(left, (std::vector<std::string>{"uploaded"}));

  // The uploaded dataset trains like any other.
  v1::JobSpec spec = SmallSpec(1, v1::PublishPolicy::NEVER);
  spec.set_dataset("uploaded");
  v1::Job job;
  ASSERT_TRUE(Submit(spec, &job).ok());
  EXPECT_EQ(job.dataset_fingerprint(), original->fingerprint);
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0);
}

TEST_F(TrainerServerTest, MetricsAreScrapedOverHttp) {
  auto trainer = StartTrainer();
  v1::Job job;
  ASSERT_TRUE(Submit(SmallSpec(2), &job).ok());
  WaitUntil(job.id(), [](const v1::Job& j) { return j.state() >= v1::Job::SUCCEEDED; });
  const std::string page = testing::HttpGet(trainer->metrics_port(), "/metrics");
  for (const char* series : {"dtfcn_trainer_jobs{state=\"queued\"} 0", "dtfcn_trainer_folds_completed_total 2",
                             "dtfcn_trainer_jobs_finished_total{state=\"SUCCEEDED\"} 1",
                             "dtfcn_trainer_epoch_duration_seconds_count 6",
                             "dtfcn_trainer_publish_decisions_total{decision=\"published\"} 1",
                             "dtfcn_trainer_published_version{model=\"walker\"} 1",
                             "dtfcn_requests_total{code=\"OK\",method=\"SubmitJob\"",
                             "dtfcn_build_info{service=\"dtfcn-trainer\""}) {
    EXPECT_NE(page.find(series), std::string::npos) << series << "\n" << page;
  }
  stub_.reset();
  EXPECT_EQ(trainer->Stop(SIGTERM), 0);
}

}  // namespace
}  // namespace dtfcn

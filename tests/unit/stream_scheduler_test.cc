// StreamScheduler with real engine sessions and test clients (no gRPC): the
// hand-over rule (callers only queue commands), every woken session stepped
// once, large steps split over the helpers, writes a step leaves started once
// (by the thread that asks in time, else by the scheduler), and client
// lifetime — a client removed while its step runs, or while its write waits,
// is released only after them.
#include "server/segmenter/stream_scheduler.h"

#include <algorithm>
#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "absl/time/clock.h"
#include "gtest/gtest.h"
#include "model/stream/stream_engine.h"
#include "tests/unit/test_models.h"

namespace dtfcn::server {
namespace {

// A client's sessions, one per performer.
std::vector<std::unique_ptr<StreamSession>> Sessions(std::vector<std::shared_ptr<const StreamingModel>> models) {
  std::vector<std::unique_ptr<StreamSession>> sessions;
  for (auto& model : models) sessions.push_back(std::make_unique<StreamSession>(std::move(model), 60.0));
  return sessions;
}

// What happened to one client, kept beyond its lifetime.
struct Record {
  absl::Mutex mu;
  std::vector<std::string> events ABSL_GUARDED_BY(mu);
  std::atomic<int> steps{0};
  std::atomic<int64_t> final_frames{0};
  absl::Notification destroyed;
  void Add(const std::string& e) {
    absl::MutexLock lock(&mu);
    events.push_back(e);
  }
  std::vector<std::string> Events() {
    absl::MutexLock lock(&mu);
    return events;
  }
  std::thread::id AfterStepThread() {
    absl::MutexLock lock(&mu);
    return after_step_thread;
  }
  std::thread::id StartWritesThread() {
    absl::MutexLock lock(&mu);
    return start_writes_thread;
  }
  int Count(const std::string& e) {
    absl::MutexLock lock(&mu);
    return static_cast<int>(std::count(events.begin(), events.end(), e));
  }
  std::thread::id after_step_thread ABSL_GUARDED_BY(mu);
  std::thread::id start_writes_thread ABSL_GUARDED_BY(mu);
};

class TestClient : public StreamClient {
 public:
  TestClient(std::shared_ptr<Record> record, int frames_per_wake, int joints)
      : record_(std::move(record)), frame_(static_cast<size_t>(frames_per_wake) * joints * 3, 0.5f) {}
  ~TestClient() override {
    record_->Add("destroyed");
    record_->destroyed.Notify();
  }
  void FeedInput(int performer, StreamSession& session) override {
    if (block_feed_ != nullptr) {
      entered_feed_.Notify();
      block_feed_->WaitForNotification();
    }
    session.Push(frame_);
  }
  void AfterStep(int performer, StreamSession& session) override {
    record_->Add(absl::StrCat("after_step ", performer));
    std::vector<int> labels;
    std::vector<float> confidence;
    session.TakeFinal(&labels, &confidence);
    record_->final_frames += static_cast<int64_t>(labels.size());
    {
      absl::MutexLock lock(&record_->mu);
      record_->after_step_thread = std::this_thread::get_id();
    }
  }
  bool StepDone() override {
    record_->Add("step_done");
    ++record_->steps;
    return hand_over_writes_;
  }
  void StartWrites() override {
    record_->Add("start_writes");
    absl::MutexLock lock(&record_->mu);
    record_->start_writes_thread = std::this_thread::get_id();
  }
  void Fail(const absl::Status& status) override { record_->Add("fail"); }
  void CheckIdle(absl::Time now) override {}
  void Stop() override { record_->Add("stop"); }

  // FeedInput waits for `gate` (set before the client is woken).
  void BlockFeedOn(absl::Notification* gate) { block_feed_ = gate; }
  // Every StepDone leaves a write to start.
  void HandOverWrites() { hand_over_writes_ = true; }
  absl::Notification entered_feed_;

 private:
  std::shared_ptr<Record> record_;
  std::vector<float> frame_;
  absl::Notification* block_feed_ = nullptr;
  bool hand_over_writes_ = false;
};

class StreamSchedulerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    model_ = new std::shared_ptr<const StreamingModel>(*StreamingModel::Create(testing::TinyCmuModel()));
  }
  static std::shared_ptr<const StreamingModel> model() { return *model_; }
  static int joints() { return (*model_)->num_joints(); }

  // Waits (polling, bounded) until `done` holds.
  template <typename F>
  static bool Eventually(F done) {
    const absl::Time deadline = absl::Now() + absl::Seconds(30);
    while (!done()) {
      if (absl::Now() > deadline) return false;
      absl::SleepFor(absl::Milliseconds(1));
    }
    return true;
  }

  // A registered client with one session whose every step leaves a write.
  static std::shared_ptr<TestClient> AddClientThatHandsOverWrites(StreamScheduler& scheduler,
                                                                  std::shared_ptr<Record> record) {
    auto client = std::make_shared<TestClient>(std::move(record), 8, joints());
    client->HandOverWrites();
    scheduler.Add(client);
    scheduler.Attach(client.get(), Sessions({model()}));
    return client;
  }

  static std::shared_ptr<const StreamingModel>* model_;
};
std::shared_ptr<const StreamingModel>* StreamSchedulerTest::model_ = nullptr;

TEST_F(StreamSchedulerTest, EveryWokenSessionIsSteppedAndItsLabelsBecomeFinal) {
  StreamScheduler scheduler({.threads = 1, .step_interval = absl::ZeroDuration()});
  auto record = std::make_shared<Record>();
  auto client = std::make_shared<TestClient>(record, /*frames_per_wake=*/8, joints());
  StreamClient* key = client.get();
  scheduler.Add(client);
  scheduler.Attach(key, Sessions({model()}));
  // Enough frames to pass the lookahead: some labels must come out final.
  const int wakes = static_cast<int>(model()->lookahead_frames()) / 8 + 20;
  for (int i = 0; i < wakes; ++i) {
    const int before = record->steps.load();
    scheduler.Wake(key);
    ASSERT_TRUE(Eventually([&] { return record->steps.load() > before; })) << "wake " << i << " was not stepped";
  }
  EXPECT_GT(record->final_frames.load(), 0);
  scheduler.Remove(key);
  client.reset();
  EXPECT_TRUE(Eventually([&] { return record->destroyed.HasBeenNotified(); }));
}

// A capture of three performers, two on one model version and one on
// another: each session is stepped in its version's batch, and the client
// hears StepDone once per step, after all three.
TEST_F(StreamSchedulerTest, AClientsPerformersAreSteppedInTheirModelsBatchesThenStepDoneOnce) {
  StreamScheduler scheduler({.threads = 1, .step_interval = absl::ZeroDuration()});
  const std::shared_ptr<const StreamingModel> other = *StreamingModel::Create(testing::TinyCmuModel({.seed = 2}));
  auto record = std::make_shared<Record>();
  auto client = std::make_shared<TestClient>(record, 8, joints());
  StreamClient* key = client.get();
  scheduler.Add(client);
  scheduler.Attach(key, Sessions({model(), other, model()}));
  for (int i = 0; i < 3; ++i) {
    const int before = record->steps.load();
    scheduler.Wake(key);
    ASSERT_TRUE(Eventually([&] { return record->steps.load() > before; }));
  }
  const std::vector<std::string> events = record->Events();
  ASSERT_EQ(events.size(), 12u);
  for (int step = 0; step < 3; ++step) {
    std::vector<std::string> after(events.begin() + step * 4, events.begin() + step * 4 + 3);
    std::sort(after.begin(), after.end());
    EXPECT_EQ(after, (std::vector<std::string>{"after_step 0", "after_step 1", "after_step 2"})) << "step " << step;
    EXPECT_EQ(events[static_cast<size_t>(step * 4 + 3)], "step_done");
  }
  scheduler.Remove(key);
}

TEST_F(StreamSchedulerTest, AClientRemovedDuringItsStepIsReleasedOnlyAfterTheStep) {
  StreamScheduler scheduler({.threads = 1, .step_interval = absl::ZeroDuration()});
  auto record = std::make_shared<Record>();
  auto client = std::make_shared<TestClient>(record, 2, joints());
  absl::Notification gate;
  client->BlockFeedOn(&gate);
  TestClient* raw = client.get();
  scheduler.Add(client);
  scheduler.Attach(raw, Sessions({model()}));
  scheduler.Wake(raw);
  raw->entered_feed_.WaitForNotification();  // the step has begun with this client
  // As a reactor's OnDone does: tell the scheduler, drop our own reference.
  scheduler.Remove(raw);
  client.reset();
  EXPECT_FALSE(record->destroyed.HasBeenNotified()) << "released while its step was running";
  gate.Notify();
  ASSERT_TRUE(Eventually([&] { return record->destroyed.HasBeenNotified(); }));
  EXPECT_EQ(record->Events(), (std::vector<std::string>{"after_step 0", "step_done", "destroyed"}));
}

TEST_F(StreamSchedulerTest, ALargeStepIsSharedByTheHelpersAndEachSessionSteppedOnce) {
  StreamScheduler scheduler({.threads = 2, .step_interval = absl::ZeroDuration()});
  // A client whose step blocks holds the scheduler while every other wake queues up.
  auto blocker_record = std::make_shared<Record>();
  auto blocker = std::make_shared<TestClient>(blocker_record, 1, joints());
  absl::Notification gate;
  blocker->BlockFeedOn(&gate);
  TestClient* blocker_key = blocker.get();
  scheduler.Add(std::move(blocker));
  scheduler.Attach(blocker_key, Sessions({model()}));
  scheduler.Wake(blocker_key);
  blocker_key->entered_feed_.WaitForNotification();

  constexpr int kClients = 200;  // one step, above the split threshold of 2 x 48
  std::vector<std::shared_ptr<Record>> records;
  std::vector<StreamClient*> keys;
  for (int i = 0; i < kClients; ++i) {
    records.push_back(std::make_shared<Record>());
    auto client = std::make_shared<TestClient>(records.back(), 4, joints());
    keys.push_back(client.get());
    scheduler.Add(std::move(client));  // the scheduler holds the only reference
    scheduler.Attach(keys.back(), Sessions({model()}));
    scheduler.Wake(keys.back());
    scheduler.Wake(keys.back());  // twice in one step: stepped once
  }
  gate.Notify();
  ASSERT_TRUE(Eventually([&] {
    for (auto& r : records) {
      if (r->steps.load() < 1) return false;
    }
    return true;
  }));
  absl::flat_hash_set<std::thread::id> threads;
  for (auto& r : records) {
    EXPECT_EQ(r->steps.load(), 1);
    threads.insert(r->AfterStepThread());
  }
  EXPECT_EQ(threads.size(), 2u) << "the step was not split over the scheduler thread and its helper";

  scheduler.StopAll();
  ASSERT_TRUE(Eventually([&] {
    for (auto& r : records) {
      if (r->Events().empty() || r->Events().back() != "stop") return false;
    }
    return true;
  }));
  for (StreamClient* key : keys) scheduler.Remove(key);
  for (auto& r : records) EXPECT_TRUE(Eventually([&] { return r->destroyed.HasBeenNotified(); }));
}

// A gRPC thread that comes by in time starts the write a step left, on
// its own thread, once; the scheduler does not start it again.
TEST_F(StreamSchedulerTest, AWriteAStepLeavesIsStartedOnceByTheThreadThatAsksInTime) {
  StreamScheduler scheduler(
      {.threads = 1, .step_interval = absl::ZeroDuration(), .write_hand_over_grace = absl::Hours(1)});
  auto record = std::make_shared<Record>();
  std::shared_ptr<TestClient> client = AddClientThatHandsOverWrites(scheduler, record);
  StreamClient* key = client.get();
  scheduler.Wake(key);
  ASSERT_TRUE(Eventually([&] { return record->steps.load() == 1; }));
  absl::SleepFor(absl::Milliseconds(20));  // the scheduler must not start it meanwhile
  EXPECT_EQ(record->Count("start_writes"), 0);
  scheduler.StartHandedOverWrites();
  EXPECT_EQ(record->Count("start_writes"), 1);
  EXPECT_EQ(record->StartWritesThread(), std::this_thread::get_id());
  scheduler.StartHandedOverWrites();  // nothing is left
  EXPECT_EQ(record->Count("start_writes"), 1);
  scheduler.Remove(key);
}

// With no gRPC thread coming by (a lone stream), the scheduler starts the
// write itself after the grace: labels never wait for the next read.
TEST_F(StreamSchedulerTest, AWriteNoThreadAsksForIsStartedByTheSchedulerAfterTheGrace) {
  StreamScheduler scheduler({.threads = 1,
                             .step_interval = absl::Milliseconds(50),  // the grace is shorter than a gather
                             .write_hand_over_grace = absl::Milliseconds(5)});
  auto record = std::make_shared<Record>();
  std::shared_ptr<TestClient> client = AddClientThatHandsOverWrites(scheduler, record);
  StreamClient* key = client.get();
  for (int step = 1; step <= 3; ++step) {
    scheduler.Wake(key);
    ASSERT_TRUE(Eventually([&] { return record->Count("start_writes") == step; })) << "step " << step;
    EXPECT_NE(record->StartWritesThread(), std::this_thread::get_id());
  }
  const std::vector<std::string> events = record->Events();
  EXPECT_EQ(std::count(events.begin(), events.end(), "step_done"), 3);
  EXPECT_EQ(events.back(), "start_writes");
  scheduler.Remove(key);
}

// A call that ends while its write waits for a thread: the client is
// released only after that write was started (the reactor checks that its
// call ended).
TEST_F(StreamSchedulerTest, AClientRemovedWhileItsWriteWaitsIsReleasedAfterTheWriteStarts) {
  StreamScheduler scheduler(
      {.threads = 1, .step_interval = absl::ZeroDuration(), .write_hand_over_grace = absl::Hours(1)});
  auto record = std::make_shared<Record>();
  std::shared_ptr<TestClient> client = AddClientThatHandsOverWrites(scheduler, record);
  StreamClient* key = client.get();
  scheduler.Wake(key);
  ASSERT_TRUE(Eventually([&] { return record->steps.load() == 1; }));
  scheduler.Remove(key);
  client.reset();
  // The scheduler applies the removal on its next turn; the write still holds the client.
  scheduler.Wake(key);  // a wake for a removed client: dropped, but it turns the loop
  absl::SleepFor(absl::Milliseconds(20));
  EXPECT_FALSE(record->destroyed.HasBeenNotified()) << "released while its write waited";
  scheduler.StartHandedOverWrites();
  EXPECT_TRUE(record->destroyed.HasBeenNotified());
  EXPECT_EQ(record->Events(), (std::vector<std::string>{"after_step 0", "step_done", "start_writes", "destroyed"}));
}

TEST_F(StreamSchedulerTest, ClientsStillRegisteredAreReleasedWithTheScheduler) {
  auto record = std::make_shared<Record>();
  {
    StreamScheduler scheduler;
    scheduler.Add(std::make_shared<TestClient>(record, 1, joints()));
  }
  EXPECT_TRUE(record->destroyed.HasBeenNotified());
}

}  // namespace
}  // namespace dtfcn::server

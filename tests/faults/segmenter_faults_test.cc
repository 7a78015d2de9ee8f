// dtfcn-server under faults, on the real binaries: broken versions appearing
// in the repository, the server killed (-9) and restarted under the CLI's
// live `stream` and batch `ingest`, and exceptions thrown inside model code.
#include <signal.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <thread>

#include "dtfcn/v1/records.pb.h"
#include "dtfcn/v1/segmenter.grpc.pb.h"
#include "google/protobuf/util/json_util.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "model/io/kinematics.h"
#include "model/package/package.h"
#include "model/util/file_util.h"
#include "tests/integration/server_process.h"
#include "tests/unit/status_testing.h"
#include "tests/unit/test_dir.h"
#include "tests/unit/test_models.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

class SegmenterFaultsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::FreshTestDir("segmenter_faults");
    fs::create_directories(dir_ / "repo" / "walker");
  }
  void TearDown() override { fs::remove_all(dir_); }

  // `env`: variables for the server alone (a fault point, model/util/crash_point.h).
  std::unique_ptr<testing::ServerProcess> Start(int port = 0, const std::vector<std::string>& env = {}) {
    std::vector<std::string> argv = {DTFCN_SERVER_BINARY, "--model_repository", (dir_ / "repo").string(),
                                     "--port", std::to_string(port), "--metrics_port", "0",
                                     "--repository_poll_seconds", "0.1", "--deadlock_detection"};
    if (!env.empty()) {
      argv.insert(argv.begin(), env.begin(), env.end());
      argv.insert(argv.begin(), "/usr/bin/env");
    }
    auto server = std::make_unique<testing::ServerProcess>(argv);
    EXPECT_TRUE(server->started()) << server->output();
    return server;
  }
  // A complete package made outside the repository, changed by `damage`,
  // then renamed in as `version`: the server sees it whole, as a publisher's.
  void PlaceVersion(int64_t version, const std::function<void(const fs::path&)>& damage,
                    const testing::TinyModelOptions& model = {.channels = 8}) {
    ModelBundle bundle = testing::TinyCmuModel(model);
    bundle.card.set_version(version);
    const fs::path staging = dir_ / ("staging_" + std::to_string(version));
    ASSERT_OK(SavePackage(staging.string(), bundle));
    damage(staging);
    fs::rename(staging, dir_ / "repo" / "walker" / std::to_string(version));
  }
  // One Segment call of CMU 01_03 to "walker"; how it ended.
  static grpc::Status SegmentTake(const testing::ServerProcess& server) {
    auto stub = v1::Segmenter::NewStub(grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials()));
    v1::SegmentRequest request;
    request.set_model("walker");
    request.mutable_motion()->set_bvh(*ReadFile(DTFCN_CMU_BVH("01_03.bvh")));
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    v1::SegmentResponse response;
    return stub->Segment(&ctx, request, &response);
  }
  static int64_t SegmentVersion(const testing::ServerProcess& server) {
    auto stub = v1::Segmenter::NewStub(grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials()));
    v1::SegmentRequest request;
    request.set_model("walker");
    auto bvh = ReadFile(DTFCN_CMU_BVH("01_03.bvh"));
    EXPECT_OK(bvh);
    request.mutable_motion()->set_bvh(*bvh);
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    v1::SegmentResponse response;
    const grpc::Status s = stub->Segment(&ctx, request, &response);
    EXPECT_TRUE(s.ok()) << s.error_message();
    return s.ok() ? response.version() : -1;
  }
  // The value of a counter line on the server's /metrics page (0 if absent).
  static double Metric(const testing::ServerProcess& server, const std::string& series) {
    return std::max(0.0, testing::MetricValue(testing::HttpGet(server.metrics_port(), "/metrics"), series));
  }
  // Runs the CLI with stdout+stderr into `log`; returns its pid.
  pid_t Cli(std::vector<std::string> args, const fs::path& log) {
    args.insert(args.begin(), DTFCN_CLI_BINARY);
    return testing::SpawnProcess(args, log.string());
  }

  fs::path dir_;
};

// Streams the first `frames` frames of CMU 01_03 and half-closes; how the call
// ended, and how many final labels came back.
grpc::Status StreamTake(const testing::ServerProcess& server, int64_t frames, int64_t* final_labels) {
  auto stub = v1::Segmenter::NewStub(grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials()));
  auto motion = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_03.bvh"));
  EXPECT_OK(motion);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  auto stream = stub->StreamSegment(&ctx);
  v1::StreamSegmentRequest config;
  config.mutable_config()->set_model("walker");
  for (const std::string& j : motion->joint_names) config.mutable_config()->add_joint_names(j);
  config.mutable_config()->set_frame_rate(motion->frame_rate);
  stream->Write(config);
  v1::StreamSegmentRequest chunk;
  chunk.mutable_frames()->set_first_frame(0);
  chunk.mutable_frames()->mutable_positions()->Assign(motion->positions.begin(),
                                                      motion->positions.begin() + frames * 31 * 3);
  stream->Write(chunk);
  stream->WritesDone();
  *final_labels = 0;
  v1::StreamSegmentResponse r;
  while (stream->Read(&r)) {
    if (r.has_labels() && r.labels().final()) *final_labels += r.labels().labels_size();
  }
  return stream->Finish();
}

TEST_F(SegmenterFaultsTest, AnExceptionInModelCodeEndsThatCallAndTheServerGoesOn) {
  PlaceVersion(1, [](const fs::path&) {});
  {
    // The first batched streaming step throws (as a LibTorch error would).
    auto server = Start(0, {"DTFCN_THROW_AT=stream.step"});
    int64_t labels = 0;
    grpc::Status s = StreamTake(*server, 400, &labels);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INTERNAL) << s.error_message();
    EXPECT_NE(s.error_message().find("streaming step failed: injected fault at stream.step"), std::string::npos)
        << s.error_message();
    s = StreamTake(*server, 400, &labels);
    EXPECT_TRUE(s.ok()) << s.error_message();
    EXPECT_EQ(labels, 400) << "the next session streams to its end";
    EXPECT_EQ(SegmentVersion(*server), 1);
    EXPECT_EQ(server->Stop(SIGTERM), 0) << server->output();
  }
  {
    // The first forward pass after the load's warm-up throws.
    auto server = Start(0, {"DTFCN_THROW_AT=servable.forward:2"});
    const grpc::Status s = SegmentTake(*server);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INTERNAL) << s.error_message();
    EXPECT_NE(s.error_message().find("forward pass failed: injected fault at servable.forward"), std::string::npos)
        << s.error_message();
    EXPECT_EQ(SegmentVersion(*server), 1) << "the next call is answered";
    EXPECT_EQ(server->Stop(SIGTERM), 0) << server->output();
  }
}

// A stream's first messages can all be read while the thread that took its
// config is still on its way to the scheduler (here it pauses 300 ms after
// configuring): the frames' and the half-close's wake-ups must not be lost.
// They were once (a wake queued before the sessions were attached was
// dropped); the idle check's safety net then stepped the stream a quarter
// of a second later, so the test reads the net's counter, not the outcome.
TEST_F(SegmenterFaultsTest, AStreamWhoseInputArrivesWhileItIsConfiguredIsStepped) {
  PlaceVersion(1, [](const fs::path&) {});
  auto server = Start(0, {"DTFCN_PAUSE_AT=stream.configured:0.3"});
  for (int i = 0; i < 3; ++i) {
    int64_t labels = 0;
    const grpc::Status s = StreamTake(*server, 400, &labels);
    EXPECT_TRUE(s.ok()) << s.error_message();
    EXPECT_EQ(labels, 400) << "stream " << i;
  }
  EXPECT_EQ(Metric(*server, "dtfcn_stream_idle_rescues_total"), 0)
      << "a stream waited for the idle check: a wake-up was lost";
  EXPECT_EQ(server->Stop(SIGTERM), 0) << server->output();
}

// An exception outside model code's own catches (std::bad_alloc building a
// response, resampling a stream's input) ends that call with INTERNAL and is
// counted; the server and the next call go on.
TEST_F(SegmenterFaultsTest, AnExceptionInTheServicesOwnCodeEndsThatCallOnly) {
  PlaceVersion(1, [](const fs::path&) {});
  {
    auto server = Start(0, {"DTFCN_THROW_AT=segment.respond"});
    const grpc::Status s = SegmentTake(*server);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INTERNAL) << s.error_message();
    EXPECT_NE(s.error_message().find("Segment failed: injected fault at segment.respond"), std::string::npos)
        << s.error_message();
    EXPECT_EQ(SegmentVersion(*server), 1) << "the next call is answered";
    EXPECT_EQ(Metric(*server, "dtfcn_internal_errors_total{where=\"Segment\"}"), 1);
    EXPECT_EQ(server->Stop(SIGTERM), 0) << server->output();
  }
  {
    auto server = Start(0, {"DTFCN_THROW_AT=stream.feed"});
    int64_t labels = 0;
    grpc::Status s = StreamTake(*server, 400, &labels);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INTERNAL) << s.error_message();
    EXPECT_NE(s.error_message().find("stream input failed: injected fault at stream.feed"), std::string::npos)
        << s.error_message();
    s = StreamTake(*server, 400, &labels);
    EXPECT_TRUE(s.ok()) << s.error_message();
    EXPECT_EQ(labels, 400) << "the next session streams to its end";
    EXPECT_EQ(Metric(*server, "dtfcn_internal_errors_total{where=\"stream input\"}"), 1);
    EXPECT_EQ(server->Stop(SIGTERM), 0) << server->output();
  }
}

// Queued Segment calls are bounded by the bytes their requests hold, not
// only by their count: with one inference thread held 2 s by the first call
// and --max_queued_mb 3, one 2 MiB take waits and the next is refused.
TEST_F(SegmenterFaultsTest, QueuedCallsAreBoundedInBytes) {
  PlaceVersion(1, [](const fs::path&) {});
  std::vector<std::string> argv = {"/usr/bin/env", "DTFCN_PAUSE_AT=segment.start:2", DTFCN_SERVER_BINARY,
                                   "--model_repository", (dir_ / "repo").string(), "--port", "0",
                                   "--metrics_port", "0", "--inference_threads", "1", "--max_queued_mb", "3"};
  testing::ServerProcess server(argv);
  ASSERT_TRUE(server.started()) << server.output();
  auto stub = v1::Segmenter::NewStub(grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials()));
  v1::SegmentRequest request;
  request.set_model("walker");
  request.mutable_motion()->set_bvh(*ReadFile(DTFCN_CMU_BVH("01_01.bvh")));  // 2.0 MiB
  std::vector<grpc::Status> statuses(3);
  std::vector<std::thread> calls;
  for (int i = 0; i < 3; ++i) {
    calls.emplace_back([&, i] {
      grpc::ClientContext ctx;
      ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
      v1::SegmentResponse response;
      statuses[i] = stub->Segment(&ctx, request, &response);
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(500));  // in order: running, waiting, refused
  }
  for (std::thread& t : calls) t.join();
  EXPECT_TRUE(statuses[0].ok()) << statuses[0].error_message();
  EXPECT_TRUE(statuses[1].ok()) << statuses[1].error_message();
  EXPECT_EQ(statuses[2].error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << statuses[2].error_message();
  EXPECT_NE(statuses[2].error_message().find("--max_queued_mb"), std::string::npos) << statuses[2].error_message();
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.output();
}

constexpr char kFailures[] = "dtfcn_model_loads_total{model=\"walker\",result=\"failure\"}";

TEST_F(SegmenterFaultsTest, BrokenVersionsAreRefusedCountedAndThePreviousKeepsServing) {
  PlaceVersion(1, [](const fs::path&) {});
  auto server = Start();
  ASSERT_EQ(SegmentVersion(*server), 1);
  EXPECT_EQ(Metric(*server, kFailures), 0);

  // One at a time: the policy (latest) only tries the newest version.
  auto wait_for_failures = [&](int n) {
    const Clock::time_point deadline = Clock::now() + std::chrono::seconds(60);
    while (Metric(*server, kFailures) < n && Clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    EXPECT_EQ(Metric(*server, kFailures), n);
  };
  // Version 2: weights that are not a weights file at all.
  PlaceVersion(2, [](const fs::path& p) { ASSERT_OK(WriteFileAtomically((p / kWeightsFile).string(), "garbage")); });
  wait_for_failures(1);
  EXPECT_EQ(SegmentVersion(*server), 1) << "the working version keeps serving";
  // Listed with why it was refused.
  auto reasons = [&] {
    auto stub = v1::Segmenter::NewStub(grpc::CreateChannel(server->address(), grpc::InsecureChannelCredentials()));
    grpc::ClientContext ctx;
    v1::ListModelsResponse models;
    EXPECT_TRUE(stub->ListModels(&ctx, v1::ListModelsRequest(), &models).ok());
    std::map<int64_t, std::string> r;
    for (const auto& m : models.models()) {
      for (const auto& v : m.versions()) r[v.version()] = v1::ModelVersionStatus::State_Name(v.state()) + ": " + v.reason();
    }
    return r;
  };
  const std::map<int64_t, std::string> after_2 = reasons();
  ASSERT_TRUE(after_2.contains(2));
  EXPECT_NE(after_2.at(2).find("ERROR"), std::string::npos) << after_2.at(2);
  EXPECT_NE(after_2.at(2).find("weights.pt"), std::string::npos) << "names the file: " << after_2.at(2);
  // Version 3: sound weights, but a card that says the network is wider than they are.
  PlaceVersion(3, [](const fs::path& p) {
    auto card = ReadFile((p / kModelCardFile).string());
    ASSERT_OK(card);
    const std::string narrow = "\"channels\": 8", wide = "\"channels\": 16";
    const size_t at = card->find(narrow);
    ASSERT_NE(at, std::string::npos) << *card;
    card->replace(at, narrow.size(), wide);
    ASSERT_OK(WriteFileAtomically((p / kModelCardFile).string(), *card));
  });
  wait_for_failures(2);
  EXPECT_EQ(SegmentVersion(*server), 1) << "the working version keeps serving";

  const std::map<int64_t, std::string> after_3 = reasons();
  EXPECT_NE(after_3.at(1).find("READY"), std::string::npos) << after_3.at(1);
  EXPECT_NE(after_3.at(3).find("ERROR"), std::string::npos) << after_3.at(3);
  EXPECT_NE(after_3.at(3).find("the model card implies"), std::string::npos) << "names the mismatch: " << after_3.at(3);

  // A good version after them is picked up as usual.
  PlaceVersion(4, [](const fs::path&) {});
  int64_t served = 1;
  for (int i = 0; i < 600 && served != 4; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    served = SegmentVersion(*server);
  }
  EXPECT_EQ(served, 4);
  EXPECT_EQ(Metric(*server, kFailures), 2) << "each broken version counted once, not once per scan";
  EXPECT_EQ(server->Stop(SIGTERM), 0);
}

// Segment lines ("  start end start_s end_s label confidence") of `dtfcn stream` output.
std::vector<std::string> SegmentLines(const std::string& output) {
  static const std::regex line(R"(^ +[0-9]+ +[0-9]+ +[0-9.]+ +[0-9.]+ +\S+ +[0-9.]+$)");
  std::vector<std::string> lines;
  std::istringstream in(output);
  for (std::string l; std::getline(in, l);) {
    if (std::regex_match(l, line)) lines.push_back(l);
  }
  return lines;
}

TEST_F(SegmenterFaultsTest, StreamResumesAcrossAServerRestartWithTheSameSegments) {
  // Untrained, but this one splits 01_01 into 9 segments (most give one).
  PlaceVersion(1, [](const fs::path&) {}, {.channels = 32, .num_labels = 3, .seed = 7});
  const int port = testing::FreePort();
  auto server = Start(port);
  const std::string address = "127.0.0.1:" + std::to_string(port);
  const std::string take = DTFCN_CMU_BVH("01_01.bvh");  // 2752 frames at 120 Hz

  // Reference: the same take streamed without a fault.
  const fs::path reference_log = dir_ / "reference.log";
  ASSERT_EQ(testing::WaitProcess(Cli({"stream", take, "--rate", "0", "--chunk_frames", "8", "--server", address},
                                     reference_log)), 0) << *ReadFile(reference_log.string());
  const std::vector<std::string> reference = SegmentLines(*ReadFile(reference_log.string()));
  ASSERT_GT(reference.size(), 3u) << *ReadFile(reference_log.string());

  // 2752 frames at 800 frames/s: 3.4 s. The server dies once 1000 frames of
  // this stream have final labels (mid-take, however slowly the CLI started)
  // and is back 1 s later.
  const std::string final_labels = "dtfcn_frames_segmented_total{model=\"walker\",version=\"1\"}";
  const double before = Metric(*server, final_labels);
  const fs::path log = dir_ / "stream.log";
  const pid_t cli = Cli({"stream", take, "--rate", "800", "--chunk_frames", "8", "--server", address}, log);
  for (int i = 0; i < 3000 && Metric(*server, final_labels) < before + 1000; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const double labelled = Metric(*server, final_labels) - before;
  ASSERT_GE(labelled, 1000) << "the stream never got going";
  ASSERT_LT(labelled, 2752) << "the stream ended before the kill";
  ASSERT_EQ(server->Stop(SIGKILL), 128 + SIGKILL);
  std::this_thread::sleep_for(std::chrono::seconds(1));
  server = Start(port);
  ASSERT_EQ(testing::WaitProcess(cli), 0) << *ReadFile(log.string());
  const std::string output = *ReadFile(log.string());
  EXPECT_NE(output.find("stream: connection lost"), std::string::npos) << output;
  // At the file's 120.0048 Hz no frame after the first lies on the 60 Hz
  // model's resampling grid, so the new stream starts again at frame 0 and
  // the CLI drops the labels it already has.
  std::smatch resumed;
  ASSERT_TRUE(std::regex_search(output, resumed, std::regex(R"(resuming at frame 0 \(([0-9]+) frames have final)")))
      << output;
  EXPECT_GE(std::stoi(resumed[1]), 1000) << "the resumed CLI knew the labels it had: " << output;
  EXPECT_NE(output.find("2752 frames sent at 800.0 frames/s, 2752 final labels"), std::string::npos) << output;
  EXPECT_EQ(SegmentLines(output), reference) << output;
  EXPECT_EQ(server->Stop(SIGTERM), 0);
}

TEST_F(SegmenterFaultsTest, IngestCarriesOnAcrossAServerRestartAndLosesNoFile) {
  PlaceVersion(1, [](const fs::path&) {});
  const int port = testing::FreePort();
  auto server = Start(port);
  const std::string address = "127.0.0.1:" + std::to_string(port);
  // 300 takes (links to the two CMU recordings).
  const fs::path takes = dir_ / "takes";
  fs::create_directories(takes);
  constexpr int kTakes = 300;
  for (int i = 0; i < kTakes; ++i) {
    fs::create_symlink(DTFCN_CMU_BVH(i % 2 ? "01_01.bvh" : "01_03.bvh"), takes / ("take_" + std::to_string(i) + ".bvh"));
  }
  const fs::path out = dir_ / "segments.jsonl", log = dir_ / "ingest.log";
  auto lines = [&] {
    std::ifstream in(out);
    return static_cast<int>(std::count(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>(), '\n'));
  };
  const pid_t cli = Cli({"ingest", takes.string(), "--out", out.string(), "--jobs", "2", "--server", address}, log);
  const auto give_up = Clock::now() + std::chrono::seconds(120);
  while (lines() < 30 && Clock::now() < give_up) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  ASSERT_GE(lines(), 30) << "the ingest wrote no 30 records in 120 s: " << ReadFile(log.string()).value_or("");
  ASSERT_EQ(server->Stop(SIGKILL), 128 + SIGKILL);
  const int before_restart = lines();
  ASSERT_LT(before_restart, kTakes) << "the ingest finished before the server was killed";
  std::this_thread::sleep_for(std::chrono::seconds(1));
  server = Start(port);
  ASSERT_EQ(testing::WaitProcess(cli), 0) << *ReadFile(log.string());

  // Every file exactly once, each a whole record.
  std::ifstream in(out);
  std::multiset<std::string> files;
  for (std::string line; std::getline(in, line);) {
    v1::TakeRecord record;
    ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(line, &record).ok()) << line;
    EXPECT_GT(record.segments_size(), 0) << line;
    files.insert(fs::path(record.file()).filename().string());
  }
  EXPECT_EQ(files.size(), static_cast<size_t>(kTakes));
  EXPECT_EQ(std::set<std::string>(files.begin(), files.end()).size(), static_cast<size_t>(kTakes)) << "no duplicates";
  const std::string output = *ReadFile(log.string());
  EXPECT_NE(output.find("300/300 files"), std::string::npos) << output;
  EXPECT_NE(output.find(", 0 failed"), std::string::npos) << output;
  EXPECT_EQ(server->Stop(SIGTERM), 0);
}

}  // namespace
}  // namespace dtfcn

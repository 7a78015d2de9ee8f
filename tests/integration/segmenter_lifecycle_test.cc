// dtfcn-server lifecycle, each test on its own real server process: health
// following the repository, session limits (performers of a capture
// included), admission by measured load, idle streams, the end of the drain
// grace period, TLS and mutual TLS, and memory across repeated reloads.
#include <signal.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include "absl/strings/str_cat.h"
#include "dtfcn/v1/segmenter.grpc.pb.h"
#include "grpc/health/v1/health.grpc.pb.h"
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

class SegmenterLifecycleTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::FreshTestDir("lifecycle");
    auto motion = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_01.bvh"));
    ASSERT_OK(motion);
    motion_ = *std::move(motion);
  }
  void TearDown() override { fs::remove_all(dir_); }

  int64_t Publish(int channels = 8, uint64_t seed = 1) {
    ModelBundle bundle = testing::TinyCmuModel({.channels = channels, .seed = seed});
    auto v = PublishPackage((dir_ / "repo" / "walker").string(), bundle);
    EXPECT_OK(v);
    return v.ok() ? *v : -1;
  }
  std::unique_ptr<testing::ServerProcess> Start(std::vector<std::string> extra, bool expect_start = true) {
    std::vector<std::string> argv = {DTFCN_SERVER_BINARY, "--model_repository", (dir_ / "repo").string(), "--port", "0",
                                     "--metrics_port", "0", "--deadlock_detection"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    auto server = std::make_unique<testing::ServerProcess>(argv);
    EXPECT_EQ(server->started(), expect_start) << server->output();
    return server;
  }
  v1::StreamSegmentRequest Config() const {
    v1::StreamSegmentRequest config;
    config.mutable_config()->set_model("walker");
    for (const std::string& j : motion_.joint_names) config.mutable_config()->add_joint_names(j);
    config.mutable_config()->set_frame_rate(motion_.frame_rate);
    return config;
  }
  v1::StreamSegmentRequest Frames(int64_t first, int64_t n) const {
    v1::StreamSegmentRequest chunk;
    chunk.mutable_frames()->set_first_frame(first);
    const int64_t per_frame = 31 * 3;
    chunk.mutable_frames()->mutable_positions()->Assign(motion_.positions.begin() + first * per_frame,
                                                        motion_.positions.begin() + (first + n) * per_frame);
    return chunk;
  }
  // A unary Segment of the first `frames` frames; returns the answering version or -1.
  static int64_t SegmentVersion(v1::Segmenter::Stub* stub, const Motion& m, int64_t frames) {
    v1::SegmentRequest request;
    request.set_model("walker");
    request.mutable_motion()->mutable_positions()->Assign(m.positions.begin(), m.positions.begin() + frames * 93);
    for (const std::string& j : m.joint_names) request.mutable_motion()->add_joint_names(j);
    request.mutable_motion()->set_frame_rate(m.frame_rate);
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    v1::SegmentResponse response;
    return stub->Segment(&ctx, request, &response).ok() ? response.version() : -1;
  }
  static std::unique_ptr<v1::Segmenter::Stub> InsecureStub(const testing::ServerProcess& server) {
    return v1::Segmenter::NewStub(grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials()));
  }

  fs::path dir_;
  Motion motion_;
};

// Readiness by default; "" is liveness (proto/README.md).
grpc::health::v1::HealthCheckResponse::ServingStatus Health(const testing::ServerProcess& server,
                                                            const std::string& service = "dtfcn.v1.Segmenter") {
  auto stub = grpc::health::v1::Health::NewStub(grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  return stub->Check(&ctx, request, &response).ok() ? response.status()
                                                    : grpc::health::v1::HealthCheckResponse::UNKNOWN;
}

TEST_F(SegmenterLifecycleTest, AnEmptyRepositoryIsAliveButNotReady) {
  fs::create_directories(dir_ / "repo");
  auto server = Start({"--repository_poll_seconds", "0.1"});
  ASSERT_TRUE(server->started());
  // Kubernetes' liveness and startup probes ask "": a pod waiting for its
  // first model is alive, so it is not restarted; readiness keeps calls away.
  EXPECT_EQ(Health(*server, ""), grpc::health::v1::HealthCheckResponse::SERVING);
  EXPECT_EQ(Health(*server), grpc::health::v1::HealthCheckResponse::NOT_SERVING);
  EXPECT_EQ(server->Stop(SIGTERM), 0) << server->output();
}

TEST_F(SegmenterLifecycleTest, HealthFollowsTheRepository) {
  // A model whose only version is broken: known, but nothing ready.
  fs::create_directories(dir_ / "repo" / "walker" / "1");
  ASSERT_OK(WriteFileAtomically((dir_ / "repo" / "walker" / "1" / "model_card.json").string(), "{ not json"));
  auto server = Start({"--repository_poll_seconds", "0.1"});
  ASSERT_TRUE(server->started());
  EXPECT_EQ(Health(*server), grpc::health::v1::HealthCheckResponse::NOT_SERVING);
  auto stub = InsecureStub(*server);
  v1::SegmentRequest request;
  request.set_model("walker");
  request.mutable_motion()->mutable_positions()->Assign(motion_.positions.begin(), motion_.positions.begin() + 93 * 50);
  for (const std::string& j : motion_.joint_names) request.mutable_motion()->add_joint_names(j);
  request.mutable_motion()->set_frame_rate(motion_.frame_rate);
  grpc::ClientContext ctx;
  v1::SegmentResponse response;
  const grpc::Status status = stub->Segment(&ctx, request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << status.error_message();

  const int64_t version = Publish();
  EXPECT_EQ(version, 2);
  grpc::health::v1::HealthCheckResponse::ServingStatus health = grpc::health::v1::HealthCheckResponse::UNKNOWN;
  for (int i = 0; i < 100 && health != grpc::health::v1::HealthCheckResponse::SERVING; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    health = Health(*server);
  }
  EXPECT_EQ(health, grpc::health::v1::HealthCheckResponse::SERVING);
  EXPECT_EQ(SegmentVersion(stub.get(), motion_, 50), 2);
  EXPECT_NE(server->output().find("failed to load walker/1"), std::string::npos) << server->output();
  stub.reset();  // closes the connection: shutdown need not wait for an idle client
  EXPECT_EQ(server->Stop(SIGTERM), 0);
}

TEST_F(SegmenterLifecycleTest, SessionsOverTheLimitAreResourceExhausted) {
  Publish();
  auto server = Start({"--max_streams", "2"});
  ASSERT_TRUE(server->started());
  auto stub = InsecureStub(*server);
  grpc::ClientContext a_ctx, b_ctx, c_ctx, d_ctx;
  for (grpc::ClientContext* ctx : {&a_ctx, &b_ctx, &c_ctx, &d_ctx}) {
    ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));  // a hang fails, not times out
  }
  auto a = stub->StreamSegment(&a_ctx);
  auto b = stub->StreamSegment(&b_ctx);
  v1::StreamSegmentResponse r;
  for (auto* s : {a.get(), b.get()}) {
    ASSERT_TRUE(s->Write(Config()));
    ASSERT_TRUE(s->Read(&r) && r.has_ready());
  }
  auto c = stub->StreamSegment(&c_ctx);
  c->Write(Config());
  while (c->Read(&r)) {
  }
  const grpc::Status refused = c->Finish();
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << refused.error_message();
  EXPECT_NE(refused.error_message().find("2 live sessions"), std::string::npos) << refused.error_message();
  // Ending a session frees its slot.
  a->WritesDone();
  while (a->Read(&r)) {
  }
  EXPECT_TRUE(a->Finish().ok());
  auto d = stub->StreamSegment(&d_ctx);
  ASSERT_TRUE(d->Write(Config()));
  EXPECT_TRUE(d->Read(&r) && r.has_ready());
  for (auto* s : {b.get(), d.get()}) {
    s->WritesDone();
    while (s->Read(&r)) {
    }
    EXPECT_TRUE(s->Finish().ok());
  }
}

// A performer of a capture is a session: three do not fit in two slots.
TEST_F(SegmenterLifecycleTest, EveryPerformerOfACaptureTakesASlot) {
  Publish();
  auto server = Start({"--max_streams", "2"});
  ASSERT_TRUE(server->started());
  auto stub = InsecureStub(*server);
  auto capture = [&](int performers) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    auto stream = stub->StreamSegment(&ctx);
    v1::StreamSegmentRequest config;
    config.mutable_config()->set_model("walker");
    config.mutable_config()->set_frame_rate(motion_.frame_rate);
    for (int p = 0; p < performers; ++p) {
      v1::StreamPerformer* performer = config.mutable_config()->add_performers();
      performer->set_name(absl::StrCat("actor", p));
      for (const std::string& j : motion_.joint_names) performer->add_joint_names(j);
    }
    stream->Write(config);
    stream->WritesDone();
    v1::StreamSegmentResponse r;
    while (stream->Read(&r)) {
    }
    return stream->Finish();
  };
  EXPECT_TRUE(capture(2).ok());
  const grpc::Status refused = capture(3);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << refused.error_message();
  EXPECT_NE(refused.error_message().find("2 live sessions"), std::string::npos) << refused.error_message();
  EXPECT_TRUE(capture(2).ok()) << "a refused capture gives its slots back";
}

// Admission by measured load: with a bound no session fits under, the
// first stream (nothing measured yet) is admitted and keeps going; once
// its steps have been measured, a new one is refused with the load and a
// retry hint, and the refusal is counted.
TEST_F(SegmenterLifecycleTest, NewSessionsPastTheMeasuredLoadAreRefusedAndAdmittedOnesGoOn) {
  Publish();
  auto server = Start({"--stream_max_load", "0.000001"});
  ASSERT_TRUE(server->started());
  auto stub = InsecureStub(*server);
  grpc::ClientContext a_ctx, b_ctx;
  for (grpc::ClientContext* ctx : {&a_ctx, &b_ctx}) {
    ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  }
  auto a = stub->StreamSegment(&a_ctx);
  v1::StreamSegmentResponse r;
  ASSERT_TRUE(a->Write(Config()));
  ASSERT_TRUE(a->Read(&r) && r.has_ready());
  std::atomic<int64_t> final_labels{0};
  std::thread reader([&] {
    v1::StreamSegmentResponse response;
    while (a->Read(&response)) {
      if (response.has_labels() && response.labels().final()) final_labels += response.labels().labels_size();
    }
  });
  // 1.2 s of frames at 120 Hz, a few per message: two load windows close with a's steps in them.
  int64_t sent = 0;
  for (; sent < 144; sent += 4) {
    ASSERT_TRUE(a->Write(Frames(sent, 4)));
    std::this_thread::sleep_for(std::chrono::milliseconds(33));
  }
  auto b = stub->StreamSegment(&b_ctx);
  b->Write(Config());
  while (b->Read(&r)) {
  }
  const grpc::Status refused = b->Finish();
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << refused.error_message();
  EXPECT_NE(refused.error_message().find("live streams are at capacity: 1 more session(s) beside 1 would load"),
            std::string::npos) << refused.error_message();
  EXPECT_NE(refused.error_message().find("retry in 2s"), std::string::npos) << refused.error_message();
  const auto& trailers = b_ctx.GetServerTrailingMetadata();
  auto hint = trailers.find("dtfcn-retry-after-ms");
  ASSERT_NE(hint, trailers.end());
  EXPECT_EQ(std::string(hint->second.data(), hint->second.size()), "2000");
  // The admitted stream is untouched: every frame gets its final label.
  for (; sent < 300; sent += 4) ASSERT_TRUE(a->Write(Frames(sent, 4)));
  a->WritesDone();
  reader.join();
  EXPECT_TRUE(a->Finish().ok());
  EXPECT_EQ(final_labels.load(), sent);
  const std::string page = testing::HttpGet(server->metrics_port(), "/metrics");
  EXPECT_EQ(testing::MetricValue(page, "dtfcn_stream_admissions_total{result=\"refused\"}"), 1) << page;
  EXPECT_EQ(testing::MetricValue(page, "dtfcn_stream_admissions_total{result=\"admitted\"}"), 1) << page;
  EXPECT_GT(testing::MetricValue(page, "dtfcn_stream_step_seconds_count"), 0) << page;
}

TEST_F(SegmenterLifecycleTest, SessionsPerClientHostAreLimited) {
  Publish();
  // (Other hosts keeping their own slots is tested on SessionSlots: every
  // loopback connection here comes from 127.0.0.1.)
  auto server = Start({"--max_streams", "10", "--max_streams_per_peer", "2"});
  ASSERT_TRUE(server->started());
  auto stub = InsecureStub(*server);
  std::vector<std::unique_ptr<grpc::ClientContext>> contexts;
  using Stream = grpc::ClientReaderWriter<v1::StreamSegmentRequest, v1::StreamSegmentResponse>;
  // Opens a stream; true once its StreamReady came.
  auto open = [&](std::unique_ptr<Stream>* s) {
    contexts.push_back(std::make_unique<grpc::ClientContext>());
    contexts.back()->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    *s = stub->StreamSegment(contexts.back().get());
    v1::StreamSegmentResponse r;
    (*s)->Write(Config());
    return (*s)->Read(&r) && r.has_ready();
  };
  auto finish = [](Stream* s) {
    s->WritesDone();
    v1::StreamSegmentResponse r;
    while (s->Read(&r)) {
    }
    return s->Finish();
  };
  std::unique_ptr<Stream> a, b, c, d;
  ASSERT_TRUE(open(&a));
  ASSERT_TRUE(open(&b));
  ASSERT_FALSE(open(&c));
  const grpc::Status refused = c->Finish();
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << refused.error_message();
  EXPECT_NE(refused.error_message().find("127.0.0.1 already has 2 live sessions"), std::string::npos)
      << refused.error_message();
  auto expect_ok = [](const grpc::Status& s) { EXPECT_TRUE(s.ok()) << s.error_message(); };
  expect_ok(finish(a.get()));
  EXPECT_TRUE(open(&d)) << "an ended session frees its host's slot";
  expect_ok(finish(b.get()));
  expect_ok(finish(d.get()));
}

TEST_F(SegmenterLifecycleTest, IdleStreamsEndWithDeadlineExceeded) {
  Publish();
  auto server = Start({"--stream_idle_seconds", "1"});
  ASSERT_TRUE(server->started());
  auto stub = InsecureStub(*server);
  for (bool send_config : {true, false}) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    auto stream = stub->StreamSegment(&ctx);
    const auto start = Clock::now();
    if (send_config) {
      ASSERT_TRUE(stream->Write(Config()));
      ASSERT_TRUE(stream->Write(Frames(0, 10)));
    }
    v1::StreamSegmentResponse r;
    int ready = 0;
    while (stream->Read(&r)) ready += r.has_ready();
    const grpc::Status status = stream->Finish();
    EXPECT_EQ(status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << status.error_message();
    EXPECT_NE(status.error_message().find("--stream_idle_seconds"), std::string::npos) << status.error_message();
    EXPECT_EQ(ready, send_config ? 1 : 0);
    EXPECT_GE(Clock::now() - start, std::chrono::milliseconds(900)) << "not before the idle timeout";
  }
  stub.reset();  // closes the connection: shutdown need not wait for an idle client
  EXPECT_EQ(server->Stop(SIGTERM), 0);
}

TEST_F(SegmenterLifecycleTest, DrainLetsStreamsFinishThenEndsTheRestWithUnavailable) {
  Publish();
  auto server = Start({"--drain_seconds", "4"});
  ASSERT_TRUE(server->started());
  auto stub = InsecureStub(*server);
  // Two live sessions: one finishes its take during the grace period, one stays open.
  grpc::ClientContext finishing_ctx, open_ctx;
  auto finishing = stub->StreamSegment(&finishing_ctx);
  auto open = stub->StreamSegment(&open_ctx);
  ASSERT_TRUE(finishing->Write(Config()));
  ASSERT_TRUE(open->Write(Config()));
  ASSERT_TRUE(finishing->Write(Frames(0, 300)));
  ASSERT_TRUE(open->Write(Frames(0, 300)));
  v1::StreamSegmentResponse r;
  ASSERT_TRUE(finishing->Read(&r) && r.has_ready());
  ASSERT_TRUE(open->Read(&r) && r.has_ready());

  ASSERT_EQ(::kill(server->pid(), SIGTERM), 0);
  // The server sees the signal within its 200 ms health loop (later on a
  // loaded machine), says so, and refuses new calls right after.
  ASSERT_TRUE(server->WaitForOutput("draining for up to")) << server->output();
  // Not ready from the first moment of the drain: a readiness probe gets
  // NOT_SERVING, or, once Shutdown() refuses new connections, no answer;
  // either takes the pod out of rotation. A new call is refused.
  EXPECT_NE(Health(*server), grpc::health::v1::HealthCheckResponse::SERVING);
  EXPECT_EQ(SegmentVersion(stub.get(), motion_, 100), -1);

  ASSERT_TRUE(finishing->Write(Frames(300, 200)));
  finishing->WritesDone();
  int64_t final_frames = 0;
  while (finishing->Read(&r)) {
    if (r.has_labels() && r.labels().final()) final_frames += r.labels().labels_size();
  }
  grpc::Status status = finishing->Finish();
  EXPECT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(final_frames, 500) << "every frame sent before the grace period ended gets its final label";

  const auto start = Clock::now();
  while (open->Read(&r)) {
  }
  status = open->Finish();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE) << status.error_message();
  EXPECT_NE(status.error_message().find("shutting down"), std::string::npos) << status.error_message();
  EXPECT_LT(Clock::now() - start, std::chrono::seconds(10));
  stub.reset();  // closes the connection: shutdown need not wait for an idle client
  EXPECT_EQ(server->Stop(SIGTERM), 0) << server->output();
  EXPECT_NE(server->output().find("ending 1 open stream(s) with UNAVAILABLE"), std::string::npos) << server->output();
}

grpc::Status ListModels(const std::shared_ptr<grpc::Channel>& channel) {
  auto stub = v1::Segmenter::NewStub(channel);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
  v1::ListModelsResponse response;
  return stub->ListModels(&ctx, v1::ListModelsRequest(), &response);
}

TEST_F(SegmenterLifecycleTest, TlsAndMutualTls) {
  Publish();
  ASSERT_TRUE(testing::MakeTestCertificates(dir_.string())) << "openssl failed";
  auto file = [&](const char* name) { return *ReadFile((dir_ / name).string()); };
  grpc::SslCredentialsOptions trusting;
  trusting.pem_root_certs = file("ca.pem");
  grpc::SslCredentialsOptions with_cert = trusting;
  with_cert.pem_private_key = file("client.key");
  with_cert.pem_cert_chain = file("client.pem");
  {
    auto server = Start({"--tls_cert", (dir_ / "server.pem").string(), "--tls_key", (dir_ / "server.key").string()});
    ASSERT_TRUE(server->started());
    const grpc::Status tls = ListModels(grpc::CreateChannel(server->address(), grpc::SslCredentials(trusting)));
    EXPECT_TRUE(tls.ok()) << tls.error_message();
    EXPECT_FALSE(ListModels(grpc::CreateChannel(server->address(), grpc::InsecureChannelCredentials())).ok())
        << "plaintext is refused";
    EXPECT_EQ(server->Stop(SIGTERM), 0);
  }
  {
    auto server = Start({"--tls_cert", (dir_ / "server.pem").string(), "--tls_key", (dir_ / "server.key").string(),
                         "--tls_client_ca", (dir_ / "ca.pem").string()});
    ASSERT_TRUE(server->started());
    const grpc::Status mtls = ListModels(grpc::CreateChannel(server->address(), grpc::SslCredentials(with_cert)));
    EXPECT_TRUE(mtls.ok()) << mtls.error_message();
    EXPECT_FALSE(ListModels(grpc::CreateChannel(server->address(), grpc::SslCredentials(trusting))).ok())
        << "a client without a certificate is refused";
    EXPECT_EQ(server->Stop(SIGTERM), 0);
  }
  auto bad = Start({"--tls_cert", (dir_ / "server.pem").string()}, /*expect_start=*/false);
  EXPECT_FALSE(bad->started());
  EXPECT_NE(bad->output().find("--tls_cert and --tls_key go together"), std::string::npos) << bad->output();
}

TEST_F(SegmenterLifecycleTest, MemoryDoesNotGrowAcrossReloads) {
  // Wide enough (1.9 M parameters, 7.5 MB of weights) that leaked versions
  // stand far above the resident size's swing between reloads, which is
  // about +-15 MB under the sanitizers' allocator (quarantine) and 3 MB
  // over 120 reloads without them.
  constexpr int kChannels = 384;
  constexpr int kMeasuredReloads = 30;
  Publish(kChannels, 1);
  auto server = Start({"--repository_poll_seconds", "0.05"});
  ASSERT_TRUE(server->started());
  auto stub = InsecureStub(*server);
  auto reload = [&](uint64_t seed) {
    const int64_t version = Publish(kChannels, seed);
    for (int i = 0; i < 400; ++i) {
      if (SegmentVersion(stub.get(), motion_, 600) == version) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(25));
    }
    return false;
  };
  for (uint64_t i = 0; i < 10; ++i) ASSERT_TRUE(reload(100 + i)) << server->output();
  const int64_t warm = server->ResidentBytes();
  for (uint64_t i = 0; i < kMeasuredReloads; ++i) ASSERT_TRUE(reload(200 + i)) << server->output();
  const int64_t after = server->ResidentBytes();
  ASSERT_GT(warm, 0);
  const int64_t version_bytes =
      testing::TinyCmuModel({.channels = kChannels}).card.architecture().parameter_count() * int64_t{sizeof(float)};
  std::cout << "resident after 10 reloads: " << warm / 1e6 << " MB, after " << 10 + kMeasuredReloads << ": "
            << after / 1e6 << " MB; one version's weights: " << version_bytes / 1e6 << " MB\n";
  // Fails if even a third of the measured reloads kept their weights alive.
  EXPECT_LT(after - warm, kMeasuredReloads / 3 * version_bytes)
      << kMeasuredReloads << " leaked versions would be " << kMeasuredReloads * version_bytes / 1e6 << " MB";
  const std::string metrics = testing::HttpGet(server->metrics_port(), "/metrics");
  EXPECT_NE(metrics.find("dtfcn_loaded_versions{model=\"walker\"} 1"), std::string::npos) << metrics;
  stub.reset();  // closes the connection: shutdown need not wait for an idle client
  EXPECT_EQ(server->Stop(SIGTERM), 0);
}

}  // namespace
}  // namespace dtfcn

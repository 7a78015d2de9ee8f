// dtfcn-server end to end: the real binary on a loopback port, real gRPC.
#include <signal.h>

#include <filesystem>
#include <set>
#include <thread>

#include "dtfcn/v1/segmenter.grpc.pb.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "model/encode/body.h"
#include "model/io/c3d.h"
#include "model/io/kinematics.h"
#include "model/io/labels.h"
#include "model/io/motion_file.h"
#include "model/io/motion_proto.h"
#include "model/package/package.h"
#include "model/util/file_util.h"
#include "tests/integration/server_process.h"
#include "tests/unit/events_csv.h"
#include "tests/unit/status_testing.h"
#include "tests/unit/test_models.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

int64_t PublishModel(const fs::path& model_dir, uint64_t seed) {
  ModelBundle b = testing::TinyCmuModel({.seed = seed});
  auto v = PublishPackage(model_dir.string(), b);
  EXPECT_OK(v);
  return *v;
}

class SegmenterServerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    repo_ = new fs::path(fs::path(::testing::TempDir()) / "segmenter_server_test_repo");
    fs::remove_all(*repo_);
    PublishModel(*repo_ / "walker", 1);
    // Of the canonical body: one that takes lower-body marker sets, one trained on whole bodies only.
    ModelBundle anybody = testing::TinyCmuModel({.body = kCanonicalBody, .upper_body_optional = true});
    EXPECT_OK(PublishPackage((*repo_ / "anybody").string(), anybody));
    ModelBundle whole = testing::TinyCmuModel({.body = kCanonicalBody});
    EXPECT_OK(PublishPackage((*repo_ / "wholebody").string(), whole));
    // A version with a novelty model whose threshold half of 01_01's frames exceed.
    ModelBundle novel = testing::TinyCmuModel({.seed = 3});
    testing::AddNoveltyModel(&novel, 0.5);
    EXPECT_OK(PublishPackage((*repo_ / "novel").string(), novel));
    server_ = new testing::ServerProcess({DTFCN_SERVER_BINARY, "--model_repository", repo_->string(), "--port", "0",
                                          "--metrics_port", "0", "--repository_poll_seconds", "0.2",
                                          "--max_frames", "4000", "--deadlock_detection",
                                          // Admission by load has its own tests (segmenter_lifecycle_test);
                                          // here a loaded test machine must not refuse streams.
                                          "--stream_max_load", "0"});
  }
  static void TearDownTestSuite() {
    delete server_;
    fs::remove_all(*repo_);
    delete repo_;
  }
  void SetUp() override {
    ASSERT_TRUE(server_->started()) << server_->output();
    channel_ = grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials());
    stub_ = v1::Segmenter::NewStub(channel_);
    auto health = grpc::health::v1::Health::NewStub(channel_);
    for (int i = 0; i < 100; ++i) {
      grpc::ClientContext ctx;
      grpc::health::v1::HealthCheckRequest req;
      req.set_service("dtfcn.v1.Segmenter");
      grpc::health::v1::HealthCheckResponse resp;
      if (health->Check(&ctx, req, &resp).ok() && resp.status() == grpc::health::v1::HealthCheckResponse::SERVING) {
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    FAIL() << "server never became SERVING: " << server_->output();
  }
  grpc::Status Segment(const v1::SegmentRequest& request, v1::SegmentResponse* response) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    return stub_->Segment(&ctx, request, response);
  }
  static v1::SegmentRequest BvhRequest(const std::string& file) {
    v1::SegmentRequest r;
    r.set_model("walker");
    r.mutable_motion()->set_bvh(*ReadFile(DTFCN_CMU_BVH(file)));
    r.mutable_motion()->set_name(file);
    return r;
  }

  static fs::path* repo_;
  static testing::ServerProcess* server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Segmenter::Stub> stub_;
};

fs::path* SegmenterServerTest::repo_ = nullptr;
testing::ServerProcess* SegmenterServerTest::server_ = nullptr;

TEST_F(SegmenterServerTest, SegmentsARealCmuRecording) {
  v1::SegmentRequest request = BvhRequest("01_01.bvh");
  request.set_include_probabilities(true);
  v1::SegmentResponse response;
  grpc::Status status = Segment(request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(response.model(), "walker");
  EXPECT_GE(response.version(), 1);
  EXPECT_EQ(response.num_frames(), 2752);
  EXPECT_EQ(response.frame_labels_size(), 2752);  // at the file's 120 Hz
  EXPECT_EQ(response.model_frames(), 1376);       // the model runs at 60 Hz
  ASSERT_GT(response.segments_size(), 0);
  EXPECT_EQ(response.segments(0).start_frame(), 0);
  EXPECT_EQ(response.segments(response.segments_size() - 1).end_frame(), 2752);
  for (int i = 1; i < response.segments_size(); ++i) {
    EXPECT_EQ(response.segments(i).start_frame(), response.segments(i - 1).end_frame());
  }
  EXPECT_EQ(response.probabilities().num_labels(), 3);
  EXPECT_EQ(response.probabilities().values_size(), 2752 * 3);
}

TEST_F(SegmenterServerTest, PackedPositionsGiveTheSameLabelsAsBvhBytes) {
  auto motion = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_01.bvh"));
  ASSERT_OK(motion);
  v1::SegmentRequest request;
  request.set_model("walker");
  request.mutable_motion()->mutable_positions()->Assign(motion->positions.begin(), motion->positions.end());
  for (const std::string& j : motion->joint_names) request.mutable_motion()->add_joint_names(j);
  request.mutable_motion()->set_frame_rate(motion->frame_rate);
  v1::SegmentResponse packed, bvh;
  ASSERT_TRUE(Segment(request, &packed).ok());
  ASSERT_TRUE(Segment(BvhRequest("01_01.bvh"), &bvh).ok());
  EXPECT_EQ(std::vector<std::string>(packed.frame_labels().begin(), packed.frame_labels().end()),
            std::vector<std::string>(bvh.frame_labels().begin(), bvh.frame_labels().end()));
}

TEST_F(SegmenterServerTest, BadInputGetsTheRightCodeAndAClearMessage) {
  v1::SegmentResponse response;
  v1::SegmentRequest unknown = BvhRequest("01_01.bvh");
  unknown.set_model("runner");
  EXPECT_EQ(Segment(unknown, &response).error_code(), grpc::StatusCode::NOT_FOUND);
  v1::SegmentRequest version = BvhRequest("01_01.bvh");
  version.set_version(99);
  EXPECT_EQ(Segment(version, &response).error_code(), grpc::StatusCode::NOT_FOUND);

  v1::SegmentRequest boxing = BvhRequest("Boxing_Toes.bvh");  // another skeleton
  grpc::Status s = Segment(boxing, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("LHipJoint"), std::string::npos) << s.error_message();

  v1::SegmentRequest too_long = BvhRequest("01_03.bvh");  // 4511 frames, limit 4000
  s = Segment(too_long, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(s.error_message().find("4000"), std::string::npos) << s.error_message();

  v1::SegmentRequest broken;
  broken.set_model("walker");
  broken.mutable_motion()->set_bvh("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n}\n");
  broken.mutable_motion()->set_name("take.bvh");
  s = Segment(broken, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("take.bvh:5:1"), std::string::npos) << s.error_message();

  auto motion = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_01.bvh"));
  v1::SegmentRequest nan;
  nan.set_model("walker");
  for (const std::string& j : motion->joint_names) nan.mutable_motion()->add_joint_names(j);
  nan.mutable_motion()->set_frame_rate(120);
  nan.mutable_motion()->mutable_positions()->Assign(motion->positions.begin(), motion->positions.begin() + 93 * 10);
  nan.mutable_motion()->set_positions(17, std::numeric_limits<float>::quiet_NaN());
  s = Segment(nan, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("non-finite"), std::string::npos) << s.error_message();
  v1::SegmentRequest ragged = nan;
  ragged.mutable_motion()->mutable_positions()->RemoveLast();
  EXPECT_EQ(Segment(ragged, &response).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  v1::SegmentRequest both = BvhRequest("01_01.bvh");
  both.mutable_motion()->set_frame_rate(120);
  EXPECT_EQ(Segment(both, &response).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

TEST_F(SegmenterServerTest, ListAndGetModel) {
  grpc::ClientContext ctx;
  v1::ListModelsResponse list;
  ASSERT_TRUE(stub_->ListModels(&ctx, v1::ListModelsRequest(), &list).ok());
  ASSERT_EQ(list.models_size(), 4);  // sorted by name
  EXPECT_EQ(list.models(0).name(), "anybody");
  EXPECT_EQ(list.models(1).name(), "novel");
  EXPECT_EQ(list.models(2).name(), "walker");
  EXPECT_EQ(list.models(2).versions(0).state(), v1::ModelVersionStatus::READY);
  grpc::ClientContext ctx2;
  v1::GetModelRequest req;
  req.set_model("walker");
  v1::GetModelResponse card;
  ASSERT_TRUE(stub_->GetModel(&ctx2, req, &card).ok());
  EXPECT_EQ(card.card().label_names_size(), 3);
  EXPECT_EQ(card.card().architecture().lookahead_frames(), 121);
}

TEST_F(SegmenterServerTest, ReloadUnderLoadFailsNoCallAndSwitchesVersion) {
  v1::SegmentResponse first;
  ASSERT_TRUE(Segment(BvhRequest("01_01.bvh"), &first).ok());
  const int64_t before = first.version();
  std::atomic<bool> stop{false};
  std::atomic<int> failures{0}, calls{0};
  std::atomic<int64_t> last_version{before};
  std::thread client([&] {
    while (!stop) {
      v1::SegmentResponse r;
      grpc::Status s = Segment(BvhRequest("01_01.bvh"), &r);
      ++calls;
      if (!s.ok()) ++failures;
      else last_version = r.version();
    }
  });
  const int64_t published = PublishModel(*repo_ / "walker", 42);
  for (int i = 0; i < 100 && last_version != published; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  stop = true;
  client.join();
  EXPECT_EQ(failures, 0) << "of " << calls << " calls";
  EXPECT_EQ(last_version, published);
}

TEST_F(SegmenterServerTest, MetricsAreScrapedOverHttp) {
  v1::SegmentResponse r;
  ASSERT_TRUE(Segment(BvhRequest("01_01.bvh"), &r).ok());
  const std::string page = testing::HttpGet(server_->metrics_port(), "/metrics");
  EXPECT_NE(page.find("200 OK"), std::string::npos);
  EXPECT_NE(page.find("dtfcn_requests_total{code=\"OK\",method=\"Segment\",model=\"walker\""), std::string::npos) << page;
  EXPECT_NE(page.find("dtfcn_request_duration_seconds_bucket{method=\"Segment\""), std::string::npos);
  // Other tests segment with walker too (and publish versions of it).
  EXPECT_GE(testing::MetricValue(page, "dtfcn_frames_segmented_total{model=\"walker\",version=\"" +
                                           std::to_string(r.version()) + "\"}"),
            r.num_frames())
      << page;
  EXPECT_EQ(page.find("dtfcn_unknown_frames_total{model=\"walker\""), std::string::npos)
      << "a version without a novelty model flags nothing";
  EXPECT_NE(page.find("dtfcn_model_loads_total{model=\"walker\",result=\"success\"}"), std::string::npos);
  // The version is the project's (CMakeLists.txt), with the checkout's `git describe` after it.
  EXPECT_NE(page.find("dtfcn_build_info{service=\"dtfcn-server\",version=\"" DTFCN_PROJECT_VERSION), std::string::npos)
      << page;
  // The heap as malloc counts it: a loaded model alone is megabytes, and
  // malloc holds at least what it has handed out. (AddressSanitizer's
  // and ThreadSanitizer's allocators replace glibc's, whose counts are then 0.)
  const double in_use = testing::MetricValue(page, "dtfcn_heap_in_use_bytes");
#if !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
  EXPECT_GT(in_use, 1e6) << page;
#endif
  EXPECT_GE(in_use, 0) << page;
  EXPECT_GE(testing::MetricValue(page, "dtfcn_heap_held_bytes"), in_use) << page;
}

// Series on a /metrics page (lines that are not comments).
int CountSeries(const std::string& page) {
  int n = 0;
  for (size_t at = page.find("\ndtfcn_"); at != std::string::npos; at = page.find("\ndtfcn_", at + 1)) ++n;
  return n;
}

TEST_F(SegmenterServerTest, NamesClientsMakeUpAddNoMetricSeries) {
  auto unknown = [&](int i) {
    grpc::ClientContext ctx;
    v1::GetModelRequest get;
    get.set_model("runner-" + std::to_string(i));
    get.set_version(1000 + i);
    v1::GetModelResponse card;
    EXPECT_EQ(stub_->GetModel(&ctx, get, &card).error_code(), grpc::StatusCode::NOT_FOUND);
    v1::SegmentRequest segment = BvhRequest("01_01.bvh");
    segment.set_model("runner-" + std::to_string(i));
    v1::SegmentResponse response;
    if (i % 10 == 0) {
      EXPECT_EQ(Segment(segment, &response).error_code(), grpc::StatusCode::NOT_FOUND);
    }
  };
  for (int i = 0; i < 10; ++i) unknown(i);  // the series for unknown names exist from here on
  const std::string before = testing::HttpGet(server_->metrics_port(), "/metrics");
  for (int i = 10; i < 1010; ++i) unknown(i);
  const std::string after = testing::HttpGet(server_->metrics_port(), "/metrics");
  EXPECT_EQ(CountSeries(after), CountSeries(before)) << after;
  EXPECT_EQ(after.find("runner-"), std::string::npos) << "no label names a model that does not exist";
  EXPECT_NE(after.find("dtfcn_requests_total{code=\"NOT_FOUND\",method=\"GetModel\",model=\"\",version=\"\"} 1010"),
            std::string::npos) << after;
}

struct StreamResult {
  grpc::Status status;
  std::vector<std::string> labels;  // final, by frame
  std::vector<v1::SegmentEvent> events;
  int64_t lookahead = 0;
  int provisional_updates = 0;
  std::string skeleton_map;  // StreamReady's
  int absent_points = 0;     // StreamReady's
  std::vector<std::string> label_names;  // StreamReady's
  std::vector<bool> unknown;  // final, by frame (empty if the session flags nothing)
  std::vector<float> novelty;
};

struct StreamOptions {
  bool out_of_order = false;
  bool skip_config = false;
  bool provisional = false;  // also paces the chunks, as a live capture would
  std::string model = "walker";
  bool disable_unknown = false;
};

// Streams `motion` in chunks of random size while another thread reads.
StreamResult StreamTake(v1::Segmenter::Stub* stub, const Motion& motion, uint64_t seed, StreamOptions options = {}) {
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  auto stream = stub->StreamSegment(&ctx);
  StreamResult result;
  std::thread reader([&] {
    v1::StreamSegmentResponse r;
    while (stream->Read(&r)) {
      if (r.has_ready()) {
        result.lookahead = r.ready().lookahead_frames();
        result.skeleton_map = r.ready().skeleton_map();
        result.absent_points = r.ready().absent_points_size();
        result.label_names.assign(r.ready().label_names().begin(), r.ready().label_names().end());
      }
      if (r.has_labels() && r.labels().final()) {
        EXPECT_EQ(r.labels().first_frame(), static_cast<int64_t>(result.labels.size()));
        for (const std::string& l : r.labels().labels()) result.labels.push_back(l);
        result.unknown.insert(result.unknown.end(), r.labels().unknown().begin(), r.labels().unknown().end());
        result.novelty.insert(result.novelty.end(), r.labels().novelty().begin(), r.labels().novelty().end());
      } else if (r.has_labels()) {
        // Provisional labels cover the frames after the last final one.
        EXPECT_TRUE(options.provisional);
        EXPECT_EQ(r.labels().first_frame(), static_cast<int64_t>(result.labels.size()));
        EXPECT_GT(r.labels().labels_size(), 0);
        EXPECT_EQ(r.labels().labels_size(), r.labels().confidences_size());
        ++result.provisional_updates;
      }
      if (r.has_event()) result.events.push_back(r.event());
    }
  });
  if (!options.skip_config) {
    v1::StreamSegmentRequest config;
    config.mutable_config()->set_model(options.model);
    for (const std::string& j : motion.joint_names) config.mutable_config()->add_joint_names(j);
    config.mutable_config()->set_frame_rate(motion.frame_rate);
    config.mutable_config()->set_provisional_labels(options.provisional);
    config.mutable_config()->set_disable_unknown(options.disable_unknown);
    stream->Write(config);
  }
  const int64_t per_frame = int64_t{motion.num_joints()} * 3;
  uint64_t state = seed;
  int64_t sent = 0;
  while (sent < motion.num_frames) {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    const int64_t n = std::min<int64_t>(1 + static_cast<int64_t>((state >> 33) % 200), motion.num_frames - sent);
    v1::StreamSegmentRequest chunk;
    chunk.mutable_frames()->set_first_frame(options.out_of_order && sent > 0 ? sent + 5 : sent);
    chunk.mutable_frames()->mutable_positions()->Assign(motion.positions.begin() + sent * per_frame,
                                                        motion.positions.begin() + (sent + n) * per_frame);
    if (!stream->Write(chunk)) break;
    sent += n;
    if (options.provisional) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  stream->WritesDone();
  reader.join();
  result.status = stream->Finish();
  return result;
}

TEST_F(SegmenterServerTest, StreamingLabelsEqualSegmentOnTheWholeTake) {
  auto motion = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_03.bvh"));
  ASSERT_OK(motion);
  motion->num_frames = 3000;  // within the server's 4000-frame limit for Segment
  motion->positions.resize(3000 * 31 * 3);
  v1::SegmentRequest request;
  request.set_model("walker");
  request.mutable_motion()->mutable_positions()->Assign(motion->positions.begin(), motion->positions.end());
  for (const std::string& j : motion->joint_names) request.mutable_motion()->add_joint_names(j);
  request.mutable_motion()->set_frame_rate(motion->frame_rate);
  v1::SegmentResponse offline;
  ASSERT_TRUE(Segment(request, &offline).ok());
  for (uint64_t seed : {1, 2}) {
    // The second run also asks for provisional labels, which must change nothing final.
    StreamResult streamed = StreamTake(stub_.get(), *motion, seed, {.provisional = seed == 2});
    if (seed == 2) {
      EXPECT_GT(streamed.provisional_updates, 0);
    }
    ASSERT_TRUE(streamed.status.ok()) << streamed.status.error_message();
    // 121 model frames at 60 Hz are 242.001 frames at the file's 120.0005 Hz, plus one to interpolate.
    EXPECT_EQ(streamed.lookahead, 244);
    EXPECT_EQ(streamed.labels, std::vector<std::string>(offline.frame_labels().begin(), offline.frame_labels().end()));
    // CLOSE events rebuild Segment's segments.
    std::vector<std::pair<int64_t, int64_t>> closes, segments;
    for (const auto& e : streamed.events) {
      if (e.kind() == v1::SegmentEvent::CLOSE) closes.emplace_back(e.segment().start_frame(), e.segment().end_frame());
    }
    for (const auto& s : offline.segments()) segments.emplace_back(s.start_frame(), s.end_frame());
    EXPECT_EQ(closes, segments);
  }
  // The streaming series count what just happened.
  const std::string page = testing::HttpGet(server_->metrics_port(), "/metrics");
  EXPECT_GT(testing::MetricValue(page, "dtfcn_stream_step_sessions_count"), 0) << page;
  EXPECT_GT(testing::MetricValue(page, "dtfcn_stream_final_label_delay_seconds_count"), 0) << page;
  EXPECT_EQ(testing::MetricValue(page, "dtfcn_active_streams"), 0) << "both sessions have ended";
}

// A version with a novelty model: runs of frames unlike its training data
// come back as `unknown` segments, from Segment and, identically, from a
// stream; the per-frame labels stay the model's own; either call can turn it off.
TEST_F(SegmenterServerTest, UnknownMotionComesBackAsUnknownSegmentsFromSegmentAndStream) {
  auto motion = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_03.bvh"));
  ASSERT_OK(motion);
  motion->num_frames = 3000;
  motion->positions.resize(3000 * 31 * 3);
  v1::SegmentRequest request;
  request.set_model("novel");
  request.mutable_motion()->mutable_positions()->Assign(motion->positions.begin(), motion->positions.end());
  for (const std::string& j : motion->joint_names) request.mutable_motion()->add_joint_names(j);
  request.mutable_motion()->set_frame_rate(motion->frame_rate);
  v1::SegmentResponse offline;
  ASSERT_TRUE(Segment(request, &offline).ok());
  ASSERT_EQ(offline.frame_novelty_size(), 3000);
  ASSERT_EQ(offline.frame_unknown_size(), 3000);
  EXPECT_GT(offline.novelty_threshold(), 0);
  int64_t unknown_frames = 0, in_unknown_segments = 0;
  for (int t = 0; t < 3000; ++t) {
    unknown_frames += offline.frame_unknown(t);
    EXPECT_NE(offline.frame_labels(t), "unknown") << "frame labels are the model's own";
    // A frame is unknown only after the score has been above the threshold (and so is it now).
    if (offline.frame_unknown(t)) EXPECT_GT(offline.frame_novelty(t), offline.novelty_threshold()) << "frame " << t;
  }
  for (const v1::Segment& s : offline.segments()) {
    if (s.label() != "unknown") continue;
    in_unknown_segments += s.end_frame() - s.start_frame();
    for (int64_t t = s.start_frame(); t < s.end_frame(); ++t) ASSERT_TRUE(offline.frame_unknown(t)) << "frame " << t;
  }
  EXPECT_GT(unknown_frames, 100);
  EXPECT_EQ(in_unknown_segments, unknown_frames) << "every unknown frame is in an unknown segment";
  auto segments_of = [](const auto& list) {
    std::vector<std::tuple<int64_t, int64_t, std::string>> out;
    for (const auto& s : list) out.emplace_back(s.start_frame(), s.end_frame(), s.label());
    return out;
  };
  StreamResult streamed = StreamTake(stub_.get(), *motion, 3, {.model = "novel"});
  ASSERT_TRUE(streamed.status.ok()) << streamed.status.error_message();
  ASSERT_FALSE(streamed.label_names.empty());
  EXPECT_EQ(streamed.label_names.back(), "unknown");
  EXPECT_EQ(streamed.labels, std::vector<std::string>(offline.frame_labels().begin(), offline.frame_labels().end()));
  EXPECT_EQ(streamed.unknown, std::vector<bool>(offline.frame_unknown().begin(), offline.frame_unknown().end()));
  ASSERT_EQ(streamed.novelty.size(), 3000u);
  std::vector<v1::Segment> closes;
  for (const auto& e : streamed.events) {
    if (e.kind() == v1::SegmentEvent::CLOSE) closes.push_back(e.segment());
  }
  EXPECT_EQ(segments_of(closes), segments_of(offline.segments()));
  // Turned off: the model's own segments, no scores.
  request.set_disable_unknown(true);
  v1::SegmentResponse plain;
  ASSERT_TRUE(Segment(request, &plain).ok());
  EXPECT_EQ(plain.frame_novelty_size(), 0);
  EXPECT_EQ(plain.frame_unknown_size(), 0);
  for (const v1::Segment& s : plain.segments()) EXPECT_NE(s.label(), "unknown");
  EXPECT_EQ(plain.frame_labels_size(), 3000);
  StreamResult unflagged = StreamTake(stub_.get(), *motion, 4, {.model = "novel", .disable_unknown = true});
  ASSERT_TRUE(unflagged.status.ok());
  EXPECT_NE(unflagged.label_names.back(), "unknown");
  EXPECT_TRUE(unflagged.unknown.empty());
  closes.clear();
  for (const auto& e : unflagged.events) {
    if (e.kind() == v1::SegmentEvent::CLOSE) closes.push_back(e.segment());
  }
  EXPECT_EQ(segments_of(closes), segments_of(plain.segments()));

  // The metrics count the unknown frames of the two flagged takes (the
  // stream's are the same), all four takes' frames, the two checked ones',
  // one unknown fraction per flagged take, and the card's held-out
  // fraction, the alert's baseline.
  const std::string page = testing::HttpGet(server_->metrics_port(), "/metrics");
  const std::string version = "version=\"" + std::to_string(offline.version()) + "\"";
  EXPECT_EQ(testing::MetricValue(page, "dtfcn_unknown_frames_total{model=\"novel\"," + version + "}"), 2 * unknown_frames)
      << page;
  EXPECT_EQ(testing::MetricValue(page, "dtfcn_frames_segmented_total{model=\"novel\"," + version + "}"), 4 * 3000);
  EXPECT_EQ(testing::MetricValue(page, "dtfcn_novelty_checked_frames_total{model=\"novel\"," + version + "}"), 2 * 3000)
      << "the calls with disable_unknown are not checked";
  EXPECT_EQ(testing::MetricValue(page, "dtfcn_take_unknown_fraction_count{model=\"novel\"}"), 2);
  EXPECT_NEAR(testing::MetricValue(page, "dtfcn_take_unknown_fraction_sum{model=\"novel\"}"),
              2.0 * unknown_frames / 3000, 1e-9);
  grpc::ClientContext ctx;
  v1::GetModelRequest get;
  get.set_model("novel");
  v1::GetModelResponse card;
  ASSERT_TRUE(stub_->GetModel(&ctx, get, &card).ok());
  ASSERT_TRUE(card.card().cross_validation().novelty().has_unknown_fraction());
  const double heldout = card.card().cross_validation().novelty().unknown_fraction();
  EXPECT_GT(heldout, 0.1) << "half the frames score above the threshold; most in runs";
  EXPECT_NEAR(testing::MetricValue(page, "dtfcn_model_heldout_unknown_fraction{model=\"novel\"," + version + "}"),
              heldout, 1e-9);
}

TEST_F(SegmenterServerTest, StreamErrorsEndTheStreamWithInvalidArgument) {
  auto motion = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_01.bvh"));
  ASSERT_OK(motion);
  StreamResult gap = StreamTake(stub_.get(), *motion, 3, {.out_of_order = true});
  EXPECT_EQ(gap.status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(gap.status.error_message().find("expected frame"), std::string::npos) << gap.status.error_message();
  StreamResult no_config = StreamTake(stub_.get(), *motion, 4, {.skip_config = true});
  EXPECT_EQ(no_config.status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(no_config.status.error_message().find("config"), std::string::npos);
  Motion renamed = *motion;
  renamed.joint_names[0] = "Pelvis";
  StreamResult missing = StreamTake(stub_.get(), renamed, 5);
  EXPECT_EQ(missing.status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(missing.status.error_message().find("Hips"), std::string::npos) << missing.status.error_message();
}

// A model of the canonical body serves BVH skeletons and a C3D marker set
// with no per-file options, says which map it used, and names what a rig lacks.
TEST_F(SegmenterServerTest, CanonicalBodyModelServesEveryRig) {
  const std::pair<std::string, std::string> takes[] = {
      // (01_03 is over this server's 4000-frame limit; body_test maps it.)
      {DTFCN_CMU_BVH("Boxing_Toes.bvh"), "boxing"}, {DTFCN_CMU_BVH("01_01.bvh"), "cmu"},
      {std::string(DTFCN_TEST_C3D_DIR) + "/Qualisys.c3d", "qualisys"}};
  for (const auto& [path, map] : takes) {
    v1::SegmentRequest request;
    request.set_model("anybody");
    ASSERT_OK(SetMotionFile(path, *ReadFile(path), request.mutable_motion()));
    v1::SegmentResponse response;
    const grpc::Status status = Segment(request, &response);
    ASSERT_TRUE(status.ok()) << path << ": " << status.error_message();
    EXPECT_EQ(response.skeleton_map(), map) << path;
    EXPECT_EQ(response.frame_labels_size(), response.num_frames()) << path;
    EXPECT_GT(response.num_frames(), 300) << path;
  }
  // The model of its own skeleton says nothing of maps.
  v1::SegmentResponse own;
  ASSERT_TRUE(Segment(BvhRequest("01_01.bvh"), &own).ok());
  EXPECT_EQ(own.skeleton_map(), "");

  const std::string qualisys = std::string(DTFCN_TEST_C3D_DIR) + "/Qualisys.c3d";
  v1::SegmentRequest forced;
  forced.set_model("anybody");
  ASSERT_OK(SetMotionFile(qualisys, *ReadFile(qualisys), forced.mutable_motion()));
  forced.set_skeleton_map("cmu");
  v1::SegmentResponse response;
  grpc::Status status = Segment(forced, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("with skeleton map 'cmu': pelvis (needs Hips"), std::string::npos)
      << status.error_message();
  // A map's text: the qualisys map with the knee taken from the lateral marker only.
  std::string text = FormatSkeletonMap(*SkeletonMapFromSpec("qualisys", "test"));
  text.replace(text.find("left_knee = L_FLE L_FME"), 23, "left_knee = L_FLE");
  forced.set_skeleton_map(text);
  status = Segment(forced, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(response.skeleton_map(), "qualisys");
  forced.set_skeleton_map("pelvis = Hips\nknee = LeftLeg\n");
  status = Segment(forced, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("skeleton_map:2: 'knee' is not a canonical point"), std::string::npos)
      << status.error_message();

  const std::string vicon = std::string(DTFCN_TEST_C3D_DIR) + "/Vicon.c3d";
  v1::SegmentRequest upper_body;
  upper_body.set_model("anybody");
  ASSERT_OK(SetMotionFile(vicon, *ReadFile(vicon), upper_body.mutable_motion()));
  status = Segment(upper_body, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("no built-in skeleton map fits"), std::string::npos) << status.error_message();
}

// Every real gait trial we have (ten of tests/data/mocap/gait and Qualisys.c3d)
// segments with no per-file option: full-body and lower-body Plug-in Gait,
// a sacrum marker, model outputs beside the markers, long gaps and lost
// markers at a trial's end; the events read equal the independent reader's.
TEST_F(SegmenterServerTest, EveryRealGaitTrialSegmentsWithNoOptions) {
  const std::string gait = DTFCN_TEST_GAIT_DIR;
  const auto csv = testing::ReadEventsCsv(gait + "/EVENTS.csv");
  ASSERT_EQ(csv.size(), 10u);
  std::vector<std::pair<std::string, std::string>> trials;  // path, map expected
  for (const auto& [name, events] : csv) trials.emplace_back(gait + "/" + name, "plug-in-gait");
  trials.emplace_back(std::string(DTFCN_TEST_C3D_DIR) + "/Qualisys.c3d", "qualisys");
  // The frames without data: where the lower body is lost (the c3d.org samples' first frames and last ~1.5 s),
  // and only there.
  const std::set<std::string> with_lost_ends = {"c3d.org__sample04__sub_labels.c3d", "c3d.org__sample09__PlugInC3D.c3d"};
  // Full-body marker sets: every canonical point; the others give no arms (and more).
  const std::set<std::string> full_body = {"PiG__PiG_Motion-FlatFoot-Full.c3d", "PiG__PiG_Motion-FlatFoot-Hole.c3d",
                                           "PiG__PiG_Motion-FlatFoot-One.c3d", "test_small.c3d", "Qualisys.c3d"};
  for (const auto& [path, map] : trials) {
    const std::string name = fs::path(path).filename().string();
    auto file = ReadC3dFile(path);
    ASSERT_OK(file);
    v1::SegmentRequest request;
    request.set_model("anybody");
    ASSERT_OK(SetMotionFile(path, *ReadFile(path), request.mutable_motion()));
    v1::SegmentResponse response;
    const grpc::Status status = Segment(request, &response);
    ASSERT_TRUE(status.ok()) << name << ": " << status.error_message();
    EXPECT_EQ(response.skeleton_map(), map) << name;
    if (full_body.contains(name)) {
      EXPECT_EQ(response.absent_points_size(), 0) << name;
    } else {
      EXPECT_TRUE(std::find(response.absent_points().begin(), response.absent_points().end(), "left_wrist") !=
                  response.absent_points().end())
          << name;
    }
    EXPECT_EQ(response.num_frames(), file->num_frames) << name;
    ASSERT_EQ(response.frame_labels_size(), file->num_frames) << name;
    int64_t no_data = 0, covered = 0;
    for (const std::string& label : response.frame_labels()) no_data += label == kNoDataLabel;
    for (const v1::Segment& s : response.segments()) {
      EXPECT_EQ(s.start_frame(), covered) << name;
      covered = s.end_frame();
      if (s.label() == kNoDataLabel) {
        EXPECT_EQ(s.confidence(), 0.0f) << name;
      }
    }
    EXPECT_EQ(covered, file->num_frames) << name;
    if (with_lost_ends.contains(name)) {
      EXPECT_GT(no_data, 0) << name;
      EXPECT_LT(no_data, file->num_frames / 2) << name;
      EXPECT_NE(response.frame_labels(file->num_frames / 3), kNoDataLabel) << name;
      EXPECT_EQ(response.frame_labels(file->num_frames - 1), kNoDataLabel) << name;
    } else {
      EXPECT_EQ(no_data, 0) << name;
    }
    // The events the server's reader sees are the independent reader's.
    if (const auto it = csv.find(fs::relative(path, gait).string()); it != csv.end()) {
      std::vector<const C3dEvent*> feet;
      for (const C3dEvent& e : file->events) {
        if (e.context == "Left" || e.context == "Right") feet.push_back(&e);
      }
      std::stable_sort(feet.begin(), feet.end(),
                       [](const C3dEvent* a, const C3dEvent* b) { return a->time_s < b->time_s; });
      ASSERT_EQ(feet.size(), it->second.size()) << name;
      for (size_t i = 0; i < feet.size(); ++i) {
        EXPECT_EQ(feet[i]->label, it->second[i].label) << name << " " << i;
        EXPECT_NEAR(feet[i]->time_s, it->second[i].time_s, 5e-5) << name << " " << i;
        EXPECT_EQ(std::llround(feet[i]->time_s * file->point_rate) + 1 - file->first_frame, it->second[i].index)
            << name << " " << i;
      }
    }
  }
  // A model trained on whole bodies only refuses a lower-body trial, naming what it lacks.
  const std::string walk = gait + "/kineticstoolkit/walk.c3d";
  v1::SegmentRequest request;
  request.set_model("wholebody");
  ASSERT_OK(SetMotionFile(walk, *ReadFile(walk), request.mutable_motion()));
  v1::SegmentResponse response;
  const grpc::Status refused = Segment(request, &response);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(refused.error_message().find("the take gives no chest, neck, head"), std::string::npos)
      << refused.error_message();
}

// A C3D's markers streamed frame by frame through the map give Segment's
// labels: a full-body set, and a lower-body one to a model that takes it
// (and not to one trained on whole bodies only).
TEST_F(SegmenterServerTest, CanonicalBodyStreamEqualsSegment) {
  struct Take {
    std::string path, map;
    int chunk_frames, absent_points;
  };
  const Take takes[] = {{std::string(DTFCN_TEST_C3D_DIR) + "/Qualisys.c3d", "qualisys", 7, 0},
                        {std::string(DTFCN_TEST_GAIT_DIR) + "/kineticstoolkit/walk.c3d", "plug-in-gait", 5, 9}};
  for (const Take& take : takes) {
    auto motion = ReadMotionFile(take.path);
    ASSERT_OK(motion);
    v1::SegmentRequest request;
    request.set_model("anybody");
    ASSERT_OK(SetMotionFile(take.path, *ReadFile(take.path), request.mutable_motion()));
    v1::SegmentResponse offline;
    ASSERT_TRUE(Segment(request, &offline).ok()) << take.path;
    EXPECT_EQ(offline.absent_points_size(), take.absent_points) << take.path;
    StreamResult streamed = StreamTake(stub_.get(), *motion, take.chunk_frames, {.model = "anybody"});
    ASSERT_TRUE(streamed.status.ok()) << take.path << ": " << streamed.status.error_message();
    EXPECT_EQ(streamed.skeleton_map, take.map);
    EXPECT_EQ(streamed.absent_points, take.absent_points) << take.path;
    EXPECT_EQ(streamed.labels, std::vector<std::string>(offline.frame_labels().begin(), offline.frame_labels().end()))
        << take.path;
    if (take.absent_points > 0) {
      StreamResult whole = StreamTake(stub_.get(), *motion, take.chunk_frames, {.model = "wholebody"});
      EXPECT_EQ(whole.status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
      EXPECT_NE(whole.status.error_message().find("trained on whole bodies only"), std::string::npos)
          << whole.status.error_message();
    }
  }
}

// One performer of a capture streamed with others: its take and the
// frames of the stream it is absent from.
struct CapturePerformer {
  std::string name, model;  // model empty: the config's
  Motion motion;            // one frame per stream frame it is present in
  std::vector<char> absent;  // per stream frame
};

struct CaptureResult {
  grpc::Status status;
  v1::StreamReady ready;
  // Per performer: (stream frame, final label), in arrival order.
  std::vector<std::vector<std::pair<int64_t, std::string>>> labels;
  std::vector<std::vector<v1::Segment>> closes;
  int label_messages = 0;  // LabelUpdates messages (one per server step at most)
  int single_labels = 0;   // one-performer `labels` messages: must be none
};

// Streams the performers as one capture in chunks of random size (1 to
// max_chunk frames), every frame holding the performers present in it.
CaptureResult StreamCapture(v1::Segmenter::Stub* stub, const std::vector<CapturePerformer>& performers,
                            int64_t frames, uint64_t seed, int max_chunk) {
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
  auto stream = stub->StreamSegment(&ctx);
  CaptureResult result;
  result.labels.resize(performers.size());
  result.closes.resize(performers.size());
  std::thread reader([&] {
    v1::StreamSegmentResponse r;
    while (stream->Read(&r)) {
      if (r.has_ready()) result.ready = r.ready();
      if (r.has_labels()) ++result.single_labels;
      if (r.has_label_updates()) ++result.label_messages;
      for (const v1::LabelUpdate& u : r.label_updates().updates()) {
        if (!u.final()) continue;
        for (int i = 0; i < u.labels_size(); ++i) {
          result.labels[static_cast<size_t>(u.performer())].emplace_back(u.first_frame() + i, u.labels(i));
        }
      }
      if (r.has_event() && r.event().kind() == v1::SegmentEvent::CLOSE) {
        result.closes[static_cast<size_t>(r.event().performer())].push_back(r.event().segment());
      }
    }
  });
  v1::StreamSegmentRequest config;
  config.mutable_config()->set_model("walker");
  config.mutable_config()->set_frame_rate(performers[0].motion.frame_rate);
  for (const CapturePerformer& p : performers) {
    v1::StreamPerformer* performer = config.mutable_config()->add_performers();
    performer->set_name(p.name);
    performer->set_model(p.model);
    for (const std::string& j : p.motion.joint_names) performer->add_joint_names(j);
  }
  stream->Write(config);
  std::vector<int64_t> next(performers.size(), 0);  // each performer's next own frame
  uint64_t state = seed;
  for (int64_t sent = 0; sent < frames;) {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    const int64_t n = std::min<int64_t>(1 + static_cast<int64_t>((state >> 33) % max_chunk), frames - sent);
    v1::StreamSegmentRequest chunk;
    chunk.mutable_frames()->set_first_frame(sent);
    for (int64_t t = sent; t < sent + n; ++t) {
      for (size_t p = 0; p < performers.size(); ++p) {
        const bool absent = performers[p].absent[static_cast<size_t>(t)] != 0;
        chunk.mutable_frames()->add_absent(absent);
        if (absent) continue;
        const int64_t per_frame = int64_t{performers[p].motion.num_joints()} * 3;
        const auto at = performers[p].motion.positions.begin() + next[p]++ * per_frame;
        chunk.mutable_frames()->mutable_positions()->Add(at, at + per_frame);
      }
    }
    if (!stream->Write(chunk)) break;
    sent += n;
  }
  stream->WritesDone();
  reader.join();
  result.status = stream->Finish();
  return result;
}

// A capture of three performers in one stream — two on the config's model,
// one on a model of its own that flags unknown motion — entering, leaving
// and lost for single frames: each performer's final labels and segments are
// Segment's on that performer's present frames, under the stream's frame
// numbers, whatever the chunking (one frame per message included).
TEST_F(SegmenterServerTest, AMultiPerformerStreamEqualsSegmentPerPerformer) {
  auto walk = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_03.bvh"));
  auto jumps = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_01.bvh"));
  ASSERT_OK(walk);
  ASSERT_OK(jumps);
  constexpr int64_t kFrames = 1400;
  std::vector<std::vector<char>> absent(3, std::vector<char>(kFrames, 0));
  for (int64_t t = 300; t < 420; ++t) absent[1][t] = 1;  // leaves the volume and comes back
  for (int64_t t : {700, 701, 1003}) absent[1][t] = 1;  // lost by the tracker
  for (int64_t t = 0; t < 90; ++t) absent[2][t] = 1;    // walks in late
  for (int64_t t = 1300; t < kFrames; ++t) absent[2][t] = 1;  // and leaves early
  const struct {
    const char* name;
    const char* model;
    const Motion* source;
    int64_t offset;
  } plan[] = {{"walker_a", "", &*walk, 0}, {"jumper", "", &*jumps, 0}, {"walker_b", "novel", &*walk, 1200}};
  std::vector<CapturePerformer> performers;
  for (size_t p = 0; p < 3; ++p) {
    CapturePerformer& cp = performers.emplace_back();
    cp.name = plan[p].name;
    cp.model = plan[p].model;
    cp.absent = absent[p];
    cp.motion = *plan[p].source;
    const int64_t present = std::count(absent[p].begin(), absent[p].end(), 0);
    const int64_t per_frame = int64_t{cp.motion.num_joints()} * 3;
    cp.motion.positions.assign(plan[p].source->positions.begin() + plan[p].offset * per_frame,
                               plan[p].source->positions.begin() + (plan[p].offset + present) * per_frame);
    cp.motion.num_frames = present;
  }
  // What Segment gives each performer's present frames, at the stream's frame numbers.
  std::vector<std::vector<std::pair<int64_t, std::string>>> expected(3);
  std::vector<std::vector<std::pair<int64_t, int64_t>>> expected_segments(3);
  for (size_t p = 0; p < 3; ++p) {
    std::vector<int64_t> stream_frame;
    for (int64_t t = 0; t < kFrames; ++t) {
      if (!absent[p][t]) stream_frame.push_back(t);
    }
    v1::SegmentRequest request;
    request.set_model(*plan[p].model ? plan[p].model : "walker");
    const Motion& m = performers[p].motion;
    request.mutable_motion()->mutable_positions()->Assign(m.positions.begin(), m.positions.end());
    for (const std::string& j : m.joint_names) request.mutable_motion()->add_joint_names(j);
    request.mutable_motion()->set_frame_rate(m.frame_rate);
    v1::SegmentResponse offline;
    const grpc::Status s = Segment(request, &offline);
    ASSERT_TRUE(s.ok()) << s.error_message();
    ASSERT_EQ(offline.frame_labels_size(), static_cast<int>(stream_frame.size()));
    for (int i = 0; i < offline.frame_labels_size(); ++i) expected[p].emplace_back(stream_frame[i], offline.frame_labels(i));
    for (const v1::Segment& seg : offline.segments()) {
      expected_segments[p].emplace_back(stream_frame[seg.start_frame()], stream_frame[seg.end_frame() - 1] + 1);
    }
  }
  for (const auto& [seed, max_chunk] : {std::pair{1, 1}, std::pair{2, 40}, std::pair{3, 200}}) {
    CaptureResult streamed = StreamCapture(stub_.get(), performers, kFrames, seed, max_chunk);
    ASSERT_TRUE(streamed.status.ok()) << streamed.status.error_message();
    EXPECT_EQ(streamed.single_labels, 0) << "a multi-performer stream sends label_updates only";
    ASSERT_EQ(streamed.ready.performers_size(), 3);
    EXPECT_EQ(streamed.ready.performers(2).performer(), "walker_b");
    EXPECT_EQ(streamed.ready.performers(2).model(), "novel");
    EXPECT_EQ(streamed.ready.performers(0).model(), "walker");
    EXPECT_EQ(streamed.ready.performers(2).label_names().size(), streamed.ready.performers(0).label_names().size() + 1)
        << "the novel model's performer also gets `unknown`";
    for (size_t p = 0; p < 3; ++p) {
      EXPECT_EQ(streamed.labels[p], expected[p]) << "performer " << p << ", chunks up to " << max_chunk;
      std::vector<std::pair<int64_t, int64_t>> closes;
      for (const v1::Segment& seg : streamed.closes[p]) closes.emplace_back(seg.start_frame(), seg.end_frame());
      EXPECT_EQ(closes, expected_segments[p]) << "performer " << p << ", chunks up to " << max_chunk;
    }
    if (max_chunk == 1) {
      // Every performer's labels of a step travel in one message.
      EXPECT_LT(streamed.label_messages, kFrames + 300) << "about one message per frame, not one per performer";
    }
  }
}

// A multi-performer config is checked as a whole and per performer, with
// errors that name the performer.
TEST_F(SegmenterServerTest, AMultiPerformerConfigIsCheckedPerPerformer) {
  auto walk = ReadMotionFromBvhFile(DTFCN_CMU_BVH("01_03.bvh"));
  ASSERT_OK(walk);
  auto refused = [&](const v1::StreamConfig& config) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    auto stream = stub_->StreamSegment(&ctx);
    v1::StreamSegmentRequest request;
    *request.mutable_config() = config;
    stream->Write(request);
    stream->WritesDone();
    v1::StreamSegmentResponse r;
    while (stream->Read(&r)) {
    }
    return stream->Finish();
  };
  v1::StreamConfig config;
  config.set_model("walker");
  config.set_frame_rate(120);
  for (const char* name : {"a", "b"}) {
    v1::StreamPerformer* p = config.add_performers();
    p->set_name(name);
    for (const std::string& j : walk->joint_names) p->add_joint_names(j);
  }
  v1::StreamConfig c = config;
  c.mutable_performers(1)->set_joint_names(0, "Pelvis");
  grpc::Status s = refused(c);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("config.performers[1] (b).joint_names lacks 1 joint(s) the model needs: Hips"),
            std::string::npos) << s.error_message();
  c = config;
  c.mutable_performers(1)->set_name("a");
  s = refused(c);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("config.performers[1].name 'a' is already"), std::string::npos) << s.error_message();
  c = config;
  c.mutable_performers(0)->set_model("runner");
  s = refused(c);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(s.error_message().find("config.performers[0] (a): "), std::string::npos) << s.error_message();
  c = config;
  c.add_joint_names("Hips");
  s = refused(c);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("must be empty when config.performers"), std::string::npos) << s.error_message();
}

// Runs last (gtest keeps file order): SIGTERM drains and exits 0.
TEST_F(SegmenterServerTest, ZzSigtermDrainsAndExitsZero) {
  EXPECT_EQ(server_->Stop(SIGTERM), 0) << server_->output();
  EXPECT_NE(server_->output().find("stopped"), std::string::npos);
}

}  // namespace
}  // namespace dtfcn

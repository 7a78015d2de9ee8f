// How many live 120 Hz sessions one dtfcn-server sustains with every final
// label arriving no later than the model's lookahead plus 50 ms.
//
//   build/tests/bench/stream_load_bench [--sessions 250,500,1000,1500,2000]
//       [--chunk_frames 4] [--seconds 8] [--server_threads 1]
//
// The real server on loopback, and the load generator in this process on
// the same two cores (so the figures include the clients' own cost). Every
// session streams 01_01.bvh in a loop at 120 Hz, `chunk_frames` frames per
// message, phases spread over a chunk period; all use the gRPC callback API
// (no thread per session). Delay of frame f's final label = time it arrives
// - capture time of frame f + L, where L is the lookahead the server
// announced (StreamReady.lookahead_frames); capture time is the ideal
// 120 Hz schedule, so time a frame waits for its chunk to fill counts too.
#include <signal.h>

#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "dtfcn/v1/segmenter.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "model/io/kinematics.h"
#include "model/package/package.h"
#include "tests/integration/server_process.h"
#include "tests/unit/test_models.h"

ABSL_FLAG(std::string, sessions, "250,500,1000,1500,2000", "session counts to try, in order");
ABSL_FLAG(int, chunk_frames, 4, "frames per message (4 = one message per 33 ms)");
ABSL_FLAG(double, seconds, 8, "measured seconds per session count (after the lookahead has filled)");
ABSL_FLAG(int, channels, 8, "gRPC connections the sessions are spread over");

namespace dtfcn {
namespace {

using Clock = std::chrono::steady_clock;
constexpr double kRate = 120;

struct Shared {
  const Motion* take;
  int chunk_frames;
  Clock::time_point measure_from, measure_until;
};

class Session final : public grpc::ClientBidiReactor<v1::StreamSegmentRequest, v1::StreamSegmentResponse> {
 public:
  Session(v1::Segmenter::Stub* stub, const Shared* shared, Clock::time_point start)
      : shared_(shared), start_(start) {
    v1::StreamSegmentRequest config;
    v1::StreamConfig* c = config.mutable_config();
    c->set_model("bench");
    for (const std::string& j : shared->take->joint_names) c->add_joint_names(j);
    c->set_frame_rate(kRate);
    stub->async()->StreamSegment(&context_, this);
    std::lock_guard lock(mu_);
    queue_.push_back(std::move(config));
    writing_ = true;
    StartWrite(&queue_.front());
    StartRead(&response_);
    StartCall();
  }

  // Sends every frame whose capture time has come, in whole chunks.
  void Tick(Clock::time_point now, bool last) {
    std::lock_guard lock(mu_);
    if (closed_) return;
    const auto due = static_cast<int64_t>(std::chrono::duration<double>(now - start_).count() * kRate);
    const int64_t per_frame = int64_t{shared_->take->num_joints()} * 3;
    while (due - sent_ >= shared_->chunk_frames) {
      v1::StreamSegmentRequest chunk;
      chunk.mutable_frames()->set_first_frame(sent_);
      auto* positions = chunk.mutable_frames()->mutable_positions();
      for (int i = 0; i < shared_->chunk_frames; ++i) {
        const int64_t f = (sent_ + i) % shared_->take->num_frames;
        positions->Add(shared_->take->positions.begin() + f * per_frame,
                       shared_->take->positions.begin() + (f + 1) * per_frame);
      }
      sent_ += shared_->chunk_frames;
      queue_.push_back(std::move(chunk));
      chunk_sent_at_.push_back(now);
    }
    if (last) closed_ = true;
    MaybeWrite();
  }

  void OnWriteDone(bool ok) override {
    std::lock_guard lock(mu_);
    writing_ = false;
    if (!ok) return;
    queue_.pop_front();
    MaybeWrite();
  }

  void OnReadDone(bool ok) override {
    if (!ok) return;
    const Clock::time_point now = Clock::now();
    if (response_.has_ready()) lookahead_ = response_.ready().lookahead_frames();
    if (response_.has_labels() && response_.labels().final() && now >= shared_->measure_from &&
        now < shared_->measure_until) {
      const int64_t first = response_.labels().first_frame();
      std::lock_guard lock(mu_);
      for (int i = 0; i < response_.labels().labels_size(); ++i) {
        const int64_t needed = first + i + lookahead_;  // the frame that makes this label final
        const double due = static_cast<double>(needed) / kRate;
        const double delay = std::chrono::duration<double>(now - start_).count() - due;
        delays_ms_.push_back(std::max(0.0, delay * 1000));
        const size_t chunk = static_cast<size_t>(needed / shared_->chunk_frames);
        if (chunk < chunk_sent_at_.size()) {
          send_delays_ms_.push_back(
              std::max(0.0, std::chrono::duration<double, std::milli>(now - chunk_sent_at_[chunk]).count()));
        }
      }
    }
    StartRead(&response_);
  }

  void OnDone(const grpc::Status& status) override {
    std::lock_guard lock(mu_);
    status_ = status;
    done_ = true;
  }

  void Cancel() { context_.TryCancel(); }
  bool done() {
    std::lock_guard lock(mu_);
    return done_;
  }
  grpc::Status status() {
    std::lock_guard lock(mu_);
    return status_;
  }
  const std::vector<double>& delays_ms() const { return delays_ms_; }
  const std::vector<double>& send_delays_ms() const { return send_delays_ms_; }

 private:
  void MaybeWrite() {
    if (writing_) return;
    if (!queue_.empty()) {
      writing_ = true;
      StartWrite(&queue_.front());
    } else if (closed_ && !writes_done_) {
      writes_done_ = true;
      StartWritesDone();
    }
  }

  const Shared* shared_;
  const Clock::time_point start_;
  grpc::ClientContext context_;
  v1::StreamSegmentResponse response_;
  int64_t lookahead_ = 0;
  std::vector<double> delays_ms_, send_delays_ms_;  // from capture time, from send time
  std::vector<Clock::time_point> chunk_sent_at_;
  std::mutex mu_;
  std::deque<v1::StreamSegmentRequest> queue_;  // front() is being written
  bool writing_ = false, closed_ = false, writes_done_ = false, done_ = false;
  int64_t sent_ = 0;
  grpc::Status status_;
};

struct Percentiles {
  double p50 = 0, p99 = 0, max = 0;
};

Percentiles Summarize(std::vector<double> v) {
  if (v.empty()) return {};
  std::sort(v.begin(), v.end());
  return {v[v.size() / 2], v[v.size() * 99 / 100], v.back()};
}

struct Result {
  Percentiles from_capture, from_send;
  size_t labels;
  int failed;
  double server_cores;
};

// CPU seconds (user + system) a process has used so far, from /proc.
double CpuSeconds(pid_t pid) {
  std::FILE* f = std::fopen(("/proc/" + std::to_string(pid) + "/stat").c_str(), "r");
  if (f == nullptr) return 0;
  char buffer[4096];
  const size_t n = std::fread(buffer, 1, sizeof buffer - 1, f);
  std::fclose(f);
  buffer[n] = 0;
  // Fields after the parenthesised command name; utime and stime are the 14th and 15th.
  const char* p = std::strrchr(buffer, ')');
  if (p == nullptr) return 0;
  unsigned long utime = 0, stime = 0;
  std::sscanf(p + 2, "%*c %*d %*d %*d %*d %*d %*u %*u %*u %*u %*u %lu %lu", &utime, &stime);
  return static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

Result Run(const std::vector<std::unique_ptr<v1::Segmenter::Stub>>& stubs, const Motion& take, int sessions,
           pid_t server_pid) {
  Shared shared{&take, absl::GetFlag(FLAGS_chunk_frames), {}, {}};
  const double chunk_seconds = shared.chunk_frames / kRate;
  // The first final labels come after the lookahead (about 2 s); measure after that.
  const Clock::time_point begin = Clock::now();
  shared.measure_from = begin + std::chrono::milliseconds(4000);
  shared.measure_until = shared.measure_from + std::chrono::milliseconds(static_cast<int64_t>(absl::GetFlag(FLAGS_seconds) * 1000));
  std::vector<std::unique_ptr<Session>> all;
  for (int i = 0; i < sessions; ++i) {
    const auto phase = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(chunk_seconds * i / sessions));
    all.push_back(std::make_unique<Session>(stubs[i % stubs.size()].get(), &shared, begin + phase));
  }
  double cpu_from = -1, cpu_until = -1;
  while (Clock::now() < shared.measure_until + std::chrono::milliseconds(500)) {
    const Clock::time_point now = Clock::now();
    if (cpu_from < 0 && now >= shared.measure_from) cpu_from = CpuSeconds(server_pid);
    if (cpu_until < 0 && now >= shared.measure_until) cpu_until = CpuSeconds(server_pid);
    for (auto& s : all) s->Tick(now, false);
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  for (auto& s : all) s->Tick(Clock::now(), true);
  const Clock::time_point give_up = Clock::now() + std::chrono::seconds(30);
  for (auto& s : all) {
    while (!s->done() && Clock::now() < give_up) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    if (!s->done()) s->Cancel();
  }
  for (auto& s : all) {
    while (!s->done()) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  std::vector<double> delays, send_delays;
  int failed = 0;
  for (auto& s : all) {
    delays.insert(delays.end(), s->delays_ms().begin(), s->delays_ms().end());
    send_delays.insert(send_delays.end(), s->send_delays_ms().begin(), s->send_delays_ms().end());
    if (!s->status().ok()) {
      if (failed++ == 0) std::fprintf(stderr, "a session failed: %s\n", s->status().error_message().c_str());
    }
  }
  return {Summarize(delays), Summarize(send_delays), delays.size(), failed,
          (cpu_until - cpu_from) / absl::GetFlag(FLAGS_seconds)};
}

int Main() {
  auto motion = ReadMotionFromBvhFile(std::string(DTFCN_TEST_BVH_DIR) + "/01_01.bvh");
  if (!motion.ok()) return std::fprintf(stderr, "%s\n", motion.status().ToString().c_str()), 1;
  const std::filesystem::path repo = std::filesystem::temp_directory_path() / "stream_load_bench_repo";
  std::filesystem::remove_all(repo);
  // The reference model of stream_bench: DTFCN w=3, C=128, K=10 at 60 Hz.
  ModelBundle bundle = testing::TinyCmuModel({.channels = 128, .num_labels = 10, .frame_rate = 60});
  if (!PublishPackage((repo / "bench").string(), bundle).ok()) return 1;
  testing::ServerProcess server({DTFCN_SERVER_BINARY, "--model_repository", repo.string(), "--port", "0",
                                 "--metrics_port", "0", "--repository_poll_seconds", "0", "--max_streams", "10000"});
  if (!server.started()) return std::fprintf(stderr, "server did not start:\n%s\n", server.output().c_str()), 1;
  std::this_thread::sleep_for(std::chrono::seconds(1));
  std::vector<std::unique_ptr<v1::Segmenter::Stub>> stubs;
  for (int c = 0; c < absl::GetFlag(FLAGS_channels); ++c) {
    grpc::ChannelArguments args;
    args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);  // a connection of its own
    stubs.push_back(v1::Segmenter::NewStub(
        grpc::CreateCustomChannel(server.address(), grpc::InsecureChannelCredentials(), args)));
  }
  std::printf("StreamSegment load: 120 Hz sessions, %d frames per message, DTFCN w=3 C=128 at 60 Hz, "
              "lookahead 121 model frames (~2.03 s)\n", absl::GetFlag(FLAGS_chunk_frames));
  std::printf("final-label delay beyond the lookahead, ms, from the capture time / from the send time of the frame "
              "that makes the label final\n");
  std::printf("%9s %10s %8s %8s %8s %8s %8s %8s %7s %7s  %s\n", "sessions", "labels", "cap p50", "cap p99", "cap max",
              "send p50", "send p99", "send max", "failed", "server", "send max <= 50 ms");
  for (absl::string_view s : absl::StrSplit(absl::GetFlag(FLAGS_sessions), ',')) {
    int n = 0;
    if (!absl::SimpleAtoi(s, &n) || n <= 0) return std::fprintf(stderr, "bad --sessions entry '%s'\n", std::string(s).c_str()), 1;
    const Result r = Run(stubs, *motion, n, server.pid());
    const bool within = r.failed == 0 && r.labels > 0 && r.from_send.max <= 50;
    std::printf("%9d %10zu %8.1f %8.1f %8.1f %8.1f %8.1f %8.1f %7d %6.2fc  %s\n", n, r.labels, r.from_capture.p50,
                r.from_capture.p99, r.from_capture.max, r.from_send.p50, r.from_send.p99, r.from_send.max, r.failed,
                r.server_cores, within ? "yes" : "no");
    std::fflush(stdout);
  }
  server.Stop(SIGTERM);
  std::filesystem::remove_all(repo);
  return 0;
}

}  // namespace
}  // namespace dtfcn

int main(int argc, char** argv) {
  absl::ParseCommandLine(argc, argv);
  return dtfcn::Main();
}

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
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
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
#include "tests/load/live_load.h"
#include "tests/unit/test_models.h"

ABSL_FLAG(std::string, sessions, "250,500,1000,1500,2000", "session counts to try, in order");
ABSL_FLAG(int, chunk_frames, 4, "frames per message (4 = one message per 33 ms)");
ABSL_FLAG(double, seconds, 8, "measured seconds per session count (after the lookahead has filled)");
ABSL_FLAG(int, channels, 8, "gRPC connections the sessions are spread over");

namespace dtfcn {
namespace {

using load::Clock;
constexpr double kRate = 120;

struct Result {
  load::Percentiles from_capture, from_send;
  size_t labels;
  int failed;
  double server_cores;
};

Result Run(const std::vector<std::unique_ptr<v1::Segmenter::Stub>>& stubs, const Motion& take, int sessions,
           pid_t server_pid) {
  load::LiveLoad shared{.take = &take, .model = "bench", .rate = kRate, .chunk_frames = absl::GetFlag(FLAGS_chunk_frames)};
  const double chunk_seconds = shared.chunk_frames / kRate;
  // The first final labels come after the lookahead (about 2 s); measure after that.
  const Clock::time_point begin = Clock::now();
  shared.measure_from = begin + std::chrono::milliseconds(4000);
  shared.measure_until = shared.measure_from + std::chrono::milliseconds(static_cast<int64_t>(absl::GetFlag(FLAGS_seconds) * 1000));
  std::vector<std::unique_ptr<load::LiveSession>> all;
  for (int i = 0; i < sessions; ++i) {
    const auto phase = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(chunk_seconds * i / sessions));
    all.push_back(std::make_unique<load::LiveSession>(stubs[i % stubs.size()].get(), &shared, begin + phase));
  }
  double cpu_from = -1, cpu_until = -1;
  while (Clock::now() < shared.measure_until + std::chrono::milliseconds(500)) {
    const Clock::time_point now = Clock::now();
    if (cpu_from < 0 && now >= shared.measure_from) cpu_from = load::CpuSeconds(server_pid);
    if (cpu_until < 0 && now >= shared.measure_until) cpu_until = load::CpuSeconds(server_pid);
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
  return {load::Summarize(delays), load::Summarize(send_delays), delays.size(), failed,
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

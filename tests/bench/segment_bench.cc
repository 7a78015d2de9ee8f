// Serving overhead of Segment: the same model and take, in process and
// through a real dtfcn-server on loopback, same run, same thread counts.
//
//   build/tests/bench/segment_bench [--requests 200] [--threads 1] [--ingest_takes 200]
//
// Model: DTFCN w=3, C=128, K=10 on the CMU skeleton at 120 Hz; take: the
// first 1500 frames (31 joints) of 01_01.bvh as packed positions. Prints
// p50/p99 latency and throughput of (a) Servable::Segment called directly
// and (b) gRPC Segment against dtfcn-server --inference_threads T
// --intra_op_threads 1, with T concurrent callers in both, and the ratios;
// (b') the same request to an echo service that computes nothing (this
// program again, with --serve_echo): what gRPC and the kernel alone add.
//
// A thread's speed depends on the core it lands on (on the development VM
// one core runs forwards ~35 % slower than the other), so single-caller
// ratios are measured with everything on one core: `taskset -c 0
// segment_bench` (the servers inherit the affinity).
//
// With --ingest_takes N: N BVH files of those 1500 frames, segmented (c) in
// process — read, parsed, forward kinematics and Servable::Segment on J
// threads — and (d) by `dtfcn ingest --jobs J` against a dtfcn-server with its
// default threads, for J = 1, 2, 4: takes per second and the ratio.
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/synchronization/notification.h"
#include "dtfcn/v1/segmenter.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "model/io/bvh.h"
#include "model/io/kinematics.h"
#include "model/nets/networks.h"
#include "model/package/package.h"
#include "model/package/servable.h"
#include "model/util/file_util.h"
#include "server/common/work_pool.h"
#include "tests/integration/server_process.h"
#include "tests/load/echo_service.h"
#include "tests/unit/test_models.h"

ABSL_FLAG(std::string, server_binary, DTFCN_SERVER_BINARY,
          "the dtfcn-server to measure (e.g. an older build, for before/after)");
ABSL_FLAG(int, requests, 200, "requests per caller and path");
ABSL_FLAG(int, threads, 1, "concurrent callers = server inference threads");
ABSL_FLAG(int, rounds, 5, "blocks per path, interleaved with the other paths' blocks");
ABSL_FLAG(bool, serve_echo, false, "run as the echo service (path b')");
ABSL_FLAG(int, ingest_takes, 0, "also time ingest of this many BVH takes, in process and through dtfcn ingest");

namespace dtfcn {
namespace {

using Clock = std::chrono::steady_clock;

// One way of running a Segment call, and what its calls took.
struct Path {
  std::string name;
  std::function<void()> call;
  std::vector<double> latencies_ms;
  double seconds = 0;  // wall time of its blocks
  double p50() const { return latencies_ms[latencies_ms.size() / 2]; }
  double p99() const { return latencies_ms[std::min(latencies_ms.size() - 1, latencies_ms.size() * 99 / 100)]; }
  double per_second() const { return static_cast<double>(latencies_ms.size()) / seconds; }
};

// One block: `requests` calls of `path` on each of `threads` threads.
void RunBlock(int threads, int requests, Path& path) {
  std::vector<std::vector<double>> latencies(threads);
  const auto start = Clock::now();
  std::vector<std::thread> callers;
  for (int t = 0; t < threads; ++t) {
    callers.emplace_back([&, t] {
      for (int i = 0; i < requests; ++i) {
        const auto a = Clock::now();
        path.call();
        latencies[t].push_back(std::chrono::duration<double, std::milli>(Clock::now() - a).count());
      }
    });
  }
  for (std::thread& c : callers) c.join();
  path.seconds += std::chrono::duration<double>(Clock::now() - start).count();
  for (const auto& l : latencies) path.latencies_ms.insert(path.latencies_ms.end(), l.begin(), l.end());
}

// Blocks of the paths in turn, `rounds` times, the order rotating, so that
// the machine's drift (frequency, neighbours) falls on every path alike.
void Measure(int threads, int requests, int rounds, std::vector<Path>& paths) {
  for (Path& p : paths) {
    for (int i = 0; i < 5; ++i) p.call();  // warm-up
  }
  const int per_block = std::max(1, requests / rounds);
  for (int r = 0; r < rounds; ++r) {
    for (size_t i = 0; i < paths.size(); ++i) RunBlock(threads, per_block, paths[(i + r) % paths.size()]);
  }
  for (Path& p : paths) std::sort(p.latencies_ms.begin(), p.latencies_ms.end());
}

double SecondsOf(const std::function<void()>& work) {
  const auto start = Clock::now();
  work();
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// (c) and (d): takes per second in process and through `dtfcn ingest`.
int IngestBench(ModelBundle& bundle, const Servable& servable, int takes) {
  auto clip = ReadBvhFile(std::string(DTFCN_TEST_BVH_DIR) + "/01_01.bvh");
  if (!clip.ok()) return std::fprintf(stderr, "%s\n", clip.status().ToString().c_str()), 1;
  clip->num_frames = 1500;
  clip->values.resize(1500 * static_cast<size_t>(clip->skeleton.num_channels));
  const std::filesystem::path root = std::filesystem::temp_directory_path() / "segment_bench_ingest";
  std::filesystem::remove_all(root);
  std::filesystem::create_directories(root / "takes");
  const std::string text = WriteBvh(*clip);
  std::vector<std::string> files;
  for (int i = 0; i < takes; ++i) {
    files.push_back((root / "takes" / ("take" + std::to_string(1000 + i) + ".bvh")).string());
    if (absl::Status s = WriteFileAtomically(files.back(), text); !s.ok()) {
      return std::fprintf(stderr, "%s\n", s.ToString().c_str()), 1;
    }
  }
  const std::filesystem::path repo = root / "repo";
  if (!PublishPackage((repo / "bench").string(), bundle).ok()) return 1;
  testing::ServerProcess server({absl::GetFlag(FLAGS_server_binary), "--model_repository", repo.string(), "--port", "0",
                                 "--metrics_port", "0", "--repository_poll_seconds", "0"});
  if (!server.started()) return std::fprintf(stderr, "server did not start:\n%s\n", server.output().c_str()), 1;
  std::printf("\ningest of %d BVH takes (1500 frames, 31 joints each); server with its default threads\n", takes);
  std::printf("%5s %22s %22s %8s\n", "jobs", "in-process takes/s", "dtfcn ingest takes/s", "ratio");
  for (int jobs : {1, 2, 4}) {
    std::atomic<int> next{0};
    const double local = SecondsOf([&] {
      std::vector<std::thread> workers;
      for (int j = 0; j < jobs; ++j) {
        workers.emplace_back([&] {
          for (int i = next++; i < takes; i = next++) {
            auto motion = ReadMotionFromBvhFile(files[i]);
            if (!motion.ok() || !servable.Segment(*motion, false).ok()) std::abort();
          }
        });
      }
      for (std::thread& w : workers) w.join();
    });
    const std::string out = (root / ("ingest-" + std::to_string(jobs) + ".jsonl")).string();
    int exit_code = -1;
    const double remote = SecondsOf([&] {
      exit_code = testing::WaitProcess(testing::SpawnProcess(
          {DTFCN_CLI_BINARY, "ingest", (root / "takes").string(), "--out", out, "--jobs", std::to_string(jobs),
           "--server", server.address(), "--model", "bench"},
          out + ".log"));
    });
    if (exit_code != 0) return std::fprintf(stderr, "dtfcn ingest failed (exit %d), see %s.log\n", exit_code, out.c_str()), 1;
    std::printf("%5d %22.1f %22.1f %7.2fx\n", jobs, takes / local, takes / remote, local / remote);
    std::fflush(stdout);
  }
  server.Stop(SIGTERM);
  std::filesystem::remove_all(root);
  return 0;
}

int Main() {
  if (absl::GetFlag(FLAGS_serve_echo)) return load::ServeEcho();
  const int requests = absl::GetFlag(FLAGS_requests), threads = absl::GetFlag(FLAGS_threads);
  auto motion = ReadMotionFromBvhFile(std::string(DTFCN_TEST_BVH_DIR) + "/01_01.bvh");
  if (!motion.ok()) return std::fprintf(stderr, "%s\n", motion.status().ToString().c_str()), 1;
  Motion take = *motion;
  take.num_frames = 1500;
  take.positions.resize(1500 * 31 * 3);
  const testing::TinyModelOptions options{.channels = 128, .num_labels = 10, .frame_rate = take.frame_rate};

  // (a) In process, one LibTorch thread per forward as the server runs them.
  SetIntraOpThreads(1);
  auto servable = Servable::Create(testing::TinyCmuModel(options));
  if (!servable.ok()) return std::fprintf(stderr, "%s\n", servable.status().ToString().c_str()), 1;
  std::vector<Path> paths;
  paths.push_back({.name = "in-process", .call = [&] {
                     if (!(*servable)->Segment(take, false).ok()) std::abort();
                   }});

  // (a') The same, but each call handed to a WorkPool thread and waited for,
  // as the server does: separates the cost of the hand-off from gRPC's.
  server::WorkPool pool(threads, 64);
  paths.push_back({.name = "in-process, work pool", .call = [&] {
                     absl::Notification done;
                     if (!pool.TrySchedule([&] {
                           if (!(*servable)->Segment(take, false).ok()) std::abort();
                           done.Notify();
                         })) {
                       std::abort();
                     }
                     done.WaitForNotification();
                   }});

  // (b) Through dtfcn-server.
  const std::filesystem::path repo = std::filesystem::temp_directory_path() / "segment_bench_repo";
  std::filesystem::remove_all(repo);
  ModelBundle bundle = testing::TinyCmuModel(options);
  if (!PublishPackage((repo / "bench").string(), bundle).ok()) return 1;
  testing::ServerProcess server({absl::GetFlag(FLAGS_server_binary), "--model_repository", repo.string(), "--port", "0",
                                 "--metrics_port", "0", "--inference_threads", std::to_string(threads),
                                 "--intra_op_threads", "1", "--repository_poll_seconds", "0"});
  if (!server.started()) return std::fprintf(stderr, "server did not start:\n%s\n", server.output().c_str()), 1;
  v1::SegmentRequest request;
  request.set_model("bench");
  request.mutable_motion()->mutable_positions()->Assign(take.positions.begin(), take.positions.end());
  for (const std::string& j : take.joint_names) request.mutable_motion()->add_joint_names(j);
  request.mutable_motion()->set_frame_rate(take.frame_rate);
  auto stub = v1::Segmenter::NewStub(grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials()));
  for (int i = 0; i < 100; ++i) {  // wait for the model to load
    grpc::ClientContext ctx;
    v1::SegmentResponse response;
    if (stub->Segment(&ctx, request, &response).ok()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  // A gRPC Segment of the take; any failure ends the benchmark.
  auto grpc_path = [&request](std::string name, v1::Segmenter::Stub* to) {
    return Path{.name = name, .call = [&request, to, name] {
                  grpc::ClientContext ctx;
                  v1::SegmentResponse response;
                  const grpc::Status s = to->Segment(&ctx, request, &response);
                  if (!s.ok() || response.frame_labels_size() != 1500) {
                    std::fprintf(stderr, "%s: Segment failed: %s\n", name.c_str(), s.error_message().c_str());
                    std::abort();
                  }
                }};
  };
  paths.push_back(grpc_path("dtfcn-server (gRPC)", stub.get()));
  testing::ServerProcess echo(load::EchoServiceArgv("--serve_echo"));
  if (!echo.started()) return std::fprintf(stderr, "echo service did not start:\n%s\n", echo.output().c_str()), 1;
  auto echo_stub = v1::Segmenter::NewStub(grpc::CreateChannel(echo.address(), grpc::InsecureChannelCredentials()));
  paths.push_back(grpc_path("echo service (gRPC)", echo_stub.get()));
  Measure(threads, requests, absl::GetFlag(FLAGS_rounds), paths);
  echo.Stop(SIGKILL);
  const Path& direct = paths[0];
  const Path& served = paths[2];
  const Path& echoed = paths[3];
  // The server's own view: mean time from the call's arrival to its reply.
  const std::string page = testing::HttpGet(server.metrics_port(), "/metrics");
  auto value = [&](const std::string& series) {
    const size_t at = page.find(series);
    return at == std::string::npos ? 0.0 : std::atof(page.c_str() + at + series.size());
  };
  const double server_mean_ms = 1000 * value("dtfcn_request_duration_seconds_sum{method=\"Segment\"} ") /
                                std::max(1.0, value("dtfcn_request_duration_seconds_count{method=\"Segment\"} "));
  server.Stop(SIGTERM);
  std::filesystem::remove_all(repo);

  std::printf("Segment, 1500 frames x 31 joints, DTFCN w=3 C=128, %d caller(s) x %d requests per path, in %d "
              "interleaved rounds\n", threads, requests, absl::GetFlag(FLAGS_rounds));
  std::printf("%-22s %9s %9s %10s\n", "path", "p50 ms", "p99 ms", "takes/s");
  for (const Path& p : paths) std::printf("%-22s %9.2f %9.2f %10.1f\n", p.name.c_str(), p.p50(), p.p99(), p.per_second());
  std::printf("inside the server (its latency histogram, warm-up included): mean %.2f ms\n", server_mean_ms);
  std::printf("server / in-process: p50 %.3fx, p99 %.3fx, throughput %.3fx\n", served.p50() / direct.p50(),
              served.p99() / direct.p99(), served.per_second() / direct.per_second());
  std::printf("transport alone (echo p50) / in-process p50: %.3f; server p50 - in-process p50 - echo p50: %.2f ms\n",
              echoed.p50() / direct.p50(), served.p50() - direct.p50() - echoed.p50());
  std::fflush(stdout);
  if (const int takes = absl::GetFlag(FLAGS_ingest_takes); takes > 0) return IngestBench(bundle, **servable, takes);
  return 0;
}

}  // namespace

int ProgramMain() { return Main(); }  // flags_main.cc parses the flags first

}  // namespace dtfcn

// How many live 120 Hz sessions one dtfcn-server sustains with the p99 final
// label arriving no later than the model's lookahead plus 50 ms and no
// session failing, against what its streaming engine alone computes on the
// same cores in the same run.
//
//   build/tests/bench/stream_load_bench [--sessions 250,500,750,1000,1250,1500]
//       [--chunk_frames 4] [--seconds 8] [--pin] [--latency_sessions 100]
//       [--performers 8] [--server_flags=--stream_max_load=0]
//
// Sessions are engine sessions: with --performers P, streams of P
// performers each (a capture, every message holding all of them). The
// server admits by measured load (--stream_max_load): a count past its
// capacity shows admitted and refused sessions; refused streams are opened
// again after the retry hint during the warm-up, as a client would.
//
// Engine-only capacity: the server's sessions without the server — the same
// model in this process, every session given one chunk per step, the
// sessions split over as many threads as the server has cores (two, or one
// with --pin), sessions at 120 Hz = frames computed per second / 120.
//
// End to end: the real server on loopback, and the load generator in this
// process on the same two cores (so the figures include the clients' own
// cost), or with --pin the generator on CPU 0 and the server on CPU 1. Every
// session streams 01_01.bvh in a loop at 120 Hz, `chunk_frames` frames per
// message, phases spread over a chunk period; all use the gRPC callback API
// (no thread per session). Delay of frame f's final label = time it arrives
// - capture time of frame f + L, where L is the lookahead the server
// announced (StreamReady.lookahead_frames); capture time is the ideal
// 120 Hz schedule, so time a frame waits for its chunk to fill counts too.
//
// "1st p99" and "1st max": call start to its first reply (the StreamReady,
// or the refusal), over every call of a round. A round's calls all start at
// once, so the echo's figures are what gRPC alone takes for such a burst.
//
// Transport only: the same sessions against an echo service (this program
// run again with --serve_echo, on the server's cores) that answers each
// chunk at once with a final label per frame, as the server's messages look,
// and computes nothing: what gRPC and the kernel alone sustain for this
// message pattern, the ceiling of any server built on them.
//
// Label delay: the same server also serves the network with a 0.5 s
// lookahead budget ("bench-fast"); --latency_sessions sessions of each model
// in turn, and the delay from a frame's capture to its final label
// (lookahead included).
#include <sched.h>
#include <signal.h>

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <barrier>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "dtfcn/v1/segmenter.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "model/io/kinematics.h"
#include "model/nets/networks.h"
#include "model/package/package.h"
#include "model/stream/stream_engine.h"
#include "tests/integration/server_process.h"
#include "tests/load/echo_service.h"
#include "tests/load/live_load.h"
#include "tests/unit/test_models.h"

ABSL_FLAG(std::string, server_binary, DTFCN_SERVER_BINARY,
          "the dtfcn-server to measure (e.g. an older build, for before/after)");
ABSL_FLAG(std::string, sessions, "250,500,750,1000,1250,1500",
          "session counts to try, in order (stops after the first that misses the bound)");
ABSL_FLAG(int, chunk_frames, 4, "frames per message (4 = one message per 33 ms)");
ABSL_FLAG(double, seconds, 8, "measured seconds per session count (after the lookahead has filled)");
ABSL_FLAG(double, warmup_seconds, 4,
          "seconds before the server's measured ones: the lookahead fills, and refused streams retry after the "
          "server's hint until then");
ABSL_FLAG(int, channels, 8, "gRPC connections the sessions are spread over");
ABSL_FLAG(bool, pin, false, "load generator on CPU 0, server (and the engine-only run) on CPU 1");
ABSL_FLAG(int, engine_sessions, 512, "sessions in the engine-only run");
ABSL_FLAG(bool, transport_only, true, "also measure the echo service's capacity (gRPC alone, no engine)");
ABSL_FLAG(bool, serve_echo, false, "run as the echo service (what --transport_only starts)");
ABSL_FLAG(int, performers, 1,
          "performers per stream (> 1: captures of that many, every message holding all; --sessions then counts "
          "performers, and the transport-only run is skipped)");
ABSL_FLAG(std::string, server_flags, "", "more flags for the server, comma-separated (e.g. --stream_max_load=0)");
ABSL_FLAG(int, latency_sessions, 100,
          "sessions per model in the label-delay comparison of the 2 s and the 0.5 s lookahead model (0 = skip)");

namespace dtfcn {
namespace {

using load::Clock;
constexpr double kRate = 120;

struct Result {
  load::Percentiles from_capture, from_send, from_frame;
  size_t labels;
  int admitted = 0, refused = 0;  // performers, at the end of the warm-up's retries
  int starved = 0;                // admitted performers without a final label in the measured seconds
  double refused_max_ms = 0;      // the slowest refusal of a config
  load::Percentiles first_reply;  // call start to first reply, every call of the round (header)
  int retries = 0;
  double replies_per_chunk;  // messages the server sent per message it received
  int failed;
  double server_cores;
  double generator_cores;  // this process: the clients' side of the transport
};

// `warmup_ms`: the first final labels come after the lookahead (about 2 s
// for the server); measure after that.
// `sessions` counts performers: streams of --performers each. A stream
// refused at its config (RESOURCE_EXHAUSTED) is opened again after the
// server's retry hint, as a client would, until the warm-up ends (a stream
// admitted late in it has fewer labels measured: its lookahead fills later).
Result Run(const std::vector<std::unique_ptr<v1::Segmenter::Stub>>& stubs, const Motion& take, int sessions,
           pid_t server_pid, const std::string& model = "bench", int warmup_ms = 4000) {
  const int performers = std::max(1, absl::GetFlag(FLAGS_performers));
  load::LiveLoad shared{.take = &take,
                        .model = model,
                        .rate = kRate,
                        .chunk_frames = absl::GetFlag(FLAGS_chunk_frames),
                        .performers = performers};
  const int streams = (sessions + performers - 1) / performers;
  const double chunk_seconds = shared.chunk_frames / kRate;
  const Clock::time_point begin = Clock::now();
  shared.measure_from = begin + std::chrono::milliseconds(warmup_ms);
  shared.measure_until = shared.measure_from + std::chrono::milliseconds(static_cast<int64_t>(absl::GetFlag(FLAGS_seconds) * 1000));
  std::vector<std::unique_ptr<load::LiveSession>> all, ended;
  std::vector<Clock::time_point> refused_seen(streams, Clock::time_point::max());
  for (int i = 0; i < streams; ++i) {
    const auto phase = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(chunk_seconds * i / streams));
    all.push_back(std::make_unique<load::LiveSession>(stubs[i % stubs.size()].get(), &shared, begin + phase));
  }
  Result result{};
  double cpu_from = -1, cpu_until = -1, own_from = -1, own_until = -1;
  while (Clock::now() < shared.measure_until + std::chrono::milliseconds(500)) {
    const Clock::time_point now = Clock::now();
    if (cpu_from < 0 && now >= shared.measure_from) {
      cpu_from = load::CpuSeconds(server_pid);
      own_from = load::CpuSeconds(getpid());
    }
    if (cpu_until < 0 && now >= shared.measure_until) {
      cpu_until = load::CpuSeconds(server_pid);
      own_until = load::CpuSeconds(getpid());
    }
    for (size_t i = 0; i < all.size(); ++i) {
      all[i]->Tick(now, false);
      if (!all[i]->refused()) continue;
      if (refused_seen[i] == Clock::time_point::max()) {
        refused_seen[i] = now;
        result.refused_max_ms = std::max(result.refused_max_ms, all[i]->refused_after_ms());
      } else if (now - refused_seen[i] >= all[i]->retry_after() && now < shared.measure_from) {
        ended.push_back(std::move(all[i]));
        all[i] = std::make_unique<load::LiveSession>(stubs[i % stubs.size()].get(), &shared, now);
        refused_seen[i] = Clock::time_point::max();
        ++result.retries;
      }
    }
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
  std::vector<double> delays, send_delays, label_delays, first_replies;
  for (const auto* calls : {&all, &ended}) {
    for (const auto& s : *calls) first_replies.push_back(s->first_reply_ms());
  }
  result.first_reply = load::Summarize(first_replies);
  int failed = 0;
  int64_t sent = 0, received = 0;
  for (auto& s : all) {
    sent += s->messages_sent();
    received += s->messages_received();
    delays.insert(delays.end(), s->delays_ms().begin(), s->delays_ms().end());
    send_delays.insert(send_delays.end(), s->send_delays_ms().begin(), s->send_delays_ms().end());
    label_delays.insert(label_delays.end(), s->label_delays_ms().begin(), s->label_delays_ms().end());
    if (s->refused()) {
      result.refused += performers;
      result.refused_max_ms = std::max(result.refused_max_ms, s->refused_after_ms());
    } else if (!s->status().ok()) {
      if (failed++ == 0) std::fprintf(stderr, "a session failed: %s\n", s->status().error_message().c_str());
    } else {
      result.admitted += performers;
      if (s->delays_ms().empty()) result.starved += performers;
    }
  }
  result.from_capture = load::Summarize(delays);
  result.from_send = load::Summarize(send_delays);
  result.from_frame = load::Summarize(label_delays);
  result.labels = delays.size();
  result.replies_per_chunk = sent == 0 ? 0 : static_cast<double>(received) / sent;
  result.failed = failed * performers;
  result.server_cores = (cpu_until - cpu_from) / absl::GetFlag(FLAGS_seconds);
  result.generator_cores = (own_until - own_from) / absl::GetFlag(FLAGS_seconds);
  return result;
}

void PinTo(int cpu) {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  if (sched_setaffinity(0, sizeof set, &set) != 0) std::perror("sched_setaffinity");
}

// Sessions at 120 Hz the streaming engine alone sustains: `sessions`
// sessions, each pushed `chunk` frames of the take per step, split over
// `threads` threads that each advance their share (as the server splits a
// step), timed after the lookahead has filled.
double EngineCapacity(const ModelBundle& bundle, const Motion& take, int sessions, int threads, int chunk) {
  std::shared_ptr<const StreamingModel> model = *StreamingModel::Create(bundle);
  const int64_t per_frame = int64_t{take.num_joints()} * 3;
  const int warmup = static_cast<int>(2 * model->lookahead_frames() / chunk) + 20;  // input frames: 2 per model frame
  const int measured = 120;
  std::barrier start_timing(threads);
  std::vector<double> seconds(threads);
  std::vector<std::thread> workers;
  for (int t = 0; t < threads; ++t) {
    const int share = sessions / threads + (t < sessions % threads ? 1 : 0);
    workers.emplace_back([&, t, share] {
      std::vector<std::unique_ptr<StreamSession>> own;
      std::vector<StreamSession*> pointers;
      for (int i = 0; i < share; ++i) {
        own.push_back(std::make_unique<StreamSession>(model, kRate));
        pointers.push_back(own.back().get());
      }
      std::vector<int> labels;
      std::vector<float> confidence;
      for (int step = 0; step < warmup + measured; ++step) {
        if (step == warmup) start_timing.arrive_and_wait();
        const Clock::time_point a = Clock::now();
        for (StreamSession* s : pointers) {
          for (int i = 0; i < chunk; ++i) {
            const int64_t f = (int64_t{step} * chunk + i) % take.num_frames;
            s->Push(std::span<const float>(take.positions.data() + f * per_frame, per_frame));
          }
        }
        if (!AdvanceSessions(pointers).ok()) std::abort();
        for (StreamSession* s : pointers) s->TakeFinal(&labels, &confidence);
        if (step >= warmup) seconds[t] += std::chrono::duration<double>(Clock::now() - a).count();
      }
    });
  }
  for (std::thread& w : workers) w.join();
  const double slowest = *std::max_element(seconds.begin(), seconds.end());
  return static_cast<double>(sessions) * chunk * measured / slowest / kRate;
}

std::vector<std::unique_ptr<v1::Segmenter::Stub>> Connect(const std::string& address) {
  std::vector<std::unique_ptr<v1::Segmenter::Stub>> stubs;
  for (int c = 0; c < absl::GetFlag(FLAGS_channels); ++c) {
    grpc::ChannelArguments args;
    args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);  // a connection of its own
    stubs.push_back(
        v1::Segmenter::NewStub(grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args)));
  }
  return stubs;
}

// One row per session count, in order, until one misses the bound; the
// most sessions admitted within it (0 if none). With admission, a count
// past capacity stays within the bound: the server refuses the rest.
int CapacityRuns(const std::vector<std::unique_ptr<v1::Segmenter::Stub>>& stubs, const Motion& take,
                 const std::vector<int>& counts, pid_t server_pid, const std::string& model, int warmup_ms) {
  std::printf("%9s %9s %8s %8s %8s %10s %8s %8s %8s %8s %8s %8s %8s %8s %7s %7s %7s %7s  %s\n", "offered",
              "admitted", "refused", "retries", "starved", "labels", "cap p50", "cap p99", "cap max", "send p50",
              "send p99", "send max", "1st p99", "1st max", "out/in", "failed", "server", "gen",
              "admitted: cap p99 <= 50 ms, none failed or starved");
  int capacity = 0;
  for (int n : counts) {
    const Result r = Run(stubs, take, n, server_pid, model, warmup_ms);
    const bool within = r.failed == 0 && r.starved == 0 && r.labels > 0 && r.from_capture.p99 <= 50;
    std::printf("%9d %9d %8d %8d %8d %10zu %8.1f %8.1f %8.1f %8.1f %8.1f %8.1f %8.1f %8.1f %7.2f %7d %6.2fc %6.2fc  %s",
                n, r.admitted, r.refused, r.retries, r.starved, r.labels, r.from_capture.p50, r.from_capture.p99,
                r.from_capture.max, r.from_send.p50, r.from_send.p99, r.from_send.max, r.first_reply.p99,
                r.first_reply.max, r.replies_per_chunk, r.failed, r.server_cores, r.generator_cores,
                within ? "yes" : "no");
    if (r.refused > 0) std::printf(" (slowest refusal %.1f ms)", r.refused_max_ms);
    std::printf("\n");
    std::fflush(stdout);
    if (!within) break;
    capacity = std::max(capacity, r.admitted);
  }
  return capacity;
}

int Main() {
  if (absl::GetFlag(FLAGS_serve_echo)) return load::ServeEcho();
  std::vector<int> counts;
  for (absl::string_view s : absl::StrSplit(absl::GetFlag(FLAGS_sessions), ',')) {
    int n = 0;
    if (!absl::SimpleAtoi(s, &n) || n <= 0) return std::fprintf(stderr, "bad --sessions entry '%s'\n", std::string(s).c_str()), 1;
    counts.push_back(n);
  }
  auto motion = ReadMotionFromBvhFile(std::string(DTFCN_TEST_BVH_DIR) + "/01_01.bvh");
  if (!motion.ok()) return std::fprintf(stderr, "%s\n", motion.status().ToString().c_str()), 1;
  // Of this process: two runs (the smoke tests) may overlap.
  const std::filesystem::path repo =
      std::filesystem::temp_directory_path() / ("stream_load_bench_repo_" + std::to_string(getpid()));
  std::filesystem::remove_all(repo);
  // The reference model of stream_bench: DTFCN w=3, C=128, K=10 at 60 Hz.
  ModelBundle bundle = testing::TinyCmuModel({.channels = 128, .num_labels = 10, .frame_rate = 60});
  if (!PublishPackage((repo / "bench").string(), bundle).ok()) return 1;
  // The same network with a lookahead budget of 0.5 s (30 model frames), served beside it.
  ModelBundle fast =
      testing::TinyCmuModel({.channels = 128, .num_labels = 10, .frame_rate = 60, .max_lookahead_frames = 30});
  if (!PublishPackage((repo / "bench-fast").string(), fast).ok()) return 1;
  const bool pin = absl::GetFlag(FLAGS_pin);
  const int chunk = absl::GetFlag(FLAGS_chunk_frames);
  const int server_cores = pin ? 1 : 2;

  // The engine alone first, on the server's cores.
  if (pin) PinTo(1);
  SetIntraOpThreads(1);  // as the server runs it
  const int engine_sessions = absl::GetFlag(FLAGS_engine_sessions);
  const double engine = EngineCapacity(bundle, *motion, engine_sessions, server_cores, chunk);
  std::printf("engine only (%d sessions, %d frames per step, %d thread%s%s): %.0f sessions at 120 Hz\n",
              engine_sessions, chunk, server_cores, server_cores == 1 ? "" : "s", pin ? ", CPU 1" : "", engine);
  if (pin) PinTo(0);

  std::vector<std::string> argv = {absl::GetFlag(FLAGS_server_binary), "--model_repository", repo.string(),
                                   "--port", "0", "--metrics_port", "0", "--repository_poll_seconds", "0",
                                   "--max_streams", "10000", "--stream_threads", std::to_string(server_cores)};
  for (absl::string_view f : absl::StrSplit(absl::GetFlag(FLAGS_server_flags), ',', absl::SkipEmpty())) {
    argv.emplace_back(f);
  }
  if (pin) argv.insert(argv.begin(), {"/usr/bin/taskset", "-c", "1"});
  testing::ServerProcess server(argv);
  if (!server.started()) return std::fprintf(stderr, "server did not start:\n%s\n", server.output().c_str()), 1;
  std::this_thread::sleep_for(std::chrono::seconds(1));
  const std::vector<std::unique_ptr<v1::Segmenter::Stub>> stubs = Connect(server.address());
  std::printf("StreamSegment load: 120 Hz sessions (%d performer(s) per stream), %d frames per message, DTFCN w=3 "
              "C=128 at 60 Hz, lookahead 121 model frames (~2.03 s), %s\n", absl::GetFlag(FLAGS_performers), chunk,
              pin ? "generator on CPU 0, server on CPU 1" : "generator and server on the same cores");
  std::printf("final-label delay beyond the lookahead, ms, from the capture time / from the send time of the frame "
              "that makes the label final\n");
  const int capacity = CapacityRuns(stubs, *motion, counts, server.pid(), "bench",
                                    static_cast<int>(absl::GetFlag(FLAGS_warmup_seconds) * 1000));
  if (const int n = absl::GetFlag(FLAGS_latency_sessions); n > 0) {
    // What a client waits for a final label: capture of its frame to arrival.
    std::printf("\nfinal-label delay from the capture of the labelled frame, ms, %d sessions per model:\n", n);
    std::printf("%-11s %11s %8s %8s %8s %7s\n", "model", "lookahead", "p50", "p99", "max", "failed");
    for (const auto& [model, look] : {std::pair<std::string, int64_t>{"bench", bundle.card.architecture().lookahead_frames()},
                                      {"bench-fast", fast.card.architecture().lookahead_frames()}}) {
      const Result r = Run(stubs, *motion, n, server.pid(), model);
      std::printf("%-11s %8.0f ms %8.1f %8.1f %8.1f %7d\n", model.c_str(), 1000.0 * look / 60, r.from_frame.p50,
                  r.from_frame.p99, r.from_frame.max, r.failed);
      std::fflush(stdout);
    }
  }
  server.Stop(SIGTERM);
  std::filesystem::remove_all(repo);

  int transport = 0;
  if (absl::GetFlag(FLAGS_transport_only) && absl::GetFlag(FLAGS_performers) <= 1) {
    testing::ServerProcess echo(load::EchoServiceArgv("--serve_echo", pin ? 1 : -1));
    if (!echo.started()) return std::fprintf(stderr, "echo service did not start:\n%s\n", echo.output().c_str()), 1;
    std::printf("\ntransport only: the same sessions against an echo service (each chunk answered at once with its "
                "labels, no engine), delay from the capture time / send time\n");
    transport = CapacityRuns(Connect(echo.address()), *motion, counts, echo.pid(), "echo", 1000);
    echo.Stop(SIGKILL);
  }
  std::printf("\ncapacity (most sessions admitted within the bound): end to end %d sessions, engine only %.0f: %.0f %%",
              capacity, engine, 100 * capacity / engine);
  if (transport > 0) {
    std::printf("; transport only %d: %.0f %% of the engine's, the server at %.0f %% of it", transport,
                100 * transport / engine, 100.0 * capacity / transport);
  }
  std::printf("\n");
  return 0;
}

}  // namespace

int ProgramMain() { return Main(); }  // flags_main.cc parses the flags first

}  // namespace dtfcn

// Soak test of dtfcn-server: for a set time, N live 120 Hz sessions (each a
// take of 10-60 s, then a new one), a paced loop of unary Segment calls, and
// a new model version published every few seconds (the oldest removed, so
// versions load and unload all the time). Loopback only; stops by itself.
//
//   build/tests/load/soak [--sessions 200] [--seconds 600] [--reload_seconds 5]
//       [--segment_per_second 10] [--warmup_seconds 60] [--max_rss_growth_percent 5]
//       [--performers 8 --chunk_frames 1]
//
// Streams refused by the server's admission (RESOURCE_EXHAUSTED at the
// config) are opened again after its retry hint, as clients would, and
// counted apart.
//
// Prints the server's RSS over time (and its heap from its metrics: malloc's
// bytes in use, and held in use or free for reuse), then calls and errors by status code,
// Segment latency and final-label delay percentiles, and exits 1 if any call
// failed or RSS grew more than --max_rss_growth_percent after the warm-up
// (0 = do not judge memory, for short runs).
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <numeric>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "absl/flags/flag.h"
#include "dtfcn/v1/segmenter.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "model/io/kinematics.h"
#include "model/package/package.h"
#include "server/common/status_util.h"
#include "tests/integration/server_process.h"
#include "tests/load/live_load.h"
#include "tests/unit/test_models.h"

ABSL_FLAG(int, sessions, 200, "live 120 Hz streams at all times");
ABSL_FLAG(int, performers, 1, "performers per stream (a capture of that many, every message holding all)");
ABSL_FLAG(int, chunk_frames, 4, "frames per message");
ABSL_FLAG(double, seconds, 600, "length of the run");
ABSL_FLAG(double, reload_seconds, 5, "a new model version every this many seconds");
ABSL_FLAG(double, segment_per_second, 10, "unary Segment calls per second (one caller, paced)");
ABSL_FLAG(double, warmup_seconds, 60, "RSS growth is measured from this point on");
ABSL_FLAG(double, max_rss_growth_percent, 5, "fail above this RSS growth after the warm-up; 0 = do not judge");
ABSL_FLAG(int, channels, 128, "channels of the served DTFCN (w = 3, 10 labels, 60 Hz)");
ABSL_FLAG(bool, deadlock_detection, false, "start the server with --deadlock_detection (the ctest does)");

namespace dtfcn {
namespace {

namespace fs = std::filesystem;
using load::Clock;

double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Calls ended, by status code name.
class Outcomes {
 public:
  void Add(const std::string& kind, const grpc::Status& s) {
    std::lock_guard lock(mu_);
    ++counts_[kind + " " + server::CodeName(s.error_code())];
    if (!s.ok() && first_error_.empty()) first_error_ = kind + ": " + s.error_message();
  }
  int64_t Failed() {
    std::lock_guard lock(mu_);
    int64_t failed = 0;
    for (const auto& [key, n] : counts_) failed += key.ends_with(" OK") ? 0 : n;
    return failed;
  }
  void Print() {
    std::lock_guard lock(mu_);
    for (const auto& [key, n] : counts_) std::printf("  %-36s %lld\n", key.c_str(), static_cast<long long>(n));
    if (!first_error_.empty()) std::printf("  first error: %s\n", first_error_.c_str());
  }

 private:
  std::mutex mu_;
  std::map<std::string, int64_t> counts_;
  std::string first_error_;
};

int Main() {
  const int sessions = absl::GetFlag(FLAGS_sessions);
  const double seconds = absl::GetFlag(FLAGS_seconds);
  auto take = ReadMotionFromBvhFile(std::string(DTFCN_TEST_BVH_DIR) + "/01_01.bvh");
  auto short_take = ReadMotionFromBvhFile(std::string(DTFCN_TEST_BVH_DIR) + "/01_03.bvh");
  if (!take.ok() || !short_take.ok()) return std::fprintf(stderr, "cannot read the CMU takes\n"), 1;

  const fs::path repo = fs::temp_directory_path() / ("dtfcn_soak_" + std::to_string(::getpid()));
  fs::remove_all(repo);
  const std::string model_dir = (repo / "soak").string();
  const int channels = absl::GetFlag(FLAGS_channels);
  uint64_t seed = 1;
  auto publish = [&] {
    ModelBundle bundle = testing::TinyCmuModel({.channels = channels, .num_labels = 10, .seed = seed++});
    return PublishPackage(model_dir, bundle);
  };
  if (!publish().ok()) return std::fprintf(stderr, "cannot publish into %s\n", model_dir.c_str()), 1;
  std::vector<std::string> argv = {DTFCN_SERVER_BINARY, "--model_repository", repo.string(), "--port", "0",
                                   "--metrics_port", "0", "--repository_poll_seconds", "1", "--max_streams", "10000"};
  if (absl::GetFlag(FLAGS_deadlock_detection)) argv.push_back("--deadlock_detection");
  testing::ServerProcess server(argv);
  if (!server.started()) return std::fprintf(stderr, "server did not start:\n%s\n", server.output().c_str()), 1;
  std::vector<std::unique_ptr<v1::Segmenter::Stub>> stubs;
  for (int c = 0; c < 4; ++c) {
    grpc::ChannelArguments args;
    args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);  // a connection of its own
    stubs.push_back(v1::Segmenter::NewStub(
        grpc::CreateCustomChannel(server.address(), grpc::InsecureChannelCredentials(), args)));
  }
  std::printf("soak: %d live 120 Hz sessions, %.0f Segment/s, a new version every %.0f s, for %.0f s "
              "(DTFCN w=3 C=%d K=10 at 60 Hz)\n",
              sessions, absl::GetFlag(FLAGS_segment_per_second), absl::GetFlag(FLAGS_reload_seconds), seconds, channels);
  v1::SegmentRequest segment_request;  // 01_03 as packed positions
  segment_request.set_model("soak");
  segment_request.mutable_motion()->mutable_positions()->Assign(short_take->positions.begin(),
                                                                short_take->positions.end());
  for (const std::string& j : short_take->joint_names) segment_request.mutable_motion()->add_joint_names(j);
  segment_request.mutable_motion()->set_frame_rate(short_take->frame_rate);
  // With the model loaded and warmed by one Segment call, before any session.
  for (int i = 0; i < 100; ++i) {
    grpc::ClientContext ctx;
    v1::SegmentResponse response;
    if (stubs[0]->Segment(&ctx, segment_request, &response).ok()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const double idle_rss = static_cast<double>(server.ResidentBytes());
  std::printf("server RSS before any session: %.1f MB\n", idle_rss / 1e6);

  const Clock::time_point begin = Clock::now();
  const Clock::time_point end = begin + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  Outcomes outcomes;
  std::atomic<bool> stop{false};
  std::atomic<int> published{1};

  // Publisher: a new version every reload_seconds; keeps the newest three folders.
  std::thread publisher([&] {
    while (!stop) {
      std::this_thread::sleep_for(std::chrono::duration<double>(absl::GetFlag(FLAGS_reload_seconds)));
      if (stop) break;
      if (auto v = publish(); v.ok()) {
        ++published;
        for (int64_t old : ListVersions(model_dir)) {
          if (old + 3 <= *v) fs::remove_all(fs::path(model_dir) / std::to_string(old));
        }
      } else {
        std::fprintf(stderr, "publish failed: %s\n", v.status().ToString().c_str());
      }
    }
  });

  // Unary Segment loop, paced.
  std::vector<double> segment_ms;
  std::thread segmenter([&] {
    const double period = 1.0 / absl::GetFlag(FLAGS_segment_per_second);
    for (int64_t i = 0; !stop; ++i) {
      std::this_thread::sleep_until(begin + std::chrono::duration_cast<Clock::duration>(
                                                std::chrono::duration<double>(static_cast<double>(i) * period)));
      grpc::ClientContext ctx;
      ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
      v1::SegmentResponse response;
      const Clock::time_point t = Clock::now();
      const grpc::Status s = stubs[0]->Segment(&ctx, segment_request, &response);
      segment_ms.push_back(Since(t) * 1000);
      outcomes.Add("Segment", s);
    }
  });

  // Live sessions: each streams a take of 10-60 s, then a new one takes its place.
  load::LiveLoad live{.take = &*take,
                      .model = "soak",
                      .rate = 120,
                      .chunk_frames = absl::GetFlag(FLAGS_chunk_frames),
                      .performers = absl::GetFlag(FLAGS_performers),
                      .measure_from = begin + std::chrono::seconds(5)};
  std::mt19937 rng(7);
  auto frames = [&] { return std::uniform_int_distribution<int64_t>(10 * 120, 60 * 120)(rng); };
  std::vector<std::unique_ptr<load::LiveSession>> live_sessions;
  std::vector<double> label_delays;
  int64_t final_labels = 0;
  auto retire = [&](std::unique_ptr<load::LiveSession>& s) {
    outcomes.Add("StreamSegment", s->status());
    label_delays.insert(label_delays.end(), s->delays_ms().begin(), s->delays_ms().end());
    final_labels += s->final_labels();
  };
  for (int i = 0; i < sessions; ++i) {
    // Start times spread over the first second; lengths random.
    live_sessions.push_back(std::make_unique<load::LiveSession>(
        stubs[i % stubs.size()].get(), &live, begin + std::chrono::milliseconds(1000 * i / sessions), frames()));
  }

  std::vector<std::pair<double, int64_t>> rss;  // (seconds, bytes)
  // The server's heap at the same samples (its metrics: malloc's bytes in
  // use, and held in use or free), -1 where a scrape failed.
  std::vector<double> heap_in_use, heap_held;
  Clock::time_point next_sample = begin;
  // A session refused by the server's admission (RESOURCE_EXHAUSTED at its
  // config) is opened again after the retry hint, as a client would.
  std::vector<Clock::time_point> retry_at(live_sessions.size(), Clock::time_point::max());
  int64_t refused = 0;
  while (Clock::now() < end) {
    const Clock::time_point now = Clock::now();
    for (size_t i = 0; i < live_sessions.size(); ++i) {
      auto& s = live_sessions[i];
      s->Tick(now, false);
      if (!s->done()) continue;
      if (s->refused() && retry_at[i] == Clock::time_point::max()) {
        ++refused;
        retry_at[i] = now + s->retry_after();
      }
      if (s->refused() && now < retry_at[i]) continue;
      if (!s->refused()) retire(s);
      retry_at[i] = Clock::time_point::max();
      s = std::make_unique<load::LiveSession>(stubs[rng() % stubs.size()].get(), &live, now, frames());
    }
    if (now >= next_sample) {
      rss.emplace_back(Since(begin), server.ResidentBytes());
      const std::string page = testing::HttpGet(server.metrics_port(), "/metrics");
      heap_in_use.push_back(testing::MetricValue(page, "dtfcn_heap_in_use_bytes"));
      heap_held.push_back(testing::MetricValue(page, "dtfcn_heap_held_bytes"));
      if (rss.size() % 30 == 1) {
        std::printf("  t=%5.0f s  server RSS %7.1f MB  heap in use %7.1f MB, held %7.1f MB  versions published %d  "
                    "calls failed %lld\n",
                    rss.back().first, rss.back().second / 1e6, heap_in_use.back() / 1e6, heap_held.back() / 1e6,
                    published.load(), static_cast<long long>(outcomes.Failed()));
        std::fflush(stdout);
      }
      next_sample += std::chrono::seconds(1);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  stop = true;
  publisher.join();
  segmenter.join();
  for (auto& s : live_sessions) s->Tick(Clock::now(), true);
  const Clock::time_point give_up = Clock::now() + std::chrono::seconds(60);
  for (auto& s : live_sessions) {
    while (!s->done() && Clock::now() < give_up) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    if (!s->done()) s->Cancel();
    while (!s->done()) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    if (!s->refused()) retire(s);
  }

  // After the warm-up: the mean of the first and of the last 10 % of samples.
  const double warmup = std::min(absl::GetFlag(FLAGS_warmup_seconds), seconds / 2);
  auto start_and_end = [&](auto value_of_sample) {
    std::vector<double> after;
    for (size_t i = 0; i < rss.size(); ++i) {
      const double v = value_of_sample(i);
      if (rss[i].first >= warmup && v >= 0) after.push_back(v);
    }
    if (after.empty()) return std::pair<double, double>{0, 0};
    const std::ptrdiff_t tenth = std::max<std::ptrdiff_t>(static_cast<std::ptrdiff_t>(after.size()) / 10, 1);
    auto mean = [](auto first, auto last) { return std::accumulate(first, last, 0.0) / static_cast<double>(last - first); };
    return std::pair<double, double>{mean(after.begin(), after.begin() + tenth), mean(after.end() - tenth, after.end())};
  };
  auto percent = [](double from, double to) { return from > 0 ? 100 * (to - from) / from : 0; };
  const auto [rss_start, rss_end] = start_and_end([&](size_t i) { return static_cast<double>(rss[i].second); });
  const auto [in_use_start, in_use_end] = start_and_end([&](size_t i) { return heap_in_use[i]; });
  const auto [held_start, held_end] = start_and_end([&](size_t i) { return heap_held[i]; });
  const double growth = percent(rss_start, rss_end);
  const double rss_max = rss.empty() ? 0 : static_cast<double>(std::max_element(rss.begin(), rss.end(), [](auto& a, auto& b) {
                                                                 return a.second < b.second;
                                                               })->second);

  std::printf("calls by outcome:\n");
  outcomes.Print();
  std::printf("streams refused by admission and opened again after the retry hint: %lld\n",
              static_cast<long long>(refused));
  const load::Percentiles seg = load::Summarize(segment_ms), delay = load::Summarize(label_delays);
  std::printf("Segment latency: p50 %.1f ms, p99 %.1f ms, max %.1f ms (%zu calls)\n", seg.p50, seg.p99, seg.max,
              segment_ms.size());
  std::printf("final-label delay beyond the lookahead: p50 %.1f ms, p99 %.1f ms, max %.1f ms (%lld labels)\n",
              delay.p50, delay.p99, delay.max, static_cast<long long>(final_labels));
  std::printf("versions published: %d\n", published.load());
  std::printf("server RSS: %.1f MB after the %.0f s warm-up, %.1f MB at the end (%+.2f %%), max %.1f MB\n",
              rss_start / 1e6, warmup, rss_end / 1e6, growth, rss_max / 1e6);
  std::printf("server heap in use (malloc's): %.1f MB after the warm-up, %.1f MB at the end (%+.2f %%); held: %.1f MB, "
              "%.1f MB (%+.2f %%)\n",
              in_use_start / 1e6, in_use_end / 1e6, percent(in_use_start, in_use_end), held_start / 1e6,
              held_end / 1e6, percent(held_start, held_end));
  std::printf("server RSS per live performer (after the warm-up, less the RSS before any session): %.1f kB\n",
              (rss_start - idle_rss) / (sessions * std::max(1, absl::GetFlag(FLAGS_performers))) / 1e3);
  server.Stop(SIGTERM);
  fs::remove_all(repo);

  const double limit = absl::GetFlag(FLAGS_max_rss_growth_percent);
  const bool ok = outcomes.Failed() == 0 && final_labels > 0 && (limit <= 0 || growth <= limit);
  std::printf("soak: %s\n", ok ? "PASS" : "FAIL");
  return ok ? 0 : 1;
}

}  // namespace

int ProgramMain() { return Main(); }  // flags_main.cc parses the flags first

}  // namespace dtfcn

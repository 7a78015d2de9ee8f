// Streaming cost per frame: the incremental engine (sessions batched into one
// step) against recomputing a receptive-field window for every new frame.
//   build/tests/bench/stream_bench
// Reference model: DTFCN w=3, C=128, 31 joints, 10 labels, 60 Hz; sessions
// stream 120 Hz input (two input frames per model frame).
#include <torch/torch.h>

#include <chrono>

#include "benchmark/benchmark.h"
#include "model/encode/encode.h"
#include "model/nets/networks.h"
#include "model/stream/stream_engine.h"

namespace dtfcn {
namespace {

ModelBundle Reference() {
  ModelBundle b;
  v1::ArchitectureConfig& a = *b.card.mutable_architecture();
  a.set_name("dtfcn");
  a.set_num_joints(31);
  a.set_num_classes(10);
  if (!CompleteArchitecture(&a).ok()) std::abort();
  std::vector<std::string> joints;
  for (int j = 0; j < 31; ++j) joints.push_back("j" + std::to_string(j));
  joints[1] = "LeftUpLeg";
  joints[2] = "RightUpLeg";
  for (const auto& j : joints) b.card.add_joint_names(j);
  for (int k = 0; k < 10; ++k) b.card.add_label_names("l" + std::to_string(k));
  b.card.set_frame_rate(60);
  b.stats = *DefaultStatsLayout(joints, BodyFrame::kBodyFrame);
  StatsToProto(b.stats, b.card.mutable_normalization());
  torch::manual_seed(1);
  b.network = *CreateNetwork(a);
  b.network->module()->eval();
  return b;
}

// One step = every session receives one 120 Hz frame, then one AdvanceSessions.
void BM_IncrementalStep(benchmark::State& state) {
  SetIntraOpThreads(static_cast<int>(state.range(1)));
  static const ModelBundle bundle = Reference();
  auto model = *StreamingModel::Create(bundle);
  const int n = static_cast<int>(state.range(0));
  std::vector<std::unique_ptr<StreamSession>> sessions;
  std::vector<StreamSession*> pointers;
  for (int i = 0; i < n; ++i) {
    sessions.push_back(std::make_unique<StreamSession>(model, 120.0));
    pointers.push_back(sessions.back().get());
  }
  std::vector<float> frame(31 * 3);
  std::vector<int> labels;
  std::vector<float> conf;
  int64_t t = 0;
  auto step = [&] {
    for (auto& s : sessions) {
      for (size_t v = 0; v < frame.size(); ++v) frame[v] = static_cast<float>((t * 7 + v) % 13);
      s->Push(frame);
    }
    if (const absl::Status status = AdvanceSessions(pointers); !status.ok()) {
      state.SkipWithError(std::string(status.message()).c_str());
    }
    for (auto& s : sessions) s->TakeFinal(&labels, &conf);
    ++t;
  };
  for (int i = 0; i < 400; ++i) step();  // past the lookahead: steady state
  for (auto _ : state) step();
  const double frames = static_cast<double>(state.iterations()) * n;
  state.counters["us_per_frame"] = benchmark::Counter(frames, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["sessions_at_120Hz"] = benchmark::Counter(frames / 120.0, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_IncrementalStep)->ArgNames({"sessions", "threads"})->ArgsProduct({{1, 64, 256, 1024}, {1, 2}})->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// The end of streams that end together (a take's end, a capture stopped):
// Finish() makes a lookahead of padding columns ready in every layer at once.
// Unbounded (StepBound::kEverything) one step computes all of them; bounded
// (kOneSlice, what the server does) a step computes at most a slice's
// columns per layer and the flush takes several steps. The time is the
// largest single step (what every other session's labels wait for);
// counters: the flush's steps and its total time.
void BM_EndOfStreamFlush(benchmark::State& state) {
  SetIntraOpThreads(1);
  static const ModelBundle bundle = Reference();
  auto model = *StreamingModel::Create(bundle);
  const int n = static_cast<int>(state.range(0));
  const StepBound bound = state.range(1) == 0 ? StepBound::kEverything : StepBound::kOneSlice;
  std::vector<float> frame(31 * 3);
  std::vector<int> labels;
  std::vector<float> conf;
  double steps = 0, total = 0;
  for (auto _ : state) {
    std::vector<std::unique_ptr<StreamSession>> sessions;
    std::vector<StreamSession*> pointers;
    for (int i = 0; i < n; ++i) {
      sessions.push_back(std::make_unique<StreamSession>(model, 120.0));
      pointers.push_back(sessions.back().get());
    }
    for (int64_t t = 0; t < 400; ++t) {  // 4-frame messages, past the lookahead
      for (auto& s : sessions) {
        for (int k = 0; k < 4; ++k) {
          for (size_t v = 0; v < frame.size(); ++v) frame[v] = static_cast<float>((t * 7 + k + v) % 13);
          s->Push(frame);
        }
      }
      if (!AdvanceSessions(pointers, bound).ok()) state.SkipWithError("step failed");
      for (auto& s : sessions) s->TakeFinal(&labels, &conf);
    }
    for (auto& s : sessions) s->Finish();
    double largest = 0;
    while (pointers.front()->has_ready_columns()) {
      const auto start = std::chrono::steady_clock::now();
      if (!AdvanceSessions(pointers, bound).ok()) state.SkipWithError("step failed");
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      largest = std::max(largest, seconds);
      total += seconds;
      ++steps;
      for (auto& s : sessions) s->TakeFinal(&labels, &conf);
    }
    state.SetIterationTime(largest);
  }
  state.counters["flush_steps"] = steps / static_cast<double>(state.iterations());
  state.counters["flush_ms"] = 1e3 * total / static_cast<double>(state.iterations());
}
BENCHMARK(BM_EndOfStreamFlush)->ArgNames({"sessions", "bounded"})->ArgsProduct({{64, 333}, {0, 1}})->UseManualTime()
    ->Iterations(3)->Unit(benchmark::kMillisecond);

// The naive alternative: per new model frame, a full forward over the
// window of 243 + 121 frames that the newly final frame depends on.
void BM_WindowRecompute(benchmark::State& state) {
  SetIntraOpThreads(2);
  static const ModelBundle bundle = Reference();
  torch::InferenceMode guard;
  torch::Tensor window = torch::rand({1, 3, 31, 243 + 121});
  for (auto _ : state) {
    torch::Tensor y = bundle.network->Forward(window, {});
    benchmark::DoNotOptimize(y.data_ptr<float>());
  }
  // One forward per model frame = two 120 Hz input frames.
  state.counters["us_per_frame"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * 2, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["sessions_at_120Hz"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * 2 / 120.0, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_WindowRecompute)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace dtfcn

BENCHMARK_MAIN();

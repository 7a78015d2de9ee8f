// DTFCN inference speed against the machine's GEMM throughput, same run.
//   build/tests/bench/nets_bench [--benchmark_filter=...]
// Reports ms per forward of a 1500-frame, 31-joint take (w=3, C=128,
// K=10) with 1 and 2 intra-op threads, the model's FLOPs and GFLOP/s, and
// a 2048^2 fp32 GEMM through the same BLAS for comparison. BM_Batched asks
// whether dynamic batching of concurrent requests would pay on CPU: B takes
// in one forward vs the same B takes one after another.
#include <torch/torch.h>

#include "benchmark/benchmark.h"
#include "model/nets/networks.h"

namespace dtfcn {
namespace {

v1::ArchitectureConfig Reference(const std::string& name) {
  v1::ArchitectureConfig c;
  c.set_name(name);
  c.set_num_joints(31);
  c.set_num_classes(10);
  if (!CompleteArchitecture(&c).ok()) std::abort();
  return c;
}

void BM_Gemm(benchmark::State& state) {
  SetIntraOpThreads(static_cast<int>(state.range(0)));
  const int64_t n = 2048;
  torch::Tensor a = torch::rand({n, n}), b = torch::rand({n, n}), c = torch::empty({n, n});
  for (auto _ : state) {
    torch::mm_out(c, a, b);
    benchmark::DoNotOptimize(c.data_ptr<float>());
  }
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * n * n * n * static_cast<double>(state.iterations()) / 1e9,
                                                 benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Gemm)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_Forward(benchmark::State& state, const std::string& arch) {
  SetIntraOpThreads(static_cast<int>(state.range(0)));
  const int64_t frames = 1500;
  const v1::ArchitectureConfig config = Reference(arch);
  torch::manual_seed(1);
  auto net = *CreateNetwork(config);
  net->module()->eval();
  torch::InferenceMode guard;
  torch::Tensor x = torch::rand({1, 3, 31, frames});
  for (int i = 0; i < 3; ++i) net->Forward(x, {});  // warm-up (oneDNN primitive creation)
  for (auto _ : state) {
    torch::Tensor y = net->Forward(x, {});
    benchmark::DoNotOptimize(y.data_ptr<float>());
  }
  const double flops = static_cast<double>(ForwardFlops(config, frames));
  state.counters["MFLOP"] = flops / 1e6;
  state.counters["GFLOP/s"] = benchmark::Counter(flops * static_cast<double>(state.iterations()) / 1e9,
                                                 benchmark::Counter::kIsRate);
}
BENCHMARK_CAPTURE(BM_Forward, dtfcn, std::string("dtfcn"))
    ->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// threads x batch: per-take time of B takes in one [B, 3, J, T] forward
// ("batched") and of B forwards of one take each ("one_by_one").
void BM_Batched(benchmark::State& state, bool batched) {
  SetIntraOpThreads(static_cast<int>(state.range(0)));
  const int64_t frames = 1500, batch = state.range(1);
  const v1::ArchitectureConfig config = Reference("dtfcn");
  torch::manual_seed(1);
  auto net = *CreateNetwork(config);
  net->module()->eval();
  torch::InferenceMode guard;
  torch::Tensor many = torch::rand({batch, 3, 31, frames});
  for (int i = 0; i < 3; ++i) net->Forward(many, {});
  for (auto _ : state) {
    if (batched) {
      benchmark::DoNotOptimize(net->Forward(many, {}).data_ptr<float>());
    } else {
      for (int64_t b = 0; b < batch; ++b) benchmark::DoNotOptimize(net->Forward(many.narrow(0, b, 1), {}).data_ptr<float>());
    }
  }
  state.counters["takes/s"] =
      benchmark::Counter(static_cast<double>(batch * static_cast<int64_t>(state.iterations())), benchmark::Counter::kIsRate);
}
BENCHMARK_CAPTURE(BM_Batched, batched, true)
    ->ArgNames({"threads", "batch"})->ArgsProduct({{1, 2}, {2, 4, 8}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Batched, one_by_one, false)
    ->ArgNames({"threads", "batch"})->ArgsProduct({{1, 2}, {2, 4, 8}})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace dtfcn

BENCHMARK_MAIN();

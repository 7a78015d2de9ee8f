// Data-layer throughput: BVH parsing (MB/s) on CMU 01_01.bvh beside C3D
// parsing (MB/s) on Vicon.c3d and AMC reading (MB/s, with its forward
// kinematics) on CMU 16_15_walk.amc beside BVH reading with forward kinematics,
// forward kinematics (frames/s), synthetic take generation and motion-image
// encoding.
//   build/tests/bench/io_bench
#include <string>

#include "benchmark/benchmark.h"
#include "model/encode/encode.h"
#include "model/io/bvh.h"
#include "model/io/c3d.h"
#include "model/io/kinematics.h"
#include "model/io/motion_file.h"
#include "model/synth/synth.h"
#include "model/util/file_util.h"
#include "model/util/sha256.h"

namespace dtfcn {
namespace {

const std::string& ReadOrDie(const std::string& path) {
  auto read = ReadFile(path);
  if (!read.ok()) {
    fprintf(stderr, "%s\n", std::string(read.status().message()).c_str());
    std::abort();
  }
  return *new std::string(*std::move(read));
}

const std::string& CmuText() {
  static const std::string& text = ReadOrDie(std::string(DTFCN_TEST_BVH_DIR) + "/01_01.bvh");
  return text;
}

void BM_ParseBvh(benchmark::State& state) {
  const std::string& text = CmuText();
  for (auto _ : state) {
    auto clip = ParseBvh(text, "01_01.bvh");
    benchmark::DoNotOptimize(clip);
  }
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(text.size()));
}
BENCHMARK(BM_ParseBvh)->Unit(benchmark::kMillisecond);

// The whole file: header, parameters, 580 frames of 51 points; its 38 analog
// channels (two thirds of the bytes) are skipped, and count in the MB/s.
void BM_ParseC3d(benchmark::State& state) {
  static const std::string& bytes = ReadOrDie(std::string(DTFCN_TEST_C3D_DIR) + "/Vicon.c3d");
  for (auto _ : state) {
    auto file = ParseC3d(bytes, "Vicon.c3d");
    if (!file.ok()) std::abort();
    benchmark::DoNotOptimize(file);
  }
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(bytes.size()));
  // The bytes actually decoded: X, Y, Z and residual of every point in every frame.
  state.counters["point_bytes_per_second"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * 580 * 51 * 16, benchmark::Counter::kIsRate,
                         benchmark::Counter::kIs1024);
}
BENCHMARK(BM_ParseC3d)->Unit(benchmark::kMillisecond);

// A whole take as a reader hands it on, joint positions and all: the AMC
// (arg 0: CMU 16_15_walk.amc, with 16.asf) and, for the same work on the
// other format, the BVH (arg 1: CMU 01_01.bvh) parsed and put through forward
// kinematics. MB/s of the take's own file.
void BM_ReadTake(benchmark::State& state) {
  static const std::string& amc = ReadOrDie(std::string(DTFCN_TEST_CMU_DIR) + "/amc/16_15_walk.amc");
  static const std::string& asf = ReadOrDie(std::string(DTFCN_TEST_CMU_DIR) + "/amc/16.asf");
  const bool is_amc = state.range(0) == 0;
  const std::string& bytes = is_amc ? amc : CmuText();
  int64_t frames = 0;
  for (auto _ : state) {
    auto motion = is_amc ? ParseAmcMotion(amc, asf, "16_15_walk.amc", "16.asf")
                         : ParseMotion(bytes, MotionFormat::kBvh, "01_01.bvh");
    if (!motion.ok()) std::abort();
    frames += motion->num_frames;
    benchmark::DoNotOptimize(motion);
  }
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(bytes.size()));
  state.counters["frames_per_second"] = benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsRate);
  state.SetLabel(is_amc ? "AMC + ASF" : "BVH");
}
BENCHMARK(BM_ReadTake)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// The fingerprint `dtfcn ingest` records for every take: the same BVH file
// through the portable code (arg 0) and through the CPU's SHA instructions
// where it has them (arg 1).
void BM_Sha256(benchmark::State& state) {
  const std::string& bytes = CmuText();
  const auto implementation = state.range(0) == 0 ? Sha256::Implementation::kPortable : Sha256::Implementation::kFastest;
  for (auto _ : state) {
    Sha256 hash(implementation);
    hash.Update(bytes);
    benchmark::DoNotOptimize(hash.Digest());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(bytes.size()));
  state.SetLabel(state.range(0) == 0 ? "portable" : Sha256::HardwareAccelerated() ? "SHA instructions" : "portable (no SHA instructions)");
}
BENCHMARK(BM_Sha256)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_ForwardKinematics(benchmark::State& state) {
  auto clip = ParseBvh(CmuText(), "01_01.bvh");
  for (auto _ : state) {
    auto motion = ForwardKinematics(*clip);
    benchmark::DoNotOptimize(motion);
  }
  state.SetItemsProcessed(state.iterations() * clip->num_frames);  // frames
  state.counters["joints"] = static_cast<double>(clip->skeleton.joints.size());
}
BENCHMARK(BM_ForwardKinematics)->Unit(benchmark::kMillisecond);

void BM_WriteBvh(benchmark::State& state) {
  auto clip = ParseBvh(CmuText(), "01_01.bvh");
  int64_t bytes = 0;
  for (auto _ : state) {
    std::string text = WriteBvh(*clip);
    bytes += static_cast<int64_t>(text.size());
    benchmark::DoNotOptimize(text);
  }
  state.SetBytesProcessed(bytes);
}
BENCHMARK(BM_WriteBvh)->Unit(benchmark::kMillisecond);

void BM_SynthesizeSequence(benchmark::State& state) {
  SynthOptions options;
  int64_t frames = 0;
  int index = 0;
  for (auto _ : state) {
    auto seq = SynthesizeSequence(options, index++ % 70);
    frames += seq->clip.num_frames;
    benchmark::DoNotOptimize(seq);
  }
  state.SetItemsProcessed(frames);
}
BENCHMARK(BM_SynthesizeSequence)->Unit(benchmark::kMillisecond);

void BM_EncodeMotion(benchmark::State& state) {
  auto motion = ForwardKinematics(*ParseBvh(CmuText(), "01_01.bvh"));
  auto layout = DefaultStatsLayout(motion->joint_names, BodyFrame::kBodyFrame);
  const Motion* motions[] = {&*motion};
  auto stats = FitNormalization(motions, *layout);
  for (auto _ : state) {
    Motion at_model_rate = ResampleMotion(*motion, 60.0);
    MotionImage image = EncodeMotion(at_model_rate, *stats);
    benchmark::DoNotOptimize(image);
  }
  state.SetItemsProcessed(state.iterations() * motion->num_frames);
}
BENCHMARK(BM_EncodeMotion)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace dtfcn

BENCHMARK_MAIN();

// The segmentation networks: DTFCN (Cheema et al. 2018) and the baselines of
// the paper's Table 1 (ED-TCN, WaveNet-style causal TCN, TDNN, LSTM).
// All map a motion image [N, 3, J, T] to per-frame logits [N, K, T].
//
// This header names LibTorch types only by forward declaration; include
// <torch/torch.h> in the .cc that calls Forward().
#ifndef DTFCN_MODEL_NETS_NETWORKS_H_
#define DTFCN_MODEL_NETS_NETWORKS_H_

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "dtfcn/v1/model.pb.h"

namespace at {
class Tensor;
struct Generator;
}
namespace torch::nn {
class Module;
}

namespace dtfcn {

// Geometry of one convolution in time: its width and dilation, and the
// frames of zero-padded context before and after an output frame.
struct ConvGeometry {
  int64_t width, dilation, before, after;
};

// Frames of input context one output frame depends on (-1: unbounded).
struct FrameContext {
  int64_t before = 0, after = 0;
};

class Network;

// One architecture, with everything the rest of the product asks of it. The
// registry, Architectures(), is the one place an architecture is named:
// adding one is a module in networks.cc and an entry in its table.
struct Architecture {
  const char* name;
  const char* summary;  // one line, for help texts and docs
  int kernel_width, channels, num_layers;  // the defaults of unset (zero) fields
  // Whether the frame-by-frame engine (model/stream) can run it: its Network
  // hands out StreamingLayers().
  bool streams;
  // Checks the architecture's own hyper-parameter ranges (the common ones
  // are checked before) and gives the context of one output frame.
  absl::StatusOr<FrameContext> (*context)(const v1::ArchitectureConfig& config);
  // Its learnt parameters, counted from the config (nothing is built).
  int64_t (*parameters)(const v1::ArchitectureConfig& config);
  // Analytic multiply-add count x 2 of one forward pass over `frames` frames.
  int64_t (*flops)(const v1::ArchitectureConfig& config, int64_t frames);
  // Builds the module (LibTorch may throw; CreateNetwork catches).
  std::unique_ptr<Network> (*create)(const v1::ArchitectureConfig& config);
};

// The name of the architecture an unset ArchitectureConfig.name means.
inline constexpr char kDefaultArchitecture[] = "dtfcn";

// Every registered architecture, in a fixed order.
const std::vector<Architecture>& Architectures();
// The registered names, in the same order.
const std::vector<std::string>& ArchitectureNames();
// The architecture called `name` ("" means kDefaultArchitecture), or
// INVALID_ARGUMENT "unknown architecture 'x' (known: ...)".
absl::StatusOr<const Architecture*> FindArchitecture(const std::string& name);

// Fills unset (zero) hyper-parameters with the architecture's defaults and
// the derived fields (receptive field, lookahead, parameter count), and
// checks ranges. num_joints and num_classes must be set by the caller.
// Builds nothing: the parameter count is the architecture's formula.
absl::Status CompleteArchitecture(v1::ArchitectureConfig* config);

// Bytes training keeps per parameter: the weight, its gradient and Adam's
// two moment estimates, 4 floats.
inline constexpr int64_t kTrainingBytesPerParameter = 16;

// RESOURCE_EXHAUSTED when a completed config has more than `max_parameters`
// (0 = no limit), naming the count, the memory its training holds and
// `budget_name` (the flag an operator raises).
absl::Status CheckParameterBudget(const v1::ArchitectureConfig& config, int64_t max_parameters,
                                  const std::string& budget_name);

// Whole frames at `rate` in `seconds`, rounded down (0.5 s at 60 Hz is 30
// frames, whatever the rounding of the product).
int64_t WholeFrames(double seconds, double rate);

// Turns max_lookahead_seconds into max_lookahead_frames at `model_rate`
// (rounded down); INVALID_ARGUMENT for a negative or absurd budget, or for
// both fields set and disagreeing. A config without seconds is unchanged.
absl::Status ResolveLookaheadBudget(v1::ArchitectureConfig* config, double model_rate);

// Analytic multiply-add count x 2 of one forward pass over T frames.
int64_t ForwardFlops(const v1::ArchitectureConfig& config, int64_t frames);

// One layer of a network as the streaming engine runs it: a convolution in
// time (the first one spans every joint and coordinate), then `activation`.
// The tensors belong to the network and live as long as it does.
struct StreamingLayer {
  enum class Activation { kRelu, kNormalizedRelu, kNone };
  ConvGeometry geometry;
  Activation activation;
  const at::Tensor* weight;  // [out, in..., width]
  const at::Tensor* bias;    // [out]
};

class Network {
 public:
  virtual ~Network() = default;
  // x: [N, 3, J, T] float. mask: [N, 1, T] with 1 for real frames and 0 for
  // padding, or an undefined tensor when every frame is real. Padded frames
  // are zeroed after every layer, so a padded sequence's outputs on its real
  // frames equal those it gets alone. Returns logits [N, K, T].
  virtual at::Tensor Forward(const at::Tensor& x, const at::Tensor& mask) = 0;
  // The same, and the last hidden layer (the classifier's input) [N, C, T]
  // in `hidden`, where novelty scores look (model/eval/novelty.h).
  virtual at::Tensor ForwardWithHidden(const at::Tensor& x, const at::Tensor& mask, at::Tensor* hidden) = 0;
  // The module tree, for optimisers and (de)serialisation.
  virtual std::shared_ptr<torch::nn::Module> module() = 0;
  // The layers in order, if the architecture streams; empty otherwise.
  virtual std::vector<StreamingLayer> StreamingLayers() { return {}; }
  const v1::ArchitectureConfig& config() const { return config_; }

 protected:
  explicit Network(v1::ArchitectureConfig config) : config_(std::move(config)) {}
  v1::ArchitectureConfig config_;
};

// Builds the network named by config.name (after CompleteArchitecture).
// INVALID_ARGUMENT for an unknown name or bad hyper-parameters,
// RESOURCE_EXHAUSTED if it does not fit in memory.
absl::StatusOr<std::unique_ptr<Network>> CreateNetwork(v1::ArchitectureConfig config);

// Parameters of a built network (what Architecture::parameters predicts).
int64_t CountParameters(Network& network);

// relu(x) / (max over dimension 1 of relu(x) + 1e-5): per frame over the
// channels of [N, C, T], per row over the columns of [rows, C] (Lea et al. 2017).
at::Tensor NormalizedRelu(const at::Tensor& x);

// Draws every weight and bias of `network` afresh from `generator`, with
// the distributions and in the order LibTorch's constructors draw them from
// its global generator: a network built after torch::manual_seed(s) and one
// built anyhow, then initialised from a generator seeded with s, are equal
// bit for bit. Training uses it, so no fold borrows the global generator.
void InitializeWeights(Network& network, at::Generator& generator);

// Sets every parameter and buffer of `to` to `from`'s (fine-tuning starts
// from a published model). FAILED_PRECONDITION naming the first tensor whose
// name or shape differs: the two must be built from one architecture config.
absl::Status CopyWeights(Network& from, Network& to);

// While one lives, dropout in this thread's Forward() calls draws from
// `generator` instead of LibTorch's global generator, so that each training
// job owns its random stream and concurrent jobs stay reproducible.
class ScopedDropoutGenerator {
 public:
  explicit ScopedDropoutGenerator(at::Generator* generator);
  ~ScopedDropoutGenerator();
  ScopedDropoutGenerator(const ScopedDropoutGenerator&) = delete;
  ScopedDropoutGenerator& operator=(const ScopedDropoutGenerator&) = delete;

 private:
  at::Generator* previous_;
};

// Threads per forward pass for this process: LibTorch's intra-op pool and,
// if it is OpenBLAS, the BLAS (which LibTorch leaves at all cores).
void SetIntraOpThreads(int threads);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_NETS_NETWORKS_H_

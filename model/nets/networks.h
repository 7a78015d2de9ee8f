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

// Architecture names accepted by CreateNetwork.
const std::vector<std::string>& ArchitectureNames();

// Fills unset (zero) hyper-parameters with the architecture's defaults and
// the derived fields (receptive field, lookahead, parameter count), and
// checks ranges. num_joints and num_classes must be set by the caller.
absl::Status CompleteArchitecture(v1::ArchitectureConfig* config);

// Analytic multiply-add count x 2 of one forward pass over T frames.
int64_t ForwardFlops(const v1::ArchitectureConfig& config, int64_t frames);

// Geometry of each DTFCN convolution (the spatial layer first, then the
// dilated ones): frames of zero-padded context before and after an output
// frame, and the dilation. Their sum of `after` is the lookahead.
struct ConvGeometry {
  int64_t width, dilation, before, after;
};
std::vector<ConvGeometry> DtfcnGeometry(const v1::ArchitectureConfig& config);

class Network {
 public:
  virtual ~Network() = default;
  // x: [N, 3, J, T] float. mask: [N, 1, T] with 1 for real frames and 0 for
  // padding, or an undefined tensor when every frame is real. Padded frames
  // are zeroed after every layer, so a padded sequence's outputs on its real
  // frames equal those it gets alone. Returns logits [N, K, T].
  virtual at::Tensor Forward(const at::Tensor& x, const at::Tensor& mask) = 0;
  // The module tree, for optimisers and (de)serialisation.
  virtual std::shared_ptr<torch::nn::Module> module() = 0;
  const v1::ArchitectureConfig& config() const { return config_; }

 protected:
  explicit Network(v1::ArchitectureConfig config) : config_(std::move(config)) {}
  v1::ArchitectureConfig config_;
};

// Builds the network named by config.name (after CompleteArchitecture).
// INVALID_ARGUMENT for an unknown name or bad hyper-parameters.
absl::StatusOr<std::unique_ptr<Network>> CreateNetwork(v1::ArchitectureConfig config);

int64_t CountParameters(Network& network);

// Guards LibTorch's global random generator where code seeds it and draws
// from it in one piece (weight initialisation under a seed).
std::mutex& GlobalGeneratorMutex();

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

#include "model/nets/networks.h"

#include <dlfcn.h>
#include <torch/torch.h>

#include <cmath>
#include <mutex>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "model/util/allocator.h"
#include "model/util/status_macros.h"
#include "torch/arg.h"

namespace dtfcn {
namespace {

namespace F = torch::nn::functional;
using torch::Tensor;

// Zero "same" padding of a kernel of width w and dilation d: the frames of
// context before and after each output frame.
struct Context {
  int64_t before;
  int64_t after;
};
Context SameContext(int64_t w, int64_t d) {
  const int64_t total = d * (w - 1);
  return {total / 2, total - total / 2};
}

Tensor PadTime(const Tensor& x, Context c) {
  if (c.before == 0 && c.after == 0) return x;
  return F::pad(x, F::PadFuncOptions({c.before, c.after}));
}

Tensor ApplyMask(const Tensor& x, const Tensor& mask) { return mask.defined() ? x * mask : x; }

// The generator dropout draws from on this thread (ScopedDropoutGenerator),
// or null for LibTorch's global one.
thread_local at::Generator* dropout_generator = nullptr;

// Inverted dropout, the same draws as torch::dropout (a Bernoulli mask over
// an empty_like tensor), but from this thread's generator, so that
// concurrent training jobs each see their own reproducible masks.
Tensor Dropout(const Tensor& x, double p, bool training) {
  if (!training || p <= 0) return x;
  at::Generator generator =
      dropout_generator != nullptr ? *dropout_generator : at::detail::getDefaultCPUGenerator();
  Tensor keep = torch::empty_like(x).bernoulli_(1 - p, generator);
  return x * keep / (1 - p);
}

// A 1-D convolution with "same" zero padding in time (asymmetric for even widths).
class SameConv1dImpl : public torch::nn::Module {
 public:
  SameConv1dImpl(int64_t in, int64_t out, int64_t w, int64_t d) : SameConv1dImpl(in, out, w, d, SameContext(w, d)) {}
  // With the zero padding given (`context` must add up to d * (w - 1)).
  SameConv1dImpl(int64_t in, int64_t out, int64_t w, int64_t d, Context context) : context_(context) {
    auto options = torch::nn::Conv1dOptions(in, out, w).dilation(d);
    // Symmetric padding goes into the convolution itself (no extra copy).
    symmetric_ = context_.before == context_.after;
    if (symmetric_) options.padding(context_.before);
    conv_ = register_module("conv", torch::nn::Conv1d(options));
  }
  Tensor forward(const Tensor& x) { return conv_(symmetric_ ? x : PadTime(x, context_)); }
  const torch::nn::Conv1d& conv() const { return conv_; }

 private:
  Context context_;
  bool symmetric_ = true;
  torch::nn::Conv1d conv_{nullptr};
};
TORCH_MODULE(SameConv1d);

// ----------------------------------------------------------------- DTFCN

// Hyper-parameters of a DTFCN (Cheema et al. 2018): a spatial convolution
// over all joints, num_layers dilated temporal convolutions (dilations
// w, w^2, ...), a per-frame classifier.
struct DtfcnOptions {
  DtfcnOptions(int64_t num_joints, int64_t num_classes) : num_joints_(num_joints), num_classes_(num_classes) {}
  TORCH_ARG(int64_t, num_joints);
  TORCH_ARG(int64_t, num_classes);
  TORCH_ARG(int64_t, channels) = 128;
  TORCH_ARG(int64_t, kernel_width) = 3;
  TORCH_ARG(int64_t, num_layers) = 4;
  TORCH_ARG(double, dropout) = 0;
  // Lookahead budget: at most this many frames of future context in all
  // (0 = causal, labels without delay); -1 = "same" padding in every layer.
  TORCH_ARG(int64_t, max_lookahead) = -1;
};

DtfcnOptions DtfcnOptionsOf(const v1::ArchitectureConfig& c, bool causal) {
  const int64_t budget = causal ? 0 : c.has_max_lookahead_frames() ? c.max_lookahead_frames() : -1;
  return DtfcnOptions(c.num_joints(), c.num_classes())
      .channels(c.channels())
      .kernel_width(c.kernel_width())
      .num_layers(c.num_layers())
      .dropout(c.dropout())
      .max_lookahead(budget);
}

// The spatial layer first, then the dilated ones; the sum of `after` is the
// lookahead. Every layer keeps its width d * (w - 1), so the receptive field
// does not depend on the budget. The budget goes to the finest layers first:
// each keeps its symmetric window while the budget lasts (the near future
// tells a boundary's exact frame), the coarser ones then look only back.
std::vector<ConvGeometry> DtfcnGeometry(const DtfcnOptions& o) {
  std::vector<ConvGeometry> layers;
  int64_t budget = o.max_lookahead();
  int64_t d = 1;
  for (int64_t l = 0; l <= o.num_layers(); ++l, d *= o.kernel_width()) {
    const Context same = SameContext(o.kernel_width(), d);
    const int64_t after = budget < 0 ? same.after : std::min(same.after, budget);
    if (budget >= 0) budget -= after;
    layers.push_back({o.kernel_width(), d, d * (o.kernel_width() - 1) - after, after});
  }
  return layers;
}

class DtfcnImpl : public torch::nn::Module {
 public:
  explicit DtfcnImpl(const DtfcnOptions& o) : options_(o), geometry_(DtfcnGeometry(o)) {
    const int64_t w = o.kernel_width();
    const ConvGeometry& first = geometry_.front();
    auto spatial = torch::nn::Conv2dOptions(3, o.channels(), {o.num_joints(), w});
    first_symmetric_ = first.before == first.after;
    if (first_symmetric_) spatial.padding({0, first.before});
    spatial_ = register_module("spatial", torch::nn::Conv2d(spatial));
    for (int64_t l = 0; l < o.num_layers(); ++l) {
      const ConvGeometry& g = geometry_[l + 1];
      temporal_.push_back(register_module(absl::StrCat("temporal", l),
                                          SameConv1d(o.channels(), o.channels(), w, g.dilation, Context{g.before, g.after})));
    }
    classifier_ = register_module("classifier",
                                  torch::nn::Conv1d(torch::nn::Conv1dOptions(o.channels(), o.num_classes(), 1)));
  }

  // The last hidden layer [N, C, T]: the classifier's input.
  Tensor features(const Tensor& x, const Tensor& mask) {
    const ConvGeometry& first = geometry_.front();
    Tensor h = spatial_(first_symmetric_ ? x : PadTime(x, {first.before, first.after}));
    h = ApplyMask(torch::relu(h.squeeze(2)), mask);
    for (size_t l = 0; l < temporal_.size(); ++l) {
      h = Dropout(h, options_.dropout(), is_training());
      h = temporal_[l](h);
      h = l + 1 == temporal_.size() ? NormalizedRelu(h) : torch::relu(h);
      h = ApplyMask(h, mask);
    }
    return h;
  }
  Tensor classify(const Tensor& h) { return classifier_(h); }

  // The same layers as forward(), for the frame-by-frame engine.
  std::vector<StreamingLayer> streaming_layers() const {
    using Activation = StreamingLayer::Activation;
    std::vector<StreamingLayer> layers = {{geometry_[0], Activation::kRelu, &spatial_->weight, &spatial_->bias}};
    for (size_t l = 0; l < temporal_.size(); ++l) {
      const torch::nn::Conv1d& conv = temporal_[l]->conv();
      layers.push_back({geometry_[l + 1], l + 1 == temporal_.size() ? Activation::kNormalizedRelu : Activation::kRelu,
                        &conv->weight, &conv->bias});
    }
    layers.push_back({{1, 1, 0, 0}, Activation::kNone, &classifier_->weight, &classifier_->bias});
    return layers;
  }

 private:
  DtfcnOptions options_;
  std::vector<ConvGeometry> geometry_;
  bool first_symmetric_ = true;
  torch::nn::Conv2d spatial_{nullptr};
  std::vector<SameConv1d> temporal_;
  torch::nn::Conv1d classifier_{nullptr};
};
TORCH_MODULE(Dtfcn);

template <bool kCausal>
absl::StatusOr<FrameContext> DtfcnContext(const v1::ArchitectureConfig& c) {
  const int64_t w = c.kernel_width();
  if (w < 2 || w > 5) return absl::InvalidArgumentError(absl::StrCat("dtfcn kernel_width must be 2..5, got ", w));
  if (c.num_layers() < 1 || c.num_layers() > 6) return absl::InvalidArgumentError("dtfcn num_layers must be 1..6");
  FrameContext context;
  for (const ConvGeometry& g : DtfcnGeometry(DtfcnOptionsOf(c, kCausal))) {
    context.before += g.before;
    context.after += g.after;
  }
  return context;
}

// Weights and biases of a convolution from `in` to `out` channels over `taps` inputs each.
int64_t ConvParameters(int64_t in, int64_t out, int64_t taps) { return in * out * taps + out; }

int64_t DtfcnParameters(const v1::ArchitectureConfig& c) {
  const int64_t j = c.num_joints(), k = c.num_classes(), ch = c.channels(), w = c.kernel_width();
  return ConvParameters(3, ch, j * w) + c.num_layers() * ConvParameters(ch, ch, w) + ConvParameters(ch, k, 1);
}

int64_t DtfcnFlops(const v1::ArchitectureConfig& c, int64_t t) {
  const int64_t j = c.num_joints(), k = c.num_classes(), ch = c.channels(), w = c.kernel_width();
  return 2 * t * (ch * 3 * j * w + c.num_layers() * ch * ch * w + k * ch);
}

// ---------------------------------------------------------------- ED-TCN

// Encoder-decoder TCN (Lea et al. 2017): two conv + normalized ReLU + max-pool
// stages, two upsample + conv stages, then a per-frame classifier.
class EdTcnImpl : public torch::nn::Module {
 public:
  explicit EdTcnImpl(const v1::ArchitectureConfig& c) {
    const int64_t in = 3 * int64_t{c.num_joints()};
    const int64_t c1 = c.channels(), c2 = c.channels() * 3 / 2, k = c.kernel_width();
    enc1_ = register_module("enc1", SameConv1d(in, c1, k, 1));
    enc2_ = register_module("enc2", SameConv1d(c1, c2, k, 1));
    dec1_ = register_module("dec1", SameConv1d(c2, c2, k, 1));
    dec2_ = register_module("dec2", SameConv1d(c2, c1, k, 1));
    out_ = register_module("classifier", torch::nn::Conv1d(torch::nn::Conv1dOptions(c1, c.num_classes(), 1)));
    dropout_ = c.dropout();
  }

  Tensor features(const Tensor& x, Tensor mask) {
    const int64_t n = x.size(0), t = x.size(3);
    Tensor h = x.reshape({n, -1, t});
    // Pooling twice needs a length divisible by 4: pad with masked zeros.
    const int64_t padded = (t + 3) / 4 * 4;
    if (!mask.defined()) mask = torch::ones({n, 1, t}, x.options());
    if (padded != t) {
      h = PadTime(h, {0, padded - t});
      mask = PadTime(mask, {0, padded - t});
    }
    Tensor mask2 = F::max_pool1d(mask, F::MaxPool1dFuncOptions(2));
    Tensor mask4 = F::max_pool1d(mask2, F::MaxPool1dFuncOptions(2));
    auto drop = [&](const Tensor& v) { return Dropout(v, dropout_, is_training()); };
    h = drop(NormalizedRelu(enc1_(h)) * mask);
    h = F::max_pool1d(h, F::MaxPool1dFuncOptions(2));
    h = drop(NormalizedRelu(enc2_(h)) * mask2);
    h = F::max_pool1d(h, F::MaxPool1dFuncOptions(2)) * mask4;
    h = h.repeat_interleave(2, /*dim=*/2);
    h = drop(NormalizedRelu(dec1_(h)) * mask2);
    h = h.repeat_interleave(2, /*dim=*/2);
    h = NormalizedRelu(dec2_(h)) * mask;
    return h.narrow(2, 0, t);
  }
  Tensor classify(const Tensor& h) { return out_(h); }

 private:
  SameConv1d enc1_{nullptr}, enc2_{nullptr}, dec1_{nullptr}, dec2_{nullptr};
  torch::nn::Conv1d out_{nullptr};
  double dropout_ = 0;
};
TORCH_MODULE(EdTcn);

absl::StatusOr<FrameContext> EdTcnContext(const v1::ArchitectureConfig& c) {
  const int64_t w = c.kernel_width();
  if (w < 2 || w > 101) return absl::InvalidArgumentError("ed_tcn kernel_width must be 2..101");
  // Convolutions at full, half, half and full resolution, plus the pooling windows.
  const Context ctx = SameContext(w, 1);
  return FrameContext{ctx.before * (1 + 2 + 2 + 1) + 3, ctx.after * (1 + 2 + 2 + 1) + 3};
}

int64_t EdTcnParameters(const v1::ArchitectureConfig& c) {
  const int64_t in = 3 * int64_t{c.num_joints()}, c1 = c.channels(), c2 = c1 * 3 / 2, w = c.kernel_width();
  return ConvParameters(in, c1, w) + ConvParameters(c1, c2, w) + ConvParameters(c2, c2, w) + ConvParameters(c2, c1, w) +
         ConvParameters(c1, c.num_classes(), 1);
}

int64_t EdTcnFlops(const v1::ArchitectureConfig& c, int64_t t) {
  const int64_t j = c.num_joints(), k = c.num_classes(), ch = c.channels(), w = c.kernel_width();
  const int64_t c2 = ch * 3 / 2;
  return 2 * t * (3 * j * ch * w + c2 * ch * w / 2 + c2 * c2 * w / 2 + c2 * ch * w + ch * k);
}

// --------------------------------------------------------------- WaveNet

// Causal dilated TCN with gated activations, residual and skip connections
// (van den Oord et al. 2016): dilations 1, 2, 4, ... with kernel width w.
class WaveNetImpl : public torch::nn::Module {
 public:
  explicit WaveNetImpl(const v1::ArchitectureConfig& c) : w_(c.kernel_width()) {
    const int64_t in = 3 * int64_t{c.num_joints()}, ch = c.channels();
    input_ = register_module("input", torch::nn::Conv1d(torch::nn::Conv1dOptions(in, ch, 1)));
    int64_t d = 1;
    for (int l = 0; l < c.num_layers(); ++l, d *= 2) {
      dilations_.push_back(d);
      gates_.push_back(register_module(absl::StrCat("gate", l),
                                       torch::nn::Conv1d(torch::nn::Conv1dOptions(ch, 2 * ch, w_).dilation(d))));
      residuals_.push_back(register_module(absl::StrCat("residual", l),
                                           torch::nn::Conv1d(torch::nn::Conv1dOptions(ch, ch, 1))));
      skips_.push_back(register_module(absl::StrCat("skip", l),
                                       torch::nn::Conv1d(torch::nn::Conv1dOptions(ch, ch, 1))));
    }
    head_ = register_module("head", torch::nn::Conv1d(torch::nn::Conv1dOptions(ch, ch, 1)));
    out_ = register_module("classifier", torch::nn::Conv1d(torch::nn::Conv1dOptions(ch, c.num_classes(), 1)));
  }

  Tensor features(const Tensor& x, const Tensor& mask) {
    const int64_t n = x.size(0), t = x.size(3);
    Tensor h = ApplyMask(input_(x.reshape({n, -1, t})), mask);
    Tensor skip = torch::zeros_like(h);
    for (size_t l = 0; l < gates_.size(); ++l) {
      // Causal: all the context comes from the past.
      Tensor g = gates_[l](PadTime(h, {dilations_[l] * (w_ - 1), 0}));
      auto halves = g.chunk(2, /*dim=*/1);
      Tensor z = torch::tanh(halves[0]) * torch::sigmoid(halves[1]);
      h = ApplyMask(h + residuals_[l](z), mask);
      skip = skip + skips_[l](z);
    }
    return torch::relu(head_(torch::relu(ApplyMask(skip, mask))));
  }
  Tensor classify(const Tensor& h) { return out_(h); }

 private:
  int64_t w_;
  std::vector<int64_t> dilations_;
  torch::nn::Conv1d input_{nullptr}, head_{nullptr}, out_{nullptr};
  std::vector<torch::nn::Conv1d> gates_, residuals_, skips_;
};
TORCH_MODULE(WaveNet);

absl::StatusOr<FrameContext> WaveNetContext(const v1::ArchitectureConfig& c) {
  const int64_t w = c.kernel_width();
  if (w < 2 || w > 5) return absl::InvalidArgumentError("wavenet kernel_width must be 2..5");
  if (c.num_layers() < 1 || c.num_layers() > 14) return absl::InvalidArgumentError("wavenet num_layers must be 1..14");
  FrameContext context;
  for (int l = 0, d = 1; l < c.num_layers(); ++l, d *= 2) context.before += d * (w - 1);
  return context;
}

int64_t WaveNetParameters(const v1::ArchitectureConfig& c) {
  const int64_t in = 3 * int64_t{c.num_joints()}, ch = c.channels(), w = c.kernel_width();
  const int64_t per_layer = ConvParameters(ch, 2 * ch, w) + 2 * ConvParameters(ch, ch, 1);
  return ConvParameters(in, ch, 1) + c.num_layers() * per_layer + ConvParameters(ch, ch, 1) +
         ConvParameters(ch, c.num_classes(), 1);
}

int64_t WaveNetFlops(const v1::ArchitectureConfig& c, int64_t t) {
  const int64_t j = c.num_joints(), k = c.num_classes(), ch = c.channels(), w = c.kernel_width();
  return 2 * t * (3 * j * ch + c.num_layers() * (2 * ch * ch * w + 2 * ch * ch) + ch * ch + ch * k);
}

// ------------------------------------------------------------------ TDNN

// Time-delay network (Waibel et al. 1989; Peddinti et al. 2015 layout):
// frame contexts [-2, 2], {-2, 0, 2}, {-3, 0, 3}, {-4, 0, 4}, then 1x1.
constexpr int kTdnnKernel[] = {5, 3, 3, 3};
constexpr int kTdnnDilation[] = {1, 2, 3, 4};

class TdnnImpl : public torch::nn::Module {
 public:
  explicit TdnnImpl(const v1::ArchitectureConfig& c) : dropout_(c.dropout()) {
    int64_t in = 3 * int64_t{c.num_joints()};
    for (int l = 0; l < 4; ++l) {
      layers_.push_back(register_module(absl::StrCat("layer", l),
                                        SameConv1d(in, c.channels(), kTdnnKernel[l], kTdnnDilation[l])));
      in = c.channels();
    }
    out_ = register_module("classifier", torch::nn::Conv1d(torch::nn::Conv1dOptions(in, c.num_classes(), 1)));
  }

  Tensor features(const Tensor& x, const Tensor& mask) {
    const int64_t n = x.size(0), t = x.size(3);
    Tensor h = x.reshape({n, -1, t});
    for (auto& layer : layers_) {
      h = ApplyMask(torch::relu(layer(h)), mask);
      h = Dropout(h, dropout_, is_training());
    }
    return h;
  }
  Tensor classify(const Tensor& h) { return out_(h); }

 private:
  double dropout_;
  std::vector<SameConv1d> layers_;
  torch::nn::Conv1d out_{nullptr};
};
TORCH_MODULE(Tdnn);

absl::StatusOr<FrameContext> TdnnContext(const v1::ArchitectureConfig&) {
  FrameContext context;
  for (int l = 0; l < 4; ++l) {
    const Context ctx = SameContext(kTdnnKernel[l], kTdnnDilation[l]);
    context.before += ctx.before;
    context.after += ctx.after;
  }
  return context;
}

int64_t TdnnParameters(const v1::ArchitectureConfig& c) {
  int64_t in = 3 * int64_t{c.num_joints()}, count = 0;
  for (int l = 0; l < 4; ++l, in = c.channels()) count += ConvParameters(in, c.channels(), kTdnnKernel[l]);
  return count + ConvParameters(c.channels(), c.num_classes(), 1);
}

int64_t TdnnFlops(const v1::ArchitectureConfig& c, int64_t t) {
  const int64_t j = c.num_joints(), k = c.num_classes(), ch = c.channels();
  return 2 * t * (3 * j * ch * 5 + 3 * ch * ch * 3 + ch * k);
}

// ------------------------------------------------------------------ LSTM

// Stacked one-layer LSTMs with our Dropout between them (what LibTorch's
// multi-layer LSTM does, but drawing from the fold's own generator instead of
// the global one, so that no training borrows a process-wide lock). The first
// layer keeps the name "lstm", so one-layer checkpoints read as before.
class LstmNetImpl : public torch::nn::Module {
 public:
  explicit LstmNetImpl(const v1::ArchitectureConfig& c) : dropout_(c.dropout()) {
    const int64_t dirs = c.bidirectional() ? 2 : 1;
    int64_t in = 3 * int64_t{c.num_joints()};
    for (int l = 0; l < c.num_layers(); ++l, in = c.channels() * dirs) {
      layers_.push_back(register_module(
          l == 0 ? std::string("lstm") : absl::StrCat("lstm", l + 1),
          torch::nn::LSTM(torch::nn::LSTMOptions(in, c.channels()).bidirectional(c.bidirectional()).batch_first(true))));
    }
    out_ = register_module("classifier", torch::nn::Linear(c.channels() * dirs, c.num_classes()));
  }

  Tensor features(const Tensor& x, const Tensor& mask) {
    namespace rnn = torch::nn::utils::rnn;
    const int64_t n = x.size(0), t = x.size(3);
    Tensor seq = x.reshape({n, -1, t}).transpose(1, 2);  // [N, T, 3J]
    Tensor lengths = mask.defined() ? mask.sum({1, 2}).to(torch::kInt64)
                                    : torch::full({n}, t, torch::kInt64);
    // Packing keeps the padding out of the recurrence (both directions).
    rnn::PackedSequence packed = rnn::pack_padded_sequence(seq, lengths, /*batch_first=*/true, /*enforce_sorted=*/false);
    for (size_t l = 0; l < layers_.size(); ++l) {
      if (l > 0) {
        packed = rnn::PackedSequence(Dropout(packed.data(), dropout_, is_training()), packed.batch_sizes(),
                                     packed.sorted_indices(), packed.unsorted_indices());
      }
      packed = std::get<0>(layers_[l]->forward_with_packed_input(packed));
    }
    Tensor h = std::get<0>(rnn::pad_packed_sequence(packed, /*batch_first=*/true, /*padding_value=*/0.0, t));
    return h.transpose(1, 2);  // [N, C, T]
  }
  Tensor classify(const Tensor& h) { return out_(h.transpose(1, 2)).transpose(1, 2); }  // [N, K, T]

 private:
  double dropout_;
  std::vector<torch::nn::LSTM> layers_;
  torch::nn::Linear out_{nullptr};
};
TORCH_MODULE(LstmNet);

absl::StatusOr<FrameContext> LstmContext(const v1::ArchitectureConfig& c) {
  if (c.num_layers() < 1 || c.num_layers() > 4) return absl::InvalidArgumentError("lstm num_layers must be 1..4");
  return FrameContext{-1, c.bidirectional() ? -1 : 0};  // the recurrence reaches back to the first frame
}

int64_t LstmParameters(const v1::ArchitectureConfig& c) {
  const int64_t ch = c.channels(), dirs = c.bidirectional() ? 2 : 1;
  int64_t count = 0, in = 3 * int64_t{c.num_joints()};
  // Per direction: four gates over the input and the hidden state, two bias vectors.
  for (int l = 0; l < c.num_layers(); ++l, in = ch * dirs) count += dirs * 4 * ch * (in + ch + 2);
  return count + ConvParameters(ch * dirs, c.num_classes(), 1);
}

int64_t LstmFlops(const v1::ArchitectureConfig& c, int64_t t) {
  const int64_t j = c.num_joints(), k = c.num_classes(), ch = c.channels();
  const int64_t dirs = c.bidirectional() ? 2 : 1;
  int64_t flops = 0, in = 3 * j;
  for (int l = 0; l < c.num_layers(); ++l, in = ch * dirs) flops += dirs * 2 * 4 * ch * (in + ch);
  return t * (flops + 2 * ch * dirs * k);
}

// Wraps any of the modules above behind Network.
template <typename Holder>
class TorchNetwork : public Network {
 public:
  template <typename Options>
  TorchNetwork(v1::ArchitectureConfig config, const Options& options) : Network(std::move(config)), net_(options) {}
  at::Tensor Forward(const at::Tensor& x, const at::Tensor& mask) override {
    return net_->classify(net_->features(x, mask));
  }
  at::Tensor ForwardWithHidden(const at::Tensor& x, const at::Tensor& mask, at::Tensor* hidden) override {
    *hidden = net_->features(x, mask);
    return net_->classify(*hidden);
  }
  std::shared_ptr<torch::nn::Module> module() override { return net_.ptr(); }
  std::vector<StreamingLayer> StreamingLayers() override {
    if constexpr (requires { net_->streaming_layers(); }) {
      return net_->streaming_layers();
    } else {
      return {};
    }
  }

 private:
  Holder net_;
};

// A module whose constructor takes the ArchitectureConfig itself.
template <typename Holder>
std::unique_ptr<Network> Create(const v1::ArchitectureConfig& c) {
  return std::make_unique<TorchNetwork<Holder>>(c, c);
}

template <bool kCausal>
std::unique_ptr<Network> CreateDtfcn(const v1::ArchitectureConfig& c) {
  return std::make_unique<TorchNetwork<Dtfcn>>(c, DtfcnOptionsOf(c, kCausal));
}

// The registry. The reference network first, then the baselines of the paper's Table 1.
const std::vector<Architecture>& Registry() {
  static const auto* registry = new std::vector<Architecture>{
      {"dtfcn", "dilated temporal fully-convolutional network (Cheema et al. 2018)", 3, 128, 4, /*streams=*/true,
       DtfcnContext<false>, DtfcnParameters, DtfcnFlops, CreateDtfcn<false>},
      {"dtfcn_causal", "DTFCN with all context from the past (max_lookahead_frames 0): final labels on arrival", 3,
       128, 4, /*streams=*/true, DtfcnContext<true>, DtfcnParameters, DtfcnFlops, CreateDtfcn<true>},
      {"ed_tcn", "encoder-decoder TCN (Lea et al. 2017)", 25, 64, 2, false, EdTcnContext, EdTcnParameters,
       EdTcnFlops, Create<EdTcn>},
      {"wavenet", "causal dilated TCN with gated units (van den Oord et al. 2016)", 2, 64, 8, false, WaveNetContext,
       WaveNetParameters, WaveNetFlops, Create<WaveNet>},
      {"tdnn", "time-delay network (Peddinti et al. 2015)", 0, 128, 4, false, TdnnContext, TdnnParameters, TdnnFlops,
       Create<Tdnn>},
      {"lstm", "LSTM over frames, optionally bidirectional", 0, 128, 1, false, LstmContext, LstmParameters,
       LstmFlops, Create<LstmNet>},
  };
  return *registry;
}

}  // namespace

const std::vector<Architecture>& Architectures() { return Registry(); }

const std::vector<std::string>& ArchitectureNames() {
  static const auto* names = [] {
    auto* n = new std::vector<std::string>;
    for (const Architecture& a : Registry()) n->push_back(a.name);
    return n;
  }();
  return *names;
}

absl::StatusOr<const Architecture*> FindArchitecture(const std::string& name) {
  const std::string wanted = name.empty() ? std::string(kDefaultArchitecture) : name;
  for (const Architecture& a : Registry()) {
    if (wanted == a.name) return &a;
  }
  return absl::InvalidArgumentError(
      absl::StrCat("unknown architecture '", wanted, "' (known: ", absl::StrJoin(ArchitectureNames(), ", "), ")"));
}

absl::Status CompleteArchitecture(v1::ArchitectureConfig* c) {
  ASSIGN_OR_RETURN(const Architecture* arch, FindArchitecture(c->name()));
  c->set_name(arch->name);
  if (c->kernel_width() == 0) c->set_kernel_width(arch->kernel_width);
  if (c->channels() == 0) c->set_channels(arch->channels);
  if (c->num_layers() == 0) c->set_num_layers(arch->num_layers);
  if (c->num_joints() < 1) return absl::InvalidArgumentError("architecture.num_joints must be >= 1");
  if (c->num_classes() < 2) return absl::InvalidArgumentError("architecture.num_classes must be >= 2");
  if (c->channels() < 1 || c->channels() > 4096) {
    return absl::InvalidArgumentError(absl::StrCat("architecture.channels must be 1..4096, got ", c->channels()));
  }
  if (c->dropout() < 0 || c->dropout() >= 1) {
    return absl::InvalidArgumentError("architecture.dropout must be in [0, 1)");
  }
  if (c->has_max_lookahead_seconds() && !c->has_max_lookahead_frames()) {
    return absl::InvalidArgumentError(
        "architecture.max_lookahead_seconds is turned into max_lookahead_frames at the model's frame rate when "
        "training starts; here give max_lookahead_frames");
  }
  if (c->has_max_lookahead_frames() && c->max_lookahead_frames() < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("architecture.max_lookahead_frames must be >= 0, got ", c->max_lookahead_frames()));
  }
  ASSIGN_OR_RETURN(const FrameContext context, arch->context(*c));
  if (c->has_max_lookahead_frames() && (context.after < 0 || context.after > c->max_lookahead_frames())) {
    return absl::InvalidArgumentError(absl::StrCat(
        "architecture '", arch->name, "' cannot keep within a lookahead of ", c->max_lookahead_frames(),
        " frames: its lookahead is fixed at ", context.after < 0 ? "the whole take" : absl::StrCat(context.after, " frames"),
        " (a lookahead budget is a dtfcn option)"));
  }
  const bool bounded = context.before >= 0 && context.after >= 0;
  c->set_receptive_field_frames(bounded ? context.before + context.after + 1 : -1);
  c->set_lookahead_frames(context.after);
  c->set_parameter_count(arch->parameters(*c));  // counted, not built: validation allocates nothing
  return absl::OkStatus();
}

absl::Status CheckParameterBudget(const v1::ArchitectureConfig& c, int64_t max_parameters,
                                  const std::string& budget_name) {
  if (max_parameters <= 0 || c.parameter_count() <= max_parameters) return absl::OkStatus();
  constexpr double kMiB = 1024.0 * 1024.0;
  return absl::ResourceExhaustedError(absl::StrFormat(
      "architecture '%s' (%d channels, kernel width %d, %d layers) has %d parameters, over the budget of %d "
      "(%s); training it would hold %.0f MiB of weights, gradients and optimiser state",
      c.name(), c.channels(), c.kernel_width(), c.num_layers(), c.parameter_count(), max_parameters, budget_name,
      static_cast<double>(c.parameter_count() * kTrainingBytesPerParameter) / kMiB));
}

int64_t WholeFrames(double seconds, double rate) {
  return static_cast<int64_t>(std::floor(seconds * rate + 1e-6));  // the epsilon absorbs the product's rounding
}

absl::Status ResolveLookaheadBudget(v1::ArchitectureConfig* c, double model_rate) {
  if (!c->has_max_lookahead_seconds()) return absl::OkStatus();
  const double seconds = c->max_lookahead_seconds();
  if (!(seconds >= 0 && seconds <= 3600)) {
    return absl::InvalidArgumentError(
        absl::StrCat("architecture.max_lookahead_seconds must be in [0, 3600], got ", seconds));
  }
  if (!(model_rate > 0)) return absl::InvalidArgumentError("the model's frame rate must be positive");
  const int64_t frames = WholeFrames(seconds, model_rate);
  if (c->has_max_lookahead_frames() && c->max_lookahead_frames() != frames) {
    return absl::InvalidArgumentError(absl::StrCat(
        "give architecture.max_lookahead_seconds or max_lookahead_frames, not both: ", seconds, " s is ", frames,
        " frames at ", model_rate, " Hz, not ", c->max_lookahead_frames()));
  }
  c->set_max_lookahead_frames(frames);
  return absl::OkStatus();
}

int64_t ForwardFlops(const v1::ArchitectureConfig& c, int64_t t) {
  const absl::StatusOr<const Architecture*> arch = FindArchitecture(c.name());
  return arch.ok() ? (*arch)->flops(c, t) : 0;
}

absl::StatusOr<std::unique_ptr<Network>> CreateNetwork(v1::ArchitectureConfig config) {
  KeepLargeBuffersOnTheHeap();  // see model/util/allocator.h
  ASSIGN_OR_RETURN(const Architecture* arch, FindArchitecture(config.name()));
  try {
    return arch->create(config);
  } catch (const c10::Error& e) {
    return absl::InvalidArgumentError(absl::StrCat("cannot build ", config.name(), ": ", e.what_without_backtrace()));
  } catch (const std::exception& e) {  // bad_alloc for absurd sizes
    return absl::ResourceExhaustedError(absl::StrCat("cannot build ", config.name(), ": ", e.what()));
  }
}

Tensor NormalizedRelu(const Tensor& x) {
  Tensor r = torch::relu(x);
  return r / (std::get<0>(r.max(/*dim=*/1, /*keepdim=*/true)) + 1e-5);
}

absl::Status CopyWeights(Network& from, Network& to) {
  torch::NoGradGuard no_grad;
  auto copy = [](const torch::OrderedDict<std::string, Tensor>& source,
                 torch::OrderedDict<std::string, Tensor>& target, const char* kind) -> absl::Status {
    if (source.size() != target.size()) {
      return absl::FailedPreconditionError(
          absl::StrCat("the networks differ: ", source.size(), " against ", target.size(), " ", kind));
    }
    for (auto& item : target) {
      const Tensor* value = source.find(item.key());
      if (value == nullptr || value->sizes() != item.value().sizes()) {
        return absl::FailedPreconditionError(absl::StrCat("the networks differ at ", kind, " ", item.key()));
      }
      item.value().copy_(*value);
    }
    return absl::OkStatus();
  };
  auto source_parameters = from.module()->named_parameters(true);
  auto target_parameters = to.module()->named_parameters(true);
  RETURN_IF_ERROR(copy(source_parameters, target_parameters, "parameters"));
  auto source_buffers = from.module()->named_buffers(true);
  auto target_buffers = to.module()->named_buffers(true);
  return copy(source_buffers, target_buffers, "buffers");
}

void InitializeWeights(Network& network, at::Generator& generator) {
  torch::NoGradGuard no_grad;
  // kaiming_uniform_(weight, a = sqrt(5)), then bias ~ U(+-1/sqrt(fan_in)):
  // Conv*d's and Linear's reset_parameters(), term for term.
  auto weight_and_bias = [&](Tensor& weight, Tensor& bias) {
    const int64_t fan_in = weight.numel() / weight.size(0);
    const double a = std::sqrt(5.0);
    const double gain = std::sqrt(2.0 / (1 + std::pow(a, 2)));
    const double bound = std::sqrt(3.0) * (gain / std::sqrt(static_cast<double>(fan_in)));
    weight.uniform_(-bound, bound, generator);
    if (bias.defined()) {
      const double bias_bound = 1 / std::sqrt(static_cast<double>(fan_in));
      bias.uniform_(-bias_bound, bias_bound, generator);
    }
  };
  // Pre-order over the registered modules: the order they were built in.
  for (const std::shared_ptr<torch::nn::Module>& m : network.module()->modules(/*include_self=*/false)) {
    if (auto* conv = m->as<torch::nn::Conv1dImpl>()) {
      weight_and_bias(conv->weight, conv->bias);
    } else if (auto* conv2 = m->as<torch::nn::Conv2dImpl>()) {
      weight_and_bias(conv2->weight, conv2->bias);
    } else if (auto* linear = m->as<torch::nn::LinearImpl>()) {
      weight_and_bias(linear->weight, linear->bias);
    } else if (auto* lstm = m->as<torch::nn::LSTMImpl>()) {
      const double stdv = 1.0 / std::sqrt(static_cast<double>(lstm->options.hidden_size()));
      for (Tensor& p : lstm->parameters()) p.uniform_(-stdv, stdv, generator);
    }
  }
}

ScopedDropoutGenerator::ScopedDropoutGenerator(at::Generator* generator) : previous_(dropout_generator) {
  dropout_generator = generator;
}
ScopedDropoutGenerator::~ScopedDropoutGenerator() { dropout_generator = previous_; }

void SetIntraOpThreads(int threads) {
  threads = std::max(threads, 1);
  at::set_num_threads(threads);
  // LibTorch does not pass the count on to a pthreads OpenBLAS (Debian's
  // libblas.so.3 alternative), which would otherwise run every GEMM on all
  // cores: oversubscribed under the server's inference pool, and not what
  // "1 thread" means in a benchmark. Looked up, as the BLAS may be another.
  using SetThreads = void (*)(int);
  if (auto set = reinterpret_cast<SetThreads>(::dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) set(threads);
}

int64_t CountParameters(Network& network) {
  int64_t count = 0;
  for (const auto& p : network.module()->parameters()) count += p.numel();
  return count;
}

}  // namespace dtfcn

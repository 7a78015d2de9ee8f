#include "model/stream/stream_engine.h"

#include <torch/torch.h>

#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "model/eval/calibration.h"
#include "model/io/labels.h"
#include "model/util/crash_point.h"
#include "model/util/status_macros.h"

namespace dtfcn {

struct StreamingModel::Layer {
  int64_t in_dim, out_dim;
  ConvGeometry geometry;
  StreamingLayer::Activation activation;  // the last layer's outputs also go through a soft-max
  torch::Tensor weight;  // [width * in_dim, out_dim]: tap-major rows
  torch::Tensor bias;    // [out_dim]
};

struct StreamSession::LayerState {
  std::vector<float> inputs;  // [columns, in_dim], column `base` first
  int64_t base = 0;
  int64_t received = 0;  // input columns so far
  int64_t next = 0;      // next output column to compute
  bool complete = false;  // every input column has arrived
};

StreamingModel::~StreamingModel() = default;

absl::StatusOr<std::shared_ptr<const StreamingModel>> StreamingModel::Create(const ModelBundle& bundle) {
  const std::vector<StreamingLayer> layers = bundle.network->StreamingLayers();
  if (layers.empty()) {
    std::vector<std::string> streaming;
    for (const Architecture& a : Architectures()) {
      if (a.streams) streaming.push_back(a.name);
    }
    return absl::InvalidArgumentError(absl::StrCat("streaming needs an architecture that streams (",
                                                   absl::StrJoin(streaming, ", "), "), this model is ",
                                                   bundle.card.architecture().name()));
  }
  std::shared_ptr<StreamingModel> model(new StreamingModel);
  model->card_ = bundle.card;
  model->stats_ = bundle.stats;
  model->temperature_ = SoftmaxTemperature(bundle.card);
  ASSIGN_OR_RETURN(model->novelty_, ServedNoveltyOf(bundle.card));
  try {
    torch::NoGradGuard no_grad;
    for (const StreamingLayer& layer : layers) {
      const torch::Tensor& w = *layer.weight;
      const int64_t out_dim = w.size(0), width = layer.geometry.width, in_dim = w.numel() / (out_dim * width);
      // Conv weight [out, in..., width] -> [width * in_dim, out], tap-major.
      torch::Tensor rows = w.reshape({out_dim, in_dim, width}).permute({2, 1, 0}).reshape({width * in_dim, out_dim});
      model->layers_.push_back({in_dim, out_dim, layer.geometry, layer.activation, rows.contiguous().clone(),
                                layer.bias->clone()});
    }
  } catch (const c10::Error& e) {
    return absl::InvalidArgumentError(absl::StrCat("model weights do not fit streaming: ", e.what_without_backtrace()));
  }
  const Layer& classifier = model->layers_.back();
  if (model->novelty_ && (classifier.geometry.width != 1 || classifier.in_dim != model->novelty_->scorer.channels())) {
    return absl::InvalidArgumentError(absl::StrCat("the novelty model (", model->novelty_->scorer.channels(),
                                                   " channels) does not fit the classifier's input (",
                                                   classifier.in_dim, ")"));
  }
  return std::shared_ptr<const StreamingModel>(std::move(model));
}

StreamSession::StreamSession(std::shared_ptr<const StreamingModel> model, double input_rate, bool flag_unknown,
                             int64_t frames_per_step)
    : model_(std::move(model)),
      input_rate_(input_rate),
      flag_unknown_(flag_unknown && model_->novelty() != nullptr),
      layers_(model_->layers().size()) {
  if (flag_unknown_) run_.emplace(model_->novelty()->threshold, model_->novelty()->min_frames);
  // Each layer's buffer grows to about twice the columns its window needs
  // (old columns are dropped once they are half of it) and then stays. Its
  // memory is taken and touched here, when the session is made: grown
  // inside the steps, every session started together reallocated in the
  // same step, and the page faults of ~90 kB each stalled all of them
  // (400 sessions: steps of 42 and 63 ms, 8 700 faults, tests/bench/README.md).
  // A step adds at most its model frames to a layer (plus one of resampling).
  const double model_frames_per_input = model_->card().frame_rate() / input_rate_;
  columns_per_step_ =
      static_cast<int64_t>(std::ceil(static_cast<double>(frames_per_step) * model_frames_per_input)) + 1;
  for (size_t l = 0; l < layers_.size(); ++l) {
    const StreamingModel::Layer& layer = model_->layers()[l];
    const int64_t window = layer.geometry.before + layer.geometry.after + 1;
    std::vector<float>& inputs = layers_[l].inputs;
    inputs.resize(static_cast<size_t>((2 * window + columns_per_step_) * layer.in_dim));
    inputs.clear();  // keeps the touched capacity
  }
}

StreamSession::~StreamSession() = default;

void StreamSession::Push(std::span<const float> positions) {
  input_.insert(input_.end(), positions.begin(), positions.end());
  input_frames_ += static_cast<int64_t>(positions.size()) / (3 * model_->num_joints());
  ResampleAvailable();
}

void StreamSession::Finish() {
  finished_ = true;
  ResampleAvailable();
}

// Encodes every model-rate frame whose source frames have arrived, exactly as
// ResampleMotion + EncodeMotion would for the whole take.
void StreamSession::ResampleAvailable() {
  const int J = model_->num_joints();
  const int64_t per_frame = int64_t{J} * 3;
  const double model_rate = model_->card().frame_rate();
  const bool same_rate = SameFrameRate(model_rate, input_rate_);
  const int64_t total = finished_ ? ResampledLength(input_frames_, input_rate_, model_rate) : -1;
  std::vector<float> frame(per_frame), column(per_frame);
  LayerState& first = layers_.front();
  while (true) {
    const int64_t k = model_frames_emitted_;
    if (total >= 0 && k >= total) break;
    const float* a;
    const float* b;
    float w = 0;
    if (same_rate) {
      if (k >= input_frames_) break;
      a = b = input_.data() + (k - input_base_) * per_frame;
    } else {
      const double x = static_cast<double>(k) * input_rate_ / model_rate;
      const int64_t i0 = static_cast<int64_t>(std::floor(x));
      if (!finished_ && i0 + 1 >= input_frames_) break;  // wait for the right neighbour
      const int64_t c0 = std::min(i0, input_frames_ - 1);
      const int64_t c1 = std::min(c0 + 1, input_frames_ - 1);
      w = static_cast<float>(x - static_cast<double>(c0));
      a = input_.data() + (c0 - input_base_) * per_frame;
      b = input_.data() + (c1 - input_base_) * per_frame;
    }
    for (int64_t v = 0; v < per_frame; ++v) frame[v] = a[v] + w * (b[v] - a[v]);
    EncodeFrame(frame.data(), J, model_->stats(), &features_, column.data());
    first.inputs.insert(first.inputs.end(), column.begin(), column.end());
    ++first.received;
    ++model_frames_emitted_;
  }
  if (total >= 0 && model_frames_emitted_ >= total) first.complete = true;
  // Drop caller frames no future model frame interpolates from.
  const int64_t keep_from = same_rate ? model_frames_emitted_
                                      : static_cast<int64_t>(std::floor(static_cast<double>(model_frames_emitted_) *
                                                                        input_rate_ / model_rate));
  const int64_t drop = std::min(keep_from, input_frames_) - input_base_;
  if (drop > 0 && drop * 2 >= input_frames_ - input_base_) {
    input_.erase(input_.begin(), input_.begin() + drop * per_frame);
    input_base_ += drop;
  }
}

void StreamSession::EmitCallerFrames() {
  const double model_rate = model_->card().frame_rate();
  const int k = model_->num_labels();
  const int64_t model_total = layers_.back().complete ? layers_.back().received : -1;
  while (caller_final_ < input_frames_) {
    // As Servable::Segment: the nearest model frame, clamped at the end of the take.
    const int64_t m = NearestSourceFrameOf(caller_final_, model_rate, input_rate_, model_total);
    if (m >= model_final_) break;
    const float* row = probs_.data() + (m - probs_base_) * k;
    const int best = MostLikelyLabel(std::span<const float>(row, k));
    if (out_labels_.empty()) out_first_ = caller_final_;
    out_labels_.push_back(best);
    out_confidence_.push_back(row[best]);
    out_probs_.insert(out_probs_.end(), row, row + k);
    if (flag_unknown_) {
      out_novelty_.push_back(novelty_[m - probs_base_]);
      out_unknown_.push_back(unknown_[m - probs_base_]);
    }
    ++caller_final_;
  }
  // Keep model probabilities only from the one the next caller frame needs.
  const int64_t next_m = NearestSourceFrame(caller_final_, model_rate, input_rate_);
  const int64_t drop = std::min(next_m, model_final_) - probs_base_;
  if (drop > 0 && drop * 2 >= model_final_ - probs_base_) {
    probs_.erase(probs_.begin(), probs_.begin() + drop * k);
    if (flag_unknown_) {
      novelty_.erase(novelty_.begin(), novelty_.begin() + drop);
      unknown_.erase(unknown_.begin(), unknown_.begin() + drop);
    }
    probs_base_ += drop;
  }
}

int64_t StreamSession::TakeFinal(std::vector<int>* labels, std::vector<float>* confidence,
                                 std::vector<float>* probabilities, std::vector<float>* novelty,
                                 std::vector<char>* unknown) {
  const int64_t first = out_labels_.empty() ? caller_final_ : out_first_;
  labels->swap(out_labels_);
  confidence->swap(out_confidence_);
  if (probabilities != nullptr) probabilities->swap(out_probs_);
  if (novelty != nullptr) novelty->swap(out_novelty_);
  if (unknown != nullptr) unknown->swap(out_unknown_);
  out_labels_.clear();
  out_confidence_.clear();
  out_probs_.clear();
  out_novelty_.clear();
  out_unknown_.clear();
  return first;
}

absl::StatusOr<int64_t> StreamSession::Provisional(std::vector<int>* labels, std::vector<float>* confidence,
                                                   std::vector<float>* novelty, std::vector<char>* unknown) const {
  labels->clear();
  confidence->clear();
  if (novelty != nullptr) novelty->clear();
  if (unknown != nullptr) unknown->clear();
  if (finished_ || caller_final_ == input_frames_) return caller_final_;
  StreamSession ended(*this);
  ended.Finish();
  StreamSession* one[] = {&ended};
  RETURN_IF_ERROR(AdvanceSessions(one));
  std::vector<int> all_labels;
  std::vector<float> all_confidence, all_novelty;
  std::vector<char> all_unknown;
  const int64_t first = ended.TakeFinal(&all_labels, &all_confidence, nullptr, &all_novelty, &all_unknown);
  // `ended` also returns this session's final frames not yet taken; skip them.
  const int64_t skip = caller_final_ - first;
  labels->assign(all_labels.begin() + skip, all_labels.end());
  confidence->assign(all_confidence.begin() + skip, all_confidence.end());
  if (flag_unknown_ && novelty != nullptr) novelty->assign(all_novelty.begin() + skip, all_novelty.end());
  if (flag_unknown_ && unknown != nullptr) unknown->assign(all_unknown.begin() + skip, all_unknown.end());
  return caller_final_;
}

bool StreamSession::done() const { return finished_ && caller_final_ == input_frames_ && out_labels_.empty(); }

int64_t StreamSession::reserved_floats() const {
  int64_t n = 0;
  for (const LayerState& l : layers_) n += static_cast<int64_t>(l.inputs.capacity());
  return n;
}

int64_t StreamSession::buffered_floats() const {
  int64_t n = static_cast<int64_t>(input_.size() + probs_.size() + novelty_.size());
  for (const LayerState& l : layers_) n += static_cast<int64_t>(l.inputs.size());
  return n;
}

bool StreamSession::has_ready_columns() const {
  for (size_t l = 0; l < layers_.size(); ++l) {
    const LayerState& st = layers_[l];
    if (st.complete ? st.next < st.received : st.next + model_->layers()[l].geometry.after < st.received) return true;
  }
  return false;
}

absl::Status AdvanceSessions(std::span<StreamSession* const> sessions, StepBound bound) {
  if (sessions.empty()) return absl::OkStatus();
  // c10::Error, bad_alloc, ...: the step's sessions are lost, not the process.
  try {
    ThrowPoint("stream.step");
    const StreamingModel& model = sessions.front()->model();
    const auto& layers = model.layers();
    torch::InferenceMode guard;
    struct Job {
      StreamSession* session;
      int64_t column;
    };
    std::vector<Job> jobs;
    std::vector<float> gathered;
    std::vector<float> scratch(model.novelty() != nullptr ? model.novelty()->scorer.channels() : 0);
    for (size_t l = 0; l < layers.size(); ++l) {
      const StreamingModel::Layer& layer = layers[l];
      const ConvGeometry& g = layer.geometry;
      const int64_t in_dim = layer.in_dim;
      jobs.clear();
      gathered.clear();
      for (StreamSession* s : sessions) {
        StreamSession::LayerState& st = s->layers_[l];
        // A complete layer has only the flush left (every input column is in).
        int64_t budget = bound != StepBound::kOneSlice ? std::numeric_limits<int64_t>::max()
                         : st.complete                 ? kFlushColumnsPerStep
                                                       : s->columns_per_step_;
        for (; budget > 0; --budget) {
          const int64_t c = st.next;
          const bool ready = st.complete ? c < st.received : c + g.after < st.received;
          if (!ready) break;
          for (int64_t i = 0; i < g.width; ++i) {
            const int64_t src = c - g.before + i * g.dilation;
            if (src < 0 || src >= st.received) {
              gathered.insert(gathered.end(), in_dim, 0.0f);  // the zero padding
            } else {
              const float* col = st.inputs.data() + (src - st.base) * in_dim;
              gathered.insert(gathered.end(), col, col + in_dim);
            }
          }
          jobs.push_back({s, c});
          ++st.next;
        }
      }
      if (!jobs.empty()) {
        const int64_t rows = static_cast<int64_t>(jobs.size());
        torch::Tensor x = torch::from_blob(gathered.data(), {rows, g.width * in_dim}, torch::kFloat32);
        torch::Tensor y = torch::addmm(layer.bias, x, layer.weight);  // [rows, out_dim]
        switch (layer.activation) {
          case StreamingLayer::Activation::kRelu: y = torch::relu(y); break;
          case StreamingLayer::Activation::kNormalizedRelu: y = NormalizedRelu(y); break;
          case StreamingLayer::Activation::kNone: break;
        }
        if (l + 1 == layers.size()) y = torch::softmax(y / model.temperature(), 1);  // as Servable
        y = y.contiguous();
        const float* out = y.data_ptr<float>();
        for (int64_t r = 0; r < rows; ++r) {
          StreamSession* s = jobs[r].session;
          const float* row = out + r * layer.out_dim;
          if (l + 1 < layers.size()) {
            StreamSession::LayerState& next = s->layers_[l + 1];
            next.inputs.insert(next.inputs.end(), row, row + layer.out_dim);
            ++next.received;
          } else {
            s->probs_.insert(s->probs_.end(), row, row + layer.out_dim);
            if (s->flag_unknown_) {
              // The classifier's input column is the last hidden layer's
              // vector of this frame (width 1): scored as Servable scores it.
              const float score = model.novelty()->scorer.Score(gathered.data() + r * in_dim, scratch.data());
              s->novelty_.push_back(score);
              s->unknown_.push_back(s->run_->Next(score));
            }
            ++s->model_final_;
          }
        }
      }
      // Completion flows down the layers; old columns are dropped.
      for (StreamSession* s : sessions) {
        StreamSession::LayerState& st = s->layers_[l];
        if (l + 1 < layers.size() && st.complete && st.next == st.received) s->layers_[l + 1].complete = true;
        const int64_t needed_from = st.next - g.before;
        const int64_t drop = std::min(needed_from, st.received) - st.base;
        if (drop > 0 && drop * 2 >= st.received - st.base) {
          st.inputs.erase(st.inputs.begin(), st.inputs.begin() + drop * in_dim);
          st.base += drop;
        }
      }
    }
    for (StreamSession* s : sessions) s->EmitCallerFrames();
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("streaming step failed: ", e.what()));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<std::vector<int>>> LabelsAtDelays(const std::shared_ptr<const StreamingModel>& model,
                                                             const Motion& motion, std::span<const int64_t> delays) {
  for (const int64_t d : delays) {
    if (d < 0) return absl::InvalidArgumentError(absl::StrCat("a label delay must be >= 0 frames, got ", d));
  }
  const int64_t frames = motion.num_frames, per_frame = int64_t{motion.num_joints()} * 3;
  std::vector<std::vector<int>> at_delay(delays.size(), std::vector<int>(static_cast<size_t>(frames), -1));
  std::vector<int> final_labels, labels;
  std::vector<float> confidence;
  StreamSession session(model, motion.frame_rate);
  StreamSession* one[] = {&session};
  auto take_final = [&] {
    session.TakeFinal(&labels, &confidence);
    final_labels.insert(final_labels.end(), labels.begin(), labels.end());
  };
  for (int64_t s = 0; s < frames; ++s) {
    session.Push(std::span<const float>(motion.positions.data() + s * per_frame, static_cast<size_t>(per_frame)));
    RETURN_IF_ERROR(AdvanceSessions(one));
    take_final();
    ASSIGN_OR_RETURN(const int64_t first_provisional, session.Provisional(&labels, &confidence));
    for (size_t i = 0; i < delays.size(); ++i) {
      const int64_t t = s - delays[i];
      if (t < 0) continue;
      at_delay[i][t] = t < first_provisional ? final_labels[t] : labels[t - first_provisional];
    }
  }
  session.Finish();
  RETURN_IF_ERROR(AdvanceSessions(one));
  take_final();
  // The last D frames: the take ended before their delay passed, so their labels are final.
  for (std::vector<int>& labels_at : at_delay) {
    for (int64_t t = 0; t < frames; ++t) {
      if (labels_at[t] < 0) labels_at[t] = final_labels[t];
    }
  }
  return at_delay;
}

}  // namespace dtfcn

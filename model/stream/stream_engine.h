// Incremental (streaming) inference of the architectures that stream (DTFCN),
// exact with respect to offline
// segmentation of the whole take.
//
// Every DTFCN layer is a convolution with zero "same" padding, so output
// column t of a layer needs its input columns t - before .. t + after. Each
// session keeps, per layer, only the input columns a future output still
// needs, and computes every output column exactly once: the work per frame
// does not depend on how long the session has run. Advance() batches the
// ready columns of many sessions into one matrix product per layer. Finish()
// supplies the zero padding after the last frame, as offline inference does.
//
// Frames enter at the caller's rate; they are resampled (linear, as
// ResampleMotion) to the model's rate, encoded (EncodeFrame) and pushed
// through the layers; final labels come back at the caller's rate (nearest
// model frame, as Servable::Segment).
#ifndef DTFCN_MODEL_STREAM_STREAM_ENGINE_H_
#define DTFCN_MODEL_STREAM_STREAM_ENGINE_H_

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "model/eval/novelty.h"
#include "model/package/package.h"

namespace dtfcn {

// The weights of one streaming model version, laid out for column-wise products.
// Immutable and shared by all sessions of that version.
class StreamingModel {
 public:
  // INVALID_ARGUMENT unless the bundle's architecture streams (its
  // Network hands out StreamingLayers(), as the registry says).
  static absl::StatusOr<std::shared_ptr<const StreamingModel>> Create(const ModelBundle& bundle);
  ~StreamingModel();

  const v1::ModelCard& card() const { return card_; }
  int num_joints() const { return card_.joint_names_size(); }
  int num_labels() const { return card_.label_names_size(); }
  // Model-rate frames after which a model frame's label is final.
  int64_t lookahead_frames() const { return card_.architecture().lookahead_frames(); }

  struct Layer;
  const std::vector<Layer>& layers() const { return layers_; }
  const NormalizationStats& stats() const { return stats_; }
  // The logits' divisor before the softmax (the card's calibration).
  double temperature() const { return temperature_; }
  // How the version flags unknown frames; nullptr if it has no novelty model.
  const ServedNovelty* novelty() const { return novelty_ ? &*novelty_ : nullptr; }

 private:
  StreamingModel() = default;
  v1::ModelCard card_;
  double temperature_ = 1;
  std::optional<ServedNovelty> novelty_;
  NormalizationStats stats_;
  std::vector<Layer> layers_;
};

enum class StepBound;  // below, with AdvanceSessions

// One live session: frames in at the caller's rate, final labels out.
class StreamSession {
 public:
  // `flag_unknown`: score novelty and mark unknown frames, if the model can
  // (as Servable::Segment: the same scores, the same runs).
  // `frames_per_step`: the most caller frames one step pushes (the server
  // feeds slices of 64); the layer buffers are reserved for it, so that a
  // step never grows them. Larger pushes still work, growing them once, as
  // the flush at the end may.
  StreamSession(std::shared_ptr<const StreamingModel> model, double input_rate, bool flag_unknown = true,
                int64_t frames_per_step = 64);
  ~StreamSession();
  StreamSession& operator=(const StreamSession&) = delete;

  // Appends frames of positions [n, J, 3] in the model's joint order.
  // Values must be finite (the caller validates). Nothing is computed until Advance().
  void Push(std::span<const float> positions);
  // No more frames: the tail is flushed with zero padding by the next Advance().
  void Finish();

  // Moves newly final caller-rate frames out: per frame, the label index and
  // its probability, and (if `probabilities` is not null) all K probabilities;
  // when flags_unknown(), with `novelty` and `unknown` (if not null) each
  // frame's novelty score and whether it is unknown.
  // Returns the index of the first frame returned.
  int64_t TakeFinal(std::vector<int>* labels, std::vector<float>* confidence,
                    std::vector<float>* probabilities = nullptr, std::vector<float>* novelty = nullptr,
                    std::vector<char>* unknown = nullptr);
  bool flags_unknown() const { return flag_unknown_; }

  // Labels of the frames received but not final yet (from frames_final() on,
  // after TakeFinal): what offline segmentation of the take so far gives
  // them, i.e. as if the stream ended now. Computes the lookahead cone on a
  // copy of the session (about a receptive-field window of work), so callers
  // should ask at a bounded rate. Returns the index of the first frame, or
  // INTERNAL as AdvanceSessions.
  absl::StatusOr<int64_t> Provisional(std::vector<int>* labels, std::vector<float>* confidence,
                                      std::vector<float>* novelty = nullptr, std::vector<char>* unknown = nullptr) const;

  int64_t frames_received() const { return input_frames_; }
  int64_t frames_final() const { return caller_final_; }
  bool finished() const { return finished_; }
  // Every final frame has been taken and the stream is finished.
  bool done() const;
  // Floats held in per-layer buffers (bounded by the receptive field, not the session length).
  int64_t buffered_floats() const;
  // Floats the per-layer buffers have room for: taken when the session is
  // made, so that steps do not grow them (a reallocation's page faults in
  // every session started together stalled all of them).
  int64_t reserved_floats() const;
  // Some layer has a column it can compute now: the next AdvanceSessions
  // has work for this session without new frames (what a bounded step left).
  bool has_ready_columns() const;

  const StreamingModel& model() const { return *model_; }

 private:
  friend absl::Status AdvanceSessions(std::span<StreamSession* const> sessions, StepBound bound);
  struct LayerState;
  StreamSession(const StreamSession&) = default;  // for Provisional()
  void ResampleAvailable();
  void EmitCallerFrames();

  std::shared_ptr<const StreamingModel> model_;
  double input_rate_;
  bool flag_unknown_;
  // The most columns a layer gains in a step of frames_per_step frames.
  int64_t columns_per_step_;
  bool finished_ = false;
  // Caller-rate input, kept only as far back as resampling needs.
  std::vector<float> input_;  // [frames, J, 3] starting at input_base_
  int64_t input_base_ = 0;
  int64_t input_frames_ = 0;
  int64_t model_frames_emitted_ = 0;  // model-rate frames encoded so far
  BodyFeatureState features_;
  std::vector<LayerState> layers_;
  // Final model-rate probabilities [frames, K] starting at probs_base_, and
  // (flagging) each frame's novelty score and unknown mark, and the run so far.
  std::vector<float> probs_;
  std::vector<float> novelty_;
  std::vector<char> unknown_;
  std::optional<UnknownRun> run_;
  int64_t probs_base_ = 0;
  int64_t model_final_ = 0;   // model frames whose probabilities are final
  int64_t caller_final_ = 0;  // caller frames handed out or ready
  std::vector<int> out_labels_;
  std::vector<float> out_confidence_, out_probs_, out_novelty_;
  std::vector<char> out_unknown_;
  int64_t out_first_ = 0;
};

// How much of a session's ready work one AdvanceSessions does.
enum class StepBound {
  kEverything,  // every column that can be computed
  // Per layer, at most the columns a step of the session's frames_per_step
  // frames adds, and of the flush at a stream's end at most
  // kFlushColumnsPerStep. Finish() makes a lookahead of zero-padded columns
  // ready in every layer at once: 333 sessions ending together made one step
  // of 483 ms, holding every other session's labels back. Bounded, the flush
  // takes several steps, each a few messages' worth of columns;
  // has_ready_columns() says a session wants another. Values are unchanged.
  kOneSlice,
};
inline constexpr int64_t kFlushColumnsPerStep = 8;

// Computes the columns that have become computable in the sessions (all, or
// as `bound` says), layer by layer, with one matrix product per layer for
// all of them. All sessions must share one StreamingModel. Not thread-safe
// for one session. INTERNAL if LibTorch (or anything below) throws: the
// sessions of the step are then in an unknown state and must end; nothing
// else is affected.
absl::Status AdvanceSessions(std::span<StreamSession* const> sessions, StepBound bound = StepBound::kEverything);

// Per delay D (frames of `motion`'s rate), every frame's label as a stream
// hands it out D frames after the frame arrived: its provisional label then,
// or its final one if final by then (what a client that does not wait for
// the lookahead gets). `motion` is in the model's joint order; it is fed
// frame by frame, with one Provisional() after each frame (so every delay
// comes from the same pass). INVALID_ARGUMENT for a negative delay.
absl::StatusOr<std::vector<std::vector<int>>> LabelsAtDelays(const std::shared_ptr<const StreamingModel>& model,
                                                             const Motion& motion, std::span<const int64_t> delays);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_STREAM_STREAM_ENGINE_H_

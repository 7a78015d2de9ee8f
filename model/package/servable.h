// A loaded model that segments Motions: joint mapping, resampling to the
// model's rate, encoding, forward pass, softmax, and labels back at the
// caller's rate. Thread-safe; no LibTorch in this header.
#ifndef DTFCN_MODEL_PACKAGE_SERVABLE_H_
#define DTFCN_MODEL_PACKAGE_SERVABLE_H_

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "model/eval/calibration.h"
#include "model/eval/novelty.h"
#include "model/io/motion.h"
#include "model/package/package.h"

namespace dtfcn {

struct SkeletonMap;

struct FrameOutputs {
  // One per input frame, at the input's rate.
  std::vector<int> labels;
  std::vector<float> confidence;  // probability of the chosen label
  // [T_input, K] row-major when requested, else empty.
  std::vector<float> probabilities;
  int64_t model_frames = 0;  // frames after resampling to the model's rate
  std::string skeleton_map;  // the map used, for a model of the canonical body
  // With novelty flagging: per input frame, the served novelty score and
  // whether the frame is unknown (model/eval/novelty.h); else both empty.
  std::vector<float> novelty;
  std::vector<char> unknown;
  float novelty_threshold = 0;
  // Per input frame, whether the take has no data there (a canonical-body
  // model, a lower-body point missing: body.h); empty when every frame has.
  // Such frames are segments labelled kNoDataLabel.
  std::vector<char> no_data;
  // Canonical points the take gives in no frame (absent input).
  std::vector<std::string> absent_points;
};

// What encoding found out about a take on its way to the model.
struct EncodeReport {
  std::string skeleton_map;                // the map used, for a model of the canonical body
  std::vector<char> no_data;               // as FrameOutputs::no_data
  std::vector<std::string> absent_points;  // as FrameOutputs::absent_points
};

class Servable {
 public:
  static absl::StatusOr<std::unique_ptr<Servable>> Create(ModelBundle bundle);
  ~Servable();

  const v1::ModelCard& card() const { return bundle_.card; }
  int num_labels() const { return bundle_.card.label_names_size(); }

  // Whether this version flags unknown frames (its card has a novelty model).
  bool flags_unknown() const { return novelty_.has_value(); }

  // Per-frame probabilities [T, K] at the model's rate for a motion image;
  // with `novelty` (and flags_unknown()), also each frame's served novelty score.
  absl::StatusOr<std::vector<float>> Probabilities(const MotionImage& image,
                                                   std::vector<float>* novelty = nullptr) const;

  // The whole pipeline. INVALID_ARGUMENT for missing joints or bad values.
  // `map`: for a model of the canonical body, the skeleton map to use
  // (nullptr = the built-in map that fits the motion best). `flag_unknown`:
  // score novelty and mark unknown frames, if the version can.
  absl::StatusOr<FrameOutputs> Segment(const Motion& motion, bool want_probabilities,
                                       const SkeletonMap* map = nullptr, bool flag_unknown = true) const;

  // Brings the motion to the model's skeleton and rate and encodes it;
  // `report` (if not null) receives the map used, the frames without data
  // and the absent points (ResolveCanonicalGaps).
  absl::StatusOr<MotionImage> Encode(const Motion& motion, const SkeletonMap* map = nullptr,
                                     EncodeReport* report = nullptr) const;

 private:
  Servable(ModelBundle bundle, std::optional<ServedNovelty> novelty)
      : bundle_(std::move(bundle)), temperature_(SoftmaxTemperature(bundle_.card)), novelty_(std::move(novelty)) {}
  ModelBundle bundle_;
  const double temperature_;  // of the card's calibration
  const std::optional<ServedNovelty> novelty_;
};

// Whether a version segments takes without an upper body: a canonical-body
// model trained with training.upper_body_dropout > 0.
bool AcceptsAbsentUpperBody(const v1::ModelCard& card);

// Segments carry label indices 0..K-1 for the card's labels, K for
// `unknown` and K + 1 for `no_data`: the label of a frame's segment, and the
// name of such an index.
inline int SegmentLabel(int label, bool unknown, int num_labels, bool no_data = false) {
  return no_data ? num_labels + 1 : unknown ? num_labels : label;
}
const std::string& SegmentLabelName(const v1::ModelCard& card, int label);
// The fraction of held-out frames the card's version flagged unknown in
// cross-validation; -1 if the card has none.
inline double HeldOutUnknownFraction(const v1::ModelCard& card) {
  const v1::NoveltyThresholds& t = card.cross_validation().novelty();
  return t.has_unknown_fraction() ? t.unknown_fraction() : -1;
}

// Picks the label with the highest probability per frame from [T, K] rows.
void ArgmaxRows(const std::vector<float>& probabilities, int num_labels, std::vector<int>* labels,
                std::vector<float>* confidence);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_PACKAGE_SERVABLE_H_

#include "model/package/servable.h"

#include <torch/torch.h>

#include "absl/strings/str_cat.h"
#include "model/encode/body.h"
#include "model/io/labels.h"
#include "model/util/crash_point.h"
#include "model/util/status_macros.h"

namespace dtfcn {

absl::StatusOr<std::unique_ptr<Servable>> Servable::Create(ModelBundle bundle) {
  if (bundle.network == nullptr) return absl::InvalidArgumentError("bundle has no network");
  RETURN_IF_ERROR(ValidateCard(bundle.card));
  bundle.network->module()->eval();
  ASSIGN_OR_RETURN(std::optional<ServedNovelty> novelty, ServedNoveltyOf(bundle.card));
  return std::unique_ptr<Servable>(new Servable(std::move(bundle), std::move(novelty)));
}

Servable::~Servable() = default;

bool AcceptsAbsentUpperBody(const v1::ModelCard& card) {
  return card.body() == kCanonicalBody && card.training().upper_body_dropout() > 0;
}

absl::StatusOr<MotionImage> Servable::Encode(const Motion& motion, const SkeletonMap* map,
                                             EncodeReport* report) const {
  RETURN_IF_ERROR(ValidateMotion(motion));
  if (motion.num_frames == 0) return absl::InvalidArgumentError("motion has no frames");
  RETURN_IF_ERROR(CheckResampling(motion.frame_rate, bundle_.card.frame_rate()));
  const std::vector<std::string> joints(bundle_.card.joint_names().begin(), bundle_.card.joint_names().end());
  EncodeReport local;
  if (report == nullptr) report = &local;
  ASSIGN_OR_RETURN(Motion mapped, MapToModelBody(motion, bundle_.card.body(), joints, map, &report->skeleton_map));
  if (bundle_.card.body() == kCanonicalBody) {
    for (const MotionGap& g : mapped.gaps) {
      if (g.frames == mapped.num_frames) report->absent_points.push_back(mapped.joint_names[g.joint]);
    }
    RETURN_IF_ERROR(ResolveCanonicalGaps(&mapped, AcceptsAbsentUpperBody(bundle_.card), &report->no_data));
  }
  return EncodeMotion(ResampleMotion(mapped, bundle_.card.frame_rate()), bundle_.stats);
}

absl::StatusOr<std::vector<float>> Servable::Probabilities(const MotionImage& image,
                                                           std::vector<float>* novelty) const {
  if (image.joints != bundle_.card.joint_names_size()) {
    return absl::InvalidArgumentError(absl::StrCat("image has ", image.joints, " joints, the model ",
                                                   bundle_.card.joint_names_size()));
  }
  try {
    ThrowPoint("servable.forward");
    torch::InferenceMode guard;
    // from_blob does not copy; the image outlives the forward pass.
    torch::Tensor x = torch::from_blob(const_cast<float*>(image.data.data()),
                                       {1, 3, image.joints, image.frames}, torch::kFloat32);
    const bool scored = novelty != nullptr && novelty_.has_value();
    torch::Tensor hidden;
    const torch::Tensor logits = scored ? bundle_.network->ForwardWithHidden(x, torch::Tensor(), &hidden)
                                        : bundle_.network->Forward(x, torch::Tensor());
    // Logits over the card's temperature: calibrated probabilities (model/eval/calibration.h).
    torch::Tensor probs = torch::softmax(logits / temperature_, /*dim=*/1)[0].transpose(0, 1).contiguous();  // [T, K]
    if (scored) {
      const torch::Tensor rows = hidden[0].transpose(0, 1).contiguous();  // [T, C]
      const int64_t c = rows.size(1);
      if (c != novelty_->scorer.channels()) {
        return absl::InternalError(absl::StrCat("the network's last hidden layer has ", c,
                                                " channels, its novelty model ", novelty_->scorer.channels()));
      }
      std::vector<float> scratch(c);
      novelty->resize(rows.size(0));
      for (int64_t t = 0; t < rows.size(0); ++t) {
        (*novelty)[t] = novelty_->scorer.Score(rows.data_ptr<float>() + t * c, scratch.data());
      }
    }
    return std::vector<float>(probs.data_ptr<float>(), probs.data_ptr<float>() + probs.numel());
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("forward pass failed: ", e.what_without_backtrace()));
  } catch (const std::exception& e) {  // bad_alloc and the like: this call fails, the server goes on
    return absl::InternalError(absl::StrCat("forward pass failed: ", e.what()));
  }
}

const std::string& SegmentLabelName(const v1::ModelCard& card, int label) {
  static const std::string* unknown = new std::string(kUnknownLabel);
  static const std::string* no_data = new std::string(kNoDataLabel);
  if (label < card.label_names_size()) return card.label_names(label);
  return label == card.label_names_size() ? *unknown : *no_data;
}

void ArgmaxRows(const std::vector<float>& probabilities, int num_labels, std::vector<int>* labels,
                std::vector<float>* confidence) {
  const size_t frames = probabilities.size() / num_labels;
  labels->resize(frames);
  confidence->resize(frames);
  for (size_t t = 0; t < frames; ++t) {
    const std::span<const float> row(probabilities.data() + t * num_labels, num_labels);
    (*labels)[t] = MostLikelyLabel(row);
    (*confidence)[t] = row[(*labels)[t]];
  }
}

absl::StatusOr<FrameOutputs> Servable::Segment(const Motion& motion, bool want_probabilities,
                                               const SkeletonMap* map, bool flag_unknown) const {
  FrameOutputs out;
  EncodeReport report;
  ASSIGN_OR_RETURN(MotionImage image, Encode(motion, map, &report));
  out.skeleton_map = std::move(report.skeleton_map);
  out.no_data = std::move(report.no_data);
  out.absent_points = std::move(report.absent_points);
  const bool flagging = flag_unknown && novelty_.has_value();
  std::vector<float> model_novelty;
  ASSIGN_OR_RETURN(std::vector<float> probs, Probabilities(image, flagging ? &model_novelty : nullptr));
  // Runs are counted at the model's rate, frame by frame, as a stream does.
  std::vector<char> model_unknown;
  if (flagging) {
    UnknownRun run(novelty_->threshold, novelty_->min_frames);
    for (float score : model_novelty) model_unknown.push_back(run.Next(score));
    out.novelty_threshold = novelty_->threshold;
  }
  const int k = num_labels();
  out.model_frames = image.frames;
  // Back to the caller's rate: each input frame takes the nearest model frame.
  std::vector<int64_t> source(static_cast<size_t>(motion.num_frames));
  for (int64_t t = 0; t < motion.num_frames; ++t) {
    source[t] = NearestSourceFrameOf(t, bundle_.card.frame_rate(), motion.frame_rate, image.frames);
  }
  std::vector<int> model_labels;
  std::vector<float> model_confidence;
  ArgmaxRows(probs, k, &model_labels, &model_confidence);
  out.labels.resize(source.size());
  out.confidence.resize(source.size());
  if (want_probabilities) out.probabilities.resize(source.size() * k);
  if (flagging) {
    out.novelty.resize(source.size());
    out.unknown.resize(source.size());
  }
  for (size_t t = 0; t < source.size(); ++t) {
    out.labels[t] = model_labels[source[t]];
    out.confidence[t] = model_confidence[source[t]];
    if (flagging) {
      out.novelty[t] = model_novelty[source[t]];
      out.unknown[t] = model_unknown[source[t]];
    }
    if (want_probabilities) {
      std::copy_n(probs.begin() + static_cast<int64_t>(source[t]) * k, k, out.probabilities.begin() + t * k);
    }
    // The network's answer on a bridge is no finding: no confidence in it.
    if (!out.no_data.empty() && out.no_data[t]) out.confidence[t] = 0;
  }
  return out;
}

}  // namespace dtfcn

#include "server/segmenter/stream_input.h"

#include <algorithm>
#include <cmath>
#include <span>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "model/encode/encode.h"
#include "model/io/coordinates.h"
#include "model/io/motion.h"

namespace dtfcn::server {

absl::StatusOr<StreamInput> StreamInput::Create(const v1::StreamConfig& config,
                                                const std::vector<std::string>& model_joints, double model_rate,
                                                absl::string_view body,
                                                bool upper_body_optional, absl::string_view field) {
  if (!(config.frame_rate() > 0) || !std::isfinite(config.frame_rate())) {
    return absl::InvalidArgumentError("config.frame_rate must be a positive number");
  }
  if (absl::Status s = CheckResampling(config.frame_rate(), model_rate); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("config.frame_rate: ", s.message()));
  }
  StreamInput input;
  const std::vector<std::string> config_joints(config.joint_names().begin(), config.joint_names().end());
  // The names the model's joints are looked up in: the rig's, or the canonical points.
  const std::vector<std::string>* names = &config_joints;
  if (body == kCanonicalBody) {
    std::optional<SkeletonMap> map;
    if (!ChoosesMapAutomatically(config.skeleton_map())) {
      auto parsed = SkeletonMapFromSpec(config.skeleton_map(), absl::StrCat(field, ".skeleton_map"));
      if (!parsed.ok()) return parsed.status();
      map = *std::move(parsed);
    }
    const std::vector<int> parents(config.joint_parents().begin(), config.joint_parents().end());
    if (!parents.empty()) {
      if (parents.size() != config_joints.size()) {
        return absl::InvalidArgumentError(absl::StrCat(field, ".joint_parents has ", parents.size(), " entries for ",
                                                       config_joints.size(), " joint_names"));
      }
      if (absl::Status s = CheckParents(parents, config_joints); !s.ok()) {
        return absl::InvalidArgumentError(absl::StrCat(field, ".joint_parents: ", s.message()));
      }
    }
    auto mapper = BodyMapper::Create(config_joints, {}, map ? &*map : nullptr, parents);
    if (!mapper.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".joint_names: ", mapper.status().message()));
    }
    if (!mapper->absent_points().empty() && !upper_body_optional) {
      return absl::InvalidArgumentError(absl::StrCat(
          field, ".joint_names give no ", absl::StrJoin(mapper->absent_point_names(), ", "), " (skeleton map '",
          mapper->map_name(),
          "'), and this model was trained on whole bodies only (training.upper_body_dropout is 0)"));
    }
    input.mapper_ = *std::move(mapper);
    input.canonical_frame_.resize(CanonicalPoints().size() * 3);
    names = &CanonicalPoints();
  }
  input.joint_map_.resize(model_joints.size());
  std::vector<std::string> missing;
  for (size_t j = 0; j < model_joints.size(); ++j) {
    auto it = std::find(names->begin(), names->end(), model_joints[j]);
    if (it == names->end()) missing.push_back(model_joints[j]);
    input.joint_map_[j] = static_cast<int>(it - names->begin());
  }
  if (!missing.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(field, ".joint_names lacks ", missing.size(),
                                                   " joint(s) the model needs: ", absl::StrJoin(missing, ", ")));
  }
  input.input_joints_ = config.joint_names_size();
  return input;
}

std::vector<std::string> StreamInput::absent_points() const {
  return mapper_ ? mapper_->absent_point_names() : std::vector<std::string>();
}

void StreamInput::AppendChecked(const float* frame, std::vector<float>* pending) {
  if (mapper_) {
    mapper_->MapFrame(frame, canonical_frame_.data());
    frame = canonical_frame_.data();
  }
  for (int j : joint_map_) pending->insert(pending->end(), frame + j * 3, frame + j * 3 + 3);
  ++frames_in_;
}

}  // namespace dtfcn::server

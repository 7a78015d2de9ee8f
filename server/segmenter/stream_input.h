// The client's half of a StreamSegment call, checked: the config's joints
// mapped onto the model's, then frame chunks that must arrive in order, whole
// and finite. Kept apart from the reactor (no gRPC, no LibTorch) so that the
// stream fuzzer drives exactly this code.
#ifndef DTFCN_SERVER_SEGMENTER_STREAM_INPUT_H_
#define DTFCN_SERVER_SEGMENTER_STREAM_INPUT_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/encode/body.h"
#include "dtfcn/v1/segmenter.pb.h"

namespace dtfcn::server {

class StreamInput {
 public:
  StreamInput() = default;
  // INVALID_ARGUMENT for a frame rate that is not a positive number or too
  // low to resample to the model's `model_rate` (CheckResampling), or
  // listing the model joints the config lacks. For a model of the canonical
  // body (`body`, ModelCard.body), the config's joints go through a skeleton
  // map (config.skeleton_map, or the built-in map that fits them best); a
  // rig without an upper body streams only to a model that accepts that
  // (`upper_body_optional`: AcceptsAbsentUpperBody), its upper body absent.
  // `field` names the rig in errors ("config", or a performer's
  // "config.performers[1] (actor2)"); `config`'s joint_names and
  // skeleton_map are that rig's.
  static absl::StatusOr<StreamInput> Create(const v1::StreamConfig& config,
                                            const std::vector<std::string>& model_joints, double model_rate,
                                            absl::string_view body = "",
                                            bool upper_body_optional = false, absl::string_view field = "config");

  // One frame of input_joints() x 3 values already checked (CaptureInput
  // checks the chunk whole first: order, size, finite values), appended to
  // `pending` in the model's joint order ([model joints, 3]).
  void AppendChecked(const float* frame, std::vector<float>* pending);

  int64_t frames_in() const { return frames_in_; }
  int input_joints() const { return input_joints_; }
  int model_joints() const { return static_cast<int>(joint_map_.size()); }
  // The skeleton map in use; empty for a model of its own skeleton.
  std::string skeleton_map() const { return mapper_ ? mapper_->map_name() : std::string(); }
  // Canonical points the rig cannot give (absent input), in canonical order.
  std::vector<std::string> absent_points() const;

 private:
  std::vector<int> joint_map_;  // model joint -> input joint (or canonical point, with a mapper)
  std::optional<BodyMapper> mapper_;
  std::vector<float> canonical_frame_;  // scratch: one frame on the canonical body
  int input_joints_ = 0;
  int64_t frames_in_ = 0;
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_SEGMENTER_STREAM_INPUT_H_

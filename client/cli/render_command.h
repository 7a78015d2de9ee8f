// `dtfcn render FILE -o take.png`: the paper's Fig. 4 for one take.
#ifndef DTFCN_CLIENT_CLI_RENDER_COMMAND_H_
#define DTFCN_CLIENT_CLI_RENDER_COMMAND_H_

#include <ostream>
#include <string>

#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "model/io/labels.h"
#include "client/lib/client.h"

namespace dtfcn::cli {

inline constexpr char kLabelsFromEvents[] = "events";

struct RenderCommandOptions {
  std::string out_path;     // PNG
  // optional .segments / .frames: the true-label bar; kLabelsFromEvents: a
  // C3D's heel-strike events by the gait_steps rule (model/io/gait.h).
  std::string labels_path;
  std::string model;        // optional: the predicted-label bar, from dtfcn-server
  client::ConnectOptions server;
  int max_width = 1600;     // frames are binned to at most this many columns
  // For a model of the canonical body: a built-in skeleton map's name or a
  // map file's text; empty = the built-in map that fits the take best.
  std::string skeleton_map;
  std::string asf;  // an AMC take's skeleton; empty = the .asf beside it
};

// The motion as an RGB image (columns = frames, rows = joints, colour = the
// joint's x/y/z relative to the root, each axis scaled over the take), with
// colour bars of the true and predicted labels and a legend.
absl::Status RunRender(const std::string& file, const RenderCommandOptions& options, std::ostream& out);

// The true per-frame labels of `file` (`frames` frames) from a .segments or
// .frames file, as indices of `label_set`.
absl::StatusOr<std::vector<int>> ReadTrueLabels(const std::string& file, const std::string& labels_path, int64_t frames,
                                                const LabelSet& label_set);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_RENDER_COMMAND_H_

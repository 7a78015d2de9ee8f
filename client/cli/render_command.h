// `dtfcn render FILE -o take.png`: the paper's Fig. 4 for one take.
#ifndef DTFCN_CLIENT_CLI_RENDER_COMMAND_H_
#define DTFCN_CLIENT_CLI_RENDER_COMMAND_H_

#include <ostream>
#include <string>

#include "absl/status/status.h"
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
};

// The motion as an RGB image (columns = frames, rows = joints, colour = the
// joint's x/y/z relative to the root, each axis scaled over the take), with
// colour bars of the true and predicted labels and a legend.
absl::Status RunRender(const std::string& file, const RenderCommandOptions& options, std::ostream& out);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_RENDER_COMMAND_H_

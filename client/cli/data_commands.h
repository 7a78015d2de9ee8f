// Offline data commands of the `dtfcn` tool: synth, inspect, dataset.
#ifndef DTFCN_CLIENT_CLI_DATA_COMMANDS_H_
#define DTFCN_CLIENT_CLI_DATA_COMMANDS_H_

#include <cstdint>
#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "model/synth/synth.h"

namespace dtfcn::cli {

struct SynthCommandOptions {
  std::string out_dir;
  SynthOptions synth;
  std::string template_bvh;  // empty = CMU skeleton
  std::string command_line;  // recorded in the manifest
};
// Generates a synthetic dataset and prints its summary.
absl::Status RunSynth(const SynthCommandOptions& options, std::ostream& out);

// Prints skeleton, frames, rate and warnings of each BVH file.
// `allow_truncated`: a C3D with fewer frames than its header promises is read, with a warning.
// `dtfcn maps`: the built-in skeleton maps; with a name, that map as a file
// (a template for one's own).
absl::Status RunMaps(const std::vector<std::string>& names, std::ostream& out);

absl::Status RunInspect(const std::vector<std::string>& files, bool allow_truncated, std::ostream& out);

// Loads and validates a dataset folder and prints its summary.
absl::Status RunDatasetSummary(const std::string& dir, std::ostream& out);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_DATA_COMMANDS_H_

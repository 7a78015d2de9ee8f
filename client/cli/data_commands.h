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

// `dtfcn maps`: the built-in skeleton maps; with a name, that map as a file
// (a template for one's own).
absl::Status RunMaps(const std::vector<std::string>& names, std::ostream& out);

struct InspectCommandOptions {
  // A C3D with fewer frames than its header promises is read, with a warning.
  bool allow_truncated = false;
  // The skeleton map to try (a built-in map's name or a map's text); empty = the one that fits best.
  std::string skeleton_map;
  // Where to write the map used, as a map file to edit (one take only).
  std::string write_map;
  // An AMC take's skeleton; empty = the .asf beside it.
  std::string asf;
};
// Prints each take's joints or markers, frames, rate, events and warnings,
// and the skeleton map a model of the canonical body would read it with.
absl::Status RunInspect(const std::vector<std::string>& files, const InspectCommandOptions& options,
                        std::ostream& out);

// Loads and validates a dataset folder and prints its summary.
absl::Status RunDatasetSummary(const std::string& dir, std::ostream& out);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_DATA_COMMANDS_H_

// `dtfcn segment FILE...`: segments recordings through a running dtfcn-server.
#ifndef DTFCN_CLIENT_CLI_SEGMENT_COMMAND_H_
#define DTFCN_CLIENT_CLI_SEGMENT_COMMAND_H_

#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "client/lib/client.h"

namespace dtfcn::cli {

struct SegmentCommandOptions {
  client::ConnectOptions server;
  std::string model;  // empty = the server's only model
  int64_t version = 0;
  std::string format = "table";  // table, json or csv
  bool probabilities = false;    // json: also the per-frame probabilities
  // For a model of the canonical body: a built-in skeleton map's name or a
  // map file's text; empty = the built-in map that fits the take best.
  std::string skeleton_map;
};
absl::Status RunSegment(const std::vector<std::string>& files, const SegmentCommandOptions& options,
                        std::ostream& out);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_SEGMENT_COMMAND_H_

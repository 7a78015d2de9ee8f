// `dtfcn segment FILE...`: segments recordings through a running dtfcn-server.
#ifndef DTFCN_CLIENT_CLI_SEGMENT_COMMAND_H_
#define DTFCN_CLIENT_CLI_SEGMENT_COMMAND_H_

#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "client/cli/take_record.h"
#include "client/lib/client.h"

namespace dtfcn::cli {

struct SegmentCommandOptions {
  client::ConnectOptions server;
  // Model, version, skeleton map (for a model of the canonical body: a
  // built-in map's name or a map file's text; empty = the built-in map that
  // fits the take best) and, for json, the per-frame probabilities.
  TakeRequest take;
  std::string format = "table";  // table, json (one TakeRecord per line) or csv
};
// Every file in turn; a file that fails is reported on `err` and the others
// go on (the status then says how many failed). The server unavailable
// stops the run.
absl::Status RunSegment(const std::vector<std::string>& files, const SegmentCommandOptions& options,
                        std::ostream& out, std::ostream& err);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_SEGMENT_COMMAND_H_

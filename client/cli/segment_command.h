// `dtfcn segment FILE...`: segments recordings through a running dtfcn-server.
#ifndef DTFCN_CLIENT_CLI_SEGMENT_COMMAND_H_
#define DTFCN_CLIENT_CLI_SEGMENT_COMMAND_H_

#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace dtfcn::cli {

struct SegmentCommandOptions {
  std::string server = "127.0.0.1:8500";
  std::string model;  // empty = the server's only model
  int64_t version = 0;
  std::string format = "table";  // table or json
  double deadline_seconds = 60;
};
absl::Status RunSegment(const std::vector<std::string>& files, const SegmentCommandOptions& options,
                        std::ostream& out);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_SEGMENT_COMMAND_H_

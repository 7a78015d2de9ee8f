// `dtfcn ingest DIR --out segments.jsonl`: the motion-database ingest job.
#ifndef DTFCN_CLIENT_CLI_INGEST_COMMAND_H_
#define DTFCN_CLIENT_CLI_INGEST_COMMAND_H_

#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "client/lib/client.h"

namespace dtfcn::cli {

struct IngestCommandOptions {
  client::ConnectOptions server;
  std::string model;
  std::string out_path;  // JSON lines of v1::TakeRecord, or SQLite (take_sink.h)
  int jobs = 4;          // files in flight
  bool progress_bar = false;  // a redrawn line (terminal) instead of log lines
  // A file whose Segment call finds the server gone (restart, drain) is
  // retried for up to this long before it counts as failed.
  double reconnect_seconds = 30;
  // For a model of the canonical body: a built-in skeleton map's name or a
  // map file's text; empty = the built-in map that fits the take best.
  std::string skeleton_map;
  std::string asf;  // the AMC takes' skeleton; empty = the .asf beside each
  bool no_unknown = false;  // SegmentRequest.disable_unknown
};

// Segments every .bvh and .c3d under `dir` (recursively, in path order), skipping files
// already in `out_path` from an earlier run. Failures are listed at the end
// and make the command fail; results of the others are kept.
absl::Status RunIngest(const std::string& dir, const IngestCommandOptions& options, std::ostream& out);

// Every motion file (.bvh, .c3d, .amc, any case) under `dir`, sorted.
std::vector<std::string> ListTakes(const std::string& dir);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_INGEST_COMMAND_H_

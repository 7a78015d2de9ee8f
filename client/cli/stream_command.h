// `dtfcn stream FILE`: replays a recording as a live capture session.
#ifndef DTFCN_CLIENT_CLI_STREAM_COMMAND_H_
#define DTFCN_CLIENT_CLI_STREAM_COMMAND_H_

#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "client/lib/client.h"

namespace dtfcn::cli {

struct StreamCommandOptions {
  client::ConnectOptions server;
  std::string model;
  int64_t version = 0;
  double rate = -1;      // frames sent per second; -1 = the file's rate, 0 = as fast as possible
  int chunk_frames = 1;  // frames per message
  // A stream that ends with UNAVAILABLE (server restarted or draining) is
  // resumed on a new one, for up to this long without progress.
  double reconnect_seconds = 30;
  // For a model of the canonical body: a built-in skeleton map's name or a
  // map file's text; empty = the built-in map that fits the take best.
  std::string skeleton_map;
  bool no_unknown = false;  // StreamConfig.disable_unknown
  std::string asf;  // an AMC take's skeleton; empty = the .asf beside it
};

// Prints each segment as it closes, then the delay from a frame's sending
// to its final label (p50 / p99, and beyond the model's lookahead). A lost
// connection is resumed on a new stream (client/lib/resumable_session.h), so
// the segments are those of an uninterrupted stream.
//
// Several files (or one whose joints carry two or more subject prefixes,
// client/cli/capture_take.h) stream as one capture of several performers:
// one message per frame holding them all, each performer's segments printed
// with its name. Such a stream is not resumed after a lost connection.
absl::Status RunStream(const std::vector<std::string>& files, const StreamCommandOptions& options, std::ostream& out);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_STREAM_COMMAND_H_

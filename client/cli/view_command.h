// `dtfcn view FILE... | FOLDER | DB.sqlite --out DIR`: one self-contained
// HTML page per take (the take in 3-D, played, under it its labels, the
// model's confidence, unknown runs and, where the take has them, its true
// labels), and for a folder or an ingested database an index page.
#ifndef DTFCN_CLIENT_CLI_VIEW_COMMAND_H_
#define DTFCN_CLIENT_CLI_VIEW_COMMAND_H_

#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "client/lib/client.h"

namespace dtfcn::cli {

struct ViewCommandOptions {
  std::string out_dir;   // the pages go here (created)
  std::string model;     // "" = the server's only model
  client::ConnectOptions server;
  std::string skeleton_map;  // as segment's --skeleton_map
  std::string asf;           // an AMC take's skeleton; empty = the .asf beside it
  // One take only: its true labels (.segments or .frames), or "events"
  // (kLabelsFromEvents: a C3D's foot events, an error when it has none).
  // Without it, a C3D's foot events are the truth where the take has them.
  std::string labels_path;
};

// Operands: motion files (a page each), or one folder (every BVH, C3D and AMC
// file under it) or one SQLite file of `dtfcn ingest` (its takes' files):
// a page each and index.html. Prints a line per page written; a take that
// fails is reported and the others go on (the status then says how many).
absl::Status RunView(const std::vector<std::string>& operands, const ViewCommandOptions& options, std::ostream& out);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_VIEW_COMMAND_H_

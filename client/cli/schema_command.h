// `dtfcn schema`: the JSON Schema of everything `dtfcn` prints as JSON. The
// repository keeps its output as client/output.schema.json (a test checks
// that the two agree and validates real output against it).
#ifndef DTFCN_CLIENT_CLI_SCHEMA_COMMAND_H_
#define DTFCN_CLIENT_CLI_SCHEMA_COMMAND_H_

#include <ostream>

#include "absl/status/status.h"

namespace dtfcn::cli {

absl::Status RunSchema(std::ostream& out);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_SCHEMA_COMMAND_H_

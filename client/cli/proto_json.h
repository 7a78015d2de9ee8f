// The JSON that `dtfcn` prints for pipelines, and its JSON Schema, both
// derived from our proto messages by one set of rules:
//   - every field is printed, zeros and empty strings and lists included;
//     field names are the proto's (snake_case), in declaration order;
//   - integers (32 and 64 bit) are JSON numbers: frame counts, versions and
//     sizes stay far below 2^53, so every consumer reads them exactly;
//   - floats are the shortest decimal that reads back to the same value;
//     NaN and infinities (never expected) are null;
//   - enums are their names; bytes are base64;
//   - a message field that is not set, and a proto3 `optional` one, is null;
//     of a oneof only the member that is set is printed;
//   - maps are objects, keys sorted.
// Messages are printed on one line, so that records can be JSON lines.
#ifndef DTFCN_CLIENT_CLI_PROTO_JSON_H_
#define DTFCN_CLIENT_CLI_PROTO_JSON_H_

#include <string>
#include <vector>

#include "google/protobuf/message.h"

namespace dtfcn::cli {

// `message` as one line of JSON (no newline).
std::string ToJson(const google::protobuf::Message& message);

// A top-level record of the schema: what a command prints.
struct JsonRecord {
  std::string name;  // its key in "$defs"
  const google::protobuf::Descriptor* type;
  std::string description;
};

// A JSON Schema (draft 2020-12), indented, of ToJson's output of each record
// and of every message they contain: all fields required, no others allowed.
// The document validates exactly the records (a "oneOf" of them).
std::string JsonSchemaOf(const std::string& title, const std::string& description,
                         const std::vector<JsonRecord>& records);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_PROTO_JSON_H_

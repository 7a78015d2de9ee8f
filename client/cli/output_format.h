// --format of the commands that print results: table (for people), json
// (proto_json.h's records, one per line) and csv where a table fits.
#ifndef DTFCN_CLIENT_CLI_OUTPUT_FORMAT_H_
#define DTFCN_CLIENT_CLI_OUTPUT_FORMAT_H_

#include <string>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "client/cli/exit_code.h"

namespace dtfcn::cli {

// OK for table and json, and for csv where `csv` says it fits; else a usage error naming `what`.
inline absl::Status CheckFormat(absl::string_view format, bool csv, absl::string_view what) {
  if (format == "table" || format == "json" || (csv && format == "csv")) return absl::OkStatus();
  return UsageError(absl::StrCat("--format for ", what, " must be table, json", csv ? " or csv" : "", ", not '",
                                 format, "'"));
}

// A CSV field (RFC 4180): quoted when it holds a comma, a quote or a line break.
inline std::string CsvField(absl::string_view s) {
  if (s.find_first_of(",\"\r\n") == absl::string_view::npos) return std::string(s);
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out.push_back('"');
    out.push_back(c);
  }
  out.push_back('"');
  return out;
}

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_OUTPUT_FORMAT_H_

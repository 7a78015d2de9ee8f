// Where `dtfcn ingest` keeps its records, by the output's extension: JSON
// lines (one v1::TakeRecord per line, as `dtfcn segment --format json`) or
// SQLite (.sqlite, .sqlite3, .db: a takes table and a segments table). Both
// are resumable: a rerun asks which files are done and skips them.
#ifndef DTFCN_CLIENT_CLI_TAKE_SINK_H_
#define DTFCN_CLIENT_CLI_TAKE_SINK_H_

#include <memory>
#include <set>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "dtfcn/v1/records.pb.h"

namespace dtfcn::cli {

// The SQLite tables (the columns are TakeRecord's and TakeSegment's fields;
// absent_points, a list, as its JSON array text, which json_each() reads).
inline constexpr const char* kTakeTablesSql =
    "CREATE TABLE IF NOT EXISTS takes (file TEXT PRIMARY KEY, file_size INTEGER NOT NULL, sha256 TEXT NOT NULL, "
    "format TEXT NOT NULL, frame_rate REAL NOT NULL, num_frames INTEGER NOT NULL, duration_s REAL NOT NULL, "
    "model TEXT NOT NULL, version INTEGER NOT NULL, skeleton_map TEXT NOT NULL, unknown_fraction REAL, "
    "absent_points TEXT NOT NULL DEFAULT '[]');"
    "CREATE INDEX IF NOT EXISTS takes_by_sha256 ON takes (sha256);"
    "CREATE TABLE IF NOT EXISTS segments (file TEXT NOT NULL REFERENCES takes (file), segment INTEGER NOT NULL, "
    "label TEXT NOT NULL, start_frame INTEGER NOT NULL, end_frame INTEGER NOT NULL, start_s REAL NOT NULL, "
    "end_s REAL NOT NULL, confidence REAL NOT NULL, PRIMARY KEY (file, segment));"
    "CREATE INDEX IF NOT EXISTS segments_by_label ON segments (label);";

// Not thread-safe: the caller serializes.
class TakeSink {
 public:
  virtual ~TakeSink() = default;
  // The files an earlier run recorded.
  virtual const std::set<std::string>& done() const = 0;
  // Records one take whole and durably: a run killed at any point keeps
  // every file written before and no part of the one being written.
  virtual absl::Status Write(const v1::TakeRecord& record) = 0;
  // What opening found worth telling ("" if nothing): a half-written line dropped.
  virtual std::string repaired() const { return ""; }
};

bool IsSqlitePath(const std::string& path);

// Creates the file if it is missing; FAILED_PRECONDITION if it cannot be written. No error
// of the output is UNAVAILABLE (that is a service away, exit 3).
absl::StatusOr<std::unique_ptr<TakeSink>> OpenTakeSink(const std::string& path);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_TAKE_SINK_H_

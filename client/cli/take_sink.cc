#include "client/cli/take_sink.h"

#include <charconv>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <utility>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "client/cli/proto_json.h"
#include "google/protobuf/util/json_util.h"
#include "model/util/file_util.h"
#include "model/util/sqlite.h"
#include "model/util/status_macros.h"

namespace dtfcn::cli {
namespace {

namespace fs = std::filesystem;

// An error of the output file, never UNAVAILABLE: `dtfcn` keeps that (exit 3) for a service that is away.
absl::Status OutputError(absl::Status s) {
  return absl::IsUnavailable(s) ? absl::AbortedError(s.message()) : s;
}

// The double of the float's shortest decimal (0.93f is 0.93, not 0.9300000071525574), as the JSON prints it.
double AsPrinted(float value) {
  char buffer[32];
  const std::to_chars_result r = std::to_chars(buffer, buffer + sizeof buffer - 1, value);
  *r.ptr = '\0';
  return std::strtod(buffer, nullptr);
}

class JsonLinesSink : public TakeSink {
 public:
  static absl::StatusOr<std::unique_ptr<TakeSink>> Open(const std::string& path) {
    auto sink = std::make_unique<JsonLinesSink>();
    std::error_code ec;
    if (fs::exists(path, ec)) {
      ASSIGN_OR_RETURN(const std::string text, ReadFile(path));
      // A run killed inside a write leaves a line without its newline: drop it, its file is segmented again.
      const size_t keep = text.empty() || text.back() == '\n' ? text.size() : text.rfind('\n') + 1;
      if (keep < text.size()) {
        fs::resize_file(path, keep, ec);
        if (ec) return absl::FailedPreconditionError(absl::StrCat("cannot repair ", path, ": ", ec.message()));
        sink->repaired_ = absl::StrCat("dropped an unfinished last line (", text.size() - keep, " bytes) of ", path);
      }
      google::protobuf::util::JsonParseOptions lenient;
      lenient.ignore_unknown_fields = true;  // records of another release still count as done
      for (absl::string_view line : absl::StrSplit(absl::string_view(text).substr(0, keep), '\n', absl::SkipEmpty())) {
        v1::TakeRecord record;
        if (google::protobuf::util::JsonStringToMessage(std::string(line), &record, lenient).ok() && !record.file().empty()) {
          sink->done_.insert(record.file());
        }
      }
    }
    sink->out_.open(path, std::ios::app);
    if (!sink->out_) return absl::FailedPreconditionError(absl::StrCat("cannot append to ", path));
    return sink;
  }

  const std::set<std::string>& done() const override { return done_; }
  std::string repaired() const override { return repaired_; }

  absl::Status Write(const v1::TakeRecord& record) override {
    out_ << ToJson(record) << "\n";
    out_.flush();  // a killed run keeps every finished file
    if (!out_) return absl::ResourceExhaustedError("cannot write the output file (disk full?)");
    return absl::OkStatus();
  }

 private:
  std::ofstream out_;
  std::set<std::string> done_;
  std::string repaired_;
};

class SqliteSink : public TakeSink {
 public:
  static absl::StatusOr<std::unique_ptr<TakeSink>> Open(const std::string& path) {
    sqlite3* db = nullptr;
    if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr) != SQLITE_OK) {
      absl::Status s = absl::FailedPreconditionError(
          absl::StrCat("cannot open ", path, ": ", db != nullptr ? sqlite3_errmsg(db) : "out of memory"));
      sqlite3_close(db);
      return s;
    }
    auto sink = std::unique_ptr<SqliteSink>(new SqliteSink(db, path));
    sqlite3_busy_timeout(db, 5000);
    RETURN_IF_ERROR(OutputError(sqlite::Exec(db, path, kTakeTablesSql)));
    // A file of an older release gains the columns added since (NULL and [] for its takes), in order.
    for (const auto& [column, type] : {std::pair<const char*, const char*>{"unknown_fraction", "REAL"},
                                       {"absent_points", "TEXT NOT NULL DEFAULT '[]'"}}) {
      const std::string query = absl::StrCat("SELECT 1 FROM pragma_table_info('takes') WHERE name = '", column, "'");
      sqlite::Statement columns(db, query.c_str());
      if (!columns.ok()) return OutputError(sqlite::LastError(db, path, "reading the takes table's columns"));
      if (columns.Step() != SQLITE_ROW) {
        const std::string add = absl::StrCat("ALTER TABLE takes ADD COLUMN ", column, " ", type);
        RETURN_IF_ERROR(OutputError(sqlite::Exec(db, path, add.c_str())));
      }
    }
    sqlite::Statement files(db, "SELECT file FROM takes");
    if (!files.ok()) return OutputError(sqlite::LastError(db, path, "reading the takes done"));
    int rc;
    while ((rc = files.Step()) == SQLITE_ROW) sink->done_.insert(files.ColumnBytes(0));
    if (rc != SQLITE_DONE) return OutputError(sqlite::LastError(db, path, "reading the takes done"));
    return sink;
  }
  ~SqliteSink() override { sqlite3_close(db_); }

  const std::set<std::string>& done() const override { return done_; }

  absl::Status Write(const v1::TakeRecord& record) override {
    RETURN_IF_ERROR(OutputError(sqlite::Exec(db_, path_, "BEGIN IMMEDIATE")));
    absl::Status s = Insert(record);
    if (s.ok()) s = sqlite::Exec(db_, path_, "COMMIT");
    if (!s.ok()) (void)sqlite::Exec(db_, path_, "ROLLBACK");
    return OutputError(s);
  }

 private:
  SqliteSink(sqlite3* db, std::string path) : db_(db), path_(std::move(path)) {}

  absl::Status Insert(const v1::TakeRecord& r) {
    sqlite::Statement take(db_,
                           "INSERT INTO takes (file, file_size, sha256, format, frame_rate, num_frames, duration_s, "
                           "model, version, skeleton_map, unknown_fraction, absent_points) "
                           "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
    if (!take.ok()) return sqlite::LastError(db_, path_, "insert into takes");
    take.BindText(1, r.file());
    take.BindInt(2, r.file_size());
    take.BindText(3, r.sha256());
    take.BindText(4, r.format());
    take.BindDouble(5, r.frame_rate());
    take.BindInt(6, r.num_frames());
    take.BindDouble(7, r.duration_s());
    take.BindText(8, r.model());
    take.BindInt(9, r.version());
    take.BindText(10, r.skeleton_map());
    if (r.has_unknown_fraction()) take.BindDouble(11, r.unknown_fraction());  // else NULL, as the JSON's null
    std::vector<std::string> quoted;
    for (const std::string& p : r.absent_points()) quoted.push_back(absl::StrCat("\"", p, "\""));  // canonical names: no escapes
    take.BindText(12, absl::StrCat("[", absl::StrJoin(quoted, ","), "]"));
    if (take.Step() != SQLITE_DONE) return sqlite::LastError(db_, path_, absl::StrCat("insert ", r.file()));
    sqlite::Statement segment(db_,
                              "INSERT INTO segments (file, segment, label, start_frame, end_frame, start_s, end_s, "
                              "confidence) VALUES (?, ?, ?, ?, ?, ?, ?, ?)");
    if (!segment.ok()) return sqlite::LastError(db_, path_, "insert into segments");
    for (int i = 0; i < r.segments_size(); ++i) {
      const v1::TakeSegment& s = r.segments(i);
      segment.Reset();
      segment.BindText(1, r.file());
      segment.BindInt(2, i);
      segment.BindText(3, s.label());
      segment.BindInt(4, s.start_frame());
      segment.BindInt(5, s.end_frame());
      segment.BindDouble(6, s.start_s());
      segment.BindDouble(7, s.end_s());
      segment.BindDouble(8, AsPrinted(s.confidence()));
      if (segment.Step() != SQLITE_DONE) return sqlite::LastError(db_, path_, absl::StrCat("insert ", r.file()));
    }
    return absl::OkStatus();
  }

  sqlite3* db_;
  const std::string path_;
  std::set<std::string> done_;
};

}  // namespace

bool IsSqlitePath(const std::string& path) {
  const std::string lower = absl::AsciiStrToLower(path);
  return absl::EndsWith(lower, ".sqlite") || absl::EndsWith(lower, ".sqlite3") || absl::EndsWith(lower, ".db");
}

absl::StatusOr<std::unique_ptr<TakeSink>> OpenTakeSink(const std::string& path) {
  return IsSqlitePath(path) ? SqliteSink::Open(path) : JsonLinesSink::Open(path);
}

}  // namespace dtfcn::cli

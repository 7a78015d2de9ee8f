// Thin helpers over SQLite's C API shared by the trainer's job store and
// `dtfcn ingest --out FILE.sqlite`: errors as absl::Status by SQLite's result
// code, and a prepared statement that finalizes itself.
#ifndef DTFCN_MODEL_UTIL_SQLITE_H_
#define DTFCN_MODEL_UTIL_SQLITE_H_

#include <sqlite3.h>

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace dtfcn::sqlite {

// "<subject>: <what>: <detail>" with the code a caller can act on: a full
// disk is RESOURCE_EXHAUSTED, a database another process holds (after the
// busy timeout's retries) or an I/O error UNAVAILABLE, a read-only file
// FAILED_PRECONDITION, a damaged one DATA_LOSS, anything else INTERNAL.
absl::Status StatusOf(int rc, absl::string_view subject, absl::string_view what, absl::string_view detail);
// The last error of `db`.
absl::Status LastError(sqlite3* db, absl::string_view subject, absl::string_view what);
// Runs SQL that returns no rows.
absl::Status Exec(sqlite3* db, absl::string_view subject, const char* sql);

class Statement {
 public:
  Statement(sqlite3* db, const char* sql) { ok_ = sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr) == SQLITE_OK; }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  bool ok() const { return ok_; }
  void BindText(int i, const std::string& s) {
    sqlite3_bind_text(stmt_, i, s.data(), static_cast<int>(s.size()), SQLITE_TRANSIENT);
  }
  void BindBlob(int i, const std::string& s) {
    sqlite3_bind_blob(stmt_, i, s.data(), static_cast<int>(s.size()), SQLITE_TRANSIENT);
  }
  void BindInt(int i, int64_t v) { sqlite3_bind_int64(stmt_, i, v); }
  void BindDouble(int i, double v) { sqlite3_bind_double(stmt_, i, v); }
  int Step() { return sqlite3_step(stmt_); }
  // Makes the statement ready to bind and step again.
  void Reset() {
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
  }
  // Column i of the current row, as bytes (text or blob).
  std::string ColumnBytes(int i) {
    const void* data = sqlite3_column_blob(stmt_, i);
    return std::string(static_cast<const char*>(data), static_cast<size_t>(sqlite3_column_bytes(stmt_, i)));
  }

 private:
  sqlite3_stmt* stmt_ = nullptr;
  bool ok_ = false;
};

}  // namespace dtfcn::sqlite

#endif  // DTFCN_MODEL_UTIL_SQLITE_H_

#include "model/util/sqlite.h"

#include "absl/strings/str_cat.h"

namespace dtfcn::sqlite {

absl::Status StatusOf(int rc, absl::string_view subject, absl::string_view what, absl::string_view detail) {
  const std::string message = absl::StrCat(subject, ": ", what, ": ", detail);
  switch (rc & 0xff) {
    case SQLITE_FULL:
      return absl::ResourceExhaustedError(absl::StrCat(message, " (the disk or the database is full)"));
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
      return absl::UnavailableError(
          absl::StrCat(message, " (another connection held the database through every retry of the busy timeout)"));
    case SQLITE_IOERR:
      return absl::UnavailableError(absl::StrCat(message, " (an I/O error of the disk)"));
    case SQLITE_READONLY:
    case SQLITE_PERM:
    case SQLITE_CANTOPEN:
      return absl::FailedPreconditionError(absl::StrCat(message, " (the database cannot be written)"));
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
      return absl::DataLossError(absl::StrCat(message, " (the database file is damaged)"));
    default:
      return absl::InternalError(message);
  }
}

absl::Status LastError(sqlite3* db, absl::string_view subject, absl::string_view what) {
  return StatusOf(sqlite3_extended_errcode(db), subject, what, sqlite3_errmsg(db));
}

absl::Status Exec(sqlite3* db, absl::string_view subject, const char* sql) {
  char* error = nullptr;
  if (const int rc = sqlite3_exec(db, sql, nullptr, nullptr, &error); rc != SQLITE_OK) {
    absl::Status s = StatusOf(rc, subject, sql, error != nullptr ? error : sqlite3_errstr(rc));
    sqlite3_free(error);
    return s;
  }
  return absl::OkStatus();
}

}  // namespace dtfcn::sqlite

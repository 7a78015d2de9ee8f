#include "server/trainer/job_store.h"

#include "absl/strings/str_cat.h"
#include "model/util/sqlite.h"

namespace dtfcn::server {
namespace {

constexpr absl::string_view kSubject = "job store";

absl::Status SqliteError(sqlite3* db, absl::string_view what) { return sqlite::LastError(db, kSubject, what); }

using sqlite::Statement;

}  // namespace

absl::StatusOr<std::unique_ptr<JobStore>> JobStore::Open(const std::string& path, absl::Duration busy_timeout) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX, nullptr) !=
      SQLITE_OK) {
    absl::Status s = absl::UnavailableError(absl::StrCat("cannot open job store ", path, ": ",
                                                         db != nullptr ? sqlite3_errmsg(db) : "out of memory"));
    sqlite3_close(db);
    return s;
  }
  std::unique_ptr<JobStore> store(new JobStore(db));
  absl::MutexLock lock(&store->mu_);
  // SQLite retries a locked database until the timeout before it reports SQLITE_BUSY.
  sqlite3_busy_timeout(db, static_cast<int>(absl::ToInt64Milliseconds(busy_timeout)));
  // WAL: readers never block the writer; synchronous=FULL: a committed job survives power loss.
  for (const char* sql : {"PRAGMA journal_mode=WAL", "PRAGMA synchronous=FULL",
                          "CREATE TABLE IF NOT EXISTS jobs (seq INTEGER PRIMARY KEY AUTOINCREMENT, id TEXT UNIQUE NOT "
                          "NULL, state INTEGER NOT NULL, job BLOB NOT NULL)",
                          "CREATE TABLE IF NOT EXISTS job_log (seq INTEGER PRIMARY KEY AUTOINCREMENT, job_id TEXT NOT "
                          "NULL, line TEXT NOT NULL)",
                          "CREATE INDEX IF NOT EXISTS job_log_by_job ON job_log (job_id, seq)"}) {
    if (absl::Status s = store->Exec(sql); !s.ok()) return absl::Status(s.code(), absl::StrCat(path, ": ", s.message()));
  }
  return store;
}

JobStore::~JobStore() {
  absl::MutexLock lock(&mu_);
  sqlite3_close(db_);
}

absl::Status JobStore::Exec(const char* sql) { return sqlite::Exec(db_, kSubject, sql); }

absl::Status JobStore::Insert(const v1::Job& job) {
  absl::MutexLock lock(&mu_);
  Statement st(db_, "INSERT INTO jobs (id, state, job) VALUES (?, ?, ?)");
  if (!st.ok()) return SqliteError(db_, "insert");
  st.BindText(1, job.id());
  st.BindInt(2, job.state());
  st.BindBlob(3, job.SerializeAsString());
  const int rc = st.Step();
  if (rc == SQLITE_CONSTRAINT) return absl::AlreadyExistsError(absl::StrCat("job ", job.id(), " exists already"));
  if (rc != SQLITE_DONE) return SqliteError(db_, "insert");
  return absl::OkStatus();
}

absl::Status JobStore::Update(const v1::Job& job) {
  absl::MutexLock lock(&mu_);
  Statement st(db_, "UPDATE jobs SET state = ?, job = ? WHERE id = ?");
  if (!st.ok()) return SqliteError(db_, "update");
  st.BindInt(1, job.state());
  st.BindBlob(2, job.SerializeAsString());
  st.BindText(3, job.id());
  if (st.Step() != SQLITE_DONE) return SqliteError(db_, "update");
  if (sqlite3_changes(db_) == 0) return absl::NotFoundError(absl::StrCat("no job ", job.id()));
  return absl::OkStatus();
}

absl::StatusOr<v1::Job> JobStore::Get(const std::string& id) {
  absl::MutexLock lock(&mu_);
  Statement st(db_, "SELECT job FROM jobs WHERE id = ?");
  if (!st.ok()) return SqliteError(db_, "get");
  st.BindText(1, id);
  const int rc = st.Step();
  if (rc == SQLITE_DONE) return absl::NotFoundError(absl::StrCat("no job '", id, "'"));
  if (rc != SQLITE_ROW) return SqliteError(db_, "get");
  v1::Job job;
  if (!job.ParseFromString(st.ColumnBytes(0))) return absl::DataLossError(absl::StrCat("job ", id, ": record does not parse"));
  return job;
}

absl::StatusOr<std::vector<v1::Job>> JobStore::List(v1::Job::State state) {
  absl::MutexLock lock(&mu_);
  Statement st(db_, state == v1::Job::STATE_UNSPECIFIED ? "SELECT job FROM jobs ORDER BY seq"
                                                         : "SELECT job FROM jobs WHERE state = ? ORDER BY seq");
  if (!st.ok()) return SqliteError(db_, "list");
  if (state != v1::Job::STATE_UNSPECIFIED) st.BindInt(1, state);
  std::vector<v1::Job> jobs;
  int rc;
  while ((rc = st.Step()) == SQLITE_ROW) {
    if (!jobs.emplace_back().ParseFromString(st.ColumnBytes(0))) return absl::DataLossError("job store: a record does not parse");
  }
  if (rc != SQLITE_DONE) return SqliteError(db_, "list");
  return jobs;
}

absl::Status JobStore::AppendLog(const std::string& id, const std::string& line) {
  absl::MutexLock lock(&mu_);
  Statement st(db_, "INSERT INTO job_log (job_id, line) VALUES (?, ?)");
  if (!st.ok()) return SqliteError(db_, "log");
  st.BindText(1, id);
  st.BindText(2, line);
  if (st.Step() != SQLITE_DONE) return SqliteError(db_, "log");
  return absl::OkStatus();
}

absl::StatusOr<std::vector<std::string>> JobStore::Log(const std::string& id) {
  absl::MutexLock lock(&mu_);
  Statement st(db_, "SELECT line FROM job_log WHERE job_id = ? ORDER BY seq");
  if (!st.ok()) return SqliteError(db_, "log");
  st.BindText(1, id);
  std::vector<std::string> lines;
  int rc;
  while ((rc = st.Step()) == SQLITE_ROW) lines.push_back(st.ColumnBytes(0));
  if (rc != SQLITE_DONE) return SqliteError(db_, "log");
  return lines;
}

}  // namespace dtfcn::server

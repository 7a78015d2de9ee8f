// Durable record of training jobs: an SQLite database file (WAL mode), one
// row per job holding its whole dtfcn.v1.Job, plus an append-only log of
// progress lines per job. Every write is a committed transaction, so a job
// is exactly as far as the store says after any crash.
#ifndef DTFCN_SERVER_TRAINER_JOB_STORE_H_
#define DTFCN_SERVER_TRAINER_JOB_STORE_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "dtfcn/v1/trainer.pb.h"

struct sqlite3;

namespace dtfcn::server {

class JobStore {
 public:
  // Opens (creating if needed) the database at `path`. A database another
  // connection holds is retried for `busy_timeout`, then UNAVAILABLE; a full
  // disk is RESOURCE_EXHAUSTED; each message says which.
  static absl::StatusOr<std::unique_ptr<JobStore>> Open(const std::string& path,
                                                        absl::Duration busy_timeout = absl::Seconds(5));
  ~JobStore();

  // Inserts a new job; ALREADY_EXISTS if its id is taken.
  absl::Status Insert(const v1::Job& job);
  // Replaces a job's record; NOT_FOUND if unknown.
  absl::Status Update(const v1::Job& job);
  absl::StatusOr<v1::Job> Get(const std::string& id);
  // Jobs in submission order; STATE_UNSPECIFIED = all.
  absl::StatusOr<std::vector<v1::Job>> List(v1::Job::State state);
  absl::Status AppendLog(const std::string& id, const std::string& line);
  absl::StatusOr<std::vector<std::string>> Log(const std::string& id);

 private:
  explicit JobStore(sqlite3* db) : db_(db) {}
  absl::Status Exec(const char* sql) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  absl::Mutex mu_;  // one connection, used by one thread at a time
  sqlite3* db_ ABSL_GUARDED_BY(mu_);
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_TRAINER_JOB_STORE_H_

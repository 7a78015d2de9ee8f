// The trainer's job store: its errors say what is wrong with the database,
// and by their code a caller can tell a full disk from a busy database.
#include "server/trainer/job_store.h"

#include <sqlite3.h>
#include <sys/mount.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "gtest/gtest.h"
#include "tests/unit/status_testing.h"

namespace dtfcn::server {
namespace {

namespace fs = std::filesystem;

fs::path FreshDir(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("job_store_test_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

v1::Job JobWithPayload(const std::string& id, size_t bytes) {
  v1::Job job;
  job.set_id(id);
  job.set_state(v1::Job::QUEUED);
  job.set_error(std::string(bytes, 'x'));  // any field: it makes the row large
  return job;
}

TEST(JobStoreTest, RoundTripsJobsAndLogs) {
  auto store = JobStore::Open((FreshDir("round_trip") / "jobs.db").string());
  ASSERT_OK(store);
  ASSERT_OK((*store)->Insert(JobWithPayload("job-1", 10)));
  EXPECT_EQ((*store)->Insert(JobWithPayload("job-1", 10)).code(), absl::StatusCode::kAlreadyExists);
  v1::Job job = JobWithPayload("job-1", 3);
  job.set_state(v1::Job::RUNNING);
  ASSERT_OK((*store)->Update(job));
  ASSERT_OK((*store)->AppendLog("job-1", "running"));
  auto got = (*store)->Get("job-1");
  ASSERT_OK(got);
  EXPECT_EQ(got->state(), v1::Job::RUNNING);
  EXPECT_EQ(*(*store)->Log("job-1"), std::vector<std::string>{"running"});
  EXPECT_EQ((*store)->Get("job-2").status().code(), absl::StatusCode::kNotFound);
}

TEST(JobStoreTest, AFullDiskIsResourceExhausted) {
  const fs::path dir = FreshDir("full");
  if (::mount("tmpfs", dir.c_str(), "tmpfs", 0, "size=256k") != 0) {
    GTEST_SKIP() << "cannot mount a small tmpfs here (" << std::strerror(errno) << "); needs root";
  }
  struct Unmount {
    fs::path path;
    ~Unmount() { ::umount2(path.c_str(), MNT_DETACH); }
  } unmount{dir};
  auto store = JobStore::Open((dir / "jobs.db").string());
  ASSERT_OK(store);
  absl::Status status;
  for (int i = 0; i < 100 && status.ok(); ++i) status = (*store)->Insert(JobWithPayload("job-" + std::to_string(i), 20000));
  EXPECT_EQ(status.code(), absl::StatusCode::kResourceExhausted) << status;
  EXPECT_NE(status.message().find("the disk or the database is full"), std::string::npos) << status;
}

TEST(JobStoreTest, ADatabaseHeldByAnotherConnectionIsUnavailableAfterRetries) {
  const fs::path path = FreshDir("busy") / "jobs.db";
  auto store = JobStore::Open(path.string(), absl::Milliseconds(50));
  ASSERT_OK(store);
  ASSERT_OK((*store)->Insert(JobWithPayload("job-1", 10)));
  sqlite3* other = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &other), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(other, "BEGIN EXCLUSIVE", nullptr, nullptr, nullptr), SQLITE_OK);
  const absl::Status status = (*store)->Update(JobWithPayload("job-1", 20));
  EXPECT_EQ(status.code(), absl::StatusCode::kUnavailable) << status;
  EXPECT_NE(status.message().find("busy timeout"), std::string::npos) << status;
  ASSERT_EQ(sqlite3_exec(other, "COMMIT", nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(other);
  EXPECT_OK((*store)->Update(JobWithPayload("job-1", 20))) << "free again: the write goes through";
}

}  // namespace
}  // namespace dtfcn::server

#include "server/common/work_pool.h"

#include <atomic>
#include <stdexcept>
#include <string>

#include "absl/synchronization/notification.h"
#include "gtest/gtest.h"

namespace dtfcn::server {
namespace {

// A call that lets an exception out does not end the pool's thread (nor the
// process): the pool reports it and runs the next call.
TEST(WorkPoolTest, AnExceptionAWorkItemLetsOutIsCaughtAndTheNextItemRuns) {
  std::atomic<int> escapes{0};
  std::string what;
  absl::Notification next_ran;
  {
    WorkPool pool(1, 8, 0, [&](const char* w) {
      what = w;
      ++escapes;
    });
    ASSERT_TRUE(pool.TrySchedule([] { throw std::runtime_error("boom"); }));
    ASSERT_TRUE(pool.TrySchedule([] { throw 42; }));
    ASSERT_TRUE(pool.TrySchedule([&] { next_ran.Notify(); }));
    EXPECT_TRUE(next_ran.WaitForNotificationWithTimeout(absl::Seconds(30)));
  }
  EXPECT_EQ(escapes, 2);
  EXPECT_EQ(what, "unknown exception");
}

// Queued items are bounded by the bytes they declare: a single item is always
// taken, more wait only while their sum stays within the bound.
TEST(WorkPoolTest, QueuedBytesAreBounded) {
  absl::Notification release;
  absl::Notification started;
  WorkPool pool(1, 64, /*max_queued_bytes=*/100);
  ASSERT_TRUE(pool.TrySchedule([&] {
    started.Notify();
    release.WaitForNotification();
  }));
  started.WaitForNotification();  // the thread holds the first item; the queue is empty
  EXPECT_TRUE(pool.TrySchedule([] {}, 150)) << "an item alone in the queue is taken whatever its size";
  EXPECT_FALSE(pool.TrySchedule([] {}, 1)) << "151 bytes would be queued";
  EXPECT_EQ(pool.queued_bytes(), 150);
  release.Notify();
}

}  // namespace
}  // namespace dtfcn::server

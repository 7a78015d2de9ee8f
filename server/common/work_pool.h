// A fixed pool of worker threads with a bounded queue, for model work that
// must not run on gRPC's callback threads. The queue is bounded in calls and,
// when given, in the bytes the queued calls hold (their requests), so that a
// burst of large requests cannot take the machine's memory before any check.
#ifndef DTFCN_SERVER_COMMON_WORK_POOL_H_
#define DTFCN_SERVER_COMMON_WORK_POOL_H_

#include <cstdint>
#include <deque>
#include <functional>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"

namespace dtfcn::server {

class WorkPool {
 public:
  // max_queued_bytes 0: no byte bound. `on_escape` (may be empty) hears of an
  // exception a work item let out; the pool catches it and goes on.
  WorkPool(int threads, int max_queued, int64_t max_queued_bytes = 0,
           std::function<void(const char* what)> on_escape = {});
  ~WorkPool();  // runs what is queued, then joins
  // False when the queue is full, or when `bytes` would take what is queued
  // over the byte bound (a call alone in the queue is always taken): the
  // caller answers RESOURCE_EXHAUSTED.
  bool TrySchedule(std::function<void()> work, int64_t bytes = 0);
  int queued() const;
  int64_t queued_bytes() const;
  int64_t max_queued_bytes() const { return max_queued_bytes_; }

 private:
  struct Item {
    std::function<void()> work;
    int64_t bytes = 0;
  };
  void Loop();
  const int max_queued_;
  const int64_t max_queued_bytes_;
  const std::function<void(const char*)> on_escape_;
  mutable absl::Mutex mu_;  // guards queue_, queued_bytes_ and stop_
  std::deque<Item> queue_ ABSL_GUARDED_BY(mu_);
  int64_t queued_bytes_ ABSL_GUARDED_BY(mu_) = 0;
  bool stop_ ABSL_GUARDED_BY(mu_) = false;
  std::vector<std::thread> threads_;
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_COMMON_WORK_POOL_H_

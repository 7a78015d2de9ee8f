// A fixed pool of worker threads with a bounded queue, for model work that
// must not run on gRPC's callback threads.
#ifndef DTFCN_SERVER_COMMON_WORK_POOL_H_
#define DTFCN_SERVER_COMMON_WORK_POOL_H_

#include <deque>
#include <functional>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"

namespace dtfcn::server {

class WorkPool {
 public:
  WorkPool(int threads, int max_queued);
  ~WorkPool();  // runs what is queued, then joins
  // False when the queue is full (the caller answers RESOURCE_EXHAUSTED).
  bool TrySchedule(std::function<void()> work);
  int queued() const;

 private:
  void Loop();
  const int max_queued_;
  mutable absl::Mutex mu_;  // guards queue_ and stop_
  std::deque<std::function<void()>> queue_ ABSL_GUARDED_BY(mu_);
  bool stop_ ABSL_GUARDED_BY(mu_) = false;
  std::vector<std::thread> threads_;
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_COMMON_WORK_POOL_H_

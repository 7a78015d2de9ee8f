#include "server/common/work_pool.h"

#include <exception>
#include <iostream>

#include "absl/strings/str_cat.h"
#include "model/util/log_line.h"

namespace dtfcn::server {

WorkPool::WorkPool(int threads, int max_queued, int64_t max_queued_bytes, std::function<void(const char*)> on_escape)
    : max_queued_(max_queued), max_queued_bytes_(max_queued_bytes), on_escape_(std::move(on_escape)) {
  for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { Loop(); });
}

WorkPool::~WorkPool() {
  {
    absl::MutexLock lock(&mu_);
    stop_ = true;
  }
  for (std::thread& t : threads_) t.join();
}

bool WorkPool::TrySchedule(std::function<void()> work, int64_t bytes) {
  absl::MutexLock lock(&mu_);
  if (stop_ || static_cast<int>(queue_.size()) >= max_queued_) return false;
  if (max_queued_bytes_ > 0 && !queue_.empty() && queued_bytes_ + bytes > max_queued_bytes_) return false;
  queue_.push_back({std::move(work), bytes});
  queued_bytes_ += bytes;
  return true;
}

int WorkPool::queued() const {
  absl::MutexLock lock(&mu_);
  return static_cast<int>(queue_.size());
}

int64_t WorkPool::queued_bytes() const {
  absl::MutexLock lock(&mu_);
  return queued_bytes_;
}

void WorkPool::Loop() {
  while (true) {
    Item item;
    {
      absl::MutexLock lock(&mu_);
      mu_.Await(absl::Condition(
          +[](WorkPool* p) ABSL_EXCLUSIVE_LOCKS_REQUIRED(p->mu_) { return p->stop_ || !p->queue_.empty(); }, this));
      if (queue_.empty()) return;  // stopping and drained
      item = std::move(queue_.front());
      queue_.pop_front();
      queued_bytes_ -= item.bytes;
    }
    // The callers catch what their calls throw (StatusOfCall); this is the
    // last line, so that one escape cannot end the process.
    try {
      item.work();
    } catch (const std::exception& e) {
      LogLine(std::cerr, absl::StrCat("work pool: a call let an exception out: ", e.what()));
      if (on_escape_) on_escape_(e.what());
    } catch (...) {
      LogLine(std::cerr, "work pool: a call let an exception of unknown type out");
      if (on_escape_) on_escape_("unknown exception");
    }
  }
}

}  // namespace dtfcn::server

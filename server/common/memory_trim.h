// Gives the memory malloc holds free back to the system now and then. The
// services keep freed buffers on the heap, so that the next forward or
// session reuses them without page faults (model/util/allocator.h); the
// price is that RSS follows the peak of what malloc ever held, and with
// sessions of every length coming and going the free share of that grows
// (a 10-minute soak: heap in use flat at ~175 MB, held 249 -> 277 MB).
// malloc_trim(0) returns the whole free pages of every arena; what is reused
// afterwards is faulted in again, so it runs seldom.
#ifndef DTFCN_SERVER_COMMON_MEMORY_TRIM_H_
#define DTFCN_SERVER_COMMON_MEMORY_TRIM_H_

#include <thread>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"

namespace dtfcn::server {

class MemoryTrimmer {
 public:
  // Trims every `interval` on a thread of its own; a zero or negative interval never does.
  explicit MemoryTrimmer(absl::Duration interval);
  ~MemoryTrimmer();  // stops at once and joins
  MemoryTrimmer(const MemoryTrimmer&) = delete;
  MemoryTrimmer& operator=(const MemoryTrimmer&) = delete;

  // Trims done so far.
  int trims() const;

 private:
  void Loop(absl::Duration interval);
  mutable absl::Mutex mu_;
  bool stop_ ABSL_GUARDED_BY(mu_) = false;
  int trims_ ABSL_GUARDED_BY(mu_) = 0;
  std::thread thread_;
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_COMMON_MEMORY_TRIM_H_

// glibc's allocator settings for a serving process. By default glibc gives
// every allocation of 128 KiB or more (a request's packed positions, a
// forward's activations) its own mmap() and hands freed heap back to the
// kernel as soon as 128 KiB are free at its top, so each large call faults
// its buffers in afresh: ~1.8 ms of CPU for a 558 KB Segment request through
// a server that computes nothing (segment_bench's echo path). Keeping large
// buffers on the heap makes them reusable from call to call; the cost is
// that the process keeps its high-water mark (up to the trim threshold per
// allocator arena) instead of returning it at once.
#ifndef DTFCN_SERVER_COMMON_HEAP_TUNING_H_
#define DTFCN_SERVER_COMMON_HEAP_TUNING_H_

#include <malloc.h>

namespace dtfcn::server {

inline void KeepLargeBuffersOnTheHeap() {
  mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc's largest allowed value
  mallopt(M_TRIM_THRESHOLD, 128 << 20);
}

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_COMMON_HEAP_TUNING_H_

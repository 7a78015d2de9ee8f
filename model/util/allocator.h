// glibc's allocator settings for processes that move buffers of megabytes:
// LibTorch's activations in every forward and backward pass, a Segment
// request's packed positions. By default glibc serves each such buffer with
// a fresh mmap() -- and a page fault per 4 KiB on first touch -- until its
// dynamic mmap threshold happens to grow past them, which depends on what the
// process allocated before. A fixed high threshold keeps them on the heap:
// the reference DTFCN forward went from 19.5 ms to 3.2 ms (2 threads), and a
// server that computes nothing answers a 558 KB Segment request in 0.4 ms
// instead of 2.0 ms (tests/bench/README.md). The cost: the process keeps
// its high-water mark instead of handing freed memory back at once.
#ifndef DTFCN_MODEL_UTIL_ALLOCATOR_H_
#define DTFCN_MODEL_UTIL_ALLOCATOR_H_

#include <malloc.h>

#include <mutex>

namespace dtfcn {

inline void KeepLargeBuffersOnTheHeap() {
  static std::once_flag once;
  std::call_once(once, [] {
    mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc's maximum on 64-bit
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
  });
}

}  // namespace dtfcn

#endif  // DTFCN_MODEL_UTIL_ALLOCATOR_H_

#include "server/common/memory_trim.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <memory>
#include <thread>
#include <vector>

#include "gtest/gtest.h"
#include "model/util/allocator.h"

namespace dtfcn::server {
namespace {

// This process's resident set, bytes (/proc/self/statm).
int64_t ResidentBytes() {
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  long pages = 0, resident = 0;
  if (f == nullptr) return -1;
  const int n = std::fscanf(f, "%ld %ld", &pages, &resident);
  std::fclose(f);
  return n == 2 ? int64_t{resident} * sysconf(_SC_PAGESIZE) : -1;
}

bool WaitFor(const MemoryTrimmer& trimmer, int trims) {
  for (int i = 0; i < 500 && trimmer.trims() < trims; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  return trimmer.trims() >= trims;
}

TEST(MemoryTrimmerTest, FreedMemoryTheHeapKeepsGoesBackToTheSystem) {
  KeepLargeBuffersOnTheHeap();  // as the services: freed buffers stay on the heap
  const int64_t before = ResidentBytes();
  ASSERT_GT(before, 0);
  {
    // 128 MiB in 256 KiB buffers (below the mmap threshold: heap), touched, then freed.
    std::vector<std::unique_ptr<char[]>> buffers;
    for (int i = 0; i < 512; ++i) {
      buffers.emplace_back(new char[256 << 10]);
      std::memset(buffers.back().get(), 1, 256 << 10);
    }
    ASSERT_GT(ResidentBytes(), before + (100 << 20));
  }
  const int64_t freed = ResidentBytes();
  EXPECT_GT(freed, before + (100 << 20)) << "the heap keeps what was freed (M_TRIM_THRESHOLD)";
  const MemoryTrimmer trimmer(absl::Milliseconds(10));
  ASSERT_TRUE(WaitFor(trimmer, 1));
  EXPECT_LT(ResidentBytes(), freed - (100 << 20)) << "the trim gives the free pages back";
}

TEST(MemoryTrimmerTest, TrimsAtItsIntervalAndStopsAtOnce) {
  const auto start = std::chrono::steady_clock::now();
  {
    const MemoryTrimmer trimmer(absl::Milliseconds(5));
    EXPECT_TRUE(WaitFor(trimmer, 3));
  }
  {
    const MemoryTrimmer hourly(absl::Hours(1));
    EXPECT_EQ(hourly.trims(), 0);
  }  // its destructor does not wait for the hour
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(10));
  const MemoryTrimmer never(absl::ZeroDuration());
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(never.trims(), 0);
}

}  // namespace
}  // namespace dtfcn::server

// CPU time (user + system) so far, from clock_gettime: of the whole process,
// or of the calling thread. Page faults count, so that touching fresh memory
// shows up where it is paid. And the cores that time can be spent on.
#ifndef DTFCN_SERVER_COMMON_CPU_TIME_H_
#define DTFCN_SERVER_COMMON_CPU_TIME_H_

#include <sched.h>
#include <time.h>

#include <algorithm>

#include "absl/time/time.h"

namespace dtfcn::server {

inline absl::Duration CpuClockTime(clockid_t clock) {
  timespec t{};
  if (clock_gettime(clock, &t) != 0) return absl::ZeroDuration();
  return absl::DurationFromTimespec(t);
}
inline absl::Duration ProcessCpuTime() { return CpuClockTime(CLOCK_PROCESS_CPUTIME_ID); }
inline absl::Duration ThreadCpuTime() { return CpuClockTime(CLOCK_THREAD_CPUTIME_ID); }

// Cores the process may run on (taskset, a container's cpuset).
inline int UsableCores() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) != 0) return 1;
  return std::max(1, CPU_COUNT(&set));
}

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_COMMON_CPU_TIME_H_

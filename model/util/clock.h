// The two clocks the project reads: wall time for records people read
// (cards, jobs), and a steady clock for durations (metrics).
#ifndef DTFCN_MODEL_UTIL_CLOCK_H_
#define DTFCN_MODEL_UTIL_CLOCK_H_

#include <chrono>
#include <string>

namespace dtfcn {

// Now in UTC as RFC 3339 to the second: "2026-12-20T22:51:18Z".
std::string NowRfc3339();

// Seconds from `start` to now on the steady clock.
inline double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace dtfcn

#endif  // DTFCN_MODEL_UTIL_CLOCK_H_

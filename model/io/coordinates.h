// The check every position a client sends goes through (whole takes and
// stream chunks): finite and within ±kMaxCoordinate. Kept apart from motion.h
// so that changing it rebuilds two files, not every reader of Motion.
#ifndef DTFCN_MODEL_IO_COORDINATES_H_
#define DTFCN_MODEL_IO_COORDINATES_H_

#include <cmath>
#include <cstddef>
#include <span>

#include "model/io/motion.h"

namespace dtfcn {

// Index of the first value that is not finite or is beyond ±kMaxCoordinate;
// values.size() if every one is good. Checks blocks without a branch per
// value (so the compiler vectorises them) and searches only a bad block:
// a 1500-frame take is ~20 µs instead of ~100 µs.
inline size_t FirstBadCoordinate(std::span<const float> values) {
  // NaN fails the comparison too.
  auto bad = [](float v) { return !(std::abs(v) <= kMaxCoordinate); };
  constexpr size_t kBlock = 64;
  size_t i = 0;
  for (; i + kBlock <= values.size(); i += kBlock) {
    bool any = false;
    for (size_t k = 0; k < kBlock; ++k) any |= bad(values[i + k]);
    if (any) break;
  }
  for (; i < values.size(); ++i) {
    if (bad(values[i])) return i;
  }
  return values.size();
}

}  // namespace dtfcn

#endif  // DTFCN_MODEL_IO_COORDINATES_H_

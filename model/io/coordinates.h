// The check every position a client sends goes through (whole takes and
// stream chunks): finite and within ±kMaxCoordinate. Kept apart from motion.h
// so that changing it rebuilds two files, not every reader of Motion.
// (~60 µs for a 1500-frame take of 31 joints, bound by reading the 558 KB:
// a vectorised block-wise check measured no faster.)
#ifndef DTFCN_MODEL_IO_COORDINATES_H_
#define DTFCN_MODEL_IO_COORDINATES_H_

#include <cmath>
#include <cstddef>
#include <span>

#include "model/io/motion.h"

namespace dtfcn {

// Index of the first value that is not finite or is beyond ±kMaxCoordinate;
// values.size() if every one is good.
inline size_t FirstBadCoordinate(std::span<const float> values) {
  for (size_t i = 0; i < values.size(); ++i) {
    if (!(std::abs(values[i]) <= kMaxCoordinate)) return i;  // NaN fails the comparison too
  }
  return values.size();
}

}  // namespace dtfcn

#endif  // DTFCN_MODEL_IO_COORDINATES_H_

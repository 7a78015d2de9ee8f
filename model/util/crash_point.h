// Named points where the crash tests (tests/faults) make the process die as
// if by kill -9, at a moment a timer-driven kill would rarely hit: halfway
// through writing a file, between writing a package and renaming it into
// place, and so on.
//
// The environment variable DTFCN_CRASH_AT selects one point, "NAME" (its first
// pass) or "NAME:N" (its N-th pass in this process). Unset, a point costs a
// test of an empty string.
#ifndef DTFCN_MODEL_UTIL_CRASH_POINT_H_
#define DTFCN_MODEL_UTIL_CRASH_POINT_H_

#include "absl/strings/string_view.h"

namespace dtfcn {

// Raises SIGKILL at the selected pass of `name`; otherwise does nothing.
void CrashPoint(absl::string_view name);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_UTIL_CRASH_POINT_H_

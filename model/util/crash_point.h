// Named points where the fault tests (tests/faults) make the process fail at
// a moment a timer-driven kill would rarely hit: halfway through writing a
// file, between writing a package and renaming it into place, inside a
// forward pass, and so on.
//
// DTFCN_CRASH_AT selects one point where the process dies as if by kill -9;
// DTFCN_THROW_AT selects one where model code throws std::runtime_error, as
// a LibTorch error would; DTFCN_PAUSE_AT (below) one where it waits. The
// first two take "NAME" (its first pass) or "NAME:N" (its N-th pass in this
// process). Unset, a point costs a test of an empty string.
//
// The points read the environment only in test builds (cmake
// -DDTFCN_FAULT_POINTS=ON, which tests/run-all.sh sets); elsewhere they are
// empty functions, so a production binary ignores these variables.
#ifndef DTFCN_MODEL_UTIL_CRASH_POINT_H_
#define DTFCN_MODEL_UTIL_CRASH_POINT_H_

#include "absl/strings/string_view.h"

namespace dtfcn {

// Raises SIGKILL at the pass of `name` DTFCN_CRASH_AT selects; otherwise does nothing.
void CrashPoint(absl::string_view name);

// Throws std::runtime_error at the pass of `name` DTFCN_THROW_AT selects;
// otherwise does nothing. Only inside model code that must turn any
// exception into a Status (the tests check that the process keeps serving).
void ThrowPoint(absl::string_view name);

// Sleeps at every pass of `name` while DTFCN_PAUSE_AT is "NAME:SECONDS" (a
// slow batch, a slow publication), so a test can act inside the window.
void PausePoint(absl::string_view name);

// True in a build with -DDTFCN_FAULT_POINTS=ON (the tests that need the
// points skip otherwise).
bool FaultPointsBuiltIn();

}  // namespace dtfcn

#endif  // DTFCN_MODEL_UTIL_CRASH_POINT_H_

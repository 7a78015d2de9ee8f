#!/usr/bin/env bash
# The whole test suite, from a fresh Debian bookworm machine (as root):
# installs dependencies, builds everything with ASan + UBSan (optimised, so
# the training tests stay fast), runs every ctest under the sanitizers (any
# report fails the test), then the libFuzzer targets.
#   bash tests/run-all.sh            (BUILD_DIR, FUZZ_SECONDS may be set)
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
build=${BUILD_DIR:-$src/build-asan}

bash "$src/deploy/install-deps.sh"

cmake -S "$src" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DDTFCN_SANITIZE=ON -DDTFCN_FAULT_POINTS=ON
cmake --build "$build"

# Every process the tests start inherits these: a UBSan report aborts like an
# ASan one; LeakSanitizer knows the one library that keeps a cache on purpose.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$src/tests/sanitizers/lsan.supp:print_suppressions=0}

status=0
(cd "$build" && ctest --output-on-failure -j"$(nproc)") || status=$?

FUZZ_SECONDS=${FUZZ_SECONDS:-60} bash "$src/tests/fuzz/run.sh" "$build-fuzz" || status=$?
exit $status

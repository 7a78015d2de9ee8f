#!/usr/bin/env bash
# The whole test suite, from a fresh Debian bookworm machine (as root):
# installs dependencies, builds (Release), runs every ctest, then the fuzzers.
#   bash tests/run-all.sh            (BUILD_DIR, FUZZ_SECONDS may be set)
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
build=${BUILD_DIR:-$src/build}

bash "$src/deploy/install-deps.sh"

cmake -S "$src" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$build"

status=0
(cd "$build" && ctest --output-on-failure -j"$(nproc)") || status=$?

FUZZ_SECONDS=${FUZZ_SECONDS:-60} bash "$src/tests/fuzz/run.sh" "$build-fuzz" || status=$?
exit $status

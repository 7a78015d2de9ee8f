#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan) and runs each for
# FUZZ_SECONDS (default 60) from the seed corpus. Exits non-zero on a crash.
#   tests/fuzz/run.sh [build-dir]
set -euo pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
build=${1:-$src/build-fuzz}
seconds=${FUZZ_SECONDS:-60}

cmake -S "$src" -B "$build" -G Ninja -DDTFCN_FUZZ=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_COMPILER=clang++ >/dev/null
cmake --build "$build" --target bvh_fuzzer

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for fuzzer in bvh; do
  mkdir -p "$work/$fuzzer"
  echo "fuzz: ${fuzzer}_fuzzer for ${seconds}s"
  (cd "$work" && "$build/tests/fuzz/${fuzzer}_fuzzer" -max_total_time="$seconds" -timeout=10 \
     -rss_limit_mb=2048 -max_len=16384 -dict="$src/tests/fuzz/$fuzzer.dict" -print_final_stats=1 \
     "$work/$fuzzer" "$src/tests/fuzz/corpus/$fuzzer") 2>&1 | grep -E '^(#[0-9]+[[:space:]]+DONE|stat::|==|SUMMARY|INFO: seed)|ERROR' || true
  # libFuzzer leaves crash-* files behind when it finds something.
  if ls "$work"/crash-* "$work"/leak-* "$work"/timeout-* >/dev/null 2>&1; then
    echo "fuzz: ${fuzzer}_fuzzer found a failing input" >&2
    exit 1
  fi
done
echo "fuzz: no crashes"

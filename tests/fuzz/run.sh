#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan) and runs each for
# FUZZ_SECONDS (default 60), as many at once as there are cores, from the seed corpus (tests/fuzz/corpus/<name>,
# made by make_seeds.py where not hand-written). Exits non-zero on a crash.
#   tests/fuzz/run.sh [build-dir]
set -euo pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
build=$(realpath -m "${1:-$src/build-fuzz}")
seconds=${FUZZ_SECONDS:-60}

cmake -S "$src" -B "$build" -G Ninja -DDTFCN_FUZZ=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_COMPILER=clang++ >/dev/null
fuzzers=(bvh asf_amc c3d labels manifest request stream)
cmake --build "$build" --target "${fuzzers[@]/%/_fuzzer}"

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# The C3D seeds are heads of the real files in tests/data/mocap, made here, never stored as seeds.
c3d_dir=${DTFCN_C3D_DIR:-$src/tests/data/mocap}
mkdir -p "$work/seeds/c3d"
if [[ -d "$c3d_dir" ]]; then
  python3 "$src/tests/fuzz/c3d_seeds.py" "$c3d_dir" "$work/seeds/c3d" 40000
else
  echo "fuzz: no $c3d_dir; c3d_fuzzer starts from an empty corpus" >&2
fi
seeds_of() { if [[ $1 == c3d ]]; then echo "$work/seeds/c3d"; else echo "$src/tests/fuzz/corpus/$1"; fi; }

# One fuzzer for `seconds`; its exit code in $work/$fuzzer.rc.
run_one() {
  local fuzzer=$1 rc=0 max_len=16384
  [[ $fuzzer == c3d ]] && max_len=40000  # a real file's header and parameters alone are 14 KB
  mkdir -p "$work/$fuzzer"
  local dict=()
  [[ -f "$src/tests/fuzz/$fuzzer.dict" ]] && dict=(-dict="$src/tests/fuzz/$fuzzer.dict")
  (cd "$work" && "$build/tests/fuzz/${fuzzer}_fuzzer" -max_total_time="$seconds" -timeout=10 \
     -rss_limit_mb=2048 -max_len="$max_len" "${dict[@]}" -print_final_stats=1 \
     -artifact_prefix="$work/${fuzzer}-" "$work/$fuzzer" "$(seeds_of "$fuzzer")") \
     >"$work/$fuzzer.log" 2>&1 || rc=$?
  echo "$rc" >"$work/$fuzzer.rc"
}

# As many at once as there are cores: each still gets its `seconds` of one core.
parallel=$(nproc)
for fuzzer in "${fuzzers[@]}"; do
  while (($(jobs -rp | wc -l) >= parallel)); do wait -n || true; done
  echo "fuzz: ${fuzzer}_fuzzer for ${seconds}s"
  run_one "$fuzzer" &
done
wait

failed=0
for fuzzer in "${fuzzers[@]}"; do
  rc=$(cat "$work/$fuzzer.rc")
  echo "fuzz: ${fuzzer}_fuzzer"
  grep -E '^(#[0-9]+[[:space:]]+DONE|stat::(number_of_executed_units|average_exec_per_sec|new_units_added)|INFO: seed)' \
    "$work/$fuzzer.log" || true
  if [[ $rc -ne 0 ]]; then
    echo "fuzz: ${fuzzer}_fuzzer failed (exit $rc):" >&2
    grep -A40 -E '^==[0-9]+==' "$work/$fuzzer.log" | head -60 >&2 || tail -40 "$work/$fuzzer.log" >&2
    for artifact in "$work/${fuzzer}"-*; do
      [[ -f "$artifact" ]] || continue
      mkdir -p "$src/build-fuzz-artifacts"
      cp "$artifact" "$src/build-fuzz-artifacts/"
      echo "fuzz: failing input saved as build-fuzz-artifacts/$(basename "$artifact")" >&2
    done
    failed=1
  fi
done
if [[ $failed -ne 0 ]]; then exit 1; fi
echo "fuzz: no crashes"

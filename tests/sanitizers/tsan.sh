#!/usr/bin/env bash
# ThreadSanitizer run of the services' concurrency tests: the stream
# scheduler and reactors, the model repository's hot reload, the work pool,
# the trainer's job manager, watchers and recovery, and the soak load, all
# through the real binaries built with -fsanitize=thread (-DDTFCN_TSAN=ON).
#
#   bash tests/sanitizers/tsan.sh            (BUILD_DIR default build-tsan)
#
# Every report of every process (tests and the services they start) lands in
# $BUILD_DIR/tsan-reports/; the run fails if that folder is not empty.
set -euo pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
build=${BUILD_DIR:-$src/build-tsan}
tests=(session_slots_test repository_test stream_engine_test stream_scheduler_test segmenter_server_test
       segmenter_lifecycle_test trainer_server_test segmenter_faults_test soak_smoke stream_load_bench_smoke
       stream_load_bench_performers_smoke)

cmake -S "$src" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DDTFCN_TSAN=ON -DDTFCN_FAULT_POINTS=ON >/dev/null
cmake --build "$build" --target dtfcn-server dtfcn-trainer dtfcn session_slots_test repository_test \
  stream_engine_test stream_scheduler_test segmenter_server_test segmenter_lifecycle_test trainer_server_test \
  segmenter_faults_test soak stream_load_bench

reports=$build/tsan-reports
rm -rf "$reports"
mkdir -p "$reports"
export TSAN_OPTIONS="log_path=$reports/report:suppressions=$src/tests/sanitizers/tsan.supp:ignore_noninstrumented_modules=1:second_deadlock_stack=1:history_size=4${TSAN_OPTIONS:+:$TSAN_OPTIONS}"
regex="^($(IFS='|'; echo "${tests[*]}"))\$"
status=0
(cd "$build" && ctest -R "$regex" --output-on-failure -j"$(nproc)") || status=$?

shopt -s nullglob
found=("$reports"/report*)
if ((${#found[@]})); then
  echo "tsan: ${#found[@]} process(es) reported:"
  grep -h "^WARNING: ThreadSanitizer\|^SUMMARY" "${found[@]}" | sort | uniq -c
  echo "full reports in $reports"
  status=1
else
  echo "tsan: no reports from ${#tests[@]} tests and the services they started"
fi
exit $status

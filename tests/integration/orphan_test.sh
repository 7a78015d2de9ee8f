#!/usr/bin/env bash
# A test program that dies leaves no service behind: segmenter_server_test is
# killed with SIGKILL once its dtfcn-server is up; the server must be gone a
# moment later (server_process.cc ties a child's life to its test).
#   orphan_test.sh SEGMENTER_SERVER_TEST
set -euo pipefail
test_binary=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$test_binary" --gtest_filter='*ListAndGetModel' >"$work/out.txt" 2>&1 &
test_pid=$!
server_pid=""
for _ in $(seq 1 300); do
  server_pid=$(pgrep -P "$test_pid" -f dtfcn-server || true)
  [[ -n "$server_pid" ]] && break
  sleep 0.1
done
[[ -n "$server_pid" ]] || { echo "FAIL: no dtfcn-server child appeared: $(cat "$work/out.txt")"; exit 1; }
# Still running (not a finished zombie), so that the kill is what ends it.
[[ $(awk '{print $3}' "/proc/$test_pid/stat") != Z ]] || { echo "FAIL: the test ended before it could be killed"; exit 1; }
kill -9 "$test_pid"
wait "$test_pid" 2>/dev/null || true
for _ in $(seq 1 50); do
  kill -0 "$server_pid" 2>/dev/null || { echo "PASS: dtfcn-server $server_pid ended with its test"; exit 0; }
  sleep 0.1
done
kill -9 "$server_pid" 2>/dev/null || true
echo "FAIL: dtfcn-server $server_pid outlived its killed test"
exit 1

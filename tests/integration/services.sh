# Sourced by the integration scripts, first thing: sets `work` to a fresh
# folder and, at exit, stops the services started and removes it.
#   fail MESSAGE                    prints "FAIL: MESSAGE" and exits 1
#   start NAME LOG BINARY ARGS...   runs BINARY ARGS --port 0 --metrics_port 0 in the background,
#                                   waits for its "listening on" line and sets NAME_port from it
#   stop_services                   SIGTERM to every service started, and waits for each
#   finish RC DIR                   (the exit trap) stops them; if the script failed, prints the end
#                                   of each service's log (a service that died says why); removes DIR
pids=()
logs=()
start() {
  local name=$1 log=$2
  shift 2
  logs+=("$log")
  "$@" --port 0 --metrics_port 0 >"$log" 2>&1 &
  pids+=($!)
  for _ in $(seq 1 600); do
    grep -q "listening on" "$log" && break
    kill -0 "${pids[-1]}" 2>/dev/null || break
    sleep 0.1
  done
  printf -v "${name}_port" '%s' "$(grep -o 'listening on [0-9.]*:[0-9]*' "$log" | grep -o '[0-9]*$')"
}
stop_services() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; wait "$p" 2>/dev/null || true; done
}
finish() {
  local rc=$1 dir=$2 log
  stop_services
  if ((rc != 0)); then
    for log in "${logs[@]}"; do
      echo "--- the last 40 lines of $(basename "$log")" >&2
      tail -n 40 "$log" >&2
    done
  fi
  rm -rf "$dir"
}
fail() { echo "FAIL: $*" >&2; exit 1; }
work=$(mktemp -d)
trap 'finish $? "$work"' EXIT

#!/usr/bin/env bash
# The main job, from a fresh Debian bookworm machine (as root): installs the
# dependencies, builds, starts dtfcn-trainer and dtfcn-server, trains a
# canonical-body DTFCN on synthetic takes through the trainer (a short job,
# about a minute), lets the server pick up the published version by itself,
# and segments a real CMU recording (01_01.bvh from Debian's
# assimp-testmodels: walking and forward jumps). The takes hold the
# generator's extended motions (jump, run, sit down) beside the paper's ten,
# so that 01_01's jumps come back as jumps.
#   bash deploy/quickstart.sh        (BUILD_DIR, WORK_DIR, EPOCHS may be set)
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
build=${BUILD_DIR:-$src/build}
work=${WORK_DIR:-$build/quickstart}
epochs=${EPOCHS:-40}

bash "$src/deploy/install-deps.sh"
cmake -S "$src" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$build" --target dtfcn dtfcn-server dtfcn-trainer

dtfcn=$build/client/cli/dtfcn
cmu=/usr/share/assimp/models/BVH/01_01.bvh
mkdir -p "$work/datasets" "$work/models"

echo "== Synthetic training data (70 labelled takes on the CMU skeleton, seed 1, with jump, run, sit_down)"
[[ -f "$work/datasets/synth70x/manifest.json" ]] ||
  "$dtfcn" synth --out "$work/datasets/synth70x" --sequences 70 --seed 1 --motions jump,run,sit_down | head -2

pids=()
cleanup() { for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; wait "$p" 2>/dev/null || true; done; }
trap cleanup EXIT
# start NAME LOG BINARY ARGS...: a service on free ports; sets NAME_port and NAME_metrics.
start() {
  local name=$1 log=$2
  shift 2
  "$@" --port 0 --metrics_port 0 >"$log" 2>&1 &
  pids+=($!)
  for _ in $(seq 1 600); do
    grep -q "listening on" "$log" && break
    kill -0 "${pids[-1]}" 2>/dev/null || { cat "$log"; exit 1; }
    sleep 0.1
  done
  printf -v "${name}_port" '%s' "$(grep -o 'listening on [0-9.]*:[0-9]*' "$log" | grep -o '[0-9]*$')"
  printf -v "${name}_metrics" '%s' "$(grep -o 'metrics on [0-9.]*:[0-9]*' "$log" | grep -o '[0-9]*$')"
}
echo "== Starting dtfcn-trainer and dtfcn-server"
start trainer "$work/trainer.log" "$build/server/trainer/dtfcn-trainer" --data_root "$work/datasets" \
  --model_repository "$work/models" --state_dir "$work/trainer-state"
start server "$work/server.log" "$build/server/segmenter/dtfcn-server" --model_repository "$work/models" \
  --repository_poll_seconds 1
T="--trainer 127.0.0.1:$trainer_port"
S="--server 127.0.0.1:$server_port"

if ! "$dtfcn" models walker $S >/dev/null 2>&1; then
  echo "== Training DTFCN (canonical body) through dtfcn-trainer: 2-fold CV x $epochs epochs, then a final fit, published as 'walker'"
  "$dtfcn" train submit $T --data synth70x --model walker --body canonical --folds 2 --epochs "$epochs" \
    --publish always --watch |
    grep -E "^job-|done:|^fold +train|^mean|^std|published"
  echo "== Waiting for dtfcn-server to load it"
  for _ in $(seq 1 100); do "$dtfcn" models $S 2>/dev/null | grep -q "READY" && break; sleep 0.2; done
fi

echo "== Segmenting $cmu"
"$dtfcn" segment "$cmu" $S

echo
echo "Metrics:    curl -s http://127.0.0.1:$server_metrics/metrics | grep dtfcn_      (dtfcn-server)"
echo "            curl -s http://127.0.0.1:$trainer_metrics/metrics | grep dtfcn_     (dtfcn-trainer)"
echo "Next steps: the README — dtfcn stream / ingest / render / models / health against these services,"
echo "            training with all 7 folds, the paper's study (model/README.md), deploy/ for Docker and Kubernetes."
echo "            The services stop when this script ends; logs are in $work."

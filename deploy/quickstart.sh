#!/usr/bin/env bash
# The main job, from a fresh Debian bookworm machine (as root): installs the
# dependencies, builds, trains a DTFCN on the synthetic benchmark (a short
# run, about a minute), starts dtfcn-server with it, and segments a real CMU
# recording (01_01.bvh from Debian's assimp-testmodels) through gRPC.
#   bash deploy/quickstart.sh        (BUILD_DIR, WORK_DIR, EPOCHS may be set)
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
build=${BUILD_DIR:-$src/build}
work=${WORK_DIR:-$build/quickstart}
epochs=${EPOCHS:-40}

bash "$src/deploy/install-deps.sh"
cmake -S "$src" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$build" --target dtfcn dtfcn-server

dtfcn=$build/client/cli/dtfcn
server=$build/server/segmenter/dtfcn-server
cmu=/usr/share/assimp/models/BVH/01_01.bvh
mkdir -p "$work"

echo "== Synthetic training data (70 labelled takes on the CMU skeleton, seed 1)"
[[ -f "$work/synth70/manifest.json" ]] || "$dtfcn" synth --out "$work/synth70" --sequences 70 --seed 1 | head -2

if [[ ! -d "$work/models/walker/1" ]]; then
  echo "== Training DTFCN: 2-fold CV x $epochs epochs, then a final fit, published to $work/models/walker"
  "$dtfcn" train --data "$work/synth70" --folds 2 --epochs "$epochs" --quiet --out "$work/models/walker"
fi

echo "== Starting dtfcn-server"
log=$work/server.log
"$server" --model_repository "$work/models" --port 0 --metrics_port 0 >"$log" 2>&1 &
pid=$!
trap 'kill "$pid" 2>/dev/null || true' EXIT
for _ in $(seq 1 100); do
  grep -q "listening on" "$log" && break
  kill -0 "$pid" 2>/dev/null || { cat "$log"; exit 1; }
  sleep 0.1
done
port=$(grep -o 'listening on [0-9.]*:[0-9]*' "$log" | grep -o '[0-9]*$')
metrics=$(grep -o 'metrics on [0-9.]*:[0-9]*' "$log" | grep -o '[0-9]*$')

echo "== Segmenting $cmu"
"$dtfcn" segment "$cmu" --server "127.0.0.1:$port"

echo
echo "Metrics:    curl -s http://127.0.0.1:$metrics/metrics | grep dtfcn_"
echo "Next steps: the README (training with all 7 folds, the study, the server's flags)."
kill -TERM "$pid"
wait "$pid" || true
trap - EXIT

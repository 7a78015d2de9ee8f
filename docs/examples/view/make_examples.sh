#!/usr/bin/env bash
# Writes this folder's pages and screenshots as the README below them says:
# a canonical-body model trained on synthetic takes, a dtfcn-server on a
# loopback port, `dtfcn view` of CMU 01_01 and the Kinetics Toolkit walk, and
# headless Chromium's screenshot of each page. tests/integration runs it
# small (SEQUENCES=6 EPOCHS=1) so that it keeps working.
#   docs/examples/view/make_examples.sh BUILD_DIR [OUT_DIR]     (default OUT_DIR: this folder)
#   SEQUENCES (50), EPOCHS (100) may be set.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
src=$(cd "$here/../../.." && pwd)
build=$(realpath "$1")
out=$(realpath -m "${2:-$here}")
sequences=${SEQUENCES:-50}
epochs=${EPOCHS:-100}
dtfcn=$build/client/cli/dtfcn
work=$(mktemp -d)
server_pid=
trap '[[ -n $server_pid ]] && kill -TERM $server_pid 2>/dev/null; wait 2>/dev/null; rm -rf "$work"' EXIT

"$dtfcn" synth --out "$work/synth" --sequences "$sequences" --seed 1 --motions jump,run,sit_down >/dev/null
"$build/server/trainer/dtfcn-trainer" train --data "$work/synth" --body canonical --folds 2 --epochs "$epochs" \
  --quiet --out "$work/models/walker" >/dev/null
"$build/server/segmenter/dtfcn-server" --model_repository "$work/models" --port 0 --metrics_port 0 >"$work/server.log" 2>&1 &
server_pid=$!
for _ in $(seq 1 300); do grep -q "listening on" "$work/server.log" && break; sleep 0.1; done
port=$(grep -o 'listening on [0-9.]*:[0-9]*' "$work/server.log" | grep -o '[0-9]*$') \
  || { echo "make_examples: dtfcn-server did not start: $(cat "$work/server.log")" >&2; exit 1; }

mkdir -p "$out"
# From the checkout, so that a page names its take by the repository's path.
(cd "$src" && "$dtfcn" view /usr/share/assimp/models/BVH/01_01.bvh tests/data/mocap/gait/kineticstoolkit/walk.c3d \
  --out "$out" --server "127.0.0.1:$port")
# The screenshots, of a frame inside each take.
for page in 01_01.bvh:120 walk.c3d:120; do
  name=${page%%:*}
  chromium --headless --no-sandbox --disable-gpu --hide-scrollbars --window-size=1150,1000 \
    --screenshot="$out/${name%%.*}.png" "file://$out/$name.html#frame=${page##*:}" >/dev/null 2>&1
  [[ -s $out/${name%%.*}.png ]] || { echo "make_examples: no screenshot of $name.html" >&2; exit 1; }
done
echo "make_examples: $out/01_01.bvh.html, walk.c3d.html, 01_01.png, walk.png"

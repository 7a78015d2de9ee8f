#!/usr/bin/env bash
# The main job, from a fresh Debian bookworm machine (as root): installs the
# dependencies, builds, and runs the data tools on real and synthetic motion.
#   bash deploy/quickstart.sh        (BUILD_DIR, WORK_DIR may be set)
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
build=${BUILD_DIR:-$src/build}
work=${WORK_DIR:-$src/build/quickstart}

bash "$src/deploy/install-deps.sh"
cmake -S "$src" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$build" --target dtfcn

dtfcn=$build/client/cli/dtfcn
echo
echo "== A real CMU recording (Debian's assimp-testmodels):"
"$dtfcn" inspect /usr/share/assimp/models/BVH/01_01.bvh
echo
echo "== The synthetic benchmark dataset (70 labelled takes, seed 1):"
"$dtfcn" synth --out "$work/synth70" --sequences 70 --seed 1
echo
echo "Dataset written to $work/synth70 (BVH + .segments + manifest.json)."

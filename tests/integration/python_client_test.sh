#!/usr/bin/env bash
# The Python client package (client/python) as a user installs it: pip,
# offline, into a fresh venv over Debian's python3-grpcio, python3-protobuf
# and python3-numpy (its build generates the stubs from proto/), then its
# pytest suite against real dtfcn-server processes.
#   python_client_test.sh DTFCN DTFCN_SERVER SOURCE_DIR DTFCN_TRAINER [PYTEST ARGS...]
set -euo pipefail
dtfcn=$(realpath "$1")
server=$(realpath "$2")
source_dir=$(realpath "$3")
trainer=$(realpath "$4")
shift 4
source "$(dirname "$0")/services.sh"  # fail; $work, removed at exit

# A copy: pip builds in the tree it is given (build/, *.egg-info).
mkdir -p "$work/src/client"
cp -r "$source_dir/proto" "$work/src/proto"
cp -r "$source_dir/client/python" "$work/src/client/python"
/usr/bin/python3 -m venv --system-site-packages "$work/venv"
"$work/venv/bin/pip" install --no-index --quiet "$work/src/client/python" >"$work/pip.log" 2>&1 ||
  fail "pip install ./client/python: $(cat "$work/pip.log")"
"$work/venv/bin/python" -c "import dtfcn, dtfcn.v1.segmenter_pb2" || fail "the installed package does not import"

# walker: the CMU skeleton of 01_01.bvh; anybody: the canonical body, for C3D.
"$dtfcn" synth --out "$work/data" --sequences 4 --min_frames 200 --max_frames 260 --seed 3 >/dev/null
"$trainer" train --data "$work/data" --folds 2 --epochs 1 --channels 8 --out "$work/repo/walker" --quiet >/dev/null
"$trainer" train --data "$work/data" --body canonical --folds 2 --epochs 1 --channels 8 \
  --out "$work/repo/anybody" --quiet >/dev/null

cd "$source_dir/client/python/tests"
DTFCN_SERVER=$server DTFCN_MODELS=$work/repo DTFCN_C3D=$source_dir/tests/data/mocap/c3d/Qualisys.c3d \
  DTFCN_CMU=$source_dir/tests/data/mocap/cmu \
  "$work/venv/bin/python" -m pytest -q -p no:cacheprovider "$@" . 2>&1 | tee "$work/pytest.log"
[[ ${PIPESTATUS[0]} -eq 0 ]] || fail "pytest failed"
echo "python_client_test: OK"

#!/usr/bin/env bash
# dtfcn view end to end: pages of a BVH and a C3D take (with its lab's foot
# events) and the index of an ingested folder, written through a real
# dtfcn-server and checked in a real browser (view_browser_test.py).
#   view_test.sh DTFCN DTFCN_SERVER DTFCN_TRAINER SOURCE_DIR SCREENSHOTS_DIR
set -euo pipefail
dtfcn=$1
server=$2
trainer=$3
source_dir=$4
shots=$5
source "$(dirname "$0")/services.sh"  # fail, start; $work, removed at exit

"$dtfcn" synth --out "$work/data" --sequences 6 --min_frames 300 --max_frames 400 --fps 30 >/dev/null
"$trainer" train --data "$work/data" --body canonical --folds 2 --epochs 2 --channels 8 --out "$work/repo/anybody" \
  --quiet >/dev/null
start server "$work/server.log" "$server" --model_repository "$work/repo"
[[ -n $server_port ]] || fail "server did not start: $(cat "$work/server.log")"
S=127.0.0.1:$server_port

# An ingested folder: two BVH rigs and a C3D walk with foot events.
mkdir -p "$work/takes/gait"
cp /usr/share/assimp/models/BVH/01_01.bvh /usr/share/assimp/models/BVH/Boxing_Toes.bvh "$work/takes/"
cp "$source_dir/tests/data/mocap/gait/kineticstoolkit/walk.c3d" "$work/takes/gait/"
"$dtfcn" ingest "$work/takes" --out "$work/takes.sqlite" --server "$S" >/dev/null
"$dtfcn" view "$work/takes.sqlite" --out "$work/pages" --server "$S" >"$work/view.log" ||
  fail "view of the database: $(cat "$work/view.log")"
grep -q "index.html (3 takes)" "$work/view.log" || fail "no index of 3 takes: $(cat "$work/view.log")"
mkdir -p "$work/records"
for take in 01_01.bvh Boxing_Toes.bvh gait/walk.c3d; do
  page=${take//\//__}
  [[ -s $work/pages/$page.html ]] || fail "no page $page.html: $(cat "$work/view.log")"
  "$dtfcn" segment --server "$S" --format json "$work/takes/$take" >"$work/records/$page.json"
done
# Errors: no --out; a file that is no take.
if "$dtfcn" view "$work/takes/01_01.bvh" --server "$S" 2>"$work/err.txt"; then fail "view without --out"; fi
grep -q -- "--out" "$work/err.txt" || fail "the error does not name --out: $(cat "$work/err.txt")"
printf 'HIERARCHY\n' >"$work/bad.bvh"
if "$dtfcn" view "$work/bad.bvh" --out "$work/bad" --server "$S" 2>"$work/err.txt"; then fail "a bad BVH viewed"; fi
grep -q "bad.bvh" "$work/err.txt" || fail "the error does not name the file: $(cat "$work/err.txt")"

# --labels events: a C3D's events make its truth; a BVH has none, and says so.
"$dtfcn" view "$work/takes/gait/walk.c3d" --labels events --out "$work/events" --server "$S" >/dev/null ||
  fail "view --labels events of a C3D with events"
grep -q '"truth":{"source"' "$work/events/walk.c3d.html" || fail "no truth in the page of a C3D viewed with its events"
if "$dtfcn" view "$work/takes/01_01.bvh" --labels events --out "$work/events" --server "$S" 2>"$work/err.txt"; then
  fail "--labels events accepted for a BVH"
fi
grep -q "01_01.bvh" "$work/err.txt" || fail "the error does not name the file: $(cat "$work/err.txt")"

mkdir -p "$shots"
/usr/bin/python3 "$(dirname "$0")/view_browser_test.py" "$work/pages" "$work/records" "$shots" ||
  fail "the browser test"
echo "view_test: OK (screenshots in $shots)"

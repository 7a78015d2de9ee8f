#!/usr/bin/env bash
# Any rig through the real binaries: dtfcn-trainer trains a model of the
# canonical body on synthetic BVH takes; dtfcn-server then segments a BVH of
# another skeleton (Boxing_Toes) and a C3D marker set (Qualisys.c3d) with no
# per-file options, streams the C3D as Segment does, takes a map file the user
# wrote, and dtfcn-trainer eval scores the C3D against its own gait events. A
# lower-body Plug-in Gait trial (walk.c3d) and one whose lower body is lost at
# both ends (sample09) go through inspect, segment, stream, ingest, render and
# eval the same way.
#   cli_any_rig_test.sh DTFCN_BINARY DTFCN_SERVER_BINARY DTFCN_TRAINER_BINARY C3D_DIR GAIT_DIR
set -euo pipefail
dtfcn=$1
server=$2
trainer=$3
c3d_dir=$4
gait_dir=$5
source "$(dirname "$0")/services.sh"  # fail, start; $work, removed at exit
qualisys=$c3d_dir/Qualisys.c3d
boxing=/usr/share/assimp/models/BVH/Boxing_Toes.bvh
walk=$gait_dir/kineticstoolkit/walk.c3d
lost_ends=$gait_dir/btkdata/c3d.org__sample09__PlugInC3D.c3d

# inspect reads a C3D: markers, rate, events; a truncated file is refused, or read when asked.
"$dtfcn" inspect "$qualisys" >"$work/inspect.txt" || fail "inspect: $(cat "$work/inspect.txt")"
grep -q "55 markers (55 usable), 340 frames at 200.000 Hz" "$work/inspect.txt" || fail "inspect: $(cat "$work/inspect.txt")"
grep -q "event LHS at 3.590 s" "$work/inspect.txt" || fail "no events: $(cat "$work/inspect.txt")"
grep -q "skeleton map: qualisys" "$work/inspect.txt" || fail "no map choice: $(cat "$work/inspect.txt")"
"$dtfcn" inspect "$boxing" | grep -q "skeleton map: boxing" || fail "inspect Boxing_Toes: no map choice"
if "$dtfcn" inspect "$c3d_dir/Optotrak.c3d" 2>"$work/err.txt"; then fail "truncated C3D accepted"; fi
grep -q "promises 1149 frames" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"
"$dtfcn" inspect --allow_truncated "$c3d_dir/Optotrak.c3d" | grep -q "warning: truncated: read 29 of the 1149" \
  || fail "--allow_truncated"
# A lower-body trial: its model outputs are no markers, its map gives the lower body.
"$dtfcn" inspect "$walk" >"$work/walk-inspect.txt" || fail "inspect walk: $(cat "$work/walk-inspect.txt")"
grep -q "58 markers (58 usable), 221 frames at 100.000 Hz" "$work/walk-inspect.txt" || fail "inspect walk: $(head -1 "$work/walk-inspect.txt")"
grep -q "model outputs stored as points (not markers): 14 angles, 10 forces, 8 moments, 6 powers" "$work/walk-inspect.txt" \
  || fail "inspect walk outputs: $(cat "$work/walk-inspect.txt")"
grep -q "skeleton map: plug-in-gait (9 of 18 canonical points; absent: chest, neck, head," "$work/walk-inspect.txt" \
  || fail "inspect walk map: $(cat "$work/walk-inspect.txt")"
"$dtfcn" inspect "$lost_ends" >"$work/ends-inspect.txt" || fail "inspect sample09: $(cat "$work/ends-inspect.txt")"
grep -q "gap: RKNE missing for 27 frames (0.450 s) from frame 255" "$work/ends-inspect.txt" \
  || fail "inspect sample09: no gap listed: $(cat "$work/ends-inspect.txt")"

# The built-in maps, and one written out as the template of a user's own.
"$dtfcn" maps >"$work/maps.txt"
for map in cmu boxing qualisys plug-in-gait mixamo biped canonical; do
  grep -q "^$map " "$work/maps.txt" || fail "maps lacks $map: $(cat "$work/maps.txt")"
done
"$dtfcn" maps qualisys | sed 's/^left_knee = L_FLE L_FME$/left_knee = L_FLE/; s/^name qualisys$/name lateral-knee/' \
  >"$work/lateral.map"
grep -q "left_knee = L_FLE$" "$work/lateral.map" || fail "map template: $(cat "$work/lateral.map")"

"$dtfcn" synth --out "$work/data" --sequences 6 --min_frames 300 --max_frames 400 --fps 30 >/dev/null
"$trainer" train --data "$work/data" --body canonical --folds 2 --epochs 2 --channels 8 --quiet \
  --out "$work/repo/anybody" >"$work/train.txt" || fail "train: $(tail -3 "$work/train.txt")"
grep -q '"body": "canonical"' "$work/repo/anybody/1/model_card.json" || fail "card lacks the body"
grep -q '"left_wrist"' "$work/repo/anybody/1/model_card.json" || fail "card lacks the canonical joints"
grep -Eq '"(upper_body_dropout|upperBodyDropout)": 0.25' "$work/repo/anybody/1/model_card.json" \
  || fail "card lacks the default upper-body dropout"
if "$trainer" train --data "$work/data" --body cmu --epochs 1 2>"$work/err.txt"; then fail "--body cmu accepted"; fi
grep -q 'body must be empty' "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"

# The lab's gait events as ground truth.
"$trainer" eval --model "$work/repo/anybody/1" --data "$qualisys" >"$work/gait.txt" || fail "eval: $(cat "$work/gait.txt")"
grep -q "skeleton map qualisys" "$work/gait.txt" || fail "eval: $(head -2 "$work/gait.txt")"
grep -q "step boundaries: 4 true" "$work/gait.txt" || fail "eval: $(cat "$work/gait.txt")"
grep -q "^frame accuracy" "$work/gait.txt" || fail "eval: $(cat "$work/gait.txt")"
"$trainer" eval --model "$work/repo/anybody/1" --data "$walk" >"$work/gait-walk.txt" || fail "eval walk: $(cat "$work/gait-walk.txt")"
grep -q "skeleton map plug-in-gait" "$work/gait-walk.txt" || fail "eval walk: $(head -2 "$work/gait-walk.txt")"
"$trainer" eval --model "$work/repo/anybody/1" --data "$lost_ends" >"$work/gait-ends.txt" || fail "eval sample09: $(cat "$work/gait-ends.txt")"
grep -Eq "^[0-9]+ frames without data \(no lower body\) left out" "$work/gait-ends.txt" || fail "eval sample09: $(head -3 "$work/gait-ends.txt")"
# One trial's gait table: its 4 strikes and 3 foot-offs, the model and the Zeni rule scored alike.
grep -Eq "^Qualisys.c3d +4\+3 +model +[0-9.]+ [0-9.]+ " "$work/gait.txt" || fail "gait table: $(tail -4 "$work/gait.txt")"
grep -Eq "^ +Zeni +[0-9.]+ [0-9.]+ [0-9.]+ " "$work/gait.txt" || fail "gait table: $(tail -4 "$work/gait.txt")"
# A folder of trials (no manifest.json): every trial with foot events, then the pooled rows.
"$trainer" eval --model "$work/repo/anybody/1" --data "$gait_dir" >"$work/gait-all.txt" || fail "eval folder: $(cat "$work/gait-all.txt")"
[[ $(grep -c " Zeni " "$work/gait-all.txt") == 11 ]] || fail "eval folder: $(cat "$work/gait-all.txt")"
[[ $(grep -c " hybrid " "$work/gait-all.txt") == 11 ]] || fail "eval folder, hybrid rows: $(cat "$work/gait-all.txt")"
grep -Eq "^pooled \(10 trials\) +70\+63 +model" "$work/gait-all.txt" || fail "eval folder: $(tail -3 "$work/gait-all.txt")"
grep -q "^kineticstoolkit/walk.c3d " "$work/gait-all.txt" || fail "eval folder names: $(cat "$work/gait-all.txt")"
# The same figures as JSON (GaitEvaluation).
"$trainer" eval --model "$work/repo/anybody/1" --data "$gait_dir" --results "$work/gait-all.json" >/dev/null \
  || fail "eval --results"
/usr/bin/python3 -c "
import json, sys
g = json.load(open(sys.argv[1]))
assert len(g['trials']) == 10 and g['pooled']['trial'] == 'pooled (10 trials)', g.get('pooled')
assert int(g['pooled']['model_strikes']['truth']) == 70 and int(g['pooled']['zeni_offs']['truth']) == 63, g['pooled']
assert sum(int(t['model_strikes']['truth']) for t in g['trials']) == 70
assert len(g['pooled']['zeni_strikes']['errors_ms']) == int(g['pooled']['zeni_strikes']['matched_50ms'])
assert int(g['pooled']['hybrid_strikes']['truth']) == 70, g['pooled']
assert sum(len(t['hybrid_strike_times'].get('left_s', [])) + len(t['hybrid_strike_times'].get('right_s', []))
           for t in g['trials']) > 0
" "$work/gait-all.json" || fail "gait JSON: $(head -c 400 "$work/gait-all.json")"

# Fine-tuning on real trials of three labs at 60, 100 and 120 Hz, one left out per fold, the synthetic
# takes replayed: the held-out trials are scored against their events, and the card names the parent.
mkdir -p "$work/real"
ln -s "$lost_ends" "$work/real/sample09.c3d"
ln -s "$walk" "$work/real/walk.c3d"
ln -s "$gait_dir/btkdata/others__FunctionalWalk.c3d" "$work/real/functional.c3d"
cat >"$work/real/manifest.json" <<'JSON'
{"name": "real", "frame_rate": 100, "label_names": ["left_step", "right_step"],
 "sequences": [{"motion": "sample09.c3d", "labels_from_events": "gait_steps"},
               {"motion": "walk.c3d", "labels_from_events": "gait_steps"},
               {"motion": "functional.c3d", "labels_from_events": "gait_steps"}]}
JSON
"$trainer" train --data "$work/real" --init_from "$work/repo/anybody/1" --replay_data "$work/data" --folds 3 --epochs 1 \
  --quiet --out "$work/tuned/lab" >"$work/tune.txt" || fail "fine-tune: $(tail -5 "$work/tune.txt")"
grep -q "from $work/repo/anybody/1" "$work/tune.txt" || fail "fine-tune: $(head -2 "$work/tune.txt")"
grep -Eq "^pooled \(3 trials\) +[0-9]+\+[0-9]+ +model" "$work/tune.txt" || fail "fine-tune table: $(tail -12 "$work/tune.txt")"
grep -q "^walk.c3d " "$work/tune.txt" || fail "fine-tune table: $(tail -12 "$work/tune.txt")"
/usr/bin/python3 -c "
import json, sys
card = json.load(open(sys.argv[1]))
p = card['fine_tuned_from']
assert p['package'] == sys.argv[2] and p['model_name'] == 'anybody' and int(p['version']) == 1, p
assert card['dataset_name'] == 'real' and len(card['label_names']) == 10, card['label_names']
assert 'replayed in every epoch' in card['notes'], card['notes']
" "$work/tuned/lab/1/model_card.json" "$work/repo/anybody/1" || fail "fine-tuned card"
if "$trainer" train --data "$work/real" --init_from "$work/repo/anybody/1" --channels 32 --folds 3 --epochs 1 \
  2>"$work/err.txt"; then fail "--channels against the parent accepted"; fi
grep -q "architecture.channels is 32 but the parent" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"

start server "$work/server.log" "$server" --model_repository "$work/repo"
[[ -n "$server_port" ]] || fail "server did not start: $(cat "$work/server.log")"
S="--server 127.0.0.1:$server_port"

# No per-file options: each rig finds its map.
"$dtfcn" segment "$qualisys" $S >"$work/c3d.txt" || fail "segment C3D: $(cat "$work/c3d.txt")"
grep -q "Qualisys.c3d: 340 frames at [0-9.]* Hz, model anybody version 1, skeleton map qualisys" "$work/c3d.txt" \
  || fail "segment C3D: $(head -2 "$work/c3d.txt")"
"$dtfcn" segment "$boxing" $S >"$work/boxing.txt" || fail "segment Boxing_Toes: $(cat "$work/boxing.txt")"
grep -q "Boxing_Toes.bvh: 3070 frames at [0-9.]* Hz, model anybody version 1, skeleton map boxing" "$work/boxing.txt" \
  || fail "segment Boxing_Toes: $(head -2 "$work/boxing.txt")"
# Lower-body Plug-in Gait, and frames without data, with no option either.
"$dtfcn" segment "$walk" $S >"$work/walk.txt" || fail "segment walk: $(cat "$work/walk.txt")"
grep -q "walk.c3d: 221 frames at [0-9.]* Hz, model anybody version 1, skeleton map plug-in-gait (absent: chest, neck, head," "$work/walk.txt" \
  || fail "segment walk: $(head -2 "$work/walk.txt")"
"$dtfcn" segment "$lost_ends" $S >"$work/ends.txt" || fail "segment sample09: $(cat "$work/ends.txt")"
grep -Eq "^ +[0-9]+ +[0-9]+ .*no_data" "$work/ends.txt" || fail "segment sample09: no no_data segment: $(cat "$work/ends.txt")"
"$dtfcn" stream "$walk" $S --rate 0 --chunk_frames 3 >"$work/walk-stream.txt" || fail "stream walk: $(tail -3 "$work/walk-stream.txt")"
"$dtfcn" render "$walk" -o "$work/walk.png" --model anybody $S >"$work/render.txt" 2>&1 || fail "render walk: $(cat "$work/render.txt")"
[[ -s "$work/walk.png" ]] || fail "render walk: no picture"
# A C3D streamed marker by marker gives Segment's segments.
"$dtfcn" stream "$qualisys" $S --rate 0 --chunk_frames 5 >"$work/stream.txt" || fail "stream: $(tail -3 "$work/stream.txt")"
grep -q "skeleton map qualisys" "$work/stream.txt" || fail "stream: $(head -2 "$work/stream.txt")"
rows() { grep -E '^ +[0-9]+ +[0-9]+ ' "$1" | awk '{print $1, $2, $3, $4, $5}'; }
[[ -n "$(rows "$work/c3d.txt")" ]] || fail "no segment rows"
diff <(rows "$work/c3d.txt") <(rows "$work/stream.txt") >"$work/stream.diff" || fail "stream != segment: $(head "$work/stream.diff")"
diff <(rows "$work/walk.txt") <(rows "$work/walk-stream.txt") >"$work/walk-stream.diff" \
  || fail "lower-body stream != segment: $(head "$work/walk-stream.diff")"
# Two performers in one capture (the take side by side with itself), one
# message per frame: each performer's segments are the take's.
"$dtfcn" stream "$qualisys" "$qualisys" $S --rate 0 >"$work/capture.txt" || fail "capture: $(tail -3 "$work/capture.txt")"
grep -q "capture of 2 performers at 200 frames/s, 340 frames" "$work/capture.txt" || fail "capture: $(head -3 "$work/capture.txt")"
grep -q "Qualisys_2: model anybody version 1, skeleton map qualisys" "$work/capture.txt" || fail "capture: $(head -3 "$work/capture.txt")"
grep -q "final labels: Qualisys 340 Qualisys_2 340" "$work/capture.txt" || fail "capture: $(tail -2 "$work/capture.txt")"
for p in Qualisys Qualisys_2; do
  diff <(rows "$work/c3d.txt") <(awk -v p=$p '$1 == p {print $2, $3, $4, $5, $6}' "$work/capture.txt") >"$work/capture.diff" \
    || fail "capture performer $p != segment: $(head "$work/capture.diff")"
done
if "$dtfcn" stream "$qualisys" "$walk" $S 2>"$work/err.txt"; then fail "takes of two rates streamed as one capture"; fi
grep -q "walk.c3d is at 100 frames/s but .*Qualisys.c3d at 200: the performers of one capture share its rate" "$work/err.txt" \
  || fail "unclear error: $(cat "$work/err.txt")"
# The user's own map file, and a map that does not fit.
"$dtfcn" segment "$qualisys" $S --skeleton_map "$work/lateral.map" | grep -q "skeleton map lateral-knee" \
  || fail "--skeleton_map FILE not used"
if "$dtfcn" segment "$qualisys" $S --skeleton_map cmu 2>"$work/err.txt"; then fail "a map that does not fit was accepted"; fi
grep -q "with skeleton map 'cmu': pelvis (needs Hips" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"

# ingest takes BVH and C3D files side by side.
mkdir -p "$work/takes"
ln -s "$qualisys" "$work/takes/walk.c3d"
ln -s "$walk" "$work/takes/legs.c3d"
ln -s "$lost_ends" "$work/takes/ends.c3d"
cp "$boxing" "$work/takes/boxing.bvh"
"$dtfcn" ingest "$work/takes" --out "$work/ingest.jsonl" $S >"$work/ingest.txt" || fail "ingest: $(cat "$work/ingest.txt")"
grep -q "4 motion files" "$work/ingest.txt" || fail "ingest: $(head -2 "$work/ingest.txt")"
[[ $(wc -l <"$work/ingest.jsonl") == 4 ]] || fail "expected 4 records: $(head -c 300 "$work/ingest.jsonl")"
/usr/bin/python3 "$(dirname "$0")/check_output.py" "$(dirname "$0")/../../client/output.schema.json" take \
  "$work/ingest.jsonl" >"$work/check.txt" 2>&1 || fail "$(cat "$work/check.txt")"
/usr/bin/python3 -c "
import json, sys
import os
r = {os.path.basename(x['file']): x for x in map(json.loads, open(sys.argv[1]))}
c3d, bvh, legs, ends = r['walk.c3d'], r['boxing.bvh'], r['legs.c3d'], r['ends.c3d']
assert (c3d['frame_rate'], c3d['num_frames'], c3d['skeleton_map']) == (200, 340, 'qualisys'), c3d
assert (bvh['num_frames'], bvh['skeleton_map']) == (3070, 'boxing'), bvh
assert (legs['num_frames'], legs['skeleton_map']) == (221, 'plug-in-gait'), legs
assert legs['absent_points'][:3] == ['chest', 'neck', 'head'] and len(legs['absent_points']) == 9, legs
assert c3d['absent_points'] == [], c3d
assert (ends['num_frames'], ends['skeleton_map']) == (281, 'plug-in-gait'), ends
assert any(s['label'] == 'no_data' for s in ends['segments']), ends['segments']
" "$work/ingest.jsonl" || fail "ingest records: $(head -c 400 "$work/ingest.jsonl")"
echo "PASS"

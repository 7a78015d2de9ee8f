#!/usr/bin/env bash
# The offline pipeline through the real binaries: dtfcn synth -> dtfcn-trainer
# train (CV + publish) -> dtfcn-trainer eval of the published package; the old
# spellings `dtfcn train|eval`; the errors a user sees. Then `dtfcn segment`
# against a real dtfcn-server serving the published model.
#   cli_train_eval_test.sh DTFCN_BINARY DTFCN_SERVER_BINARY DTFCN_TRAINER_BINARY
set -euo pipefail
dtfcn=$1
server=$2
trainer=$3
source "$(dirname "$0")/services.sh"  # fail, start; $work, removed at exit

# A command's --help: its usage and its own flags, exit 0.
"$dtfcn" segment --help >"$work/help.txt" || fail "dtfcn segment --help exited $?"
grep -q "usage: dtfcn segment FILE.bvh" "$work/help.txt" || fail "segment help: $(cat "$work/help.txt")"
grep -q -- "--format (default table)" "$work/help.txt" || fail "segment help lacks --format: $(cat "$work/help.txt")"
if grep -q -- "--sequences" "$work/help.txt"; then fail "segment help lists synth's flags"; fi
"$dtfcn" train --help >"$work/help.txt" || fail "dtfcn train --help exited $?"
grep -q -- "--epochs (default 100)" "$work/help.txt" || fail "train help lacks --epochs: $(cat "$work/help.txt")"
# The services' --help, and dtfcn-trainer's per command: usage and flags, exit 0.
"$server" --help >"$work/help.txt" || fail "dtfcn-server --help exited $?"
grep -q -- "--max_queued_mb (default 1024)" "$work/help.txt" || fail "server help: $(cat "$work/help.txt")"
"$trainer" --help >"$work/help.txt" || fail "dtfcn-trainer --help exited $?"
grep -q -- "--max_model_parameters (default 20000000)" "$work/help.txt" || fail "trainer help: $(cat "$work/help.txt")"
"$trainer" train --help >"$work/help.txt" || fail "dtfcn-trainer train --help exited $?"
grep -q -- "--epochs (default 100)" "$work/help.txt" && grep -q -- "--data (default" "$work/help.txt" \
  || fail "trainer train help: $(cat "$work/help.txt")"
if grep -q -- "--max_model_parameters" "$work/help.txt"; then fail "train help lists the service's flags"; fi
"$trainer" eval --help >"$work/help.txt" || fail "dtfcn-trainer eval --help exited $?"
grep -q -- "--model (default" "$work/help.txt" || fail "trainer eval help: $(cat "$work/help.txt")"
if grep -q -- "--final_fit" "$work/help.txt"; then fail "eval help lists train's flags"; fi
# A dataset called "list" is trained locally, not taken for the remote `dtfcn train list`.
if (cd "$work" && "$dtfcn" train --data list --folds 2 >/dev/null 2>"$work/err.txt"); then fail "train of a missing dataset passed"; fi
grep -q "'dtfcn train' is now 'dtfcn-trainer train'" "$work/err.txt" || fail "--data list misrouted: $(cat "$work/err.txt")"

"$dtfcn" synth --out "$work/data" --sequences 4 --min_frames 200 --max_frames 260 --fps 30 --seed 3 >"$work/synth.txt"
grep -q "dataset data: 4 sequences" "$work/synth.txt" || fail "synth summary: $(cat "$work/synth.txt")"

"$trainer" train --data "$work/data" --folds 2 --epochs 2 --channels 8 --out "$work/repo/walker" >"$work/train.txt"
grep -q "fold 1/2 epoch 2/2" "$work/train.txt" || fail "no per-epoch progress"
grep -q "^mean " "$work/train.txt" || fail "no CV table"
grep -q "^unknown motion: mahalanobis threshold at 95% known on [0-9]* held-out frames; [0-9.]*% of them" "$work/train.txt" \
  || fail "no held-out unknown fraction: $(grep -A3 '^std' "$work/train.txt")"
grep -q "published $work/repo/walker/1" "$work/train.txt" || fail "not published: $(tail -3 "$work/train.txt")"
[[ -f "$work/repo/walker/1/model_card.json" && -f "$work/repo/walker/1/weights.pt" ]] || fail "package files missing"
grep -q '"dataset_fingerprint"' "$work/repo/walker/1/model_card.json" || fail "card lacks the fingerprint"
/usr/bin/python3 -c "
import json, sys
card = json.load(open(sys.argv[1]))
n, t = card['novelty'], card['cross_validation']['novelty']
assert n['hidden_channels'] == 8 and len(n['whitening']) == 64 and n['classes'], n.keys()
assert t['served_score'] == 'mahalanobis' and len(t['thresholds']) == 4 and t['known_fraction'] == 0.95, t
assert n['train_quantile'] > 0 and t['served_scale'] > 0, (n['train_quantile'], t)
# Unknown frames are among the held-out frames above their threshold (about 5 %).
assert 0 <= t['unknown_fraction'] <= 0.1, t
assert all('novelty_stats' not in f for f in card['cross_validation']['folds']), 'fold statistics in the card'
" "$work/repo/walker/1/model_card.json" || fail "card's novelty model: $(grep -c novelty "$work/repo/walker/1/model_card.json")"

# A second publish, through the old spelling, is version 2 with version 1 as its parent.
"$dtfcn" train --data "$work/data" --folds 2 --epochs 1 --channels 8 --out "$work/repo/walker" --quiet \
  >/dev/null 2>"$work/moved.txt"
grep -q "'dtfcn train' is now 'dtfcn-trainer train'" "$work/moved.txt" || fail "no note: $(cat "$work/moved.txt")"
grep -q '"parent_version": "1"' "$work/repo/walker/2/model_card.json" || fail "version 2 lacks its parent"

"$trainer" eval --model "$work/repo/walker/2" --data "$work/data" --novelty >"$work/novelty.txt"
grep -q "novelty on data: [0-9]* known frames; served score mahalanobis" "$work/novelty.txt" \
  && grep -q "^known frames flagged unknown: [0-9.]*% (held-out folds: [0-9.]*%)" "$work/novelty.txt" || fail "eval --novelty: $(cat "$work/novelty.txt")"
"$trainer" eval --model "$work/repo/walker/2" --data "$work/data" >"$work/eval.txt"
grep -q "frame accuracy" "$work/eval.txt" || fail "eval output: $(cat "$work/eval.txt")"
grep -q "truth" "$work/eval.txt" || fail "no confusion matrix"
"$dtfcn" eval --model "$work/repo/walker/2" --data "$work/data" >"$work/eval_moved.txt" 2>/dev/null
cmp -s "$work/eval.txt" "$work/eval_moved.txt" || fail "dtfcn eval differs from dtfcn-trainer eval"
if "$dtfcn" train --data "$work/data" --fold 2 2>"$work/err.txt"; then fail "the 1-based --fold was forwarded"; fi
grep -q "dtfcn-trainer train --fold N-1" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"

# Errors name what is wrong and exit non-zero.
if "$trainer" train --data "$work/nope" 2>"$work/err.txt"; then fail "missing dataset accepted"; fi
grep -q "no dataset folder $work/nope" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"
if "$trainer" train --data "$work/data" --arch transformer 2>"$work/err.txt"; then fail "unknown arch accepted"; fi
grep -q "unknown architecture 'transformer'" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"
if "$trainer" train --data "$work/data" --lr -1 2>"$work/err.txt"; then fail "negative lr accepted"; fi
grep -q "learning_rate" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"
# segment through a real server on a free port.
start server "$work/server.log" "$server" --model_repository "$work/repo"
port=$server_port
[[ -n "$port" ]] || fail "server did not start: $(cat "$work/server.log")"
cmu=/usr/share/assimp/models/BVH/01_01.bvh
"$dtfcn" segment "$cmu" --server "127.0.0.1:$port" >"$work/segment.txt"
grep -q "01_01.bvh: 2752 frames at 120.* Hz, model walker version 2" "$work/segment.txt" || fail "segment: $(head -3 "$work/segment.txt")"
grep -q "confidence" "$work/segment.txt" || fail "no segment table"
# --format json: a take record per file, every field present, integers as
# numbers, checked against the schema in the repo (client/output.schema.json).
schema="$(dirname "$0")/../../client/output.schema.json"
check() { /usr/bin/python3 "$(dirname "$0")/check_output.py" "$schema" "$1" "$2" >"$work/check.txt" 2>&1 || fail "$(cat "$work/check.txt")"; }
diff <("$dtfcn" schema) "$schema" >"$work/schema.diff" || fail "client/output.schema.json is not what 'dtfcn schema' prints: $(head "$work/schema.diff")"
"$dtfcn" segment "$cmu" --server "127.0.0.1:$port" --format json >"$work/segment.json"
check take "$work/segment.json"
/usr/bin/python3 - "$work/segment.json" "$cmu" "$(sha256sum "$cmu" | cut -d' ' -f1)" "$(stat -c %s "$cmu")" <<'PY' \
  || fail "json output: $(head -c 400 "$work/segment.json")"
import json, sys
r = json.loads(open(sys.argv[1]).readline())
assert (r['file'], r['sha256'], r['file_size'], r['format']) == (sys.argv[2], sys.argv[3], int(sys.argv[4]), 'bvh'), r
assert (r['model'], r['version'], r['num_frames']) == ('walker', 2, 2752), r
rate = r['frame_rate']
assert abs(rate - 120) < 0.01 and abs(r['duration_s'] - 2752 / rate) < 1e-9, (rate, r['duration_s'])
s = r['segments']
assert s[0]['start_frame'] == 0 and s[-1]['end_frame'] == 2752, (s[0], s[-1])
assert all(a['end_frame'] == b['start_frame'] for a, b in zip(s, s[1:]))
assert all(abs(x['start_s'] - x['start_frame'] / rate) < 1e-9 and abs(x['end_s'] - x['end_frame'] / rate) < 1e-9 for x in s)
assert r['probabilities'] is None
# The trainer fitted a novelty model and a threshold on the held-out folds, so
# the server flags motion unlike the training data: unknown_fraction is the
# share of frames in `unknown` segments.
u = r['unknown_fraction']
assert u is not None and 0 <= u <= 1, u
unknown = sum(x['end_frame'] - x['start_frame'] for x in s if x['label'] == 'unknown')
assert abs(unknown / 2752 - u) < 1e-9, (unknown, u)
PY
"$dtfcn" segment "$cmu" --server "127.0.0.1:$port" --format json --no_unknown >"$work/no_unknown.json"
check take "$work/no_unknown.json"
/usr/bin/python3 -c "
import json, sys
r = json.loads(open(sys.argv[1]).readline())
assert r['unknown_fraction'] is None and all(s['label'] != 'unknown' for s in r['segments']), r['unknown_fraction']
" "$work/no_unknown.json" || fail "--no_unknown: $(head -c 300 "$work/no_unknown.json")"
# Exit codes: 1 for an input that fails (the others still printed), 2 for a
# usage error, 3 for a server that is not there.
head -c 5000 "$cmu" >"$work/broken.bvh"
code() { local rc=0; "$@" >"$work/out.txt" 2>"$work/err.txt" || rc=$?; echo $rc; }
rc=$(code "$dtfcn" segment "$cmu" "$work/broken.bvh" /usr/share/assimp/models/BVH/01_03.bvh --server "127.0.0.1:$port" \
  --format json)
[[ $rc == 1 ]] || fail "one failed file of three: exit $rc, not 1 ($(cat "$work/err.txt"))"
[[ $(wc -l <"$work/out.txt") == 2 ]] || fail "the good files' records: $(head -c 300 "$work/out.txt")"
grep -q "broken.bvh: " "$work/err.txt" && grep -q "1 of 3 files could not be segmented" "$work/err.txt" \
  || fail "failure not listed: $(cat "$work/err.txt")"
[[ $(code "$dtfcn" segment "$work/broken.bvh" --server "127.0.0.1:$port") == 1 ]] || fail "a malformed file is not exit 1"
[[ $(code "$dtfcn" segment "$cmu" --server "127.0.0.1:$port" --format xml) == 2 ]] || fail "--format xml is not exit 2"
grep -q "must be table, json or csv, not 'xml'" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"
[[ $(code "$dtfcn" segment --server "127.0.0.1:$port") == 2 ]] || fail "no file is not exit 2"
[[ $(code "$dtfcn" segment "$cmu" --no_such_flag) == 2 ]] || fail "an unknown flag is not exit 2"
grep -q "unknown flag --no_such_flag" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"
[[ $(code "$dtfcn" ingest "$work" --out x.jsonl --jobs=many) == 2 ]] || fail "a bad flag value is not exit 2"
[[ $(code "$dtfcn" segment "$cmu" --server 127.0.0.1:1) == 3 ]] || fail "no server is not exit 3"
[[ $(code "$dtfcn" --help) == 0 ]] && grep -q "Exit codes: 0 all done; 1 some inputs failed" "$work/out.txt" \
  || fail "--help lacks the exit codes"
# stream: the take replayed as a live session gives the segments Segment gives.
"$dtfcn" stream "$cmu" --server "127.0.0.1:$port" --rate 0 --chunk_frames 7 >"$work/stream.txt" \
  || fail "stream: $(tail -3 "$work/stream.txt")"
rows() { grep -E '^ +[0-9]+ +[0-9]+ ' "$1" | awk '{print $1, $2, $3, $4, $5}'; }
[[ -n "$(rows "$work/segment.txt")" ]] || fail "no segment rows"
diff <(rows "$work/segment.txt") <(rows "$work/stream.txt") >"$work/stream.diff" || fail "stream != segment: $(head "$work/stream.diff")"
grep -q "2752 final labels" "$work/stream.txt" || fail "stream summary: $(tail -2 "$work/stream.txt")"
"$dtfcn" stream "$cmu" --server "127.0.0.1:$port" --rate 1500 --chunk_frames 4 >"$work/paced.txt" || fail "paced stream"
grep -q "delay from a frame's sending to its final label: p50" "$work/paced.txt" || fail "no delay: $(tail -2 "$work/paced.txt")"
diff <(rows "$work/segment.txt") <(rows "$work/paced.txt") >/dev/null || fail "paced stream != segment"

# ingest: a folder tree with one corrupt file; the rest succeed, the corrupt
# one is reported, and a rerun after fixing it segments just that one.
mkdir -p "$work/takes/a/b" "$work/takes/c"
cp "$cmu" "$work/takes/a/first.bvh"
cp "$cmu" "$work/takes/a/b/second.BVH"
cp /usr/share/assimp/models/BVH/01_03.bvh "$work/takes/c/third.bvh"
head -c 5000 "$cmu" >"$work/takes/c/broken.bvh"
echo "not a take" >"$work/takes/c/notes.txt"
if "$dtfcn" ingest "$work/takes" --out "$work/ingest.jsonl" --jobs 3 --server "127.0.0.1:$port" >"$work/ingest.txt"; then
  fail "ingest with a corrupt file succeeded"
fi
grep -q "4 motion files" "$work/ingest.txt" || fail "ingest: $(head -2 "$work/ingest.txt")"
grep -q "1 file(s) failed" "$work/ingest.txt" && grep -q "broken.bvh:" "$work/ingest.txt" || fail "failure not listed: $(cat "$work/ingest.txt")"
[[ $(wc -l <"$work/ingest.jsonl") == 3 ]] || fail "expected 3 records: $(cat "$work/ingest.jsonl" | head -c 300)"
/usr/bin/python3 -c "
import json, sys
records = [json.loads(l) for l in open(sys.argv[1])]
by_name = {r['file'].split('/')[-1]: r for r in records}
assert set(by_name) == {'first.bvh', 'second.BVH', 'third.bvh'}, by_name.keys()
assert by_name['first.bvh']['segments'] == by_name['second.BVH']['segments']
assert by_name['third.bvh']['num_frames'] == 4511 and by_name['third.bvh']['segments'][-1]['end_frame'] == 4511
# The same record as segment's, but for the file's name.
segment = json.loads(open(sys.argv[2]).readline())
assert {**by_name['first.bvh'], 'file': ''} == {**segment, 'file': ''}, 'ingest and segment records differ'
" "$work/ingest.jsonl" "$work/segment.json" || fail "ingest records"
check take "$work/ingest.jsonl"
cp "$cmu" "$work/takes/c/broken.bvh"
"$dtfcn" ingest "$work/takes" --out "$work/ingest.jsonl" --server "127.0.0.1:$port" >"$work/ingest2.txt" \
  || fail "rerun: $(cat "$work/ingest2.txt")"
grep -q "3 done by an earlier run, 1 to segment" "$work/ingest2.txt" || fail "not resumed: $(head -2 "$work/ingest2.txt")"
[[ $(wc -l <"$work/ingest.jsonl") == 4 ]] || fail "expected 4 records after the rerun"
# A run killed inside a write leaves half a line: the next run drops it and segments that file again.
truncate -s -40 "$work/ingest.jsonl"
"$dtfcn" ingest "$work/takes" --out "$work/ingest.jsonl" --server "127.0.0.1:$port" >"$work/ingest3.txt" \
  || fail "rerun after a torn line: $(cat "$work/ingest3.txt")"
grep -q "dropped an unfinished last line" "$work/ingest3.txt" && grep -q "3 done by an earlier run, 1 to segment" "$work/ingest3.txt" \
  || fail "torn line not repaired: $(head -3 "$work/ingest3.txt")"
check take "$work/ingest.jsonl"
[[ $(wc -l <"$work/ingest.jsonl") == 4 ]] || fail "expected 4 records after the repair"

# ingest into SQLite: the same records as tables, queried with sqlite3; resumable.
db="$work/takes.sqlite"
"$dtfcn" ingest "$work/takes" --out "$db" --jobs 2 --server "127.0.0.1:$port" >"$work/ingest_db.txt" \
  || fail "ingest into SQLite: $(cat "$work/ingest_db.txt")"
[[ $(sqlite3 "$db" "SELECT COUNT(*) FROM takes") == 4 ]] || fail "takes: $(sqlite3 "$db" "SELECT file FROM takes")"
sqlite3 "$db" "SELECT name FROM sqlite_master WHERE type = 'index' AND tbl_name = 'segments'" | grep -q segments_by_label \
  || fail "no index on segments.label"
sqlite3 -json "$db" "SELECT * FROM takes ORDER BY file" >"$work/takes.json"
sqlite3 -json "$db" "SELECT * FROM segments ORDER BY file, segment" >"$work/segments.json"
# The README's queries: seconds per label with sqlite3, and with jq over the JSON lines.
sqlite3 -json "$db" "SELECT label, SUM(end_s - start_s) AS seconds FROM segments GROUP BY label" >"$work/labels.json"
jq -s '[.[].segments[]] | group_by(.label) | map({label: .[0].label, seconds: (map(.end_s - .start_s) | add)})' \
  "$work/ingest.jsonl" >"$work/labels_jq.json"
/usr/bin/python3 - "$work/ingest.jsonl" "$work/takes.json" "$work/segments.json" "$work/labels.json" "$schema" \
  "$work/labels_jq.json" <<'PY' \
  || fail "SQLite tables differ from the JSON lines"
import collections, json, sys
records = sorted((json.loads(l) for l in open(sys.argv[1])), key=lambda r: r['file'])
takes, segments, labels = (json.load(open(p)) for p in sys.argv[2:5])
take_def = json.load(open(sys.argv[5]))['$defs']['dtfcn.v1.TakeRecord']['properties']
scalars = [k for k in take_def if k not in ('segments', 'probabilities')]
assert list(takes[0]) == scalars, (list(takes[0]), scalars)  # the columns are the record's fields
for r, t in zip(records, takes):
    t = {k: json.loads(v) if isinstance(r[k], list) else v for k, v in t.items()}  # lists as JSON array text
    assert {k: r[k] for k in scalars} == t, (r['file'], t)
rows = [{'file': r['file'], 'segment': i, **s} for r in records for i, s in enumerate(r['segments'])]
assert len(rows) == len(segments), (len(rows), len(segments))
for a, b in zip(rows, segments):
    assert a.keys() == b.keys() and all(a[k] == b[k] for k in a), (a, b)
seconds = collections.Counter()
for s in rows: seconds[s['label']] += s['end_s'] - s['start_s']
expected = {k: round(v, 6) for k, v in seconds.items()}
assert {l['label']: round(l['seconds'], 6) for l in labels} == expected, labels
assert {l['label']: round(l['seconds'], 6) for l in json.load(open(sys.argv[6]))} == expected
PY
"$dtfcn" ingest "$work/takes" --out "$db" --server "127.0.0.1:$port" >"$work/ingest_db2.txt" || fail "SQLite rerun"
grep -q "4 done by an earlier run, 0 to segment" "$work/ingest_db2.txt" || fail "SQLite not resumed: $(head -2 "$work/ingest_db2.txt")"
[[ $(sqlite3 "$db" "SELECT COUNT(*) FROM takes") == 4 ]] || fail "takes after the rerun"

# models and health as JSON and CSV.
"$dtfcn" models --server "127.0.0.1:$port" --format json >"$work/models.json"
check models "$work/models.json"
"$dtfcn" models walker --server "127.0.0.1:$port" --format json >"$work/card.json"
check model_card "$work/card.json"
/usr/bin/python3 -c "
import json, sys
m = json.load(open(sys.argv[1]))['models']
assert [(x['name'], [(v['version'], v['state']) for v in x['versions']]) for x in m] == [('walker', [(2, 'READY')])], m
c = json.load(open(sys.argv[2]))
assert (c['model_name'], c['version'], c['parent_version']) == ('walker', 2, 1), c
assert c['architecture']['max_lookahead_frames'] is None and c['architecture']['lookahead_frames'] > 0
assert c['cross_validation']['calibration']['temperature'] > 0, c['cross_validation']['calibration']
assert all(f['calibration_stats'] is None for f in c['cross_validation']['folds'])
" "$work/models.json" "$work/card.json" || fail "models json: $(head -c 300 "$work/models.json")"
"$dtfcn" models --server "127.0.0.1:$port" --format csv >"$work/models.csv"
[[ "$(cat "$work/models.csv")" == "$(printf 'model,version,state,reason\nwalker,2,READY,')" ]] \
  || fail "models csv: $(cat "$work/models.csv")"
[[ $(code "$dtfcn" models walker --server "127.0.0.1:$port" --format csv) == 2 ]] || fail "a card as CSV is not exit 2"
[[ $(code "$dtfcn" health --server "127.0.0.1:$port" --trainer 127.0.0.1:1 --format json) == 3 ]] \
  || fail "health without a trainer is not exit 3"
check health "$work/out.txt"
/usr/bin/python3 -c "
import json, sys
s = json.load(open(sys.argv[1]))['services']
assert [(x['name'], x['status']) for x in s] == [('dtfcn-server', 'SERVING'), ('dtfcn-trainer', 'UNREACHABLE')], s
assert s[0]['error'] == '' and 'running at 127.0.0.1:1' in s[1]['error'], s
" "$work/out.txt" || fail "health json: $(cat "$work/out.txt")"

# render: Fig. 4 of a synthetic take, with its true labels and the model's; the PNG decodes.
"$dtfcn" render "$work/data/seq_000.bvh" -o "$work/take.png" --labels "$work/data/seq_000.segments" \
  --model walker --server "127.0.0.1:$port" >"$work/render.txt" || fail "render: $(cat "$work/render.txt")"
grep -q "true labels, predicted labels" "$work/render.txt" || fail "render: $(cat "$work/render.txt")"
/usr/bin/python3 -c "
import struct, sys, zlib
data = open(sys.argv[1], 'rb').read()
assert data[:8] == b'\x89PNG\r\n\x1a\n', 'not a PNG'
pos, idat, ihdr = 8, b'', None
while pos < len(data):
    n, kind = struct.unpack('>I4s', data[pos:pos + 8])
    body = data[pos + 8:pos + 8 + n]
    if kind == b'IHDR': ihdr = struct.unpack('>IIBBBBB', body)
    if kind == b'IDAT': idat += body
    pos += 12 + n
w, h, depth, colour = ihdr[:4]
channels = {2: 3, 6: 4}[colour]
raw = zlib.decompress(idat)
assert depth == 8 and len(raw) == h * (1 + w * channels), (w, h, len(raw))
assert w > 200 and h > 31 * 6, (w, h)
print(w, h)
" "$work/take.png" >"$work/png.txt" || fail "the PNG does not decode"
grep -q "$(cat "$work/png.txt" | tr ' ' 'x' | sed 's/x/ x /')" "$work/render.txt" || fail "size: $(cat "$work/png.txt") vs $(cat "$work/render.txt")"
if "$dtfcn" render "$cmu" -o "$work/bad.png" --labels "$work/data/seq_000.segments" 2>"$work/err.txt"; then
  fail "labels of another take accepted"
fi
grep -q "seq_000.segments" "$work/err.txt" || fail "render error: $(cat "$work/err.txt")"

# CSV: a header, then segments that tile the take.
"$dtfcn" segment "$cmu" --server "127.0.0.1:$port" --format csv >"$work/segment.csv"
/usr/bin/python3 -c "
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
assert rows and rows[0]['start_frame'] == '0' and rows[-1]['end_frame'] == '2752', rows[-1]
assert all(a['end_frame'] == b['start_frame'] for a, b in zip(rows, rows[1:]))
" "$work/segment.csv" || fail "csv output: $(head -3 "$work/segment.csv")"
"$dtfcn" segment "$cmu" --server "127.0.0.1:$port" --format json --probabilities >"$work/probs.json"
check take "$work/probs.json"
/usr/bin/python3 -c "
import json, sys
p = json.load(open(sys.argv[1]))['probabilities']
assert len(p['values']) == 2752 * p['num_labels'] and len(p['label_names']) == p['num_labels'], (len(p['values']), p['label_names'])
" "$work/probs.json" || fail "probabilities: $(head -c 300 "$work/probs.json")"
if "$dtfcn" segment /usr/share/assimp/models/BVH/Boxing_Toes.bvh --server "127.0.0.1:$port" 2>"$work/err.txt"; then
  fail "a take with another skeleton was accepted"
fi
grep -q "lacks .* joint(s) the model needs" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"
if "$dtfcn" segment "$cmu" --server 127.0.0.1:1 2>"$work/err.txt"; then fail "no server, yet success"; fi
grep -q "is dtfcn-server running" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"
echo "cli train/eval/segment: all checks passed"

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
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

# A command's --help: its usage and its own flags, exit 0.
"$dtfcn" segment --help >"$work/help.txt" || fail "dtfcn segment --help exited $?"
grep -q "usage: dtfcn segment FILE.bvh" "$work/help.txt" || fail "segment help: $(cat "$work/help.txt")"
grep -q -- "--format (default table)" "$work/help.txt" || fail "segment help lacks --format: $(cat "$work/help.txt")"
if grep -q -- "--sequences" "$work/help.txt"; then fail "segment help lists synth's flags"; fi
"$dtfcn" train --help >"$work/help.txt" || fail "dtfcn train --help exited $?"
grep -q -- "--epochs (default 100)" "$work/help.txt" || fail "train help lacks --epochs: $(cat "$work/help.txt")"

"$dtfcn" synth --out "$work/data" --sequences 4 --min_frames 200 --max_frames 260 --fps 30 --seed 3 >"$work/synth.txt"
grep -q "dataset data: 4 sequences" "$work/synth.txt" || fail "synth summary: $(cat "$work/synth.txt")"

"$trainer" train --data "$work/data" --folds 2 --epochs 2 --channels 8 --out "$work/repo/walker" >"$work/train.txt"
grep -q "fold 1/2 epoch 2/2" "$work/train.txt" || fail "no per-epoch progress"
grep -q "^mean " "$work/train.txt" || fail "no CV table"
grep -q "published $work/repo/walker/1" "$work/train.txt" || fail "not published: $(tail -3 "$work/train.txt")"
[[ -f "$work/repo/walker/1/model_card.json" && -f "$work/repo/walker/1/weights.pt" ]] || fail "package files missing"
grep -q '"dataset_fingerprint"' "$work/repo/walker/1/model_card.json" || fail "card lacks the fingerprint"

# A second publish, through the old spelling, is version 2 with version 1 as its parent.
"$dtfcn" train --data "$work/data" --folds 2 --epochs 1 --channels 8 --out "$work/repo/walker" --quiet \
  >/dev/null 2>"$work/moved.txt"
grep -q "'dtfcn train' is now 'dtfcn-trainer train'" "$work/moved.txt" || fail "no note: $(cat "$work/moved.txt")"
grep -q '"parent_version": "1"' "$work/repo/walker/2/model_card.json" || fail "version 2 lacks its parent"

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
source "$(dirname "$0")/services.sh"
trap 'stop_services; rm -rf "$work"' EXIT
start server "$work/server.log" "$server" --model_repository "$work/repo"
port=$server_port
[[ -n "$port" ]] || fail "server did not start: $(cat "$work/server.log")"
cmu=/usr/share/assimp/models/BVH/01_01.bvh
"$dtfcn" segment "$cmu" --server "127.0.0.1:$port" >"$work/segment.txt"
grep -q "01_01.bvh: 2752 frames, model walker version 2" "$work/segment.txt" || fail "segment: $(head -3 "$work/segment.txt")"
grep -q "confidence" "$work/segment.txt" || fail "no segment table"
"$dtfcn" segment "$cmu" --server "127.0.0.1:$port" --format json >"$work/segment.json"
/usr/bin/python3 -c "import json,sys; r=json.load(open(sys.argv[1]))['result']; assert r['segments'][-1]['end_frame']=='2752', r['segments'][-1]" \
  "$work/segment.json" || fail "json output: $(head -c 300 "$work/segment.json")"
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
assert by_name['third.bvh']['num_frames'] == '4511' and by_name['third.bvh']['segments'][-1]['end_frame'] == '4511'
" "$work/ingest.jsonl" || fail "ingest records"
cp "$cmu" "$work/takes/c/broken.bvh"
"$dtfcn" ingest "$work/takes" --out "$work/ingest.jsonl" --server "127.0.0.1:$port" >"$work/ingest2.txt" \
  || fail "rerun: $(cat "$work/ingest2.txt")"
grep -q "3 done by an earlier run, 1 to segment" "$work/ingest2.txt" || fail "not resumed: $(head -2 "$work/ingest2.txt")"
[[ $(wc -l <"$work/ingest.jsonl") == 4 ]] || fail "expected 4 records after the rerun"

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
/usr/bin/python3 -c "import json,sys; p=json.load(open(sys.argv[1]))['result']['probabilities']; assert len(p['values']) == 2752 * p['num_labels'], len(p['values'])" \
  "$work/probs.json" || fail "probabilities: $(head -c 300 "$work/probs.json")"
if "$dtfcn" segment /usr/share/assimp/models/BVH/Boxing_Toes.bvh --server "127.0.0.1:$port" 2>"$work/err.txt"; then
  fail "a take with another skeleton was accepted"
fi
grep -q "lacks .* joint(s) the model needs" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"
if "$dtfcn" segment "$cmu" --server 127.0.0.1:1 2>"$work/err.txt"; then fail "no server, yet success"; fi
grep -q "is dtfcn-server running" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"
echo "cli train/eval/segment: all checks passed"

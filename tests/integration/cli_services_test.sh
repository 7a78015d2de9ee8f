#!/usr/bin/env bash
# The `dtfcn` commands that talk to the services, against a real
# dtfcn-trainer and dtfcn-server on loopback: train submit --watch publishes
# a version the server loads; a variant with a lookahead budget served beside
# it; models, health, train list / cancel; errors.
# The client library's example (client/examples) runs against the same server.
#   cli_services_test.sh DTFCN DTFCN_SERVER DTFCN_TRAINER EXAMPLE
set -euo pipefail
dtfcn=$1
server_bin=$2
trainer_bin=$3
example=$4
source "$(dirname "$0")/services.sh"  # fail, start; $work, removed at exit
schema="$(dirname "$0")/../../client/output.schema.json"
check() { /usr/bin/python3 "$(dirname "$0")/check_output.py" "$schema" "$1" "$2" >"$work/check.txt" 2>&1 || fail "$(cat "$work/check.txt")"; }
code() { local rc=0; "$@" >"$work/out.txt" 2>"$work/err.txt" || rc=$?; echo $rc; }

mkdir -p "$work/data" "$work/repo"
"$dtfcn" synth --out "$work/data/small" --sequences 4 --min_frames 200 --max_frames 260 --seed 3 >/dev/null
start trainer "$work/trainer.log" "$trainer_bin" --data_root "$work/data" --model_repository "$work/repo" --state_dir "$work/state"
start server "$work/server.log" "$server_bin" --model_repository "$work/repo" --repository_poll_seconds 0.2
[[ -n "$trainer_port" && -n "$server_port" ]] || fail "services did not start: $(cat "$work"/*.log)"
T="--trainer 127.0.0.1:$trainer_port"
S="--server 127.0.0.1:$server_port"

# No model yet: the server is not SERVING, so health fails and says so.
if "$dtfcn" health $S $T >"$work/health0.txt"; then fail "health passed without a model"; fi
grep -q "dtfcn-server .* NOT_SERVING" "$work/health0.txt" || fail "health: $(cat "$work/health0.txt")"

"$dtfcn" train submit $T --data small --model walker --folds 2 --epochs 2 --channels 8 --watch >"$work/submit.txt" \
  || fail "submit --watch: $(cat "$work/submit.txt")"
job=$(head -1 "$work/submit.txt")
[[ $job == job-* ]] || fail "no job id: $(head -3 "$work/submit.txt")"
grep -q "fold 2/2 epoch 2/2" "$work/submit.txt" || fail "no progress lines"
grep -q "^mean " "$work/submit.txt" || fail "no CV table"
grep -q "published walker version 1" "$work/submit.txt" || fail "not published: $(tail -3 "$work/submit.txt")"

# The server picks the version up; models lists it and shows its card.
for _ in $(seq 1 50); do "$dtfcn" models $S 2>/dev/null | grep -q "version 1 .*READY" && break; sleep 0.2; done
"$dtfcn" models $S >"$work/models.txt"
grep -q "^walker" "$work/models.txt" && grep -q "version 1 .*READY" "$work/models.txt" || fail "models: $(cat "$work/models.txt")"
"$dtfcn" models walker $S >"$work/card.txt"
grep -q "trained by job $job" "$work/card.txt" || fail "card: $(cat "$work/card.txt")"
grep -q "^mean " "$work/card.txt" || fail "card has no CV table"
grep -q "^calibration: temperature [0-9.]* on [0-9]* held-out frames" "$work/card.txt" || fail "card has no calibration"
# The example segments a take, then streams it: the segments its stream
# closes are the ones Segment gave.
take=$(ls "$work/data/small"/*.bvh | head -1)
"$example" "$take" "127.0.0.1:$server_port" >"$work/example.txt" 2>&1 || fail "example: $(cat "$work/example.txt")"
grep '^segment ' "$work/example.txt" | cut -d' ' -f2- >"$work/example_segment.txt"
grep '^closed ' "$work/example.txt" | cut -d' ' -f2- >"$work/example_stream.txt"
[[ -s "$work/example_segment.txt" ]] || fail "example printed no segment: $(cat "$work/example.txt")"
diff "$work/example_segment.txt" "$work/example_stream.txt" >/dev/null \
  || fail "example: streamed segments differ from Segment's: $(cat "$work/example.txt")"
"$dtfcn" health $S $T >"$work/health1.txt" || fail "health: $(cat "$work/health1.txt")"
[[ $(grep -c " SERVING" "$work/health1.txt") == 2 ]] || fail "health: $(cat "$work/health1.txt")"
"$dtfcn" health $S $T --format json >"$work/health1.json" || fail "health json: $(cat "$work/health1.json")"
check health "$work/health1.json"
grep -q '"name":"dtfcn-server","target":"127.0.0.1:[0-9]*","status":"SERVING","error":""' "$work/health1.json" \
  || fail "health json: $(cat "$work/health1.json")"

# A variant with a lookahead budget, served beside the first: 0.25 s at the
# data's 60 Hz is 15 frames; a stream of it says so and its labels come sooner.
# Submitted and followed as JSON lines: the job, then one event per line, the last one the job's end.
"$dtfcn" train submit $T --data small --model walker-fast --lookahead_seconds 0.25 --folds 2 --epochs 2 --channels 8 \
  --watch --format json >"$work/fast.jsonl" || fail "submit walker-fast: $(tail -c 300 "$work/fast.jsonl")"
head -1 "$work/fast.jsonl" >"$work/fast_job.json" && tail -n +2 "$work/fast.jsonl" >"$work/fast_events.jsonl"
check job "$work/fast_job.json"
check job_event "$work/fast_events.jsonl"
/usr/bin/python3 -c "
import json, sys
events = [json.loads(l) for l in open(sys.argv[1])]
assert len(events) >= 5, len(events)  # 2 folds x 2 epochs, the final fit, the publication
last = events[-1]['job']
assert (last['state'], last['published'], last['published_version']) == ('SUCCEEDED', True, 1), last['state']
assert last['spec']['architecture']['max_lookahead_seconds'] == 0.25, last['spec']['architecture']
assert last['cross_validation']['mean_test']['frame_accuracy'] >= 0
assert any(e['job']['progress']['epoch'] == 2 for e in events)
" "$work/fast_events.jsonl" || fail "walker-fast events: $(tail -c 400 "$work/fast.jsonl")"
for _ in $(seq 1 50); do "$dtfcn" models $S 2>/dev/null | grep -q "^walker-fast" && break; sleep 0.2; done
"$dtfcn" models walker-fast $S >"$work/fast_card.txt"
grep -q "receptive field 243 frames, lookahead 15 frames (0.250 s, budget 15 frames)" "$work/fast_card.txt" \
  || fail "walker-fast card: $(cat "$work/fast_card.txt")"
take=$(find "$work/data/small" -name '*.bvh' | sort | head -1)
for model in walker walker-fast; do
  "$dtfcn" stream "$take" --model $model --rate 600 $S >"$work/stream_$model.txt" \
    || fail "stream $model: $(cat "$work/stream_$model.txt")"
done
grep -q "model walker version 1, labels final 122 frames" "$work/stream_walker.txt" \
  || fail "stream walker: $(head -2 "$work/stream_walker.txt")"
grep -q "model walker-fast version 1, labels final 16 frames" "$work/stream_walker-fast.txt" \
  || fail "stream walker-fast: $(head -2 "$work/stream_walker-fast.txt")"
p50() { grep -o "final label: p50 [0-9.]*" "$1" | grep -o "[0-9.]*$"; }
awk -v slow="$(p50 "$work/stream_walker.txt")" -v fast="$(p50 "$work/stream_walker-fast.txt")" \
  'BEGIN { exit !(fast < slow) }' || fail "walker-fast labels are not sooner: $(tail -1 "$work/stream_walker-fast.txt")"

# A long job, cancelled while it runs; watch then reports the cancellation.
long=$("$dtfcn" train submit $T --data small --model walker --folds 2 --epochs 2000 --channels 8) || fail "submit of the long job"
for _ in $(seq 1 100); do "$dtfcn" train list $T --state running | grep -q "$long" && break; sleep 0.1; done
"$dtfcn" train cancel "$long" $T | grep -q "$long" || fail "cancel"
if "$dtfcn" train watch "$long" $T >"$work/watch.txt" 2>&1; then fail "watch of a cancelled job succeeded"; fi
grep -q "was cancelled" "$work/watch.txt" || fail "watch: $(cat "$work/watch.txt")"
"$dtfcn" train list $T >"$work/list.txt"
grep -q "$job .*SUCCEEDED .*published version 1" "$work/list.txt" || fail "list: $(cat "$work/list.txt")"
grep -q "$long .*CANCELLED" "$work/list.txt" || fail "list: $(cat "$work/list.txt")"
[[ $(code "$dtfcn" train watch "$long" $T --format json) == 1 ]] || fail "watch of a cancelled job is not exit 1"
tail -1 "$work/out.txt" | grep -q '"state":"CANCELLED"' || fail "watch json: $(tail -c 300 "$work/out.txt")"
"$dtfcn" train list $T --format json >"$work/list.json"
check jobs "$work/list.json"
"$dtfcn" train list $T --format csv >"$work/list.csv"
/usr/bin/python3 -c "
import csv, json, sys
jobs = json.load(open(sys.argv[1]))['jobs']
rows = list(csv.DictReader(open(sys.argv[2])))
assert [(j['id'], j['state']) for j in jobs] == [(r['job'], r['state']) for r in rows], (jobs, rows)
states = {j['id']: j['state'] for j in jobs}
assert states[sys.argv[3]] == 'SUCCEEDED' and states[sys.argv[4]] == 'CANCELLED', states
# The temperature fitted on the held-out folds; the folds' statistics stay on the trainer.
cv = next(j for j in jobs if j['id'] == sys.argv[3])['cross_validation']
assert cv['calibration']['temperature'] > 0 and cv['calibration']['frames'] > 0, cv['calibration']
assert all(f['calibration_stats'] is None for f in cv['folds']), 'calibration statistics sent to a client'
by_id = {r['job']: r for r in rows}
assert by_id[sys.argv[3]]['published_version'] == '1' and float(by_id[sys.argv[3]]['test_frame_accuracy']) >= 0
" "$work/list.json" "$work/list.csv" "$job" "$long" || fail "list json/csv: $(cat "$work/list.csv")"

# Errors name the problem and the way out.
if "$dtfcn" train submit $T --data nothing --model walker 2>"$work/err1.txt"; then fail "unknown dataset accepted"; fi
grep -q "no dataset 'nothing'" "$work/err1.txt" || fail "err1: $(cat "$work/err1.txt")"
[[ $(code "$dtfcn" train submit $T --data small --model walker --arch transformer) == 2 ]] \
  || fail "a spec the trainer refuses is not a usage error: $(cat "$work/err.txt")"
grep -q "unknown architecture 'transformer'" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"
[[ $(code "$dtfcn" models --server 127.0.0.1:1) == 3 ]] || fail "no server is not exit 3"
if "$dtfcn" models --server 127.0.0.1:1 2>"$work/err2.txt"; then fail "no server, yet success"; fi
grep -q "is dtfcn-server running at 127.0.0.1:1" "$work/err2.txt" || fail "err2: $(cat "$work/err2.txt")"
echo "cli_services_test: OK"

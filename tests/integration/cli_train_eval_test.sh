#!/usr/bin/env bash
# The offline pipeline through the real `dtfcn` binary: synth -> train (CV +
# publish) -> eval of the published package; and the errors a user sees.
#   cli_train_eval_test.sh DTFCN_BINARY
set -euo pipefail
dtfcn=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

"$dtfcn" synth --out "$work/data" --sequences 4 --min_frames 200 --max_frames 260 --fps 30 --seed 3 >"$work/synth.txt"
grep -q "dataset data: 4 sequences" "$work/synth.txt" || fail "synth summary: $(cat "$work/synth.txt")"

"$dtfcn" train --data "$work/data" --folds 2 --epochs 2 --channels 8 --out "$work/repo/walker" >"$work/train.txt"
grep -q "fold 1/2 epoch 2/2" "$work/train.txt" || fail "no per-epoch progress"
grep -q "^mean " "$work/train.txt" || fail "no CV table"
grep -q "published $work/repo/walker/1" "$work/train.txt" || fail "not published: $(tail -3 "$work/train.txt")"
[[ -f "$work/repo/walker/1/model_card.json" && -f "$work/repo/walker/1/weights.pt" ]] || fail "package files missing"
grep -q '"dataset_fingerprint"' "$work/repo/walker/1/model_card.json" || fail "card lacks the fingerprint"

# A second publish is version 2 with version 1 as its parent.
"$dtfcn" train --data "$work/data" --folds 2 --epochs 1 --channels 8 --out "$work/repo/walker" --quiet >/dev/null
grep -q '"parent_version": "1"' "$work/repo/walker/2/model_card.json" || fail "version 2 lacks its parent"

"$dtfcn" eval --model "$work/repo/walker/2" --data "$work/data" >"$work/eval.txt"
grep -q "frame accuracy" "$work/eval.txt" || fail "eval output: $(cat "$work/eval.txt")"
grep -q "truth" "$work/eval.txt" || fail "no confusion matrix"

# Errors name what is wrong and exit non-zero.
if "$dtfcn" train --data "$work/nope" 2>"$work/err.txt"; then fail "missing dataset accepted"; fi
grep -q "no dataset folder $work/nope" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"
if "$dtfcn" train --data "$work/data" --arch transformer 2>"$work/err.txt"; then fail "unknown arch accepted"; fi
grep -q "unknown architecture 'transformer'" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"
if "$dtfcn" train --data "$work/data" --lr -1 2>"$work/err.txt"; then fail "negative lr accepted"; fi
grep -q "learning_rate" "$work/err.txt" || fail "unclear error: $(cat "$work/err.txt")"
echo "cli train/eval: all checks passed"

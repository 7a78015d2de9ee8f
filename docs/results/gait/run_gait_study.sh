#!/usr/bin/env bash
# Steps on real walking: the 11 real trials of tests/data/mocap (four labs,
# 60-120 Hz, 74 foot strikes marked by the labs), each left out in turn and
# scored against its lab's events, the Zeni rule beside every figure:
#
#   zero_shot   a canonical-body model of 70 synthetic takes at 100 Hz (the
#               README's recipe otherwise: 2 folds x 40 epochs), as it is
#   real_only   trained on the 10 other real trials alone, from fresh weights
#   fine_tuned  that synthetic model, fine-tuned on the 10 other trials
#               (--init_from)
#   fine_tuned_replay  the same with 20 other synthetic takes replayed in
#               every epoch (--replay_data); its final fit on all 11 is the
#               lab model of the README
# The three runs on real trials cut half of the takes of each epoch to a
# random window (--crop_share 0.5): the lab trials are 1.7-12 s long, and
# without it most strikes the models missed were within 0.15 s of a trial's
# first or last frame. Each epoch also draws every take as it is, mirrored
# (--mirror: left and right swapped) or played at 0.77-1.3 times its speed
# (--time_stretch 1.3), so that ten trials' performers teach both feet and
# a range of cadences.
#
#   bash docs/results/gait/run_gait_study.sh
#
# Outputs here: <run>.json (the gait figures per held-out trial and pooled:
# CrossValidation.gait / GaitEvaluation) and <run>.log. Finished runs are
# skipped. Environment: DTFCN, DTFCN_TRAINER (binaries, default build/...),
# WORK (default build/gait_study: the synthetic data and the models), EPOCHS
# (fine-tuning and real-only epochs, default 30), RATE (the synthetic
# takes' and so the models' frame rate, default 100 Hz).
set -euo pipefail
src=$(cd "$(dirname "$0")/../../.." && pwd)
out=$src/docs/results/gait
dtfcn=$(realpath -m "${DTFCN:-$src/build/client/cli/dtfcn}")
trainer=$(realpath -m "${DTFCN_TRAINER:-$src/build/server/trainer/dtfcn-trainer}")
work=$(realpath -m "${WORK:-$src/build/gait_study}")
epochs=${EPOCHS:-30}
augment=(--crop_share 0.5 --mirror --time_stretch 1.3)
rate=${RATE:-100}
mkdir -p "$work"
# Synthetic takes of 10-25 s at the study's rate.
synth() { "$dtfcn" synth --out "$1" --sequences "$2" --seed "$3" --fps "$rate" \
  --min_frames $((rate * 10)) --max_frames $((rate * 25)) >/dev/null; }

# The parent: the README's recipe (70 synthetic takes, canonical body, 2 folds x 40 epochs).
if [[ ! -d "$work/models/synth/1" ]]; then
  [[ -f "$work/synth70/manifest.json" ]] || synth "$work/synth70" 70 1
  "$trainer" train --data "$work/synth70" --body canonical --folds 2 --epochs 40 --quiet \
    --out "$work/models/synth" >"$out/parent.log" 2>&1
fi
parent=$work/models/synth/1

# The real trials as one dataset (real11/: links into tests/data/mocap and a manifest that labels
# steps from each lab's heel strikes), in file order: fold i leaves trial i out.
real=$out/real11
folds=$(grep -o '"motion"' "$real/manifest.json" | wc -l)

if [[ ! -f "$out/zero_shot.json" ]]; then
  "$trainer" eval --model "$parent" --data "$src/tests/data/mocap" --results "$out/zero_shot.json" >"$out/zero_shot.log" 2>&1
fi
if [[ ! -f "$out/real_only.json" ]]; then
  "$trainer" train --data "$real" --body canonical --folds "$folds" --epochs "$epochs" "${augment[@]}" --quiet \
    --results "$out/real_only.json" >"$out/real_only.log" 2>&1
fi
if [[ ! -f "$out/fine_tuned.json" ]]; then
  "$trainer" train --data "$real" --init_from "$parent" --folds "$folds" --epochs "$epochs" --lr 3e-4 \
    "${augment[@]}" --quiet --results "$out/fine_tuned.json" --out "$work/models/walker_real" \
    >"$out/fine_tuned.log" 2>&1
fi
# The same, replaying 20 other synthetic takes in every epoch so that the model keeps the other
# motions: the lab model (README).
[[ -f "$work/synth20/manifest.json" ]] || synth "$work/synth20" 20 2
if [[ ! -f "$out/fine_tuned_replay.json" ]]; then
  "$trainer" train --data "$real" --init_from "$parent" --replay_data "$work/synth20" --folds "$folds" \
    --epochs "$epochs" --lr 3e-4 "${augment[@]}" --quiet --results "$out/fine_tuned_replay.json" \
    --out "$work/models/walker_lab" \
    >"$out/fine_tuned_replay.log" 2>&1
fi
# The synthetic benchmark on 20 takes none of the models saw (seed 3).
[[ -f "$work/synth20_test/manifest.json" ]] || synth "$work/synth20_test" 20 3
for model in "$parent" "$work/models/walker_real/$(ls "$work/models/walker_real" | sort -n | tail -1)" \
             "$work/models/walker_lab/$(ls "$work/models/walker_lab" | sort -n | tail -1)"; do
  "$trainer" eval --model "$model" --data "$work/synth20_test" | head -2
done >"$out/synthetic.log" 2>&1
python3 "$out/summarize.py"
python3 "$out/plot_trials.py"

#!/usr/bin/env bash
# Reproduction study on the synthetic benchmark: the paper's Table 1, Fig. 3
# and Fig. 5, the label-latency study (lookahead budgets) and the
# calibration of confidences (temperature scaling), unknown motion (novelty
# scores on classes a model never saw) and its drift alert's baseline. Every run
# keeps per-fold checkpoints, so rerunning this script after an interruption
# resumes where it stopped; finished runs (their JSON exists) are skipped.
# Raw results: docs/results/*.json; logs: *.log.
#
#   bash docs/results/run_study.sh [table1|ablations|fig3|fig5|latency|calibration|novelty|drift|lstm|all]   (default all)
#
# "all" runs the stages in that order: the LSTM row of Table 1, much the
# slowest (its recurrence is sequential over ~1000 frames), comes last; it
# can also run on its own, beside the others ("lstm").
#
# Environment: DTFCN, DTFCN_TRAINER and DTFCN_SERVER (binaries, default
# build/client/cli/dtfcn, build/server/trainer/dtfcn-trainer and
# build/server/segmenter/dtfcn-server), DATA (default build/study/synth70,
# generated if missing), CKPT (default build/study/ckpt).
set -euo pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
out=$src/docs/results
dtfcn=${DTFCN:-$src/build/client/cli/dtfcn}
trainer=${DTFCN_TRAINER:-$src/build/server/trainer/dtfcn-trainer}
data=${DATA:-$src/build/study/synth70}
ckpt=${CKPT:-$src/build/study/ckpt}
what=${1:-all}
dtfcn=$(realpath -m "$dtfcn"); trainer=$(realpath -m "$trainer"); data=$(realpath -m "$data"); ckpt=$(realpath -m "$ckpt")

[[ -f "$data/manifest.json" ]] || "$dtfcn" synth --out "$data" --sequences 70 --seed 1 >/dev/null

# run NAME ARGS...: one cross-validation, skipped when its results exist.
run() {
  local name=$1
  shift
  if [[ -f "$out/$name.json" ]]; then
    echo "study: $name done already"
    return
  fi
  echo "study: $name ($*) started $(date -u +%FT%TZ)"
  local start=$SECONDS
  # Relative names, so that the logs name no path of this machine.
  (cd "$out" && "$trainer" train --data "$data" --quiet --checkpoint_dir "$ckpt/$name" --results "$name.json.tmp" "$@" \
    >"$name.log" 2>&1)
  mv "$out/$name.json.tmp" "$out/$name.json"
  sed -i "s|$src/||g" "$out/$name.log"  # paths given absolute (--data, --out) as the repo's own
  echo "study: $name finished in $((SECONDS - start)) s"
}

if [[ $what == table1 || $what == all ]]; then
  # Table 1: all five architectures, 7 folds x 100 epochs at 60 Hz.
  run table1_dtfcn --arch dtfcn --folds 7 --epochs 100
  run table1_tdnn --arch tdnn --folds 7 --epochs 100
  run table1_ed_tcn --arch ed_tcn --folds 7 --epochs 100
  run table1_wavenet --arch wavenet --folds 7 --epochs 100
fi

if [[ $what == ablations || $what == all ]]; then
  # Choices the paper leaves open, each against table1_dtfcn (same folds/epochs).
  run ablation_smoothing --arch dtfcn --folds 7 --epochs 100 --smoothing 0.15
  run ablation_root_relative --arch dtfcn --folds 7 --epochs 100 --body_frame root
fi

if [[ $what == fig3 || $what == all ]]; then
  # Fig. 3: kernel width w = 2..5 (receptive field w^5); 7 folds x 50 epochs.
  for w in 2 3 4 5; do run fig3_w$w --arch dtfcn --kernel_width $w --folds 7 --epochs 50; done
fi

if [[ $what == fig5 || $what == all ]]; then
  # Fig. 5: label noise (frame flips) 0-80 % for receptive fields 32, 243,
  # 1024 (w = 2, 3, 4); Table 1's 60 Hz and 128 channels, 3 folds x 50 epochs
  # to fit the compute budget. (A first, smaller attempt at 30 Hz, 64
  # channels, 30 epochs was under-trained; its results are in fig5_reduced/.)
  for w in 2 3 4; do
    for noise in 0 20 40 60 80; do
      run fig5_w${w}_noise$noise --arch dtfcn --kernel_width $w \
        --label_noise "$(awk "BEGIN{print $noise/100}")" --folds 3 --epochs 50
    done
  done
fi

if [[ $what == latency || $what == all ]]; then
  # Label latency: DTFCN with a lookahead budget of L seconds (the rest of its
  # 243-frame receptive field from the past). The model without a budget
  # (121 frames, 2.02 s of lookahead) is also scored on the provisional
  # labels a stream gives at each delay before they are final. 3 folds x 50
  # epochs (Fig. 5's budget): Table 1's 7 x 100 takes ~28 min per run on the
  # 2-core machine of this study, against ~6 min.
  run latency_full --arch dtfcn --folds 3 --epochs 50 --provisional_delays 0,0.125,0.25,0.5,1
  for L in 0 0.5 0.125 0.25 1; do run latency_L$L --arch dtfcn --lookahead_seconds $L --folds 3 --epochs 50; done
  run latency_wavenet --arch wavenet --folds 3 --epochs 50
  # The causal DTFCN with Table 1's recipe, against Table 1's WaveNet row.
  run latency_L0_table1 --arch dtfcn --lookahead_seconds 0 --folds 7 --epochs 100
fi

if [[ $what == calibration || $what == all ]]; then
  # Temperature scaling on the held-out folds (CrossValidation.calibration):
  # Table 1's DTFCN recipe, whose JSON then holds ECE and NLL before and after.
  run calibration_dtfcn --arch dtfcn --folds 7 --epochs 100
  # A model trained on noisy labels (20 % of frames flipped, Fig. 5), at Fig. 5's reduced budget.
  run calibration_noise20 --arch dtfcn --folds 3 --epochs 50 --label_noise 0.2
fi

if [[ $what == novelty || $what == all ]]; then
  # Unknown motion: models that never saw turns, or reach/retrieve, and one
  # that saw all ten labels, at Fig. 5's budget (3 folds x 50 epochs); each
  # is published, then `eval --novelty` scores held-out takes that contain
  # the missing motions (or jump/run/sit_down, which no model saw).
  study=$(dirname "$data")
  for v in turn reach; do
    [[ -f "$study/synth70_no_$v/manifest.json" ]] ||
      "$dtfcn" synth --out "$study/synth70_no_$v" --sequences 70 --seed 1 --without $v >/dev/null
  done
  [[ -f "$study/novel_test/manifest.json" ]] || "$dtfcn" synth --out "$study/novel_test" --sequences 20 --seed 2 >/dev/null
  [[ -f "$study/extra_test/manifest.json" ]] ||
    "$dtfcn" synth --out "$study/extra_test" --sequences 20 --seed 3 --motions jump,run,sit_down >/dev/null
  latest() { ls -v "$ckpt/repo/$1" | tail -1; }
  for v in turn reach; do
    run novelty_no_$v --arch dtfcn --folds 3 --epochs 50 --data "$study/synth70_no_$v" --out "$ckpt/repo/no_$v"
  done
  run novelty_all --arch dtfcn --folds 3 --epochs 50 --out "$ckpt/repo/all"
  # Runs of 1 frame (every frame above the threshold), 0.25 s, 0.5 s (as served) and 1 s at 60 Hz.
  for n in 1 15 30 60; do
    (cd "$out" && "$trainer" eval --model "$ckpt/repo/no_turn/$(latest no_turn)" --data "$study/novel_test" \
      --novel_labels turn --min_unknown_frames $n >"novelty_no_turn_min$n.txt")
    (cd "$out" && "$trainer" eval --model "$ckpt/repo/no_reach/$(latest no_reach)" --data "$study/novel_test" \
      --novel_labels reach,retrieve --min_unknown_frames $n >"novelty_no_reach_min$n.txt")
    (cd "$out" && "$trainer" eval --model "$ckpt/repo/all/$(latest all)" --data "$study/extra_test" \
      --novelty --min_unknown_frames $n >"novelty_extra_min$n.txt")
    (cd "$out" && "$trainer" eval --model "$ckpt/repo/all/$(latest all)" --data "$study/novel_test" \
      --novelty --min_unknown_frames $n >"novelty_known_min$n.txt")
  done
fi

if [[ $what == drift || $what == all ]]; then
  # Drift for operators: the unknown-motion alert compares the share of frames
  # labelled unknown with the share the version flagged on its own held-out
  # folds (its card's cross_validation.novelty.unknown_fraction). novelty_all's
  # recipe again (its run predates that share), then the share on fresh takes
  # of known motion, on motion no model saw, and on CMU 01_01 and 01_03
  # segmented by a real dtfcn-server, as its /metrics page counts them.
  study=$(dirname "$data")
  [[ -f "$study/novel_test/manifest.json" ]] || "$dtfcn" synth --out "$study/novel_test" --sequences 20 --seed 2 >/dev/null
  [[ -f "$study/extra_test/manifest.json" ]] ||
    "$dtfcn" synth --out "$study/extra_test" --sequences 20 --seed 3 --motions jump,run,sit_down >/dev/null
  run drift_all --arch dtfcn --folds 3 --epochs 50 --out "$ckpt/drift_repo/drift"
  version=$(ls -v "$ckpt/drift_repo/drift" | tail -1)
  # As served, and with the folds' threshold unscaled.
  for pooled in "" _pooled; do
    flag=${pooled:+--pooled_threshold}
    (cd "$out" && "$trainer" eval --model "$ckpt/drift_repo/drift/$version" --data "$study/novel_test" --novelty \
      $flag >"drift_known$pooled.txt")
    (cd "$out" && "$trainer" eval --model "$ckpt/drift_repo/drift/$version" --data "$study/extra_test" --novelty \
      $flag >"drift_extra$pooled.txt")
  done
  source "$src/tests/integration/services.sh"
  logs_dir=$(mktemp -d)
  trap 'finish $? "$logs_dir"' EXIT
  start server "$logs_dir/server.log" "${DTFCN_SERVER:-$src/build/server/segmenter/dtfcn-server}" \
    --model_repository "$ckpt/drift_repo" --repository_poll_seconds 0
  [[ -n "$server_port" ]] || { echo "study: dtfcn-server did not start" >&2; exit 1; }
  metrics_port=$(grep -o 'metrics on [0-9.]*:[0-9]*' "$logs_dir/server.log" | grep -o '[0-9]*$')
  cmu=/usr/share/assimp/models/BVH
  (cd "$cmu" && "$dtfcn" segment 01_01.bvh 01_03.bvh --server "127.0.0.1:$server_port" --model drift --format json) |
    jq -r '"\(.file)  \(.num_frames) frames  unknown_fraction \(.unknown_fraction)"' >"$out/drift_cmu.txt"
  curl -s "http://127.0.0.1:$metrics_port/metrics" |
    grep -E '^dtfcn_(unknown_frames_total|frames_segmented_total|model_heldout_unknown_fraction|take_unknown_fraction_(sum|count))' \
    >>"$out/drift_cmu.txt"
  stop_services
fi

if [[ $what == lstm || $what == all ]]; then
  # The LSTM row: its recurrence is sequential over every frame, ~10x the
  # time per epoch of the convolutional models, so 7 folds x 30 epochs at
  # 30 Hz (the others: 100 epochs at 60 Hz).
  run table1_lstm --arch lstm --folds 7 --epochs 30 --train_fps 30
fi

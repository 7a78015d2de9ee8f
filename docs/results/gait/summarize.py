#!/usr/bin/env python3
"""The gait study's table (gait.md here): foot strikes of the 11 real trials,
each trial scored by a model that never trained on it, pooled per lab and over
all, for the four models (each alone and as the hybrid, with the Zeni rule's
strikes near the trial's ends: model/eval/hybrid_strikes.h) and the Zeni rule
beside them. Reads zero_shot.json
(GaitEvaluation), real_only.json, fine_tuned.json and fine_tuned_replay.json
(CrossValidation).

  python3 docs/results/gait/summarize.py
"""
import json
import os
import statistics

HERE = os.path.dirname(os.path.abspath(__file__))
RUNS = [("synthetic only (zero-shot)", "zero_shot.json"), ("real only", "real_only.json"),
        ("synthetic, then fine-tuned", "fine_tuned.json"),
        ("fine-tuned, synthetic replayed", "fine_tuned_replay.json")]
TOLERANCES = ("16ms", "50ms")


def lab_of(trial):
    """The lab set a trial belongs to, from its path under tests/data/mocap (either spelling)."""
    name = trial.replace("/", "_")
    for prefix in ("gait_btkdata_", "gait_gaitalytics_", "gait_kineticstoolkit_", "c3d_"):
        if name.startswith(prefix):
            return {"c3d_": "qualisys"}.get(prefix, prefix[len("gait_"):-1])
    raise ValueError(trial)


def trials(path):
    data = json.load(open(os.path.join(HERE, path)))
    if "trials" in data:
        return data["trials"]
    return [t for fold in data["folds"] for t in fold.get("gait_trials", [])]


def pool(events):
    """Recall at each tolerance, precision at 50 ms, median |error| and bias (ms) of pooled events."""
    truth = sum(int(e.get("truth", 0)) for e in events)
    predicted = sum(int(e.get("predicted", 0)) for e in events)
    matched = {t: sum(int(e.get(f"matched_{t}", 0)) for e in events) for t in TOLERANCES}
    errors = [float(x) for e in events for x in e.get("errors_ms", [])]
    # Three decimals: 70 of 74 is 0.946, which two would show as the 0.95 of a target.
    share = lambda n, d: f"{n / d:.3f}" if d else "-"
    median = f"{statistics.median(abs(x) for x in errors):.0f}" if errors else "-"
    bias = f"{statistics.mean(errors):+.0f}" if errors else "-"
    return [str(truth), share(matched["16ms"], truth), share(matched["50ms"], truth),
            share(matched["50ms"], predicted), median, bias]


def main():
    runs = [(name, trials(path)) for name, path in RUNS]
    sets = sorted({lab_of(t["trial"]) for _, ts in runs for t in ts})
    lines = ["| trials | by | strikes | recall ±16 ms | recall ±50 ms | precision ±50 ms | median error (ms) | bias (ms) |",
             "|---|---|---|---|---|---|---|---|"]
    for lab in sets + ["all"]:
        chosen = lambda ts: [t for t in ts if lab == "all" or lab_of(t["trial"]) == lab]
        count = len(chosen(runs[0][1]))
        label = f"{lab} ({count})" if lab != "all" else f"**all {count}**"
        lines.append(f"| {label} | Zeni rule | " + " | ".join(pool([t["zeni_strikes"] for t in chosen(runs[0][1])])) + " |")
        for name, ts in runs:
            lines.append(f"| | {name} | " + " | ".join(pool([t["model_strikes"] for t in chosen(ts)])) + " |")
            lines.append(f"| | {name}, rule at the ends | " +
                         " | ".join(pool([t.get("hybrid_strikes", {}) for t in chosen(ts)])) + " |")
    with open(os.path.join(HERE, "gait.md"), "w") as out:
        out.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()

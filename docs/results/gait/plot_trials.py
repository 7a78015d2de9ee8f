#!/usr/bin/env python3
"""Per-trial pictures of the gait study: on one time axis, for each foot, the
lab's foot strikes, the Zeni rule's, the synthetic model's (zero_shot.json),
the fine-tuned model's on the trial it never trained on (the fold that held it
out, fine_tuned_replay.json: the lab model's recipe) and that model's hybrid
(the rule's strikes near the trial's ends, model/eval/hybrid_strikes.h). Writes trial_<name>.png here.

  python3 docs/results/gait/plot_trials.py [TRIAL ...]   (default: four trials)
"""
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT = ["gait_kineticstoolkit_walk.c3d", "gait_btkdata_others__FunctionalWalk.c3d", "c3d_Qualisys.c3d",
           "gait_btkdata_PiG__PiG_Motion-FlatFoot-Hole.c3d"]


def times(event_times, foot):
    return [float(t) for t in (event_times or {}).get(f"{foot}_s", [])]


def trials_by_name():
    """The held-out trials of the fine-tuning and the zero-shot trials, by file name."""
    zero = json.load(open(os.path.join(HERE, "zero_shot.json")))
    tuned = json.load(open(os.path.join(HERE, "fine_tuned_replay.json")))
    # zero_shot names trials by their path under tests/data/mocap; the study's dataset by that path with / as _.
    zero_shot = {t["trial"].replace("/", "_"): t for t in zero["trials"]}
    held_out = {t["trial"]: t for f in tuned["folds"] for t in f.get("gait_trials", [])}
    return zero_shot, held_out


def picture(name, zero, tuned):
    rows = [  # (label, source, field)
        ("lab", zero, "lab_strikes"), ("Zeni", zero, "zeni_strike_times"),
        ("synthetic", zero, "model_strike_times"), ("fine-tuned", tuned, "model_strike_times"),
        ("hybrid", tuned, "hybrid_strike_times")]
    data, ytics, y = [], [], 0
    for foot in ("right", "left"):
        for label, source, field in rows:
            y += 1
            ytics.append(f'"{foot} {label}" {y}')
            for t in times(source.get(field), foot):
                data.append(f"{t:.4f} {y} {rows.index((label, source, field))}")
        y += 0.5
    everything = [float(d.split()[0]) for d in data] or [0, 1]
    script = f"""
set terminal pngcairo size 1000,420 font 'sans,10'
set output '{os.path.join(HERE, "trial_" + os.path.splitext(name)[0] + ".png")}'
set title "{name}: foot strikes (fine-tuned and hybrid: this trial left out)" noenhanced
set xlabel 'capture time (s)'
set ytics noenhanced ({", ".join(ytics)})
set yrange [0.3:{y + 0.2}]
set xrange [{min(everything) - 0.2}:{max(everything) + 0.2}]
set grid xtics
unset key
set palette defined (0 'black', 1 '#d95f02', 2 '#7570b3', 3 '#1b9e77', 4 '#e7298a')
unset colorbox
plot '-' using 1:2:3 with points pointtype 9 pointsize 1.6 palette
{chr(10).join(data)}
e
"""
    subprocess.run(["gnuplot"], input=script, text=True, check=True)


def main():
    zero_shot, held_out = trials_by_name()
    for name in sys.argv[1:] or DEFAULT:
        if name not in zero_shot or name not in held_out:
            sys.exit(f"{name}: not a trial of both runs (known: {', '.join(sorted(held_out))})")
        picture(name, zero_shot[name], held_out[name])


if __name__ == "__main__":
    main()

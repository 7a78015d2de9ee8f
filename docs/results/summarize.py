#!/usr/bin/env python3
"""Turns the study's raw results (docs/results/*.json, written by
run_study.sh) into the tables and plots of model/README.md:

  table1.md          Table 1 (markdown), mean +- std over 7 folds
  ablations.md       DTFCN with one choice changed each, against its Table 1 row
  folds.csv          every fold of every run
  fig3.csv/fig3.png  kernel width w vs parameters and train/test accuracy
  fig5.csv/fig5.png  label noise vs test accuracy per receptive field
                     (and the same for the first, reduced attempt in fig5_reduced/)
  latency.md/.csv/.png  label delay vs accuracy and edit: DTFCN trained for
                     each lookahead budget, and the 2 s model's provisional labels

    /usr/bin/python3 docs/results/summarize.py    (needs gnuplot for the PNGs)
Runs that have not finished are left out; nothing is retrained.
"""
import glob
import json
import os
import subprocess

HERE = os.path.dirname(os.path.abspath(__file__))
ARCHS = [("dtfcn", "DTFCN"), ("ed_tcn", "ED-TCN"), ("wavenet", "WaveNet"), ("tdnn", "TDNN"), ("lstm", "LSTM")]
PAPER = {"dtfcn": 91.64, "ed_tcn": 88.69, "wavenet": 88.47, "tdnn": 85.54, "lstm": 81.95}
METRICS = ["frame_accuracy", "edit_score", "f1_at_10", "f1_at_25", "f1_at_50"]


def load(name):
    path = os.path.join(HERE, name + ".json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f)


def get(metrics, key):
    return float(metrics.get(key, 0.0))


def epoch_seconds(name):
    """Mean seconds per training epoch over the folds, from the run's log."""
    total, folds, epochs = 0.0, 0, 0
    cv = load(name)
    if cv is None:
        return None
    for f in cv.get("folds", []):
        total += float(f.get("seconds", 0))
        folds += 1
    log = os.path.join(HERE, name + ".log")
    if os.path.exists(log):
        with open(log) as f:
            for line in f:
                if " folds x " in line:
                    epochs = int(line.split(" folds x ")[1].split()[0])
    return total / (folds * epochs) if folds and epochs else None


def table1():
    rows = ["| model | paper test acc | train acc | test acc | edit | F1@10 | F1@25 | F1@50 | s/epoch |",
            "|---|---|---|---|---|---|---|---|---|"]
    for arch, title in ARCHS:
        cv = load("table1_" + arch)
        if cv is None:
            rows.append(f"| {title} | {PAPER[arch]:.2f} | (not run yet) | | | | | | |")
            continue
        mt, st, mr, sr = cv["mean_test"], cv["std_test"], cv["mean_train"], cv["std_train"]
        cells = [f"{get(mr, 'frame_accuracy'):.2f} ± {get(sr, 'frame_accuracy'):.2f}"]
        cells += [f"{get(mt, m):.2f} ± {get(st, m):.2f}" for m in METRICS]
        sec = epoch_seconds("table1_" + arch)
        rows.append(f"| {title} | {PAPER[arch]:.2f} | " + " | ".join(cells) + f" | {sec:.2f} |")
    with open(os.path.join(HERE, "table1.md"), "w") as f:
        f.write("\n".join(rows) + "\n")


ABLATIONS = [("table1_dtfcn", "DTFCN as in Table 1 (BODY_FRAME, clipping at 1.0, no smoothing loss)"),
             ("ablation_smoothing", "+ MS-TCN smoothing loss (weight 0.15, tau 4)"),
             ("ablation_root_relative", "ROOT_RELATIVE normalisation instead of BODY_FRAME"),
             ("ablation_no_clipping", "no gradient clipping")]


def ablations():
    rows = ["| run | train acc | test acc | edit | F1@10 | F1@50 | s/epoch |", "|---|---|---|---|---|---|---|"]
    for name, title in ABLATIONS:
        cv = load(name)
        if cv is None:
            continue
        mt, st, mr = cv["mean_test"], cv["std_test"], cv["mean_train"]
        sec = epoch_seconds(name)
        rows.append(f"| {title} | {get(mr, 'frame_accuracy'):.2f} | "
                    f"{get(mt, 'frame_accuracy'):.2f} ± {get(st, 'frame_accuracy'):.2f} | "
                    f"{get(mt, 'edit_score'):.2f} ± {get(st, 'edit_score'):.2f} | {get(mt, 'f1_at_10'):.2f} | "
                    f"{get(mt, 'f1_at_50'):.2f} | " + (f"{sec:.2f}" if sec else "") + " |")
    with open(os.path.join(HERE, "ablations.md"), "w") as f:
        f.write("\n".join(rows) + "\n")


def folds_csv():
    with open(os.path.join(HERE, "folds.csv"), "w") as out:
        out.write("run,fold,split," + ",".join(METRICS) + ",loss,seconds\n")
        for path in sorted(glob.glob(os.path.join(HERE, "*.json"))):
            name = os.path.basename(path)[:-5]
            with open(path) as f:
                cv = json.load(f)
            for fold in cv.get("folds", []):
                for split in ("train", "test"):
                    m = fold.get(split, {})
                    out.write(f"{name},{fold.get('fold', 0) + 1},{split}," +
                              ",".join(f"{get(m, k):.4f}" for k in METRICS + ['loss']) +
                              f",{float(fold.get('seconds', 0)):.1f}\n")


def params(w, channels=128, joints=31, classes=10):
    return (3 * joints * w + 1) * channels + 4 * (channels * channels * w + channels) + (channels + 1) * classes


def fig3():
    rows = []
    for w in (2, 3, 4, 5):
        cv = load(f"fig3_w{w}")
        if cv is None:
            continue
        rows.append((w, params(w), w ** 5, get(cv["mean_train"], "frame_accuracy"),
                     get(cv["mean_test"], "frame_accuracy"), get(cv["std_test"], "frame_accuracy"),
                     get(cv["mean_test"], "edit_score"), get(cv["mean_test"], "f1_at_50")))
    if not rows:
        return
    csv = os.path.join(HERE, "fig3.csv")
    write_csv(csv, "w,parameters,receptive_field,train_acc,test_acc,test_std,test_edit,test_f1_50", rows)
    labels = ", ".join(f'"{r[1] / 1000:.0f}k (RF {r[2]})" {r[1]}' for r in rows)
    plot(f"""
set output '{os.path.join(HERE, 'fig3.png')}'
set title 'DTFCN: kernel width w = 2..5 (receptive field w^5), 7-fold CV, 50 epochs'
set xlabel 'parameters'; set ylabel 'frame accuracy (%)'
set key bottom left; set grid
set xtics ({labels})
set xrange [{rows[0][1] - 40000}:{rows[-1][1] + 40000}]
set datafile separator ','
plot '{csv}' skip 1 using 2:4 with linespoints lw 2 title 'train', \\
     '' skip 1 using 2:5:6 with yerrorlines lw 2 title 'test (mean ± std over folds)'
""")


def fig5(folder=HERE, run="3-fold CV, 50 epochs"):
    """Fig. 5 from the fig5_* runs in folder, drawn into that folder."""
    rows = []
    for w in (2, 3, 4):
        for noise in (0, 20, 40, 60, 80):
            cv = load(os.path.join(folder, f"fig5_w{w}_noise{noise}"))
            if cv is not None:
                rows.append((w, w ** 5, noise, get(cv["mean_test"], "frame_accuracy"),
                             get(cv["std_test"], "frame_accuracy"), get(cv["mean_train"], "frame_accuracy"),
                             get(cv["mean_test"], "edit_score")))
    if not rows:
        return
    csv = os.path.join(folder, "fig5.csv")
    write_csv(csv, "w,receptive_field,noise_percent,test_acc,test_std,train_acc,test_edit", rows)
    curves = []
    for w in sorted({r[0] for r in rows}):
        curves.append(f"'{csv}' skip 1 using ($1=={w} ? $3 : 1/0):4:5 with yerrorlines lw 2 "
                      f"title 'receptive field {w ** 5} (w={w})'")
    plot(f"""
set output '{os.path.join(folder, 'fig5.png')}'
set title 'DTFCN under noisy training labels (frame flips), {run}'
set xlabel 'training labels corrupted (%)'; set ylabel 'test frame accuracy (%)'
set key bottom left; set grid; set xrange [-5:85]
set datafile separator ','
plot {', '.join(curves)}
""")


LATENCY_BUDGETS = ("0", "0.125", "0.25", "0.5", "1")  # seconds, as run_study.sh names the runs
RATE = 60  # the benchmark's frame rate


def latency():
    """Accuracy against label delay: DTFCN trained for each lookahead budget,
    against today's model (no budget, 121 frames) scored on the provisional
    labels a stream gives at each delay, and the causal WaveNet."""
    full = load("latency_full")
    rows = []  # delay_s, frames, trained acc, std, edit, f1@50, provisional acc, edit, f1@50
    provisional = {}
    if full is not None:
        for d in full.get("mean_provisional", []):
            provisional[int(d.get("delay_frames", 0))] = d["test"]
    for budget in LATENCY_BUDGETS:
        cv = load("latency_L" + budget)
        frames = int(float(budget) * RATE + 1e-6)
        p = provisional.get(frames)
        if cv is None and p is None:
            continue
        trained = [None] * 4
        if cv is not None:
            trained = [get(cv["mean_test"], "frame_accuracy"), get(cv["std_test"], "frame_accuracy"),
                       get(cv["mean_test"], "edit_score"), get(cv["mean_test"], "f1_at_50")]
        prov = [get(p, "frame_accuracy"), get(p, "edit_score"), get(p, "f1_at_50")] if p is not None else [None] * 3
        rows.append([frames / RATE, frames] + trained + prov)
    if full is not None:
        m, sd = full["mean_test"], full["std_test"]
        final = [get(m, "frame_accuracy"), get(sd, "frame_accuracy"), get(m, "edit_score"), get(m, "f1_at_50")]
        rows.append([121 / RATE, 121] + final + [final[0], final[2], final[3]])
    if not rows:
        return
    fmt = lambda v, spec="{:.2f}": "" if v is None else spec.format(v)
    md = ["| label delay (s) | lookahead (frames at 60 Hz) | trained for it: test acc | edit | F1@50 "
          "| 2 s model, provisional: test acc | edit | F1@50 |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        acc = "" if r[2] is None else f"{r[2]:.2f} ± {r[3]:.2f}"
        md.append(f"| {r[0]:.3f} | {r[1]} | {acc} | {fmt(r[4])} | {fmt(r[5])} | {fmt(r[6])} | {fmt(r[7])} | {fmt(r[8])} |")
    for name, title in (("latency_wavenet", "WaveNet, causal (3 folds x 50 epochs)"),
                        ("latency_L0_table1", "DTFCN, causal (Table 1's recipe: 7 folds x 100 epochs)"),
                        ("table1_wavenet", "WaveNet, causal (Table 1: 7 folds x 100 epochs)")):
        cv = load(name)
        if cv is not None:
            md.append(f"| 0.000 | 0 | {title}: {get(cv['mean_test'], 'frame_accuracy'):.2f} ± "
                      f"{get(cv['std_test'], 'frame_accuracy'):.2f} | {get(cv['mean_test'], 'edit_score'):.2f} | "
                      f"{get(cv['mean_test'], 'f1_at_50'):.2f} | | | |")
    with open(os.path.join(HERE, "latency.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    csv = os.path.join(HERE, "latency.csv")
    with open(csv, "w") as f:
        f.write("delay_s,lookahead_frames,trained_acc,trained_std,trained_edit,trained_f1_50,"
                "provisional_acc,provisional_edit,provisional_f1_50\n")
        for r in rows:
            f.write(",".join("" if v is None else f"{v}" for v in r) + "\n")
    wavenet = load("latency_wavenet")

    def wavenet_point(key):  # the causal WaveNet of the same recipe, at delay 0
        if wavenet is None:
            return ""
        return (f", '+' using (0):({get(wavenet['mean_test'], key)}) with points pt 7 ps 1.5 "
                f"title 'WaveNet (causal, same recipe)'")
    plot(f"""
set output '{os.path.join(HERE, 'latency.png')}'
set datafile separator ','; set datafile missing ''
set multiplot layout 1,2 title 'Label delay against accuracy: DTFCN, 3-fold CV, 50 epochs'
set xlabel 'label delay (s)'; set grid; set key bottom right; set xrange [-0.1:2.2]; set samples 2
set ylabel 'test frame accuracy (%)'
plot '{csv}' skip 1 using 1:3:4 with yerrorlines lw 2 title 'trained for the delay (budget)', \\
     '' skip 1 using 1:7 with linespoints lw 2 title '2 s model, provisional labels'{wavenet_point('frame_accuracy')}
set ylabel 'edit score'
plot '{csv}' skip 1 using 1:5 with linespoints lw 2 title 'trained for the delay', \\
     '' skip 1 using 1:8 with linespoints lw 2 title '2 s model, provisional labels'{wavenet_point('edit_score')}
unset multiplot
""")


def write_csv(path, header, rows):
    """One line per row, values as str() gives them."""
    with open(path, "w") as f:
        f.write(header + "\n")
        for r in rows:
            f.write(",".join(str(x) for x in r) + "\n")


def plot(script):
    try:
        subprocess.run(["gnuplot"], input="set terminal pngcairo size 900,600 font 'sans,11'\n" + script,
                       text=True, check=True)
    except FileNotFoundError:
        print("gnuplot not found: CSVs written, PNGs skipped")


if __name__ == "__main__":
    table1()
    ablations()
    folds_csv()
    fig3()
    fig5()
    fig5(os.path.join(HERE, "fig5_reduced"), "first attempt: 30 Hz, 64 channels, 3 folds x 30 epochs")
    latency()
    print(open(os.path.join(HERE, "table1.md")).read())

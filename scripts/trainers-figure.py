#!/usr/bin/env python3
"""docs/TRAINERS.md's figure: the final error against the trainer's delay,
one line per way of using feedback, a panel per P(correct), from the
per-cell table `hfsweep summarize results/trainers --format csv` on standard
input. Writes the PNG named by its one argument."""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

rows = list(csv.DictReader(sys.stdin))
control = next(r for r in rows if r["group"] == "control")
cells = [r for r in rows if r["group"] != "control"]


def series(r):
    if r["feedback_model"] == "tamer":
        window = "window = delay" if r["group"].startswith("tamer-window") else "window [7, 20]"
        return f"tamer, {window}"
    return r["feedback_model"]


names = ["reward", "coach", "tamer, window [7, 20]", "tamer, window = delay"]
colours = dict(zip(names, ["#1b9e77", "#d95f02", "#7570b3", "#e7298a"]))
fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
for ax, p in zip(axes, ["0.6", "0.9"]):
    c, s = float(control["mean_final_error"]), float(control["sem"])
    ax.axhspan(c - s, c + s, color="0.85", label="control ± SEM")
    for name in names:
        pts = sorted(
            (int(r["feedback_delay"]), float(r["mean_final_error"]), float(r["sem"]))
            for r in cells
            if series(r) == name and r["p_correct"] == p
        )
        d, m, e = zip(*pts)
        ax.errorbar(d, m, yerr=e, marker="o", capsize=3, color=colours[name], label=name)
    ax.set_title(f"P(correct) = {p}, P(feedback) = 0.05")
    ax.set_xlabel("feedback delay d (steps)")
    ax.set_xticks([0, 5, 10, 20])
axes[0].set_ylabel("final tracking error (rad), mean ± SEM, n = 30")
axes[1].legend(loc="upper left", bbox_to_anchor=(1.02, 1), frameon=False)
fig.tight_layout()
fig.savefig(sys.argv[1], dpi=110)

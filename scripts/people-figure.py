#!/usr/bin/env python3
"""docs/TRAINERS.md's study of trainers as people are (TRAINERS.md §E): the
final error against each behaviour's strength, one panel per behaviour, one
line per way of using feedback, each line starting at its ideal trainer,
from the per-cell table `hfsweep summarize results/people --format csv` on
standard input. Writes the PNG named by its one argument, and prints the
study's table (markdown) to standard output."""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

rows = list(csv.DictReader(line for line in sys.stdin if "," in line))
control = next(r for r in rows if r["group"] == "control")
rules = ["reward", "coach", "tamer"]
colours = dict(zip(rules, ["#1b9e77", "#d95f02", "#7570b3"]))


def strength(r):
    """The behaviour a cell's trainer shows, and its strength as a label
    and a position on its panel's axis (0: the ideal trainer)."""
    g = r["group"]
    if g == "hindsight":
        k = int(r["trainer_horizon"])
        return g, f"k = {k}", k
    if g == "noisy":
        t = float(r["trainer_noise"])
        return g, f"τ = {t:g}", t
    if g == "inattentive":
        on, off = float(r["attention_on"]), float(r["attention_off"])
        return g, f"{on:g}/{off:g}", 1 - on / (on + off)
    if g == "tiring":
        t = float(r["feedback_half_life"])
        return g, f"T = {t:g}", 10_000 / t
    return g, "ideal", 0


panels = [
    ("hindsight", "horizon k (steps)", 1),
    ("noisy", "noise τ (rad)", 0),
    ("inattentive", "share of steps inattentive, off/(on + off)", 0),
    ("tiring", "steps / half-life T", 0),
]
cells = [r for r in rows if r["group"] != "control"]
ideal = {r["feedback_model"]: r for r in cells if r["group"] == "ideal"}
fig, axes = plt.subplots(1, 4, figsize=(15, 4), sharey=True)
c, s = float(control["mean_final_error"]), float(control["sem"])
for ax, (name, xlabel, origin) in zip(axes, panels):
    ax.axhspan(c - s, c + s, color="0.85", label="control ± SEM")
    for rule in rules:
        base = ideal[rule]
        pts = [(origin, float(base["mean_final_error"]), float(base["sem"]))]
        pts += sorted(
            (strength(r)[2], float(r["mean_final_error"]), float(r["sem"]))
            for r in cells
            if r["group"] == name and r["feedback_model"] == rule
        )
        x, m, e = zip(*pts)
        ax.errorbar(x, m, yerr=e, marker="o", capsize=3, color=colours[rule], label=rule)
    ax.set_title(name)
    ax.set_xlabel(xlabel)
axes[0].set_ylabel("final tracking error (rad), mean ± SEM, n = 30")
axes[-1].legend(loc="upper left", bbox_to_anchor=(1.02, 1), frameon=False)
fig.tight_layout()
fig.savefig(sys.argv[1], dpi=110)


def cell(r):
    text = f"{float(r['mean_final_error']):.4f} ± {float(r['sem']):.4f} ({float(r['p_holm']):.2g})"
    better = float(r["vs_control"]) < 0 and float(r["p_holm"]) < 0.05
    return f"**{text}**" if better else text


print("| trainer | " + " | ".join(rules) + " |")
print("|---|" + "---|" * len(rules))
order = ["ideal"] + [p[0] for p in panels]
for group in order:
    labels = sorted(
        {(strength(r)[2], strength(r)[1]) for r in cells if r["group"] == group}
    )
    for _, label in labels:
        by_rule = {
            r["feedback_model"]: r
            for r in cells
            if r["group"] == group and strength(r)[1] == label
        }
        name = group if label == "ideal" else f"{group}, {label}"
        print(f"| {name} | " + " | ".join(cell(by_rule[x]) for x in rules) + " |")

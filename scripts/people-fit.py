#!/usr/bin/env python3
"""docs/PEOPLE.md's validation: each simulated person's fitted parameters
against the ones it was drawn with. Reads `hfsweep fit DIR --format csv`
(the file named by the first argument) and `hfsweep summarize DIR --format
csv` (the second: each cell's drawn values), prints the table of coverage
and median errors (markdown), and draws the PNG named by the third: one
panel per parameter, each person's estimate and 95 % interval against the
truth, red where the interval misses it."""
import csv
import math
import statistics
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def number(x):
    return math.inf if x == "inf" else float(x) if x not in ("", None) else None


fits = list(csv.DictReader(open(sys.argv[1])))
truth = {r["cell"]: r for r in csv.DictReader(line for line in open(sys.argv[2]) if "," in line)}
parameters = list(dict.fromkeys(r["parameter"] for r in fits))
fig, axes = plt.subplots(2, 5, figsize=(18, 7.5))
print("| parameter | identified | coverage of the 95 % interval | median error | median truth |")
print("|---|---|---|---|---|")
for ax, p in zip(axes.flat, parameters):
    rows = [r for r in fits if r["parameter"] == p and r["identifiable"] == "true"]
    points = []
    for r in rows:
        t = float(truth[r["cell"]][p])
        e, lo, hi = number(r["estimate"]), number(r["lo"]), number(r["hi"])
        points.append((t, e, lo, hi, lo <= t + 1e-9 and t <= hi + 1e-9))
    covered = sum(c for *_, c in points) / max(len(points), 1)
    errors = [abs(e - t) for t, e, *_ in points]
    median = statistics.median(errors) if errors else math.nan
    truths = statistics.median(float(truth[r["cell"]][p]) for r in fits if r["parameter"] == p)
    print(f"| `{p}` | {len(points)} | {covered:.2f} | {median:.3g} | {truths:.3g} |")
    top = 1.3 * max(t for t, *_ in points)
    for t, e, lo, hi, c in points:
        shown = [min(v, top) for v in (e, lo, hi)]
        ax.errorbar(t, shown[0], yerr=[[max(shown[0] - shown[1], 0)], [max(shown[2] - shown[0], 0)]],
                    fmt="o", ms=3, lw=0.8, color="#1b9e77" if c else "#d62728")
    ax.plot([0, top], [0, top], color="grey", lw=0.8, ls="--")
    ax.set_xlim(0, top)
    ax.set_ylim(0, top)
    ax.set_title(f"{p}\ncoverage {covered:.2f} of {len(points)}", fontsize=9)
    ax.set_xlabel("truth", fontsize=8)
    ax.set_ylabel("estimate, 95 % interval", fontsize=8)
    ax.tick_params(labelsize=7)
fig.suptitle("hfsweep fit: 50 simulated people, two trials of 4 000 steps each (red: the interval misses the truth)")
fig.tight_layout()
fig.savefig(sys.argv[3], dpi=110)

#!/usr/bin/env python3
"""docs/EXPLAIN.md's figures: each claim's statistic against one candidate
choice, from `hfsweep claims DIR --by KEY --format csv` on standard input; a
filled marker where the claim holds at that level, a hollow one where not,
and a dotted line at the paper's value (or the claim's threshold). Writes the
PNG named by its first argument; the second names the key for the axis."""
import csv
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

out, key = sys.argv[1], sys.argv[2]
rows = [r for r in csv.DictReader(sys.stdin) if r["claim"]]
claims = list(dict.fromkeys(r["claim"] for r in rows))
# What each statistic is, and the line its verdict is judged against.
meaning = {
    "control": ("control group's mean (rad)", 0.22),
    "best": ("best cell, held-out mean (rad)", 0.12),
    "helps": ("best − control (rad)", 0.0),
    "worst": ("paper's worst cell: rank from worst", 1.0),
    "p_feedback": ("lowest P(fb) − best other (rad)", 0.0),
    "p_correct": ("Welch p, lowest vs highest", 0.05),
    "smear": ("best inner − better end (rad)", 0.0),
}
fig, axes = plt.subplots(1, len(claims), figsize=(2.6 * len(claims), 2.8), squeeze=False)
levels = sorted({float(r[key]) for r in rows})
log = min(levels) > 0 and max(levels) / min(levels) >= 10
for ax, claim in zip(axes[0], claims):
    pts = [(float(r[key]), float(r["statistic"]), r["holds"] == "true") for r in rows if r["claim"] == claim]
    pts = [p for p in pts if math.isfinite(p[1])]
    ax.plot([p[0] for p in pts], [p[1] for p in pts], color="#4e79a7", lw=1)
    for x, y, holds in pts:
        ax.plot(x, y, "o", color="#4e79a7", mfc="#4e79a7" if holds else "white", ms=6)
    label, line = meaning.get(claim, (claim, None))
    if line is not None:
        ax.axhline(line, color="#999", ls=":", lw=1)
    if claim == "p_correct":
        ax.set_yscale("log")
    if log:
        ax.set_xscale("log")
    ax.set_title(claim, fontsize=10)
    ax.set_ylabel(label, fontsize=8)
    ax.set_xlabel(key, fontsize=8)
    ax.tick_params(labelsize=7)
fig.suptitle(f"The paper's claims against {key} (filled: the claim holds)", fontsize=11)
fig.tight_layout()
fig.savefig(out, dpi=110)
print(f"{out}: {len(claims)} claims over {len(levels)} levels of {key}")

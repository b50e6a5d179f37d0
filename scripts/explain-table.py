#!/usr/bin/env python3
"""A Markdown table of `hfsweep claims DIR --by KEY[,KEY…] --format csv` on
standard input: a row per claim, a column per level (or combination of levels)
of the keys (its one argument, comma-separated), each entry ✓ or ✗ with the
claim's statistic."""
import csv
import sys

keys = sys.argv[1].split(",")
rows = [r for r in csv.DictReader(sys.stdin) if r["claim"]]
level = lambda r: ", ".join(f"{k} = {r[k]}" for k in keys)
levels = list(dict.fromkeys(level(r) for r in rows))
claims = list(dict.fromkeys(r["claim"] for r in rows))
at = {(r["claim"], level(r)): r for r in rows}
print("| claim | " + " | ".join(levels) + " |")
print("|---" * (len(levels) + 1) + "|")
for c in claims:
    cells = []
    for l in levels:
        r = at.get((c, l))
        if r is None:
            cells.append("—")
            continue
        x = float(r["statistic"])
        shown = f"{x:.1e}" if x != 0 and abs(x) < 1e-3 else f"{x:.4g}"
        cells.append(("✓ " if r["holds"] == "true" else "✗ ") + shown)
    print(f"| `{c}` | " + " | ".join(cells) + " |")

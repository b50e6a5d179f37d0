#!/usr/bin/env python3
"""docs/EXPLAIN.md's joint random search, read.

`explain-search.py pick SAMPLES.csv BEST.toml K < CLAIMS.csv`: from
`claims DIR --by sample --format csv` on standard input and
`summarize DIR --by sample --format csv` (SAMPLES.csv), prints how many
samples hold each number of the seven claims, how often each claim holds,
and the K samples that hold the most (ties to the lower index) with their
drawn values; writes BEST.toml, a sweep that runs each of them again on
fresh seeds at the paper's grid, 20 trials a cell, with a control group of
60 at its values.

`explain-search.py confirm BEST.toml < CLAIMS.csv`: from `claims DIR --by
KEYS --format csv` of that sweep's results (KEYS: the drawn keys, which
tell its samples apart), prints each sample's claims at n = 20 beside
those it held in the search."""
import csv
import sys
from collections import Counter, defaultdict

CLAIMS = ["control", "best", "helps", "worst", "p_feedback", "p_correct", "smear"]
# The open choices the search draws, in the order the tables show them.
DRAWN = ["feedback_scale", "feedback_delay", "alpha_mu", "alpha_sigma", "alpha_v",
         "lambda_w", "lambda_v", "samples_per_step", "emg_crosstalk"]
WHOLE = {"feedback_delay", "samples_per_step"}


def held(rows, key):
    """Per level of `key`, the set of claims that hold there."""
    out = defaultdict(set)
    for r in rows:
        if r["claim"]:
            out[r[key]]
            if r["holds"] == "true":
                out[r[key]].add(r["claim"])
    return out


def shown(k, v):
    return str(int(float(v))) if k in WHOLE else f"{float(v):.3g}"


def marks(claims):
    return " ".join("✓" if c in claims else "·" for c in CLAIMS)


def pick(samples_csv, best_toml, k):
    rows = list(csv.DictReader(sys.stdin))
    by = held(rows, "sample")
    counts = Counter(len(c) for c in by.values())
    print(f"{len(by)} samples; claims held (of 7):\n")
    print("| claims held | " + " | ".join(str(n) for n in range(8)) + " |")
    print("|---" * 9 + "|")
    print("| samples | " + " | ".join(str(counts.get(n, 0)) for n in range(8)) + " |")
    each = Counter(c for claims in by.values() for c in claims)
    print("\n| claim | " + " | ".join(f"`{c}`" for c in CLAIMS) + " |")
    print("|---" * 8 + "|")
    print("| samples where it holds | " + " | ".join(str(each.get(c, 0)) for c in CLAIMS) + " |")
    values = {r["sample"]: r for r in csv.DictReader(open(samples_csv))}
    best = sorted(by, key=lambda s: (-len(by[s]), int(s)))[:k]
    print("\n| sample | " + " | ".join(DRAWN) + " | " + " ".join(CLAIMS) + " |")
    print("|---" * (len(DRAWN) + 2) + "|")
    for s in best:
        cells = [shown(d, values[s][d]) for d in DRAWN]
        print(f"| {s} | " + " | ".join(cells) + f" | {marks(by[s])} |")
    with open(best_toml, "w") as f:
        f.write("# Written by scripts/explain-search.py from results/explain-search: the\n"
                "# samples that held the most claims there, each run again on fresh seeds\n"
                "# at the paper's grid (20 trials a cell) with a control group of 60 at\n"
                "# its values. `claims --by " + ",".join(DRAWN) + "` judges each.\n")
        f.write('name = "explain-search-best"\nseed = 2018\nsteps = 10000\n')
        for s in best:
            fixed = "".join(f"{d} = {int(float(values[s][d])) if d in WHOLE else repr(float(values[s][d]))}\n"
                            for d in DRAWN)
            f.write(f'[[group]]\nname = "sample-{s}"\nreplicates = 20\n{fixed}'
                    "p_feedback = [0.03, 0.05, 0.09]\np_correct = [0.6, 0.75, 0.9]\nsmear = [0.2, 0.5, 0.9]\n")
            f.write(f'[[group]]\nname = "sample-{s}-control"\ncontrol = true\nreplicates = 60\n{fixed}p_feedback = 0.0\n')


def confirm(best_toml):
    import tomllib
    groups = tomllib.load(open(best_toml, "rb"))["group"]
    rows = list(csv.DictReader(sys.stdin))
    level = lambda r: tuple(float(r[d]) for d in DRAWN)
    by = held([dict(r, level=level(r)) for r in rows], "level")
    print("| sample | claims held at n = 20 | " + " ".join(CLAIMS) + " |")
    print("|---|---|---|")
    for g in groups:
        if g.get("control"):
            continue
        claims = by[tuple(float(g[d]) for d in DRAWN)]
        print(f"| {g['name'].removeprefix('sample-')} | {len(claims)} | {marks(claims)} |")


if sys.argv[1] == "pick":
    pick(sys.argv[2], sys.argv[3], int(sys.argv[4]))
else:
    confirm(sys.argv[2])

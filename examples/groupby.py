"""Join a sweep's tables in pandas: the cells' figures, the trials, and a
groupby on a list-valued key (tamer_window, tile_resolutions) as tuples.

    python3 examples/groupby.py results/trainers [--key tamer_window]

Parquet lists arrive in pandas as numpy arrays, which cannot be grouped
on; as tuples they can. `cells.parquet` holds each cell's n, diverged,
mean, SEM, 95 % interval and median, keyed by `cell` like the trials
table (and like `hfsweep summarize --format json`); `dataset.json` says
which sweep and engine wrote the directory.
"""

import argparse
import json
import sys
from pathlib import Path

import pandas as pd


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", help="an hfsweep results directory")
    ap.add_argument("--key", default="tamer_window", help="a key to group the final error by")
    args = ap.parse_args()
    results = Path(args.results)

    about = json.loads((results / "dataset.json").read_text())
    print(f"sweep {about['sweep']} ({about['sweep_xxh3']}), engine {about['engine']}, schema {about['schema_version']}")

    trials = pd.read_parquet(results / "trials")
    cells = pd.read_parquet(results / "cells.parquet")
    # Each trial beside its cell's figures: one join on the cell's key.
    joined = trials.merge(cells[["cell", "n", "mean_final_error", "ci_low", "ci_high"]], on="cell")
    assert len(joined) == len(trials)

    key = trials[args.key]
    if key.map(lambda v: hasattr(v, "__len__") and not isinstance(v, str)).all():
        trials[args.key] = key.map(tuple)
    table = (
        trials.groupby(["group", args.key], observed=True)["final_error"]
        .agg(["count", "mean", "sem"])
        .reset_index()
    )
    print(table.to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Redraw a sweep's learning curves from its results directory with pandas,
duckdb and matplotlib: mean tracking error per bin, per level of a key.

    python3 examples/curves.py results/paper curves.png [--by p_feedback]

The trials and curves tables are Parquet datasets (one file per part), so
duckdb joins them directly; pandas (or polars, `pl.read_parquet`) reads them
just as well.
"""

import argparse
import sys

import duckdb
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", help="an hfsweep results directory")
    ap.add_argument("out", help="the PNG to write")
    ap.add_argument("--by", default="p_feedback", help="the key whose levels get a curve each")
    args = ap.parse_args()

    # One row per trial and bin: its level of --by, the bin's last step and error.
    curves = duckdb.sql(
        f"""
        SELECT t."{args.by}" AS level, c.step_end,
               avg(c.tracking_error) AS mean,
               stddev_samp(c.tracking_error) / sqrt(count(*)) AS sem,
               count(*) AS n
        FROM '{args.results}/curves/*.parquet' c
        JOIN '{args.results}/trials/*.parquet' t USING (trial_id)
        GROUP BY level, c.step_end
        ORDER BY level, c.step_end
        """
    ).df()

    fig, ax = plt.subplots(figsize=(10, 4))
    for level, g in curves.groupby("level"):
        ax.plot(g.step_end, g["mean"], label=f"{args.by} = {level}")
        ax.fill_between(g.step_end, g["mean"] - g["sem"], g["mean"] + g["sem"], alpha=0.2)
    ax.set_xlabel("step")
    ax.set_ylabel("tracking error (rad)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(f"{len(curves)} points, {curves.level.nunique()} curves -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

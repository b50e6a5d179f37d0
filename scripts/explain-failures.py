#!/usr/bin/env python3
"""docs/EXPLAIN.md's failure table: for each results directory named, how
many trials would count as failed under each definition the paper may have
used, and the n per cell that excluding them predicts for the paper's 7
planned trials a cell (its worst cell had n = 4; it reports 232 of its 249
planned trials). Definitions: the trial diverged (non-finite weights or σ);
its final error was near the motionless arm's 0.382 (≥ 0.3 rad); its policy's
σ collapsed (last bin's mean σ ≤ 1.5 σ_min = 0.015). An argument DIR:KEY[,KEY]
gives a row per level (or combination of levels) of those keys."""
import sys

import duckdb

con = duckdb.connect()
print("| results | trials | diverged | final error ≥ 0.3 | σ collapsed | any | predicted n of 7 per cell (min, mean) | predicted of 249 |")
print("|---|---|---|---|---|---|---|---|")
for arg in sys.argv[1:]:
    d, _, by = arg.partition(":")
    keys = [k for k in by.split(",") if k]
    group = ", ".join(keys) or "1"
    for row in con.execute(
        f"""WITH last AS (SELECT trial_id, arg_max(sigma, bin) AS s FROM read_parquet('{d}/curves/*.parquet') GROUP BY trial_id),
        t AS (SELECT t.*, t.diverged AS dv, coalesce(t.final_error >= 0.3, false) AS far,
                     coalesce(l.s <= 0.015, false) AS sc, t.p_feedback > 0 AS fb
              FROM read_parquet('{d}/trials/*.parquet') t JOIN last l USING (trial_id)),
        cells AS (SELECT {group}, cell, avg((dv OR far OR sc)::int) AS rate FROM t WHERE fb GROUP BY ALL)
        SELECT {group}, count(*), sum(dv::int), sum(far::int), sum(sc::int), sum((dv OR far OR sc)::int),
               (SELECT min(7 * (1 - rate)) FROM cells c WHERE {" AND ".join(f"c.{k} = t.{k}" for k in keys) or "true"}),
               (SELECT avg(7 * (1 - rate)) FROM cells c WHERE {" AND ".join(f"c.{k} = t.{k}" for k in keys) or "true"}),
               249 * (1 - avg((dv OR far OR sc)::int))
        FROM t GROUP BY ALL ORDER BY ALL"""
    ).fetchall():
        level = ", ".join(f"{k} = {v}" for k, v in zip(keys, row[: len(keys)]))
        n, dv, far, sc, anyf, lo, mean, of = row[len(keys):] if keys else row[1:]
        name = f"`{d}`" + (f" at {level}" if keys else "")
        cells = "—" if lo is None else f"{lo:.1f}, {mean:.2f}"
        print(f"| {name} | {n} | {dv} | {far} | {sc} | {anyf} | {cells} | {of:.0f} |")

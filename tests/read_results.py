"""Reads an hfsweep results directory the way users do: pyarrow.dataset and duckdb.

Usage: python3 read_results.py RESULTS_DIR EXPECTED_TRIALS EXPECTED_BINS [BACKEND_PREFIX]
Exits non-zero, with a message, on any mismatch.
"""
import sys

import duckdb
import pyarrow as pa
import pyarrow.dataset as ds

out, n_trials, n_bins = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
backend_prefix = sys.argv[4] if len(sys.argv) > 4 else ""

trials = ds.dataset(f"{out}/trials", format="parquet").to_table()
curves = ds.dataset(f"{out}/curves", format="parquet").to_table()
assert trials.num_rows == n_trials, (trials.num_rows, n_trials)
assert curves.num_rows == n_trials * n_bins, (curves.num_rows, n_trials * n_bins)

category = pa.dictionary(pa.int32(), pa.string())
expect = {
    "trial_id": pa.uint64(), "group": category, "cell": pa.uint64(), "replicate": pa.uint32(),
    "seed": pa.uint64(), "p_feedback": pa.float64(), "p_correct": pa.float64(), "smear": pa.float64(),
    "emg_lead": pa.int64(), "tile_resolutions": pa.list_(pa.int64()),
    "emg_gains": pa.list_(pa.float64()), "feedback_model": category, "steps": pa.uint32(),
    "final_error": pa.float64(), "diverged": pa.bool_(), "backend": pa.string(),
}
for name, kind in expect.items():
    assert trials.schema.field(name).type == kind, (name, trials.schema.field(name).type)
for name in ["trial_id", "bin", "step_end", "tracking_error", "mdp_reward", "human_reward", "feedback_count", "sigma"]:
    assert name in curves.schema.names, name

meta = ds.dataset(f"{out}/trials", format="parquet").schema.metadata or {}
first = sorted(ds.dataset(f"{out}/trials", format="parquet").files)[0]
import pyarrow.parquet as pq
kv = pq.ParquetFile(first).metadata.metadata
for key in [b"hfsweep.version", b"hfsweep.backend", b"hfsweep.sweep_xxh3", b"hfsweep.varying"]:
    assert key in kv, key
# A list-valued parameter is a list of numbers.
assert trials.column("tile_resolutions")[0].as_py() == [5, 8, 12, 20], trials.column("tile_resolutions")[0]

# The cells table: one row per cell, its swept values, joined to the trials on `cell`.
import pyarrow.parquet as pq
cells = pq.read_table(f"{out}/cells.parquet")
varying = pq.ParquetFile(f"{out}/cells.parquet").metadata.metadata[b"hfsweep.varying"].decode().split(",")
figures = ["n", "diverged", "failed", "mean_final_error", "sem", "ci_low", "ci_high", "median"]
assert cells.column_names == ["cell", "group"] + varying + figures, (cells.column_names, varying)
assert cells.num_rows == len(set(trials.column("cell").to_pylist())), cells.num_rows
assert len(set(cells.column("cell").to_pylist())) == cells.num_rows
# Each cell's n and mean are its finished trials' that did not fail, and
# its `failed` theirs: collapsed, or above the error the trial was judged by.
by_cell = duckdb.sql(
    f"""SELECT c.cell, c.n, c.mean_final_error, c.failed,
               count(t.final_error) FILTER (WHERE NOT t.failed) AS finished,
               avg(t.final_error) FILTER (WHERE NOT t.failed) AS mean,
               count(*) FILTER (WHERE t.failed) AS failed_t,
               count(*) FILTER (WHERE t.failed <> (t.collapsed OR coalesce(t.final_error > t.fail_above, false))) AS misjudged
        FROM '{out}/cells.parquet' c JOIN '{out}/trials/*.parquet' t USING (cell) GROUP BY ALL"""
).fetchall()
for cell, n, mean, failed, finished, mean_t, failed_t, misjudged in by_cell:
    assert n == finished and failed == failed_t and misjudged == 0, (cell, n, finished, failed, failed_t, misjudged)
    assert n == 0 or abs(mean - mean_t) < 1e-12, (cell, mean, mean_t)
# The directory's metadata, for readers that do not read Parquet metadata.
import json
about = json.load(open(f"{out}/dataset.json"))
assert about["sweep_xxh3"] == kv[b"hfsweep.sweep_xxh3"].decode() and about["varying"] == varying, about
assert str(about["schema_version"]) == kv[b"hfsweep.schema_version"].decode(), about
# The sweep's text is kept once, in sweep.toml; each part names it by checksum.
import json
manifest = json.load(open(f"{out}/manifest.json"))
assert kv[b"hfsweep.sweep_xxh3"].decode() == manifest["sweep_xxh3"], (kv, manifest)
assert b"hfsweep.sweep" not in kv
assert pq.ParquetFile(first).metadata.row_group(0).column(0).compression == "ZSTD"

backends = set(trials.column("backend").to_pylist())
assert all(b.startswith(backend_prefix) for b in backends), backends

con = duckdb.connect()
rows = con.execute(f"SELECT count(*), count(DISTINCT cell) FROM read_parquet('{out}/trials/*.parquet')").fetchone()
assert rows[0] == n_trials, rows
joined = con.execute(
    f"""SELECT count(*) FROM read_parquet('{out}/curves/*.parquet') c
        JOIN read_parquet('{out}/trials/*.parquet') t USING (trial_id)"""
).fetchone()[0]
assert joined == n_trials * n_bins, joined
same = con.execute(
    f"""SELECT count(*) FROM read_parquet('{out}/trials/*.parquet') t
        JOIN read_parquet('{out}/cells.parquet') c USING (cell)
        WHERE t.group = c.group AND t.p_feedback = c.p_feedback"""
).fetchone()[0]
assert same == n_trials, same
# Every finished trial's final error lies between the smallest and largest bin error it had.
bad = con.execute(
    f"""SELECT count(*) FROM read_parquet('{out}/trials/*.parquet') t
        JOIN (SELECT trial_id, min(tracking_error) lo, max(tracking_error) hi
              FROM read_parquet('{out}/curves/*.parquet') GROUP BY trial_id) c USING (trial_id)
        WHERE NOT t.diverged AND (t.final_error < c.lo - 1e-6 OR t.final_error > c.hi + 1e-6)"""
).fetchone()[0]
assert bad == 0, bad
print(f"read {trials.num_rows} trials, {curves.num_rows} curve rows, {rows[1]} cells")

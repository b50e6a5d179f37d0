"""The Python package against the command line: the same sweeps give the
same tables, each resumes the other's runs, and bad input is refused as the
command refuses it."""

import contextlib
import json
import math
import os
import pathlib
import signal
import subprocess
import sys

import duckdb
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import hfsweep
from conftest import ROOT

SMOKE = ROOT / "sweeps" / "smoke.toml"

# The smoke sweep, as a dict of the file's structure.
SMOKE_DICT = {
    "name": "smoke",
    "seed": 7,
    "steps": 400,
    "bin_steps": 50,
    "fail_above": 0.76,
    "group": [
        {"name": "feedback", "replicates": 8, "p_feedback": [0.05, 0.5], "p_correct": [0.9], "smear": [0.2, 0.9]},
        {"name": "control", "replicates": 8, "p_feedback": 0.0},
    ],
}


def written(directory: pathlib.Path, table: str) -> pa.Table:
    """A table as pyarrow reads the command's Parquet parts, by trial."""
    return sorted_by_trial(pq.read_table(directory / table))


def sorted_by_trial(t: pa.Table) -> pa.Table:
    keys = [("trial_id", "ascending")] + ([("bin", "ascending")] if "bin" in t.column_names else [])
    # The trials table's `group` is dictionary-encoded in each part:
    # compared as its values.
    return t.sort_by(keys).combine_chunks().cast(pa.schema([
        pa.field(f.name, f.type.value_type if pa.types.is_dictionary(f.type) else f.type) for f in t.schema
    ]))


@pytest.fixture(scope="module")
def cli_smoke(cli, tmp_path_factory):
    """The smoke sweep as the command line runs it."""
    out = tmp_path_factory.mktemp("cli") / "smoke"
    cli("run", SMOKE, "--out", out, "--backend", "cpu")
    return out


def test_a_dict_and_a_file_are_the_same_sweep():
    from_dict = hfsweep.Sweep(SMOKE_DICT)
    from_file = hfsweep.Sweep.from_file(SMOKE)
    assert (from_dict.name, from_dict.trials, from_dict.steps) == ("smoke", 40, 400)
    a = hfsweep.run(from_dict, backend="cpu", progress=False)
    b = hfsweep.run(SMOKE, backend="cpu", progress=False)
    assert a.run["trials"] == b.run["trials"] == 40
    assert written(a.dir, "trials").equals(written(b.dir, "trials"))


def test_the_plan_counts_what_the_run_writes():
    plan = hfsweep.Sweep.from_file(SMOKE).plan(estimate=True)
    assert [(g["name"], g["cells"], g["trials"]) for g in plan["groups"]] == [("feedback", 4, 32), ("control", 1, 8)]
    assert (plan["cells"], plan["trials"], plan["steps"], plan["trial_steps"], plan["bins"]) == (5, 40, 400, 16000, 8)
    assert plan["memory"]["bytes_per_trial"] > 0 and plan["seconds"] > 0


def test_tables_equal_the_command_lines_in_every_reader(cli_smoke, tmp_path):
    res = hfsweep.run(SMOKE, out=tmp_path / "py", backend="cpu", progress=False)
    for table, ours in [("trials", res.trials()), ("curves", res.curves())]:
        theirs = written(cli_smoke, table)
        by_pyarrow = sorted_by_trial(pa.table(ours))
        assert by_pyarrow.equals(theirs), table
        by_polars = pl.DataFrame(ours).sort(theirs.column_names[:2] if table == "curves" else "trial_id")
        assert by_polars.equals(pl.DataFrame(theirs)), table
        t = ours  # duckdb reads the object by its name
        by_duckdb = duckdb.sql("select * from t").arrow()
        assert sorted_by_trial(pa.table(by_duckdb)).equals(theirs), table
    # The directory the command wrote, opened here, reads the same.
    opened = hfsweep.open(cli_smoke)
    assert sorted_by_trial(pa.table(opened.trials())).equals(written(cli_smoke, "trials"))
    cells = pa.table(opened.cells())
    assert cells.equals(pq.read_table(cli_smoke / "cells.parquet"))


def test_answers_equal_the_command_lines_json(cli, cli_smoke):
    res = hfsweep.open(cli_smoke)
    for ours, args in [
        (res.summarize(), []),
        (res.summarize(by="p_feedback"), ["--by", "p_feedback"]),
        (res.summarize(by=["p_feedback", "smear"], failures="worst", test="rank"), ["--by", "p_feedback,smear", "--failures", "worst", "--test", "rank"]),
    ]:
        theirs = json.loads(cli("summarize", cli_smoke, "--format", "json", *args).stdout)
        # (JSON writes an infinite mean as "inf".)
        theirs = [{k: math.inf if v == "inf" else v for k, v in row.items()} for row in theirs]
        assert pa.table(ours).to_pylist() == theirs, args
    # Columns come in the order the command's CSV gives them.
    header = cli("summarize", cli_smoke, "--format", "csv").stdout.splitlines()[0].split(",")
    assert res.summarize().column_names == header
    claims = json.loads(cli("claims", cli_smoke, "--format", "json").stdout)
    assert pa.table(res.claims()).to_pylist() == claims


def test_answers_are_typed_as_docs_output_says(cli, tmp_path):
    """Each answer's table is the library's batch: counts unsigned, figures
    floats, a key's column of its parameter's type (a list as a list), and
    the same rows as the command's JSON."""
    sweep = {"name": "typed", "seed": 3, "steps": 200, "bin_steps": 50, "fail_above": 10, "paired": True, "group": [
        {"name": "tamer", "feedback_model": "tamer", "p_correct": [0.6, 0.9],
         "tune": {"replicates": 2, "rungs": [100], "keep": 0.5, "final_replicates": 2,
                  "tamer_window": [[0, 0], [5, 5]], "alpha_tamer": [0.01, 0.3]}},
        {"name": "tiles", "replicates": 2, "tile_resolutions": [[5, 8], [12]]},
        {"name": "control", "control": True, "replicates": 2, "p_feedback": 0.0},
    ]}
    out = tmp_path / "typed"
    res = hfsweep.run(sweep, out=out, backend="cpu", progress=False)
    cells = pa.table(res.summarize())
    types = {f.name: f.type for f in cells.schema}
    assert types["cell"] == pa.uint64() and types["n"] == pa.uint64()
    assert types["p_correct"] == pa.float64() and types["p"] == pa.float64()
    assert types["tile_resolutions"] == pa.list_(pa.int64())
    assert cells.schema.field("tile_resolutions").metadata == {b"hfsweep.param": b"true"}
    tuning = pa.table(res.summarize(tuning=True))
    types = {f.name: f.type for f in tuning.schema}
    assert types["configuration"] == pa.uint64() and types["at_100"] == pa.float64()
    assert types["alpha_tamer"] == pa.float64() and types["tamer_window"] == pa.list_(pa.int64())
    claims = pa.table(res.claims())
    assert claims.schema.field("holds").type == pa.bool_()
    for ours, args in [(tuning, ["--tuning"]), (pa.table(res.summarize(importance=True)), ["--importance"]),
                       (pa.table(res.summarize(by="tile_resolutions")), ["--by", "tile_resolutions"])]:
        theirs = json.loads(cli("summarize", out, "--format", "json", *args).stdout)
        assert ours.to_pylist() == theirs, args
    compared = res.summarize(compare="tamer,control")
    groups = pa.table(compared).schema.metadata[b"groups"]
    assert json.loads(groups) == ["tamer", "control"]


def test_figures_and_the_report_are_the_command_lines(cli, cli_smoke, tmp_path):
    res = hfsweep.open(cli_smoke)
    ours = res.plot(tmp_path / "ours", by="p_feedback")
    cli("plot", cli_smoke, "--out", tmp_path / "theirs", "--by", "p_feedback")
    assert sorted(p.name for p in ours) == sorted(os.listdir(tmp_path / "theirs"))
    for p in ours:
        if p.suffix in (".csv", ".svg"):
            assert p.read_bytes() == (tmp_path / "theirs" / p.name).read_bytes(), p.name
    page = res.report(tmp_path / "page.html", claims_by="p_feedback")
    assert page == tmp_path / "page.html" and "<h2>Against the paper" in page.read_text()
    with pytest.raises(hfsweep.InputError, match=r"bins: 0 is out of range \(allowed range \[1, 100\]\)"):
        res.plot(tmp_path / "none", bins=0)
    with pytest.raises(hfsweep.InputError, match="--claims-by names `smear` twice"):
        res.report(tmp_path / "none.html", claims_by="smear,smear")
    assert not (tmp_path / "none").exists() and not (tmp_path / "none.html").exists()


def test_the_population_figure_is_the_command_lines(cli, tmp_path):
    sweep = ROOT / "sweeps" / "pbt-smoke.toml"
    res = hfsweep.run(sweep, out=tmp_path / "pbt", backend="cpu", progress=False)
    ours = res.plot(tmp_path / "ours", pbt=True)
    cli("plot", tmp_path / "pbt", "--out", tmp_path / "theirs", "--pbt")
    assert {"pbt.png", "pbt.svg", "pbt.csv"} <= {p.name for p in ours}
    for name in ("pbt.csv", "pbt.svg"):
        assert (tmp_path / "ours" / name).read_bytes() == (tmp_path / "theirs" / name).read_bytes(), name
    schedules = pl.read_csv(tmp_path / "ours" / "pbt.csv")
    assert set(schedules["key"]) == {"smear", "alpha_mu"} and schedules["best"].any()


def test_a_table_shows_itself_in_a_notebook(cli_smoke):
    res = hfsweep.open(cli_smoke)
    answer = res.summarize()
    frame = answer.to_pandas()
    assert list(frame.columns) == answer.column_names and len(frame) == len(answer)
    assert answer.to_polars().equals(pl.DataFrame(answer))
    html = answer._repr_html_()
    assert html.count("<tr>") == len(answer) + 1 and f"{len(answer)} rows × {len(answer.column_names)} columns" in html
    first = pa.table(answer).to_pylist()[0]
    assert f"<td>{first['group']}</td>" in html and f"<td>{first['mean_final_error']:.6g}</td>" in html
    # A long table shows its first and last ten rows.
    trials = res.trials()
    assert len(trials) > 20 and trials._repr_html_().count("<tr>") == 1 + 10 + 1 + 10


def test_infinite_answers_stay_infinite(cli, tmp_path):
    """`--failures worst` makes a diverging cell's mean +inf: JSON writes it
    as "inf", and Python's table holds the float, which a mean keeps."""
    sweep = {"name": "worst", "seed": 4, "steps": 200, "group": [
        {"name": "wild", "replicates": 3, "alpha_mu": 1000.0, "alpha_v": 1000.0, "alpha_sigma": 1000.0},
        {"name": "control", "replicates": 3, "p_feedback": 0.0},
    ]}
    res = hfsweep.run(sweep, out=tmp_path / "worst", backend="cpu", progress=False)
    table = pa.table(res.summarize(failures="worst"))
    assert pa.types.is_floating(table.schema.field("mean_final_error").type)
    means = dict(zip(table.column("group").to_pylist(), table.column("mean_final_error").to_pylist()))
    assert means["wild"] == float("inf"), means
    assert pl.DataFrame(table)["mean_final_error"].mean() == float("inf")
    theirs = json.loads(cli("summarize", tmp_path / "worst", "--failures", "worst", "--format", "json").stdout)
    assert [c["mean_final_error"] for c in theirs if c["group"] == "wild"] == ["inf"]


def test_conflicting_questions_are_refused(cli_smoke):
    res = hfsweep.open(cli_smoke)
    with pytest.raises(hfsweep.InputError, match="by and importance"):
        res.summarize(by="p_feedback", importance=True)
    with pytest.raises(hfsweep.InputError, match="names `smear` twice"):
        res.summarize(by="smear,smear")
    with pytest.raises(hfsweep.InputError, match="allowed: t, rank"):
        res.claims(test="welch")


def grown(replicates: int) -> dict:
    """The smoke sweep with more replicates: every trial already written stays."""
    spec = json.loads(json.dumps(SMOKE_DICT))
    for group in spec["group"]:
        group["replicates"] = replicates
    return spec


def test_python_resumes_the_command_lines_run(cli, tmp_path):
    out = tmp_path / "grown"
    cli("run", SMOKE, "--out", out, "--backend", "cpu")
    res = hfsweep.run(grown(12), out=out, backend="cpu", resume=True, progress=False)
    assert (res.run["resumed"], res.run["trials"], res.run["grown_from"]) == (40, 60, 40)
    # And the command line resumes Python's.
    again = tmp_path / "grown-again"
    (again.parent / "grown.toml").write_text(hfsweep.Sweep(grown(12)).to_toml())
    hfsweep.run(SMOKE_DICT, out=again, backend="cpu", progress=False)
    said = cli("run", again.parent / "grown.toml", "--out", again, "--backend", "cpu", "--resume").stderr
    assert "60 of 60 trials written, 40 written before" in said
    assert written(again, "trials").equals(written(out, "trials"))


def long_sweep() -> dict:
    """Enough batches of two trials to stop between them."""
    return {"name": "long", "seed": 3, "steps": 2000, "group": [{"name": "g", "replicates": 200, "p_feedback": 0.1}]}


@contextlib.contextmanager
def holding(tmp_path):
    """Holds the runs inside it once their first batch is listed in the
    manifest (src/hold.rs), until they are told to stop, so that a callback
    stops a run with batches left however fast the machine; yields the path
    a run creates once held there."""
    path = tmp_path / "held"
    path.unlink(missing_ok=True)
    os.environ.update(HFSWEEP_HOLD="1:written", HFSWEEP_HELD=str(path))
    # Ctrl-C as Python takes it by default, also where the tests were started
    # with SIGINT ignored (a background job), which Python then leaves ignored.
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield path
    finally:
        signal.signal(signal.SIGINT, before)
        del os.environ["HFSWEEP_HOLD"], os.environ["HFSWEEP_HELD"]
        if not path.exists():
            pytest.fail("the run never held: build the package with --features test-hooks, as scripts/test does")


def when_held(held, act):
    """A progress callback that does `act` once the run is held."""
    def callback(done, total):
        if held.exists():
            act()
    return callback


def interrupt():
    os.kill(os.getpid(), signal.SIGINT)


def test_an_interrupted_run_keeps_what_it_wrote_and_resumes(cli, tmp_path):
    out = tmp_path / "long"
    with holding(tmp_path) as held, pytest.raises(KeyboardInterrupt, match="resume=True"):
        hfsweep.run(long_sweep(), out=out, backend="cpu", batch=2, progress=when_held(held, interrupt))
    kept = pq.read_table(out / "trials").num_rows
    assert 0 < kept < 200 and kept % 2 == 0
    (tmp_path / "long.toml").write_text(hfsweep.Sweep(long_sweep()).to_toml())
    said = cli("run", tmp_path / "long.toml", "--out", out, "--backend", "cpu", "--resume").stderr
    assert f"200 of 200 trials written, {kept} written before" in said


def test_a_tuned_runs_progress_ends_at_its_total(tmp_path):
    calls = []
    hfsweep.run(ROOT / "sweeps" / "tune-smoke.toml", out=tmp_path / "t", backend="cpu",
                progress=lambda done, total: calls.append((done, total)))
    totals = {total for _, total in calls}
    assert calls[0] == (0, calls[-1][1]) and len(totals) == 1, totals
    assert calls[-1][0] == calls[-1][1]
    assert all(a[0] <= b[0] for a, b in zip(calls, calls[1:]))


def test_a_run_says_nothing_of_the_display(tmp_path):
    """Vulkan's loader complains of an unset XDG_RUNTIME_DIR, which a run
    that shows nothing on a display has no use for."""
    env = {k: v for k, v in os.environ.items() if k != "XDG_RUNTIME_DIR"}
    code = f"import hfsweep; hfsweep.run({SMOKE_DICT!r}, out={str(tmp_path / 'q')!r}, backend='auto', progress=False)"
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "XDG_RUNTIME_DIR" not in done.stderr, done.stderr


def enough():
    raise RuntimeError("enough")


def test_an_exception_in_the_callback_stops_the_run_after_its_batch(tmp_path):
    out = tmp_path / "stopped"
    with holding(tmp_path) as held, pytest.raises(RuntimeError, match="enough"):
        hfsweep.run(long_sweep(), out=out, backend="cpu", batch=2, progress=when_held(held, enough))
    res = hfsweep.run(long_sweep(), out=out, backend="cpu", resume=True, progress=False)
    assert 0 < res.run["resumed"] < 200 and res.run["trials"] == 200


@pytest.mark.parametrize("name", ["coach-lambda-one.toml", "cross-unknown-key.toml", "duplicate-group-names.toml"])
def test_bad_files_raise_the_command_lines_message(cli, name, tmp_path):
    path = ROOT / "tests" / "bad" / name
    said = cli("run", path, "--out", tmp_path / "never", check=False)
    assert said.returncode == 2
    with pytest.raises(hfsweep.InputError) as raised:
        hfsweep.run(path, out=tmp_path / "never", progress=False)
    e = raised.value
    assert isinstance(e, ValueError)
    assert said.stderr.strip() == f"error: {e}"
    assert pathlib.Path(e.file) == path and e.line >= 1 and e.column >= 1
    assert f"`{e.key}`" in str(e) or e.key is None
    assert not (tmp_path / "never").exists()


def test_input_error_names_the_file_line_and_key():
    with pytest.raises(hfsweep.InputError) as raised:
        hfsweep.Sweep.from_file(ROOT / "tests" / "bad" / "coach-lambda-one.toml")
    e = raised.value
    assert (e.line, e.column, e.key, e.group) == (8, 16, "coach_lambda", None)
    with pytest.raises(hfsweep.InputError) as raised:
        hfsweep.Sweep({"name": "x", "seed": 1, "steps": 100, "group": [{"name": "a", "p_feedbak": 0.1}]})
    assert raised.value.key == "p_feedbak" and raised.value.file == "<dict>"
    with pytest.raises(hfsweep.InputError, match="leave the key out"):
        hfsweep.Sweep({"name": "x", "seed": 1, "steps": 100, "base": {"gamma": None}})
    with pytest.raises(hfsweep.InputError, match="allowed: auto, gpu, cpu, cpu-ref"):
        hfsweep.run(SMOKE, backend="fast")


def test_a_run_without_out_leaves_nothing(tmp_path):
    res = hfsweep.run(SMOKE_DICT, backend="cpu", progress=False)
    where = res.dir
    assert (where / "sweep.toml").exists()
    del res
    assert not where.exists()


def test_the_quickstart_runs():
    """examples/quickstart.py, and the notebook it is the twin of."""
    script = ROOT / "examples" / "quickstart.py"
    notebook = json.loads((ROOT / "examples" / "quickstart.ipynb").read_text())
    cells = ["".join(c["source"]) for c in notebook["cells"] if c["cell_type"] == "code"]
    assert cells == code_cells(script.read_text()), "run scripts/quickstart-notebook to bring the notebook in line"
    os.environ["MPLBACKEND"] = "Agg"
    here = os.getcwd()
    os.chdir(ROOT)
    try:
        exec(compile(script.read_text(), str(script), "exec"), {"__name__": "__main__"})
    finally:
        os.chdir(here)


def code_cells(text: str) -> list:
    """The `# %%` cells of a percent-format script, as the notebook holds them."""
    cells, current = [], None
    for line in text.splitlines(keepends=True):
        if line.startswith("# %%"):
            if current is not None:
                cells.append(current)
            current = None if "[markdown]" in line else ""
        elif current is not None:
            current += line
    if current is not None:
        cells.append(current)
    return [c.strip("\n") for c in cells]


def test_a_dict_writes_distributions_and_ranges_as_a_file_does(tmp_path):
    spec = {"name": "x", "seed": 1, "steps": 100, "group": [{
        "name": "s", "method": "random", "samples": 3,
        "alpha_mu": {"dist": "uniform", "low": 0.01, "high": 0.05},
        "cross": {"smear": {"start": 0.1, "stop": 0.5, "num": 3}},
    }]}
    text = """name = "x"
seed = 1
steps = 100

[[group]]
name = "s"
method = "random"
samples = 3
alpha_mu = { dist = "uniform", low = 0.01, high = 0.05 }

[group.cross]
smear = { start = 0.1, stop = 0.5, num = 3 }
"""
    (tmp_path / "x.toml").write_text(text)
    from_dict, from_file = hfsweep.Sweep(spec), hfsweep.Sweep.from_file(tmp_path / "x.toml")
    assert from_dict.plan() == from_file.plan() and from_dict.trials == 9


def test_a_choice_of_pairs_is_drawn_from_a_dict_as_from_a_file(tmp_path):
    window = {"dist": "choice", "values": [[0, 0], [0, 10], [5, 20]]}
    spec = {"name": "c", "seed": 2, "steps": 100, "group": [{
        "name": "s", "method": "random", "samples": 12, "feedback_model": "tamer", "tamer_window": window,
    }]}
    res = hfsweep.run(spec, out=tmp_path / "c", backend="cpu", progress=False)
    drawn = pa.table(res.trials()).column("tamer_window").to_pylist()
    assert {tuple(w) for w in drawn} <= {(0, 0), (0, 10), (5, 20)} and len({tuple(w) for w in drawn}) > 1
    with pytest.raises(hfsweep.InputError, match="at least one value") as raised:
        hfsweep.Sweep({**spec, "group": [{**spec["group"][0], "tamer_window": {"dist": "choice", "values": []}}]})
    assert raised.value.key == "tamer_window"


def test_odd_dict_values_are_refused_or_taken_as_python_takes_them():
    numpy = __import__("numpy")
    spec = {"name": "x", "seed": numpy.int64(1), "steps": 100,
            "group": [{"name": "g", "p_feedback": [numpy.float32(0.25), 0.5], "paired": numpy.bool_(True)}]}
    assert hfsweep.Sweep(spec).trials == 2
    itself = []
    itself.append(itself)
    with pytest.raises(hfsweep.InputError, match="nested more than") as raised:
        hfsweep.Sweep({"name": "x", "seed": 1, "steps": 100, "group": [{"name": "g", "p_feedback": itself}]})
    assert raised.value.key == "p_feedback"
    with pytest.raises(hfsweep.InputError, match=r"at `group\[0\]\.p_feedback`"):
        hfsweep.Sweep({"name": "x", "seed": 1, "steps": 100, "group": [{"name": "g", "p_feedback": object()}]})


def test_places_are_read_from_every_kind_of_message(tmp_path):
    with pytest.raises(hfsweep.InputError) as raised:
        hfsweep.Sweep.from_toml('name = "x"\nseed = 1\nsteps = 100\n[base]\ngamma = 2.0\n[[group]]\n', origin="a:1:2")
    assert (raised.value.file, raised.value.line, raised.value.key) == ("a:1:2", 5, "gamma")
    spaced = tmp_path / "my sweeps" / "bare.toml"
    spaced.parent.mkdir()
    spaced.write_text((ROOT / "tests" / "bad" / "malformed-bare-word.toml").read_text())
    with pytest.raises(hfsweep.InputError) as raised:
        hfsweep.Sweep.from_file(spaced)
    assert (raised.value.file, raised.value.line, raised.value.column) == (str(spaced), 6, 14)
    with pytest.raises(hfsweep.InputError) as raised:
        hfsweep.Sweep.from_file(ROOT / "tests" / "bad" / "unknown-top-level-key.toml")
    assert (raised.value.line, raised.value.key) == (5, "stpes")


def test_compare_gives_the_command_lines_rows(cli, cli_smoke):
    ours = pa.table(hfsweep.open(cli_smoke).compare(["feedback", "control"]))
    theirs = json.loads(cli("summarize", cli_smoke, "--compare", "feedback,control", "--format", "json").stdout)
    assert ours.to_pylist() == theirs
    assert pa.table(hfsweep.open(cli_smoke).summarize(compare="feedback,control")).equals(ours)
    assert pa.types.is_floating(ours.schema.field("value").type)
    assert pa.types.is_floating(ours.schema.field("smear").type)


THREE_RULES = {
    "name": "three-rules", "seed": 31, "steps": 400, "bin_steps": 50, "paired": True,
    "base": {"p_feedback": 0.5, "smear": 0.5},
    "group": [
        *({"name": rule, "feedback_model": rule, "replicates": 8,
           "p_correct": [0.6, 0.9], "feedback_delay": [0, 5]} for rule in ("reward", "coach", "tamer")),
        {"name": "control", "control": True, "replicates": 8, "p_feedback": 0.0},
    ],
}


@pytest.mark.parametrize("test", ["t", "rank"])
def test_every_pair_in_every_condition_is_scipys(tmp_path, test):
    """The comparison of three rules and the control, recomputed from the
    trials table with scipy: paired differences, their tests, Holm's
    correction over every pair of every condition, the ranks, and rliable's
    IQM and probability of improvement."""
    import itertools
    import numpy as np
    from scipy import stats

    res = hfsweep.run(THREE_RULES, out=tmp_path / "three", backend="cpu", progress=False)
    trials = written(res.dir, "trials").to_pandas()
    trials = trials[~(trials.diverged | trials.failed)]
    groups = ["reward", "coach", "tamer", "control"]
    got = pa.table(res.compare(groups, test=test)).to_pandas()
    location = np.mean if test == "t" else np.median
    rules = trials[trials.group != "control"]
    conditions = sorted({(p, d) for p, d in zip(rules.p_correct, rules.feedback_delay)}, key=lambda c: (c[1], c[0]))

    def errors(group, p, d):
        rows = trials[trials.group == group]
        if group != "control":
            rows = rows[(rows.p_correct == p) & (rows.feedback_delay == d)]
        return dict(zip(rows.seed, rows.final_error))

    expected, pvalues = [], []
    for (p, d) in conditions:
        for a, b in itertools.combinations(groups, 2):
            ea, eb = errors(a, p, d), errors(b, p, d)
            seeds = sorted(set(ea) & set(eb))
            diff = np.array([ea[s] - eb[s] for s in seeds])
            if test == "t":
                pv = stats.ttest_rel([ea[s] for s in seeds], [eb[s] for s in seeds]).pvalue
            else:
                pv = stats.wilcoxon(diff, zero_method="wilcox", correction=True, method="approx").pvalue
            expected.append(dict(p_correct=p, feedback_delay=d, group=a, versus=b, value=location(diff),
                                 p_improvement=np.mean(diff < 0) + 0.5 * np.mean(diff == 0), p=pv))
            pvalues.append(pv)
    order = np.argsort(pvalues, kind="stable")
    holm, running = np.empty(len(pvalues)), 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(pvalues) - rank) * pvalues[i]))
        holm[i] = running
    pairs = got[(got.scope == "condition") & (got.row == "pair")].reset_index(drop=True)
    assert len(pairs) == len(expected) == 4 * 6
    assert pairs.paired.all()
    for row, want, adjusted in zip(pairs.itertuples(), expected, holm):
        assert (row.p_correct, row.feedback_delay, row.group, row.versus) == (
            want["p_correct"], want["feedback_delay"], want["group"], want["versus"])
        assert row.value == pytest.approx(want["value"], abs=1e-12)
        assert row.p_improvement == pytest.approx(want["p_improvement"], abs=1e-12)
        assert row.p == pytest.approx(want["p"], rel=1e-6)
        assert row.p_holm == pytest.approx(adjusted, rel=1e-6)
        assert row.test == ("paired t" if test == "t" else "wilcoxon")
    # Ranks: 1 + the groups of a lower location told apart by Holm.
    standing = got[(got.scope == "condition") & (got.row == "group")]
    wins = {g: [0, 0] for g in groups}
    for (p, d) in conditions:
        here = standing[(standing.p_correct == p) & (standing.feedback_delay == d)].set_index("group")
        for g in groups:
            assert here.value[g] == pytest.approx(location(list(errors(g, p, d).values())), abs=1e-12)
        apart = {(r.group, r.versus): r.p_holm < 0.05 for r in pairs.itertuples()
                 if (r.p_correct, r.feedback_delay) == (p, d)}
        ranks = {g: 1 + sum(bool(here.value[h] < here.value[g] and apart.get((g, h), apart.get((h, g))))
                            for h in groups) for g in groups}
        assert {g: here["rank"][g] for g in groups} == ranks
        first = [g for g in groups if ranks[g] == 1]
        for g in first:
            wins[g][0 if len(first) == 1 else 1] += 1
    overall = got[got.scope == "all"]
    for g in groups:
        row = overall[(overall.row == "group") & (overall.group == g)].iloc[0]
        pooled = [e for c in ([conditions[0]] if g == "control" else conditions) for e in errors(g, *c).values()]
        assert row.value == pytest.approx(stats.trim_mean(pooled, 0.25), abs=1e-12)
        assert row.ci_low <= row.value <= row.ci_high
        assert [row.wins, row.ties] == wins[g]
    for a, b in itertools.combinations(groups, 2):
        row = overall[(overall.row == "pair") & (overall.group == a) & (overall.versus == b)].iloc[0]
        each = []
        for c in conditions:
            x, y = list(errors(a, *c).values()), list(errors(b, *c).values())
            each.append(1 - stats.mannwhitneyu(x, y).statistic / (len(x) * len(y)))
        assert row.p_improvement == pytest.approx(np.mean(each), abs=1e-12)
    with pytest.raises(hfsweep.InputError, match="only `reward` given"):
        res.compare("reward")
    with pytest.raises(hfsweep.InputError, match="no cells of a group `nobody`"):
        res.compare(["reward", "nobody"])
    paths = res.plot(tmp_path / "figures", compare="all")
    assert {p.name for p in paths} >= {"versus.png", "versus.svg", "versus.csv"}


def test_a_failed_run_without_out_leaves_nothing(tmp_path):
    import glob
    import tempfile
    mine = lambda: set(glob.glob(os.path.join(tempfile.gettempdir(), f"hfsweep-{os.getpid()}-*")))
    before = mine()

    with holding(tmp_path) as held, pytest.raises(RuntimeError):
        hfsweep.run(long_sweep(), backend="cpu", batch=2, progress=when_held(held, enough))
    with holding(tmp_path) as held, pytest.raises(KeyboardInterrupt, match="out=None keeps nothing"):
        hfsweep.run(long_sweep(), backend="cpu", batch=2, progress=when_held(held, interrupt))
    with pytest.raises(TypeError):
        hfsweep.run(SMOKE, backend="cpu", progress=lambda: None)
    assert mine() == before


def test_inside_a_slurm_array_a_run_is_its_tasks_shard(tmp_path, monkeypatch):
    for name, value in [("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_MIN", "0"),
                        ("SLURM_ARRAY_TASK_MAX", "2"), ("SLURM_ARRAY_TASK_STEP", "1"), ("SLURM_ARRAY_TASK_COUNT", "3")]:
        monkeypatch.setenv(name, value)
    res = hfsweep.run(SMOKE, out=tmp_path / "shard", backend="cpu", progress=False)
    assert 0 < res.run["total"] < 40
    assert [p.name for p in (tmp_path / "shard").glob("manifest*")] == ["manifest-s02of03.json"]


def test_run_refuses_what_the_command_line_refuses(tmp_path):
    with pytest.raises(hfsweep.InputError, match="resume=True and force=True"):
        hfsweep.run(SMOKE_DICT, out=tmp_path / "both", resume=True, force=True, progress=False)
    with pytest.raises(hfsweep.InputError, match="out: an empty path"):
        hfsweep.run(SMOKE_DICT, out="", progress=False)
    for batch in [10**20, 0, 2.5, True]:
        with pytest.raises(hfsweep.InputError, match="batch: .* is not allowed"):
            hfsweep.run(SMOKE_DICT, out=tmp_path / "batch", batch=batch, progress=False)
    assert not (tmp_path / "both").exists() and not (tmp_path / "batch").exists()


def test_a_forked_child_leaves_its_parents_temporary_directory():
    res = hfsweep.run(SMOKE_DICT, backend="cpu", progress=False)
    child = os.fork()
    if child == 0:
        # The child's copy of `res` goes before it exits.
        del res
        import gc
        gc.collect()
        os._exit(0)
    os.waitpid(child, 0)
    assert (res.dir / "sweep.toml").exists()


def test_cells_are_those_of_the_listed_parts(tmp_path):
    out = tmp_path / "cells"
    res = hfsweep.run(SMOKE_DICT, out=out, backend="cpu", batch=20, progress=False)
    held = lambda t: sum((n or 0) + (d or 0) + (f or 0) for n, d, f in zip(*(t.column(c).to_pylist() for c in ["n", "diverged", "failed"])))
    assert held(pa.table(res.cells())) == 40
    # A part lost and a repair that drops it: cells() counts what is left,
    # where cells.parquet still holds the run's end.
    manifest = json.loads((out / "manifest.json").read_text())
    (out / "trials" / manifest["parts"][0]["file"]).unlink()
    import subprocess
    from conftest import binary
    subprocess.run([str(binary()), "repair", str(out)], check=True, capture_output=True)
    left = pq.read_table(out / "trials").num_rows
    assert left == 20
    assert held(pa.table(hfsweep.open(out).cells())) == left


def test_numpy_arrays_are_lists_and_odd_keys_are_named():
    import numpy as np
    d = {"name": "np", "seed": 1, "steps": 100, "group": [
        {"name": "g", "p_feedback": np.array([0.1, 0.2]), "smear": np.array([0.3]), "p_correct": np.float64(0.9)},
    ]}
    text = hfsweep.Sweep(d).to_toml()
    assert "p_feedback = [0.1, 0.2]" in text and "smear = [0.3]" in text and "p_correct = 0.9" in text, text
    with pytest.raises(hfsweep.InputError, match="unknown key") as raised:
        hfsweep.Sweep({"name": "x", "seed": 1, "steps": 100, "group": [{"name": "a", "p_feed\nback": 0.1}]})
    assert "TOML" not in str(raised.value)


def test_fit_gives_the_command_lines_rows(cli, tmp_path):
    sweep = tmp_path / "one.toml"
    sweep.write_text(
        'name = "one"\nseed = 3\nsteps = 2000\nfail_above = 10.0\nrecord_feedback = true\n'
        '[[group]]\nname = "person"\nreplicates = 2\np_feedback = 0.2\np_correct = 0.8\nfeedback_delay = 4\n'
    )
    out = tmp_path / "out"
    cli("run", sweep, "--out", out, "--backend", "cpu")
    res = hfsweep.open(out)
    events = pl.from_arrow(pa.table(res.feedback()))
    assert events.height > 0 and set(events["sign"].to_list()) <= {-1, 1}
    assert pa.table(res.paths()).num_rows == 2 * 2001
    for models in [False, True]:
        flag = ["--models"] if models else []
        theirs = json.loads(cli("fit", out, "--model", "delay", "--format", "json", *flag).stdout)
        words = {"inf": math.inf, "-inf": -math.inf}
        theirs = [{k: words.get(v, v) if isinstance(v, str) else v for k, v in row.items()} for row in theirs]
        assert pa.table(hfsweep.fit(out, model="delay", models=models)).to_pylist() == theirs
    with pytest.raises(hfsweep.InputError, match="not one of"):
        hfsweep.fit(out, model="everything")


//! The real binary, end to end: exit statuses, output files, summaries, and
//! the Parquet files read back by pyarrow and duckdb.

mod common;

use common::{run_text, scratch};
use std::process::{Command, Output};

fn hfsweep(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hfsweep"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A fresh directory under the target directory, removed first if it exists.
#[test]
fn run_then_summarize_the_smoke_sweep() {
    let out = scratch("cli-smoke");
    let o = hfsweep(&[
        "run",
        "sweeps/smoke.toml",
        "--out",
        out.to_str().unwrap(),
        "--backend",
        "cpu-ref",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("40 trials"), "{}", stderr(&o));
    for f in [
        "sweep.toml",
        "trials/part-00000.parquet",
        "curves/part-00000.parquet",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    assert_eq!(
        std::fs::read_to_string(out.join("sweep.toml")).unwrap(),
        std::fs::read_to_string("sweeps/smoke.toml").unwrap()
    );

    let o = hfsweep(&["summarize", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = stdout(&o);
    let lines: Vec<&str> = table.lines().collect();
    assert_eq!(lines.len(), 1 + 5, "{table}");
    assert!(
        lines[0].contains("p_feedback")
            && lines[0].contains("smear")
            && lines[0].contains("mean_final_error")
    );
    assert!(
        lines[5].contains("control") && lines[5].split_whitespace().any(|w| w == "8"),
        "{table}"
    );

    let o = hfsweep(&["summarize", out.to_str().unwrap(), "--format", "json"]);
    let cells: serde_json::Value = serde_json::from_slice(&o.stdout).expect("valid JSON");
    assert_eq!(cells.as_array().unwrap().len(), 5);
    assert_eq!(cells[4]["n"], 8);
    let o = hfsweep(&["summarize", out.to_str().unwrap(), "--format", "csv"]);
    assert_eq!(stdout(&o).lines().count(), 6);
    // Every feedback cell against the control group, Holm-adjusted.
    assert!(cells[0]["p"].is_number() && cells[0]["p_holm"].is_number());
    assert_eq!(cells[0]["test"], "welch");
    assert!(cells[0]["p_holm"].as_f64() >= cells[0]["p"].as_f64());
    assert!(
        cells[4]["p"].is_null(),
        "the control is not compared with itself"
    );
    // Every row keys its cell as the trials table does, with an interval
    // about its mean and its median.
    let trials = hfsweep::output::read_table(&out, hfsweep::output::TRIALS).unwrap();
    let keys: std::collections::HashSet<u64> = trials
        .iter()
        .flat_map(|b| {
            let c: &arrow_array::UInt64Array = b
                .column_by_name("cell")
                .unwrap()
                .as_any()
                .downcast_ref()
                .unwrap();
            c.values().to_vec()
        })
        .collect();
    for c in cells.as_array().unwrap() {
        assert!(keys.contains(&c["cell"].as_u64().unwrap()), "{c}");
        let (lo, mean, hi) = (
            c["ci_low"].as_f64().unwrap(),
            c["mean_final_error"].as_f64().unwrap(),
            c["ci_high"].as_f64().unwrap(),
        );
        assert!(lo < mean && mean < hi, "{c}");
        assert!(c["median"].is_number());
    }

    // The paper's marginal tables: feedback cells pooled per level.
    let o = hfsweep(&[
        "summarize",
        out.to_str().unwrap(),
        "--by",
        "p_feedback",
        "--format",
        "json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let levels: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let levels = levels.as_array().unwrap();
    assert_eq!(levels.len(), 2);
    assert_eq!(levels[0]["p_feedback"], 0.05);
    assert_eq!(levels[0]["n"], 16);
    let mean = |c: &serde_json::Value| c["mean_final_error"].as_f64().unwrap();
    let pooled = (mean(&cells[0]) + mean(&cells[1])) / 2.0;
    assert!(
        (mean(&levels[0]) - pooled).abs() < 1e-12,
        "a level is its cells pooled"
    );
    let o = hfsweep(&["summarize", out.to_str().unwrap(), "--by", "p_feedbak"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("p_feedbak") && stderr(&o).contains("p_feedback"));

    // Rerunning into the same directory is refused, and leaves the results alone.
    let before = std::fs::read(out.join("trials/part-00000.parquet")).unwrap();
    let o = hfsweep(&["run", "sweeps/smoke.toml", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("not empty") && stderr(&o).contains("--force"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        std::fs::read(out.join("trials/part-00000.parquet")).unwrap(),
        before
    );

    // The same sweep run again gives the same results, bit for bit.
    let o = hfsweep(&[
        "run",
        "sweeps/smoke.toml",
        "--out",
        out.to_str().unwrap(),
        "--force",
        "--backend",
        "cpu",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let again = hfsweep(&["summarize", out.to_str().unwrap()]);
    assert_eq!(stdout(&again), table);
}

#[test]
fn parquet_output_reads_in_pyarrow_and_duckdb() {
    let out = scratch("cli-pyarrow");
    let o = hfsweep(&["run", "sweeps/smoke.toml", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let py = Command::new("python3")
        .args(["tests/read_results.py", out.to_str().unwrap(), "40", "8"])
        .output();
    let py = py.expect("python3 runs (the test script installs pyarrow and duckdb: scripts/test)");
    assert!(
        py.status.success(),
        "reading with pyarrow/duckdb failed:\n{}{}",
        stdout(&py),
        stderr(&py)
    );
}

#[test]
fn bad_input_exits_2_and_writes_nothing() {
    let dir = scratch("cli-bad");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("typo.toml");
    std::fs::write(
        &file,
        "name = 'typo'\nseed = 1\nsteps = 100\n[[group]]\np_feedbak = [0.1]\n",
    )
    .unwrap();
    let out = dir.join("out");
    let o = hfsweep(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("typo.toml:5:") && e.contains("p_feedbak") && e.contains("p_feedback"),
        "{e}"
    );
    assert!(!out.exists());

    let o = hfsweep(&[
        "run",
        "sweeps/smoke.toml",
        "--out",
        out.to_str().unwrap(),
        "--backend",
        "gpu",
        "--adapter",
        "no-such-adapter",
    ]);
    // A name no adapter has is the user's to fix (exit 2); no adapter at all, the machine's.
    let code = if stderr(&o).contains("no GPU adapter") {
        1
    } else {
        2
    };
    assert_eq!(o.status.code(), Some(code), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("no-such-adapter") || code == 1,
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());

    let o = hfsweep(&[
        "run",
        "sweeps/smoke.toml",
        "--out",
        out.to_str().unwrap(),
        "--gpu-memory",
        "lots",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!out.exists());

    let o = hfsweep(&["plan", dir.join("missing.toml").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.toml"), "{}", stderr(&o));

    let o = hfsweep(&["summarize", dir.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("no sweep.toml") && stderr(&o).contains("results directory"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn plan_describes_the_paper_sweep() {
    let o = hfsweep(&["plan", "sweeps/paper.toml"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("28 cells") && text.contains("249 trials") && text.contains("10000 steps"),
        "{text}"
    );
    assert!(
        text.contains("per trial") && text.contains("18176 features"),
        "{text}"
    );
}

#[test]
fn plan_gives_the_memory_of_each_rule_a_sweep_mixes() {
    let o = hfsweep(&["plan", "sweeps/trainers-smoke.toml"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    // Per backend, a line per rule; a trial carries only its own rule's state.
    let cpu: Vec<&str> = text
        .lines()
        .skip_while(|l| !l.trim_start().starts_with("cpu "))
        .take(4)
        .collect();
    let kib = |rule: &str| -> f64 {
        let line = cpu
            .iter()
            .find(|l| l.trim_start().starts_with(rule))
            .unwrap();
        line.split_whitespace().nth(1).unwrap().parse().unwrap()
    };
    assert!(
        kib("reward") < kib("tamer") && kib("tamer") < kib("coach"),
        "{text}"
    );
    // 18 176 records of 32 bytes (568 KiB) and a few KiB beside them.
    assert!(kib("reward") <= 575.0, "{text}");
}

#[test]
fn summarize_formats_agree_on_names_and_types() {
    let out = common::results("sweeps/smoke.toml", "cli-formats");
    let dir = out.to_str().unwrap();
    for by in [None, Some("p_feedback")] {
        let mut args = vec!["summarize", dir];
        if let Some(by) = by {
            args.extend(["--by", by]);
        }
        let format = |f: &str| {
            let mut a = args.clone();
            a.extend(["--format", f]);
            stdout(&hfsweep(&a))
        };
        let table = format("table");
        let header: Vec<&str> = table.lines().next().unwrap().split_whitespace().collect();
        let csv = format("csv");
        let csv_header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        // The table leaves out the cell's key, which CSV and JSON join on.
        assert_eq!(csv_header[0], "cell");
        assert_eq!(csv_header[1..], header, "{by:?}");
        let json: serde_json::Value = serde_json::from_str(&format("json")).unwrap();
        let first = json[0].as_object().unwrap();
        let mut keys: Vec<&str> = first.keys().map(String::as_str).collect();
        let mut names = csv_header.clone();
        keys.sort();
        names.sort();
        assert_eq!(keys, names, "{by:?}");
        assert!(
            first["p_feedback"].is_number() && first["n"].is_u64(),
            "{first:?}"
        );
        assert!(first["mean_final_error"].is_f64() && first["group"].is_string());
        // CSV keeps full precision: its mean reads back as JSON's.
        let column = csv_header
            .iter()
            .position(|h| *h == "mean_final_error")
            .unwrap();
        let mean: f64 = csv
            .lines()
            .nth(1)
            .unwrap()
            .split(',')
            .nth(column)
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(mean, first["mean_final_error"].as_f64().unwrap());
    }
}

#[test]
fn off_a_terminal_progress_is_a_plain_line_every_interval() {
    let out = scratch("cli-progress");
    let o = hfsweep(&[
        "run",
        "tests/resume.toml",
        "--backend",
        "cpu-ref",
        "--batch",
        "8",
        "--progress-interval",
        "0.2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    let lines: Vec<&str> = e.lines().filter(|l| l.starts_with("progress: ")).collect();
    assert!(lines.len() >= 2, "{e}");
    for line in lines {
        assert!(
            line.contains("/40 trials (") && line.contains(" trial-steps/s, ETA "),
            "{line}"
        );
    }
    assert!(e.contains("5 new parts"), "{e}");
}

#[test]
fn a_wrong_key_is_blamed_on_its_own_flag() {
    let out = common::results("sweeps/smoke.toml", "cli-flags");
    let dir = out.to_str().unwrap();
    let figures = out.join("figures");
    for (flag, args) in [
        (
            "--x",
            vec![
                "plot",
                dir,
                "--x",
                "foo",
                "--out",
                figures.to_str().unwrap(),
            ],
        ),
        (
            "--y",
            vec![
                "plot",
                dir,
                "--y",
                "foo",
                "--out",
                figures.to_str().unwrap(),
            ],
        ),
        (
            "--by",
            vec![
                "plot",
                dir,
                "--by",
                "foo",
                "--out",
                figures.to_str().unwrap(),
            ],
        ),
        ("--by", vec!["summarize", dir, "--by", "foo"]),
    ] {
        let o = hfsweep(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(
            stderr(&o).starts_with(&format!("error: {flag}: `foo`")),
            "{args:?}: {}",
            stderr(&o)
        );
    }
}

#[test]
fn a_reader_that_stops_early_ends_the_command_quietly() {
    let out = common::results("sweeps/smoke.toml", "cli-pipe");
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = Command::new(env!("CARGO_BIN_EXE_hfsweep"))
        .args(["summarize", out.to_str().unwrap()])
        .stdout(writer)
        .output()
        .unwrap();
    let e = stderr(&o);
    assert!(!e.contains("panicked") && !e.contains("Broken pipe"), "{e}");
    use std::os::unix::process::ExitStatusExt;
    assert!(
        o.status.success() || o.status.signal() == Some(13),
        "{:?}",
        o.status
    );
}

#[test]
fn the_output_page_lists_every_curve_column() {
    let page = std::fs::read_to_string("docs/OUTPUT.md").unwrap();
    let table = hfsweep::output::curves_markdown();
    assert!(
        page.contains(&table),
        "docs/OUTPUT.md's curves table is out of date; it should read:\n{table}"
    );
}

#[test]
fn the_sweeps_page_lists_every_parameter() {
    let o = hfsweep(&["params"]);
    assert!(o.status.success());
    let page = std::fs::read_to_string("docs/SWEEPS.md").unwrap();
    assert!(
        page.contains(&stdout(&o)),
        "docs/SWEEPS.md's parameter table is out of date: paste `hfsweep params` into it"
    );
}

/// The README's table has one row per subcommand, saying what its `-h`
/// says first, so the two cannot drift apart.
#[test]
fn the_readme_lists_every_command_as_its_help_does() {
    let readme = std::fs::read_to_string("README.md").unwrap();
    let rows: Vec<(&str, &str)> = readme
        .lines()
        .filter_map(|l| l.strip_prefix("| `hfsweep "))
        .filter_map(|l| l.split_once("` | "))
        .map(|(usage, about)| (usage, about.trim_end_matches(" |")))
        .collect();
    let o = hfsweep(&["help"]);
    let listed: Vec<String> = stdout(&o)
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .filter(|c| c != "help")
        .collect();
    assert!(listed.len() >= 10, "{listed:?}");
    let named: Vec<&str> = rows
        .iter()
        .map(|(usage, _)| usage.split(' ').next().unwrap())
        .collect();
    assert_eq!(
        named.iter().collect::<std::collections::BTreeSet<_>>(),
        listed
            .iter()
            .map(String::as_str)
            .collect::<std::collections::BTreeSet<_>>()
            .iter()
            .collect(),
        "README.md's command table should have a row per subcommand"
    );
    for (usage, about) in rows {
        let command = usage.split(' ').next().unwrap();
        let o = hfsweep(&[command, "-h"]);
        let first = stdout(&o).lines().next().unwrap_or_default().to_string();
        assert_eq!(
            about, first,
            "README.md's row for `{command}` should say what `hfsweep {command} -h` does"
        );
    }
}

/// `summarize DIR --format json` with `extra` options: its rows, and what
/// it said on standard error.
fn summary_json(out: &std::path::Path, extra: &[&str]) -> (Vec<serde_json::Value>, String) {
    let mut args = vec!["summarize", out.to_str().unwrap(), "--format", "json"];
    args.extend(extra);
    let o = hfsweep(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    (rows.as_array().unwrap().clone(), stderr(&o))
}

#[test]
fn control_groups_are_what_the_sweep_says() {
    let dir = scratch("cli-controls");
    let run = |name: &str, text: &str| run_text(&dir, name, text);
    // A hyperparameter sweep without feedback: no control, every table whole.
    let hyper = run("hyper", "name='hyper'\nseed=1\nsteps=300\nfail_above=0.76\n[[group]]\nname='lr'\nreplicates=3\nalpha_v=[0.05,0.2]\nalpha_mu=[0.005,0.02]\n");
    let (cells, note) = summary_json(&hyper, &[]);
    assert_eq!(cells.len(), 4);
    assert!(note.contains("no control group"), "{note}");
    assert!(
        cells.iter().all(|c| c.get("vs_control").is_none()),
        "{cells:?}"
    );
    let (levels, _) = summary_json(&hyper, &["--by", "alpha_v"]);
    assert_eq!(levels.len(), 2);
    assert_eq!(levels[0]["n"], 6);
    // It sweeps none of the paper's factors: no Figure 2, and the plot
    // says so; its heatmap is over its own keys, its report compares nothing.
    let o = hfsweep(&["plot", hyper.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("figure2 (the paper's Figure 2) is not drawn: no group sweeps p_feedback, p_correct or smear"), "{}", stderr(&o));
    assert!(!hyper.join("figures/figure2.csv").exists());
    let heatmap = std::fs::read_to_string(hyper.join("figures/heatmap.csv")).unwrap();
    assert!(
        heatmap.starts_with("alpha_v,alpha_mu,") || heatmap.starts_with("alpha_mu,alpha_v,"),
        "{heatmap}"
    );
    let o = hfsweep(&["report", hyper.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = std::fs::read_to_string(hyper.join("report.html")).unwrap();
    assert!(page.contains("Nothing is compared"));
    // A group that says it is the control, though it has feedback.
    let named = run("named", "name='named'\nseed=1\nsteps=300\nfail_above=0.76\n[base]\np_feedback=0.1\n[[group]]\nname='usual'\ncontrol=true\nreplicates=4\n[[group]]\nname='smeared'\nreplicates=4\nsmear=[0.5,0.9]\n");
    let (cells, note) = summary_json(&named, &[]);
    assert!(note.contains("usual (control = true)"), "{note}");
    assert!(cells[0]["group"] == "usual" && cells[0]["p"].is_null());
    assert!(
        cells[1]["p"].is_number() && cells[2]["p_holm"].is_number(),
        "{cells:?}"
    );
    let (groups, _) = summary_json(&named, &["--by", "group"]);
    assert_eq!(groups.len(), 1, "{groups:?}");
    assert_eq!(
        (groups[0]["group"].as_str(), groups[0]["n"].as_u64()),
        (Some("smeared"), Some(8))
    );
    let o = hfsweep(&["summarize", named.to_str().unwrap(), "--by", "group,smear"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stdout(&o).lines().count(), 3, "{}", stdout(&o));
}

#[test]
fn a_random_key_is_pooled_in_quantile_bins() {
    let out = run_text(
        &scratch("cli-bins"),
        "rnd",
        "name='rnd'\nseed=3\nsteps=200\nfail_above=10\n[[group]]\nname='explore'\nmethod='random'\nsamples=40\np_feedback={dist='loguniform',low=0.001,high=0.3}\n[[group]]\nname='control'\nreplicates=4\np_feedback=0.0\n",
    );
    for (bins, expect) in [(None, 8usize), (Some("3"), 3), (Some("100"), 40)] {
        let mut extra = vec!["--by", "p_feedback"];
        if let Some(b) = bins {
            extra.extend(["--bins", b]);
        }
        let (levels, _) = summary_json(&out, &extra);
        assert_eq!(levels.len(), expect, "{bins:?}: {levels:?}");
        let n: u64 = levels.iter().map(|l| l["n"].as_u64().unwrap()).sum();
        assert_eq!(n, 40, "every sample in one level");
        if expect < 40 {
            let first = levels[0]["p_feedback"].as_str().unwrap();
            let last = levels[expect - 1]["p_feedback"].as_str().unwrap();
            assert!(
                first.starts_with("[0.001") && first.ends_with(')'),
                "{first}"
            );
            assert!(last.ends_with(']'), "{last}");
        }
    }
}

#[test]
fn importance_weighs_every_swept_key_and_the_noise() {
    let out = run_text(
        &scratch("cli-importance"),
        "imp",
        "name='imp'\nseed=2\nsteps=300\nfail_above=0.76\n[base]\np_feedback=0.1\naction_clip=0.001\n[[group]]\nname='grid'\n\
         replicates=4\namplitude=[0.0, 0.6]\np_correct=[0.5, 1.0]\nsmear=[0.0, 0.5]\n\
         [[group]]\nname='drawn'\nmethod='random'\nsamples=24\n\
         amplitude={dist='uniform',low=0.0,high=0.6}\n",
    );
    let (rows, _) = summary_json(&out, &["--importance"]);
    let grid: Vec<_> = rows.iter().filter(|r| r["group"] == "grid").collect();
    let effects: Vec<&str> = grid.iter().map(|r| r["effect"].as_str().unwrap()).collect();
    assert_eq!(
        effects,
        [
            "amplitude",
            "p_correct",
            "smear",
            "amplitude × p_correct",
            "amplitude × smear",
            "p_correct × smear",
            "higher-order interactions",
            "replicates"
        ]
    );
    // A full decomposition of the variance; an arm that hardly moves (clip
    // 0.001 rad) errs by the target's amplitude, whatever the feedback.
    let total: f64 = grid.iter().map(|r| r["share"].as_f64().unwrap()).sum();
    assert!((total - 1.0).abs() < 1e-9, "{total}");
    let amplitude = grid[0]["share"].as_f64().unwrap();
    assert!(amplitude > 0.9 && grid[0]["kind"] == "main", "{grid:?}");
    assert!(grid[0]["sd"].as_f64().unwrap() > 0.0);
    assert!(grid[7]["noise"].is_null() && grid[1]["noise"].as_f64().unwrap() > 0.0);
    // A random group: a binned main effect, stated as such.
    let drawn: Vec<_> = rows.iter().filter(|r| r["group"] == "drawn").collect();
    assert_eq!(drawn[0]["kind"], "binned main");
    assert_eq!(drawn[0]["levels"], 8);
    assert!(drawn[0]["share"].as_f64().unwrap() > 0.5, "{drawn:?}");
    // The table and CSV carry the same rows; --by and --importance exclude each other.
    let o = hfsweep(&[
        "summarize",
        out.to_str().unwrap(),
        "--importance",
        "--format",
        "csv",
    ]);
    assert_eq!(stdout(&o).lines().count(), rows.len() + 1);
    assert!(stdout(&o).starts_with("group,effect,kind,levels,share,sd,noise\n"));
    let o = hfsweep(&[
        "summarize",
        out.to_str().unwrap(),
        "--importance",
        "--by",
        "smear",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn importance_ranks_a_planted_effect_first() {
    // P(correct) decides what frequent feedback teaches; the EMG's lead of
    // one step or three hardly matters.
    let out = run_text(
        &scratch("cli-planted"),
        "planted",
        "name='planted'\nseed=5\nsteps=2000\nfail_above=0.76\n[base]\np_feedback=0.5\nsmear=0.5\n\
         [[group]]\nname='grid'\nreplicates=8\np_correct=[0.5, 1.0]\nemg_lead=[1, 3]\n",
    );
    let (rows, _) = summary_json(&out, &["--importance"]);
    let share = |effect: &str| {
        let r = rows.iter().find(|r| r["effect"] == effect).unwrap();
        (
            r["share"].as_f64().unwrap(),
            r["sd"].as_f64().unwrap(),
            r["noise"].as_f64(),
        )
    };
    let (correct, sd, _) = share("p_correct");
    let (lead, _, noise) = share("emg_lead");
    assert!(correct > 0.3 && correct - 3.0 * sd > lead, "{rows:?}");
    assert!(
        lead < 2.0 * noise.unwrap(),
        "the lead is within noise: {rows:?}"
    );
}

#[test]
fn messages_say_what_to_do() {
    let dir = scratch("cli-messages");
    // A group whose name holds a comma is named in --compare all the same.
    let text = "name = 'commas'\nseed = 2\nsteps = 300\nfail_above = 0.76\n[[group]]\nname = 'fb, low'\nreplicates = 4\np_feedback = 0.1\n\
                [[group]]\nname = 'control'\ncontrol = true\nreplicates = 4\np_feedback = 0.0\n";
    let out = run_text(&dir, "commas", text);
    let d = out.to_str().unwrap();
    let o = hfsweep(&[
        "summarize",
        d,
        "--compare",
        "fb, low,control",
        "--format",
        "csv",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).starts_with("scope,row,group,versus,"),
        "{}",
        stdout(&o)
    );
    assert!(
        stdout(&o).contains("\"fb, low\",control,"),
        "{}",
        stdout(&o)
    );
    // `--by ,` names no key.
    let o = hfsweep(&["summarize", d, "--by", ","]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("has an empty name"), "{}", stderr(&o));
    // A manifest of another directory's sweep: the manifest is what to move.
    let other = run_text(&dir, "other", &text.replace("seed = 2", "seed = 3"));
    std::fs::copy(other.join("manifest.json"), out.join("manifest.json")).unwrap();
    let o = hfsweep(&["repair", d]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("if the manifest came from another directory, move it away"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn plan_names_each_backend_that_cannot_hold_a_tuned_population() {
    let dir = scratch("cli-plan-population");
    std::fs::create_dir_all(&dir).unwrap();
    let sweep = dir.join("big.toml");
    std::fs::write(
        &sweep,
        "name = 'big'\nseed = 1\nsteps = 1000\nbin_steps = 50\n[[group]]\nname = 'g'\n\
         tile_resolutions = [[40, 40]]\ntilings = 16\n[group.tune]\nconfigurations = 20000\nreplicates = 4\n\
         alpha_mu = { dist = 'loguniform', low = 0.001, high = 0.3 }\n",
    )
    .unwrap();
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 4000000 && exec {} plan {}",
            env!("CARGO_BIN_EXE_hfsweep"),
            sweep.display()
        ))
        .output()
        .unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}{}", stdout(&o));
    assert!(
        e.starts_with("error: no backend here can hold the tuned population"),
        "{e}"
    );
    assert!(
        e.contains("\n  cpu: ") && e.contains("\n  cpu-ref: "),
        "{e}"
    );
}

//! Comparisons users can trust: paired seeds, diverged trials counted under
//! every `--failures` mode, `--by` that pools only the groups that set the
//! key, and the paper's claims judged on a random group by its terciles.

mod common;

use common::{hfsweep, run_text as run, scratch};
use serde_json::Value;
use std::path::Path;

fn summary(dir: &Path, extra: &[&str]) -> (Vec<Value>, String) {
    let mut args = vec!["summarize", dir.to_str().unwrap(), "--format", "json"];
    args.extend(extra);
    let o = hfsweep(&args);
    let cells: Value = serde_json::from_slice(&o.stdout).unwrap();
    (
        cells.as_array().unwrap().clone(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// The standard error of `args`, which must be refused as bad input (exit 2).
fn refused(args: &[&str]) -> String {
    let o = common::command(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    err
}

/// Two cells without feedback that differ only in P(correct), which they
/// never use, and a control: paired, their trials are the same trials.
const IDLE: &str =
    "name = \"idle\"\nseed = 9\nsteps = 1500\nfail_above = 0.76\npaired = true\n[base]\np_feedback = 0.0\n\
                    [[group]]\nname = \"idle\"\nreplicates = 6\np_correct = [0.6, 0.9]\n\
                    [[group]]\nname = \"control\"\ncontrol = true\nreplicates = 6\n";

#[test]
fn paired_cells_draw_the_same_noise() {
    let dir = scratch("compare-paired");
    let paired = run(&dir, "paired", IDLE);
    let unpaired = run(&dir, "unpaired", &IDLE.replace("paired = true\n", ""));
    let (cells, notes) = summary(&paired, &[]);
    let errors = |c: &Value| (c["mean_final_error"].as_f64(), c["median"].as_f64());
    assert_eq!(errors(&cells[0]), errors(&cells[1]), "{cells:?}");
    assert_eq!(errors(&cells[0]), errors(&cells[2]), "the control's too");
    // Every paired difference is 0: nothing to test, and said so.
    assert_eq!(cells[0]["vs_control"], 0.0);
    assert!(
        notes.contains("2 of 2 cells are paired with the control"),
        "{notes}"
    );
    // Pooled, the two paired cells are one value per replicate, and say so;
    // n still counts their trials.
    let (levels, notes) = summary(&paired, &["--by", "group"]);
    let idle = levels.iter().find(|c| c["group"] == "idle").unwrap();
    assert_eq!(idle["n"], 12, "{idle}");
    assert_eq!(
        errors(idle),
        errors(&cells[0]),
        "the same trials, seed by seed"
    );
    assert!(notes.contains("levels pool paired cells: their mean, sem, interval and median are over one value per paired replicate"), "{notes}");
    let (cells, notes) = summary(&unpaired, &[]);
    assert_ne!(errors(&cells[0]), errors(&cells[1]));
    assert_eq!(cells[0]["test"], "welch");
    assert!(!notes.contains("paired"), "{notes}");
    let (_, notes) = summary(&unpaired, &["--by", "group"]);
    assert!(!notes.contains("pool paired cells"), "{notes}");
}

/// COACH with a step size that diverges about half of its trials.
const DIVERGING: &str = "name = \"diverging\"\nseed = 3\nsteps = 2000\nfail_above = 0.76\n[base]\np_feedback = 0.05\n\
                         [[group]]\nname = \"coach\"\nreplicates = 12\nfeedback_model = \"coach\"\nalpha_coach = [0.001, 0.3]\n\
                         [[group]]\nname = \"reward\"\nreplicates = 12\nsmear = [0.2, 0.5]\n\
                         [[group]]\nname = \"control\"\ncontrol = true\nreplicates = 12\np_feedback = 0.0\n";

#[test]
fn every_failures_mode_counts_the_diverged_trials() {
    let dir = run(&scratch("compare-failures"), "diverging", DIVERGING);
    let (cells, notes) = summary(&dir, &[]);
    let bad = &cells[1];
    let diverged = bad["diverged"].as_u64().unwrap();
    let failed = bad["failed"].as_u64().unwrap();
    assert!((1..12).contains(&diverged), "{bad}");
    assert_eq!(bad["n"].as_u64().unwrap() + diverged + failed, 12);
    let lost = match failed {
        0 => format!("{diverged} trials of 60 diverged, in 1 cell: excluded"),
        f => format!("{diverged} trials of 60 diverged and {f} failed"),
    };
    assert!(notes.contains(&lost), "{notes}");
    // Worst: above every finite error; a mean over it is +∞, written as
    // JSON's "inf" (null would read as missing, and a mean drop it), the
    // median and the rank test stand.
    let (worst, notes) = summary(&dir, &["--failures", "worst", "--test", "rank"]);
    assert!(notes.contains("counted as the worst error"), "{notes}");
    let w = &worst[1];
    assert_eq!(w["n"], 12);
    assert_eq!(w["mean_final_error"], "inf", "{w}");
    // (No standard error of an infinite mean: null.)
    assert!(w["sem"].is_null(), "{w}");
    let csv = String::from_utf8(
        hfsweep(&[
            "summarize",
            dir.to_str().unwrap(),
            "--failures",
            "worst",
            "--format",
            "csv",
        ])
        .stdout,
    )
    .unwrap();
    assert!(csv.lines().nth(2).unwrap().contains(",inf,"), "{csv}");
    // (+∞ too, where most diverged.)
    let median = match &w["median"] {
        Value::String(s) => s.parse::<f64>().unwrap(),
        m => m.as_f64().unwrap(),
    };
    assert!(median >= bad["median"].as_f64().unwrap(), "{w}");
    assert_eq!(w["test"], "mann-whitney");
    assert!(w["p"].is_number(), "{w}");
    // As an error: each diverged trial counts as that error.
    let (fixed, notes) = summary(&dir, &["--failures", "as-error=0.382"]);
    assert!(
        notes.contains("counted as a final error of 0.382"),
        "{notes}"
    );
    let f = &fixed[1];
    let (n, m) = (
        bad["n"].as_f64().unwrap(),
        bad["mean_final_error"].as_f64().unwrap(),
    );
    let expected = (n * m + (diverged + failed) as f64 * 0.382) / 12.0;
    assert!(
        (f["mean_final_error"].as_f64().unwrap() - expected).abs() < 1e-12,
        "{f}"
    );
    // `as-error` wants its X.
    let err = refused(&["summarize", dir.to_str().unwrap(), "--failures", "as-error"]);
    assert!(err.contains("as-error=X"), "{err}");
}

#[test]
fn by_pools_only_the_groups_that_set_the_key() {
    let dir = run(&scratch("compare-by"), "diverging", DIVERGING);
    let (levels, notes) = summary(&dir, &["--by", "alpha_coach"]);
    assert_eq!(levels.len(), 2, "{levels:?}");
    for l in &levels {
        assert_eq!(l["group"], "coach", "reward is not COACH at 0.01: {l}");
    }
    assert!(
        notes.contains("--by alpha_coach: left out reward"),
        "{notes}"
    );
    let (levels, _) = summary(&dir, &["--by", "smear"]);
    assert!(levels.iter().all(|l| l["group"] == "reward"), "{levels:?}");
    // The table shows a key only where the row's group sets it.
    let o = hfsweep(&["summarize", dir.to_str().unwrap()]);
    let table = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = table.lines().collect();
    let column = lines[0].find(" smear").unwrap() + 1..lines[0].find(" smear").unwrap() + 6;
    let under = |row: &str| row[column.clone()].trim().to_string();
    assert!(
        lines[1].starts_with("coach") && under(lines[1]).is_empty(),
        "{table}"
    );
    assert!(
        lines[3].starts_with("reward") && under(lines[3]) == "0.2",
        "{table}"
    );
    let err = refused(&["summarize", dir.to_str().unwrap(), "--by", "gamma"]);
    assert!(
        err.contains("no group outside the control sets gamma"),
        "{err}"
    );
}

#[test]
fn the_claims_judge_a_random_group_by_its_terciles() {
    let text = "name = \"explore\"\nseed = 2017\nsteps = 10000\n[[group]]\nname = \"explore\"\nmethod = \"random\"\nsamples = 81\n\
                p_feedback = { dist = \"loguniform\", low = 0.001, high = 0.3 }\np_correct = { dist = \"uniform\", low = 0.5, high = 1.0 }\n\
                smear = { dist = \"uniform\", low = 0.0, high = 0.95 }\n[[group]]\nname = \"control\"\ncontrol = true\nreplicates = 12\np_feedback = 0.0\n\
                [[group]]\nname = \"aside\"\nreplicates = 2\nsmear = [0.2, 0.5]\n";
    let dir = run(&scratch("compare-claims"), "explore", text);
    let o = hfsweep(&["claims", dir.to_str().unwrap(), "--format", "json"]);
    let claims: Vec<Value> = serde_json::from_slice(&o.stdout).unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("judged on explore and the control; left out: `aside` does not vary the paper's p_feedback, p_correct"), "{err}");
    let claim = |k: &str| claims.iter().find(|c| c["claim"] == k);
    // The best of 27 terciles is chosen on half of its trials: more than one.
    let best = claim("best").expect("a best condition");
    let ours = best["ours"].as_str().unwrap();
    let n: usize = ours
        .split("n = ")
        .nth(1)
        .unwrap()
        .split([')', ','])
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(n >= 2, "{ours}");
    assert!(
        ours.contains("p_feedback = ["),
        "a bin, not a sampled value: {ours}"
    );
    let helps = claim("helps").unwrap()["ours"]
        .as_str()
        .unwrap()
        .to_string();
    assert!(!helps.contains("NaN"), "{helps}");
    // Each factor in three levels, not 81.
    let smear = claim("smear").unwrap()["ours"]
        .as_str()
        .unwrap()
        .to_string();
    assert_eq!(smear.matches(" → ").count(), 3, "{smear}");
    // The report agrees.
    hfsweep(&["report", dir.to_str().unwrap()]);
    let page = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(
        page.contains("judged on explore and the control"),
        "the report's note"
    );
    assert!(!page.contains("Welch p = NaN"));
}

#[test]
fn the_tables_join_on_the_cell_key() {
    let text = "name = \"windows\"\nseed = 4\nsteps = 600\nfail_above = 0.76\n[base]\np_feedback = 0.05\nfeedback_model = \"tamer\"\n\
                [[group]]\nname = \"tamer\"\nreplicates = 3\ntamer_window = [[0, 0], [5, 5]]\nfeedback_delay = [0, 5]\n";
    let dir = run(&scratch("compare-join"), "windows", text);
    // The cells table holds summarize's figures, cell by cell.
    let (cells, _) = summary(&dir, &[]);
    let table = hfsweep::output::read_parquet(
        &dir.join("cells.parquet"),
        &std::fs::read(dir.join("cells.parquet")).unwrap().into(),
    )
    .unwrap();
    let column = |name: &str| -> Vec<f64> {
        let c = table[0].column_by_name(name).unwrap();
        let c: &arrow_array::Float64Array = c.as_any().downcast_ref().unwrap();
        c.values().to_vec()
    };
    let keys: &arrow_array::UInt64Array = table[0]
        .column_by_name("cell")
        .unwrap()
        .as_any()
        .downcast_ref()
        .unwrap();
    for (k, (mean, lo)) in column("mean_final_error")
        .iter()
        .zip(column("ci_low"))
        .enumerate()
    {
        let c = cells
            .iter()
            .find(|c| c["cell"].as_u64() == Some(keys.value(k)))
            .unwrap();
        assert_eq!(c["mean_final_error"].as_f64(), Some(*mean));
        assert_eq!(c["ci_low"].as_f64(), Some(lo));
        // JSON keeps a list as a list and an integer as an integer.
        assert!(
            c["tamer_window"].is_array() && c["feedback_delay"].is_u64(),
            "{c}"
        );
    }
    let about: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("dataset.json")).unwrap()).unwrap();
    let part = dir.join("trials").join("part-00000.parquet");
    assert_eq!(
        about["sweep_xxh3"].as_str(),
        hfsweep::output::file_sweep_id(&part).as_deref()
    );
    assert_eq!(
        about["schema_version"].to_string(),
        hfsweep::output::file_key(&part, "hfsweep.schema_version").unwrap()
    );
    // pandas groups on a list key as tuples.
    let o = std::process::Command::new("python3")
        .args(["examples/groupby.py", dir.to_str().unwrap()])
        .output()
        .unwrap();
    let printed = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{printed}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        printed.contains("(0, 0)") && printed.contains("(5, 5)"),
        "{printed}"
    );
}

#[test]
fn the_report_and_study_figure_read_a_study_of_several_rules() {
    // p_feedback varies, but only the control sets it (the rest have [base]'s).
    let dir = run(&scratch("compare-report"), "diverging", DIVERGING);
    let d = dir.to_str().unwrap();
    hfsweep(&["report", d, "--failures", "worst", "--test", "rank"]);
    let page = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(page.contains("Mann–Whitney"), "the report names its test");
    assert!(
        !page.contains("By p_feedback"),
        "no table of a key only the control sets"
    );
    for by in [None, Some("group"), Some("smear")] {
        let mut args = vec!["plot", d, "--compare"];
        args.extend(by.iter().flat_map(|b| ["--by", b]));
        hfsweep(&args);
        let csv = std::fs::read_to_string(dir.join("figures/compare.csv")).unwrap();
        // COACH against its α, reward against its smear; by smear, only
        // the group that sets it, a panel per level.
        let svg = std::fs::read_to_string(dir.join("figures/compare.svg")).unwrap();
        assert_eq!(
            svg.contains("diverged") && svg.contains("excluded"),
            by != Some("smear"),
            "the figure counts the failures it leaves out (none where COACH is not drawn)"
        );
        if by == Some("smear") {
            assert!(
                !csv.contains("coach") && csv.contains("\"0.5\",\"reward\""),
                "{csv}"
            );
        } else {
            assert!(
                csv.contains("\"coach\",\"\",alpha_coach,\"0.001\""),
                "{by:?}: {csv}"
            );
            assert!(
                csv.contains("\"reward\",\"\",smear,\"0.2\""),
                "{by:?}: {csv}"
            );
        }
    }

    // A key no group sets is refused, as summarize refuses it, and the
    // figure already drawn stays.
    let before = std::fs::read(dir.join("figures/compare.csv")).unwrap();
    let err = refused(&["plot", d, "--compare", "--by", "alpha_tamer"]);
    assert!(
        err.contains("no group outside the control sets alpha_tamer"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(dir.join("figures/compare.csv")).unwrap(),
        before
    );
    // The report's table by a key names the groups it leaves out.
    assert!(
        page.contains("--by alpha_coach: left out reward"),
        "the report names them"
    );
    // A merge writes the cells' figures too, and returns.
    let merged = dir.with_file_name("merged");
    hfsweep(&["merge", d, "--out", merged.to_str().unwrap()]);
    let (cells, _) = summary(&merged, &[]);
    let table = hfsweep::output::read_parquet(
        &merged.join("cells.parquet"),
        &std::fs::read(merged.join("cells.parquet")).unwrap().into(),
    )
    .unwrap();
    let n: &arrow_array::UInt64Array = table[0]
        .column_by_name("n")
        .unwrap()
        .as_any()
        .downcast_ref()
        .unwrap();
    assert_eq!(
        n.values().iter().sum::<u64>(),
        cells.iter().map(|c| c["n"].as_u64().unwrap()).sum::<u64>()
    );
}

/// COACH at a step size whose trials often collapse within 2 000 steps:
/// the policy's mean runs past the action clip and the arm stays at a
/// joint limit. `fail_above` pinned-arm high, so that only collapse fails
/// a trial that does not diverge.
const COLLAPSING: &str = "name = \"collapsing\"\nseed = 2026\nsteps = 2000\nfail_above = 0.76\n[base]\n\
                          p_feedback = 0.05\nsmear = 0.5\nfeedback_model = \"coach\"\np_correct = 0.6\nfeedback_delay = 5\ncoach_lambda = 0.69\n\
                          [[group]]\nname = \"coach\"\nreplicates = 30\nalpha_coach = [0.01, 0.34]\n";

/// Each trial of `dir`'s trials table: id, α_coach, final error, diverged,
/// collapsed, failed.
fn judged(dir: &Path) -> Vec<(u64, f64, Option<f64>, bool, bool, bool)> {
    use arrow_array::{Array, BooleanArray, Float64Array, UInt64Array};
    let mut rows = Vec::new();
    for b in hfsweep::output::read_table(dir, hfsweep::output::TRIALS).unwrap() {
        let col = |name: &str| b.column_by_name(name).unwrap().clone();
        let (id, alpha, error) = (col("trial_id"), col("alpha_coach"), col("final_error"));
        let id: &UInt64Array = id.as_any().downcast_ref().unwrap();
        let alpha: &Float64Array = alpha.as_any().downcast_ref().unwrap();
        let error: &Float64Array = error.as_any().downcast_ref().unwrap();
        let flags: Vec<BooleanArray> = ["diverged", "collapsed", "failed"]
            .map(|c| {
                col(c)
                    .as_any()
                    .downcast_ref::<BooleanArray>()
                    .unwrap()
                    .clone()
            })
            .into();
        for r in 0..b.num_rows() {
            let e = (!error.is_null(r)).then(|| error.value(r));
            let [d, c, f] = [0, 1, 2].map(|k| flags[k].value(r));
            rows.push((id.value(r), alpha.value(r), e, d, c, f));
        }
    }
    rows
}

/// Each trial's last `n` bins of its curve: (tracking error, σ).
fn last_bins(dir: &Path, n: usize) -> std::collections::HashMap<u64, Vec<(f32, f32)>> {
    use arrow_array::{Array, Float32Array, UInt64Array};
    let mut bins: std::collections::HashMap<u64, Vec<(f32, f32)>> = Default::default();
    for b in hfsweep::output::read_table(dir, hfsweep::output::CURVES).unwrap() {
        let col = |name: &str| b.column_by_name(name).unwrap().clone();
        let (id, error, sigma) = (col("trial_id"), col("tracking_error"), col("sigma"));
        let id: &UInt64Array = id.as_any().downcast_ref().unwrap();
        let error: &Float32Array = error.as_any().downcast_ref().unwrap();
        let sigma: &Float32Array = sigma.as_any().downcast_ref().unwrap();
        for r in 0..b.num_rows() {
            bins.entry(id.value(r))
                .or_default()
                .push((error.value(r), sigma.value(r)));
        }
    }
    for v in bins.values_mut() {
        v.drain(..v.len().saturating_sub(n));
    }
    bins
}

#[test]
fn a_collapsed_trial_fails_and_counts_as_a_diverged_one_does() {
    let dir = run(&scratch("compare-collapse"), "collapsing", COLLAPSING);
    let trials = judged(&dir);
    let bins = last_bins(&dir, 2);
    // (θ_hi − θ_lo)/2: an arm pinned at either limit, over a whole period.
    let pinned = (1.5446 - 0.0349) / 2.0;
    let mut collapsed = [0usize; 2];
    for &(id, alpha, error, diverged, c, failed) in &trials {
        assert!(!(diverged && (c || failed)), "a diverged trial is neither");
        // The last period (two bins of 100 steps): σ below a step, the arm
        // at a limit while the target swings, as MODEL-CHOICES.md says.
        let last = &bins[&id];
        let mean = last.iter().map(|b| f64::from(b.0)).sum::<f64>() / 2.0;
        let pinned_there = last.iter().all(|b| b.1 <= 0.1) && mean >= 0.9 * pinned;
        assert_eq!(c, !diverged && pinned_there, "trial {id}: {last:?}");
        if c {
            collapsed[usize::from(alpha > 0.1)] += 1;
            let (low, high) = (last[0].0.min(last[1].0), last[0].0.max(last[1].0));
            assert!(low < 0.45 && high > 1.0, "the bins alternate: {last:?}");
        }
        let above = error.is_some_and(|e| e > 0.76);
        assert_eq!(failed, !diverged && (c || above), "trial {id}");
    }
    assert_eq!(collapsed[0], 0, "the small step size does not collapse");
    assert!((2..30).contains(&collapsed[1]), "{collapsed:?}");
    let failed_big = trials.iter().filter(|t| t.1 > 0.1 && t.5).count();
    let diverged_big = trials.iter().filter(|t| t.1 > 0.1 && t.3).count();

    // The summary leaves failed trials out as it does diverged ones, counts
    // them in its own column and says by what rule.
    let (cells, notes) = summary(&dir, &[]);
    let big = &cells[1];
    assert_eq!(
        big["failed"].as_u64().unwrap() as usize,
        failed_big,
        "{big}"
    );
    assert_eq!(big["diverged"].as_u64().unwrap() as usize, diverged_big);
    assert_eq!(
        big["n"].as_u64().unwrap() as usize + failed_big + diverged_big,
        30
    );
    assert!(
        notes.contains(&format!("and {failed_big} failed (a final error above fail_above = 0.76 rad, or an arm collapsed at a joint limit)")),
        "{notes}"
    );
    // Counted as the worst, every trial is in n and the mean is +∞.
    let (worst, _) = summary(&dir, &["--failures", "worst"]);
    assert_eq!(worst[1]["n"], 30);
    assert_eq!(worst[1]["mean_final_error"], "inf");
    // --fail-above judges a trial that ran all its steps by another error;
    // a collapse stays a failure.
    let (strict, notes) = summary(&dir, &["--fail-above", "0.3"]);
    assert!(notes.contains("above 0.3 rad (--fail-above)"), "{notes}");
    let strict_failed = trials
        .iter()
        .filter(|t| t.1 > 0.1 && !t.3 && (t.4 || t.2.is_some_and(|e| e > 0.3)))
        .count();
    assert_eq!(
        strict[1]["failed"].as_u64().unwrap() as usize,
        strict_failed
    );
    assert!(strict_failed > failed_big);
    let err = refused(&["summarize", dir.to_str().unwrap(), "--fail-above=-1"]);
    assert!(err.contains("out of range"), "{err}");

    // Judged by its own rule, the sweep may not change it once written.
    let changed = COLLAPSING.replace("fail_above = 0.76", "fail_above = 0.5");
    let file = dir.parent().unwrap().join("collapsing-changed.toml");
    std::fs::write(&file, changed).unwrap();
    let o = common::command(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--resume",
    ])
    .output()
    .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("changes `fail_above` from 0.76 to 0.5"),
        "{err}"
    );
}

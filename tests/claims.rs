//! `hfsweep claims --by KEY` and `report --claims-by KEY`: the paper's
//! claims at each level of a key are those of that level's cells run alone.

use std::path::Path;

mod common;
use common::{hfsweep, run_text as run, scratch};

/// The paper's grid at 2 trials a cell, its 10 000 steps, with `extra`
/// lines in its feedback group, and a control group of 6.
fn sweep(name: &str, base: &str, extra: &str) -> String {
    format!(
        "name = \"{name}\"\nseed = 5\nsteps = 10000\n[base]\n{base}\n[[group]]\nname = \"feedback\"\nreplicates = 2\n\
         p_feedback = [0.03, 0.05, 0.09]\np_correct = [0.6, 0.75, 0.9]\nsmear = [0.2, 0.5, 0.9]\n{extra}\n\
         [[group]]\nname = \"control\"\ncontrol = true\nreplicates = 6\np_feedback = 0.0\n"
    )
}

fn claims(dir: &Path, by: &[&str]) -> Vec<serde_json::Value> {
    let mut args = vec!["claims", dir.to_str().unwrap(), "--format", "json"];
    args.extend(by);
    serde_json::from_slice(&hfsweep(&args).stdout).unwrap()
}

#[test]
fn the_claims_at_each_level_are_those_of_its_cells_run_alone() {
    let dir = scratch("claims-by");
    std::fs::create_dir_all(&dir).unwrap();
    // feedback_scale crossed with the grid; the control group has one
    // (feedback_scale is idle without feedback), which every level shares.
    let both = run(
        &dir,
        "both",
        &sweep("both", "", "feedback_scale = [0.5, 2.0]"),
    );
    let by = claims(&both, &["--by", "feedback_scale"]);
    assert_eq!(
        by.len(),
        2 * 7,
        "seven claims at each of two levels: {by:?}"
    );
    for level in [0.5, 2.0] {
        // A level's cells have the same keys, so the same trials, alone.
        let alone = run(
            &dir,
            &format!("alone-{level}"),
            &sweep("alone", "", &format!("feedback_scale = {level}")),
        );
        let alone = claims(&alone, &[]);
        let here: Vec<&serde_json::Value> = by
            .iter()
            .filter(|c| {
                // A level is typed as its key's values are.
                c["feedback_scale"].as_f64().unwrap() == level
            })
            .collect();
        assert_eq!(here.len(), alone.len());
        for (a, b) in here.iter().zip(&alone) {
            for field in ["claim", "holds", "statistic", "verdict", "ours"] {
                assert_eq!(
                    a[field], b[field],
                    "feedback_scale = {level}, {field}: {a} vs {b}"
                );
            }
        }
    }
    // Two keys: a row per combination of their levels; one of the paper's
    // factors held fixed leaves nothing to compare.
    let pairs = claims(&both, &["--by", "feedback_scale,smear"]);
    assert_eq!(pairs.len(), 2 * 3, "{pairs:?}");
    for c in &pairs {
        assert!(
            c["feedback_scale"].is_f64() && c["smear"].is_f64() && c["holds"].is_null(),
            "{c}"
        );
        let verdict = c["verdict"].as_str().unwrap();
        assert!(
            verdict.contains("does not vary the paper's smear"),
            "{verdict}"
        );
    }
    // The report's table of them: a column per level, a row per claim.
    let page = both.join("report.html");
    let (d, p) = (both.to_str().unwrap(), page.to_str().unwrap());
    hfsweep(&["report", d, "--out", p, "--claims-by", "feedback_scale"]);
    let page = std::fs::read_to_string(page).unwrap();
    let table = &page[page
        .find("<h3>The claims by feedback_scale</h3>")
        .expect("the claims by level")..];
    let table = &table[..table.find("</table>").unwrap()];
    assert_eq!(table.matches("<th>feedback_scale = ").count(), 2);
    let marks = table.matches("class=\"verdict-by\"").count();
    assert_eq!(marks, 14, "{table}");
    let holding = by.iter().filter(|c| c["holds"] == true).count();
    assert_eq!(table.matches("✓").count(), holding, "{table}");
}

#[test]
fn claims_by_an_unknown_key_is_refused_with_the_swept_ones() {
    let o = common::command(&["claims", "results-that-do-not-exist", "--by", "nope"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let dir = scratch("claims-bad");
    std::fs::create_dir_all(&dir).unwrap();
    let out = run(
        &dir,
        "short",
        "name = \"s\"\nseed = 1\nsteps = 300\nfail_above = 0.76\n[[group]]\nsmear = [0.2, 0.5]\n",
    );
    let o = common::command(&["claims", out.to_str().unwrap(), "--by", "smaer"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("`smaer` is not a parameter") && err.contains("smear"),
        "{err}"
    );
    // A sweep the claims do not apply to says why, and exits 0.
    let o = hfsweep(&["claims", out.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("not compared: no group varies the paper's p_feedback, p_correct and smear as a grid: `group1` does not vary the paper's p_feedback, p_correct"),
        "{text}"
    );
}

#[test]
fn a_sharded_directory_summarises_and_claims_as_one_run_does() {
    let dir = scratch("claims-shards");
    let text = sweep("shards", "", "").replace("replicates = 2", "replicates = 4");
    let whole = run(&dir, "whole", &text);
    // Three shards in small parts: each cell's trials are read out of
    // replicate order, and the same trials run in another batch.
    let (file, sharded) = (dir.join("whole.toml"), dir.join("sharded"));
    let (f, s) = (file.to_str().unwrap(), sharded.to_str().unwrap());
    for k in 1..=3 {
        let shard = format!("{k}/3");
        let args = ["--backend", "cpu", "--batch", "7", "--shard", &shard];
        hfsweep(&[&["run", f, "--out", s, "--resume"][..], &args].concat());
    }
    let summary = |d: &Path| {
        let o = hfsweep(&["summarize", d.to_str().unwrap(), "--format", "json"]);
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    assert_eq!(summary(&sharded), summary(&whole));
    let (a, b) = (claims(&sharded, &[]), claims(&whole, &[]));
    assert_eq!(a.len(), 7, "{a:?}");
    assert_eq!(a, b);
    // The report's data and its explorer's trials, in the same order.
    let data = |d: &Path| {
        let page = dir.join(format!("{}.html", d.file_name().unwrap().to_str().unwrap()));
        hfsweep(&[
            "report",
            d.to_str().unwrap(),
            "--out",
            page.to_str().unwrap(),
        ]);
        let page = std::fs::read_to_string(page).unwrap();
        let json = |id: &str| {
            let start = page.find(&format!("id=\"{id}\">")).expect(id) + id.len() + 6;
            page[start..start + page[start..].find("</script>").unwrap()].to_string()
        };
        (json("hfsweep-data"), json("hfsweep-curves"))
    };
    assert!(data(&sharded) == data(&whole), "the reports' data differ");
}

#[test]
fn claims_by_sample_judge_each_sample_of_a_crossed_group_against_its_own_control() {
    let dir = scratch("claims-sample");
    std::fs::create_dir_all(&dir).unwrap();
    // Each sample's agent learns at its own rate, so each needs its own
    // control: the cross's cells without feedback.
    let text = "name = \"crossed\"\nseed = 5\nsteps = 10000\n[[group]]\nname = \"search\"\nmethod = \"random\"\n\
                samples = 2\nreplicates = 2\nalpha_mu = { dist = \"loguniform\", low = 0.005, high = 0.03 }\n\
                [group.cross]\np_feedback = [0.0, 0.03, 0.05, 0.09]\np_correct = [0.6, 0.75, 0.9]\nsmear = [0.2, 0.5, 0.9]\n";
    let out = run(&dir, "crossed", text);
    // The trials table says each trial's sample, 72 trials each.
    let mut per_sample = std::collections::BTreeMap::new();
    for b in hfsweep::output::read_table(&out, hfsweep::output::TRIALS).unwrap() {
        let column = b.column_by_name("sample").expect("a `sample` column");
        let sample: &arrow_array::UInt32Array = column.as_any().downcast_ref().unwrap();
        for s in sample.iter() {
            *per_sample
                .entry(s.expect("every trial has a sample"))
                .or_insert(0) += 1;
        }
    }
    assert_eq!(per_sample, [(0, 72), (1, 72)].into());
    let by_sample = claims(&out, &["--by", "sample"]);
    assert_eq!(by_sample.len(), 2 * 7, "{by_sample:?}");
    // The drawn key tells the samples apart as well: the same claims, the
    // control matched by value instead of by sample.
    let by_value = claims(&out, &["--by", "alpha_mu"]);
    assert_eq!(by_value.len(), by_sample.len());
    let summary = |args: &[&str]| -> Vec<serde_json::Value> {
        let mut all = vec!["summarize", out.to_str().unwrap(), "--format", "json"];
        all.extend(args);
        serde_json::from_slice(&hfsweep(&all).stdout).unwrap()
    };
    let cells = summary(&[]);
    // summarize --by sample: a row per sample, its drawn value beside it,
    // compared with its own control.
    let rows = summary(&["--by", "sample"]);
    assert_eq!(rows.len(), 2, "{rows:?}");
    for (sample, r) in rows.iter().enumerate() {
        assert_eq!(r["sample"], sample, "{r}");
        assert_eq!(r["n"], 27 * 2, "{r}");
        assert!(r["vs_control"].is_number(), "{r}");
        let rate = r["alpha_mu"].as_f64().unwrap();
        let here: Vec<&serde_json::Value> = by_sample
            .iter()
            .filter(|c| c["sample"].as_u64() == Some(sample as u64))
            .collect();
        let there: Vec<&serde_json::Value> = by_value
            .iter()
            .filter(|c| c["alpha_mu"].as_f64().unwrap() == rate)
            .collect();
        assert_eq!((here.len(), there.len()), (7, 7), "sample {sample}");
        for (a, b) in here.iter().zip(&there) {
            for field in ["claim", "holds", "statistic", "verdict"] {
                assert_eq!(a[field], b[field], "sample {sample}, {field}");
            }
        }
        // The control claim is the mean of this sample's 9 cells without
        // feedback, 18 trials.
        let own: Vec<&serde_json::Value> = cells
            .iter()
            .filter(|c| c["p_feedback"] == 0.0 && c["alpha_mu"] == rate)
            .collect();
        assert_eq!(own.len(), 9);
        let mean = pooled_mean(&own);
        let control = here[0]["statistic"].as_f64().unwrap();
        assert!((control - mean).abs() < 1e-12, "{control} vs {mean}");
    }
    let (ok, err) = stderr(&["summarize", out.to_str().unwrap(), "--by", "sample"]);
    assert!(
        ok && err.contains("compared with its own sample's"),
        "{err}"
    );
    // A level pooled over the samples is compared with all their control.
    let control: Vec<&serde_json::Value> =
        cells.iter().filter(|c| c["p_feedback"] == 0.0).collect();
    let control = pooled_mean(&control);
    for r in summary(&["--by", "p_correct"]) {
        let vs = r["vs_control"].as_f64().unwrap();
        let expected = r["mean_final_error"].as_f64().unwrap() - control;
        assert!((vs - expected).abs() < 1e-12, "{vs} vs {expected}: {r}");
    }
    // The study figure has no row per sample, and says where one is.
    let (ok, err) = stderr(&["plot", out.to_str().unwrap(), "--by", "sample"]);
    assert!(!ok && err.contains("summarize --by sample"), "{err}");
}

/// Whether `args` succeed, and what they print on standard error.
fn stderr(args: &[&str]) -> (bool, String) {
    let o = common::command(args).output().unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn a_samples_control_is_matched_on_the_crossed_keys_that_shape_learning() {
    let dir = scratch("claims-sample-learning");
    std::fs::create_dir_all(&dir).unwrap();
    // The tiles shape learning without feedback; the trainer's window does
    // not: each cell's control is its sample's at its own tiles, pooled
    // over the windows.
    let group = |name: &str| {
        format!(
            "[[group]]\nname = \"{name}\"\nmethod = \"random\"\nsamples = 2\nreplicates = 2\nfeedback_model = \"tamer\"\n\
             alpha_mu = {{ dist = \"uniform\", low = 0.003, high = 0.03 }}\n[group.cross]\n\
             tile_resolutions = [[5, 8], [12, 20]]\ntamer_window = [[3, 5], [7, 20]]\np_feedback = [0.0, 0.05]\n"
        )
    };
    let text = format!(
        "name = \"learning\"\nseed = 3\nsteps = 300\nfail_above = 0.76\n{}{}",
        group("a"),
        group("b")
    );
    let out = run(&dir, "learning", &text);
    let cells: Vec<serde_json::Value> = serde_json::from_slice(
        &hfsweep(&["summarize", out.to_str().unwrap(), "--format", "json"]).stdout,
    )
    .unwrap();
    let mut compared = 0;
    for c in cells.iter().filter(|c| c["p_feedback"] != 0.0) {
        let own: Vec<&serde_json::Value> = cells
            .iter()
            .filter(|o| {
                o["p_feedback"] == 0.0
                    && ["group", "alpha_mu", "tile_resolutions"]
                        .iter()
                        .all(|k| o[*k] == c[*k])
            })
            .collect();
        assert_eq!(own.len(), 2, "both windows: {c}");
        let mean = pooled_mean(&own);
        let vs = c["vs_control"].as_f64().unwrap();
        let expected = c["mean_final_error"].as_f64().unwrap() - mean;
        assert!((vs - expected).abs() < 1e-12, "{vs} vs {expected}: {c}");
        compared += 1;
    }
    assert_eq!(
        compared,
        2 * 2 * 2 * 2,
        "every feedback cell of both groups"
    );
    // Two groups' samples 0 are different draws: not one level.
    let (ok, err) = stderr(&["summarize", out.to_str().unwrap(), "--by", "sample"]);
    assert!(!ok && err.contains("give --by group,sample"), "{err}");
    let rows: Vec<serde_json::Value> = serde_json::from_slice(
        &hfsweep(&[
            "summarize",
            out.to_str().unwrap(),
            "--by",
            "group,sample",
            "--format",
            "json",
        ])
        .stdout,
    )
    .unwrap();
    assert_eq!(rows.len(), 4, "{rows:?}");
}

/// The mean final error of the trials of `cells` (summarize's JSON rows).
fn pooled_mean(cells: &[&serde_json::Value]) -> f64 {
    let n = |c: &serde_json::Value| c["n"].as_f64().unwrap();
    let sum: f64 = cells
        .iter()
        .map(|c| c["mean_final_error"].as_f64().unwrap() * n(c))
        .sum();
    sum / cells.iter().map(|c| n(c)).sum::<f64>()
}

/// A random group of 60 samples of two replicates, judged in terciles:
/// some tercile cells hold fewer than four trials, which can neither choose
/// the best condition on one half nor estimate it on the other.
const SMALL_RANDOM: &str = "name = \"r\"\nseed = 11\nsteps = 10000\n\
    [[group]]\nname = \"search\"\nmethod = \"random\"\nsamples = 60\nreplicates = 2\n\
    p_feedback = { dist = \"loguniform\", low = 0.01, high = 0.5 }\n\
    p_correct = { dist = \"uniform\", low = 0.5, high = 1.0 }\n\
    smear = { dist = \"uniform\", low = 0.0, high = 0.95 }\n\
    [[group]]\nname = \"control\"\nreplicates = 30\np_feedback = 0.0\n";

#[test]
fn claims_on_a_small_random_group_state_no_nan_and_no_best_of_one() {
    let out = run(&scratch("claims-small-random"), "r", SMALL_RANDOM);
    let o = hfsweep(&["claims", out.to_str().unwrap(), "--format", "json"]);
    let claims: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let claims = claims.as_array().unwrap();
    let ours = |key: &str| {
        let c = claims
            .iter()
            .find(|c| c["claim"] == key)
            .unwrap_or_else(|| panic!("no {key}"));
        c["ours"].as_str().unwrap().to_string()
    };
    for c in claims {
        let text = c["ours"].as_str().unwrap();
        assert!(!text.contains("NaN") && !text.contains("(n = 1)"), "{c}");
    }
    let best = ours("best");
    assert!(best.contains("of fewer than 4 trials left out"), "{best}");
    let n: usize = best
        .split("n = ")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(n >= 2, "{best}");
    assert!(ours("helps").contains("Welch p = "), "{}", ours("helps"));
}

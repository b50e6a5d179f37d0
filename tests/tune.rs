//! Tuned groups (docs/TUNING.md): successive halving finds what a full run
//! finds at a fraction of its steps; its decisions are the same on every
//! backend, batch size and shard, and after kills at random moments; its
//! final trials are fresh; a directory keeps its search.

mod common;

use arrow_array::types::Int32Type;
use arrow_array::{Array, DictionaryArray, RecordBatch, StringArray, UInt32Array, UInt64Array};
use hfsweep::output::{read_table, TRIALS};
use hfsweep::sweep::{Role, Sweep};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::time::Duration;

use common::{command as hfsweep, hfsweep as succeeds, scratch};

const SMOKE: &str = "sweeps/tune-smoke.toml";
const KILLED: &str = "tests/tune.toml";

/// Each decision of a directory's ladders: (group, condition, steps) →
/// (configurations best first, how many went on, their objectives).
type Decisions = BTreeMap<(String, String, u32), (Vec<u32>, usize, Vec<Option<f64>>)>;

fn decisions(out: &Path) -> Decisions {
    let mut all = Decisions::new();
    for m in common::manifests(out) {
        for r in m["ladder"].as_array().into_iter().flatten() {
            let ranked = r["ranked"].as_array().unwrap();
            let key = (
                r["group"].as_str().unwrap().to_string(),
                r["condition"].as_str().unwrap().to_string(),
                r["steps"].as_u64().unwrap() as u32,
            );
            let value = (
                ranked
                    .iter()
                    .map(|x| x[0].as_u64().unwrap() as u32)
                    .collect(),
                r["kept"].as_u64().unwrap() as usize,
                ranked.iter().map(|x| x[1].as_f64()).collect(),
            );
            assert!(all.insert(key, value).is_none(), "a decision made twice");
        }
    }
    all
}

/// The written trials by id: (role, configuration, steps run, final error).
fn trials(out: &Path) -> BTreeMap<u64, (String, Option<u32>, u32, Option<f64>)> {
    let mut all = BTreeMap::new();
    for b in read_table(out, TRIALS).unwrap() {
        let ids: &UInt64Array = col(&b, "trial_id");
        let role: &DictionaryArray<Int32Type> = col(&b, "role");
        let names: &StringArray = role.values().as_any().downcast_ref().unwrap();
        let configuration: &UInt32Array = col(&b, "configuration");
        let steps: &UInt32Array = col(&b, "steps");
        let error: &arrow_array::Float64Array = col(&b, "final_error");
        for r in 0..b.num_rows() {
            let value = (
                role.key(r)
                    .map(|k| names.value(k).to_string())
                    .unwrap_or_default(),
                configuration.is_valid(r).then(|| configuration.value(r)),
                steps.value(r),
                error.is_valid(r).then(|| error.value(r)),
            );
            assert!(
                all.insert(ids.value(r), value).is_none(),
                "a trial written twice"
            );
        }
    }
    all
}

fn col<'a, T: 'static>(b: &'a RecordBatch, name: &str) -> &'a T {
    b.column_by_name(name)
        .unwrap_or_else(|| panic!("no column {name}"))
        .as_any()
        .downcast_ref::<T>()
        .unwrap()
}

/// The smoke sweep run as two shards, into `tune-NAME-1` and `tune-NAME-2`.
fn two_shards(name: &str) -> Vec<std::path::PathBuf> {
    let shards: Vec<_> = (1..=2)
        .map(|k| scratch(&format!("tune-{name}-{k}")))
        .collect();
    for (k, out) in shards.iter().enumerate() {
        run(
            SMOKE,
            out,
            &["--backend", "cpu", "--shard", &format!("{}/2", k + 1)],
        );
    }
    shards
}

fn run(sweep: &str, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["run", sweep, "--out", out.to_str().unwrap()];
    args.extend(extra);
    let o = hfsweep(&args).output().unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// `summarize DIR --importance --format json`: its rows, and what it said
/// on standard error.
fn importance(out: &Path) -> (Vec<serde_json::Value>, String) {
    let args = [
        "summarize",
        out.to_str().unwrap(),
        "--importance",
        "--format",
        "json",
    ];
    let o = hfsweep(&args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{err}");
    (serde_json::from_slice(&o.stdout).unwrap(), err)
}

/// A directory of the test's own (`scratch(name)`) holding `text` as
/// `file`: the directory and the sweep file's path.
fn sweep_file(name: &str, file: &str, text: &str) -> (std::path::PathBuf, String) {
    let dir = scratch(name);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(file);
    std::fs::write(&path, text).unwrap();
    (dir, path.to_str().unwrap().to_string())
}

/// 27 configurations of the actor's and critic's step sizes, without a
/// trainer: tuned by successive halving, and each run in full on fresh seeds.
const LANDSCAPE: &str = r#"
name = "landscape"
seed = 3
steps = 3000
fail_above = 0.76
bin_steps = 100
[base]
p_feedback = 0.0
[[group]]
name = "tuned"
[group.tune]
replicates = 2
rungs = [200, 1000]
keep = 0.334
final_replicates = 8
alpha_mu = { start = 0.0003, stop = 1.0, num = 9, log = true }
alpha_v = [0.03, 0.1, 0.3]
[[group]]
name = "full"
replicates = 8
alpha_mu = { start = 0.0003, stop = 1.0, num = 9, log = true }
alpha_v = [0.03, 0.1, 0.3]
"#;

#[test]
fn a_landscape_is_searched_to_its_best_at_a_fraction_of_the_steps() {
    let dir = scratch("tune-landscape");
    let out = common::run_text(&dir, "landscape", LANDSCAPE);
    let o = hfsweep(&["summarize", out.to_str().unwrap(), "--format", "json"])
        .output()
        .unwrap();
    let rows: Vec<serde_json::Value> = serde_json::from_slice(&o.stdout).unwrap();
    let point = |r: &serde_json::Value| (r["alpha_mu"].to_string(), r["alpha_v"].to_string());
    let mean = |r: &serde_json::Value| r["mean_final_error"].as_f64().unwrap();
    let mut full: Vec<&serde_json::Value> = rows.iter().filter(|r| r["group"] == "full").collect();
    full.sort_by(|a, b| mean(a).total_cmp(&mean(b)));
    let winner = rows.iter().find(|r| r["group"] == "tuned").unwrap();
    assert_eq!((full.len(), winner["n"].as_u64()), (27, Some(8)));
    // The winner is among the three best of the full run, and its own
    // fresh trials are within 5 % of the best configuration's.
    let place = full.iter().position(|r| point(r) == point(winner)).unwrap();
    assert!(place < 3, "the winner is only the {}th best", place + 1);
    assert!(
        mean(winner) <= 1.05 * mean(full[0]),
        "winner {} against the best {}",
        mean(winner),
        mean(full[0])
    );
    // And its ladder spent at most a third of the steps that running every
    // configuration's tuning trials to the end would have.
    let spent: u64 = trials(&out)
        .values()
        .filter(|t| t.0 == "tune")
        .map(|t| u64::from(t.2))
        .sum();
    assert!(
        spent * 3 <= 27 * 2 * 3000,
        "the ladder spent {spent} trial-steps"
    );
    // Every configuration stopped at a rung has the final error of the
    // steps it ran: the objective it was ranked by.
    for ((_, _, steps), (order, kept, objectives)) in decisions(&out) {
        let written = trials(&out);
        for (k, objective) in order.iter().zip(&objectives).skip(kept) {
            let stopped: Vec<_> = written
                .values()
                .filter(|t| t.1 == Some(*k) && t.0 == "tune")
                .collect();
            assert!(stopped.iter().all(|t| t.2 == steps), "configuration {k}");
            let errors: f64 =
                stopped.iter().map(|t| t.3.unwrap()).sum::<f64>() / stopped.len() as f64;
            assert!(
                (errors - objective.unwrap()).abs() < 1e-12,
                "configuration {k}"
            );
        }
    }
}

#[test]
fn a_configuration_is_ranked_by_its_replicates_aggregated_as_asked() {
    // The worst replicate's error, and the mean of the worst half of four.
    let worst = |xs: &[f64]| xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let worst_half = |xs: &[f64]| {
        let mut xs = xs.to_vec();
        xs.sort_by(|a, b| b.total_cmp(a));
        (xs[0] + xs[1]) / 2.0
    };
    type Of = fn(&[f64]) -> f64;
    let cases: [(&str, usize, &str, Of); 2] = [
        ("worst", 2, "aggregate = \"worst\"", worst),
        ("cvar", 4, "aggregate = \"cvar\"\ncvar = 0.5", worst_half),
    ];
    for (name, replicates, table, of) in cases {
        let text = LANDSCAPE
            .replace("replicates = 2\n", &format!("replicates = {replicates}\n"))
            .replace("keep = 0.334", &format!("keep = 0.334\n{table}"));
        let out = common::run_text(&scratch(&format!("tune-aggregate-{name}")), name, &text);
        let written = trials(&out);
        for ((_, _, steps), (order, kept, objectives)) in decisions(&out) {
            for (k, objective) in order.iter().zip(&objectives).skip(kept) {
                let errors: Vec<f64> = written
                    .values()
                    .filter(|t| t.1 == Some(*k) && t.0 == "tune" && t.2 == steps)
                    .map(|t| t.3.unwrap())
                    .collect();
                assert_eq!(errors.len(), replicates, "{name} {k}");
                let want = of(&errors);
                assert!(
                    (want - objective.unwrap()).abs() < 1e-12,
                    "{name}: configuration {k}: {want} against {objective:?}"
                );
            }
        }
    }
}

#[test]
fn decisions_are_the_same_on_every_backend_batch_size_and_shard() {
    let reference = scratch("tune-cpu");
    run(SMOKE, &reference, &["--backend", "cpu"]);
    let expected = decisions(&reference);
    assert_eq!(expected.len(), 4 * 3, "four conditions, three rungs each");
    let ids: BTreeSet<u64> = trials(&reference).keys().copied().collect();
    let exactly = |out: &Path, what: &str| {
        assert_eq!(decisions(out), expected, "{what}");
        assert_eq!(
            trials(out).keys().copied().collect::<BTreeSet<_>>(),
            ids,
            "{what}"
        );
    };
    let batch = scratch("tune-batch");
    run(SMOKE, &batch, &["--backend", "cpu", "--batch", "3"]);
    exactly(&batch, "--batch 3");
    // Each shard decides whole conditions (`decisions` refuses a decision
    // made twice), and their merge holds every decision.
    let shards = two_shards("shard");
    for (k, out) in shards.iter().enumerate() {
        assert!(
            !decisions(out).is_empty(),
            "shard {} decided nothing",
            k + 1
        );
    }
    let merged = scratch("tune-shards-merged");
    hfsweep::merge::merge(&shards, &merged, false, None).unwrap();
    exactly(&merged, "two shards, merged");
    let mut backends = vec!["cpu-ref"];
    if common::gpu(None).is_some() {
        backends.push("gpu");
    }
    for backend in backends {
        let out = scratch(&format!("tune-{backend}"));
        run(SMOKE, &out, &["--backend", backend]);
        // The same decisions; the objectives agree to the backends' tolerance.
        let theirs = decisions(&out);
        for (key, (order, kept, objectives)) in &expected {
            let (o, k, x) = &theirs[key];
            assert_eq!((o, k), (order, kept), "{backend}: {key:?}");
            for (a, b) in objectives.iter().zip(x) {
                assert!((a.unwrap() - b.unwrap()).abs() < 1e-4, "{backend}: {key:?}");
            }
        }
        assert_eq!(
            trials(&out).keys().copied().collect::<BTreeSet<_>>(),
            ids,
            "{backend}"
        );
    }
}

#[test]
fn a_search_killed_at_random_moments_resumes_to_the_same_decisions() {
    let reference = scratch("tune-killed-reference");
    run(KILLED, &reference, &["--backend", "cpu", "--batch", "2"]);
    let (expected, written) = (decisions(&reference), trials(&reference));
    let out = scratch("tune-killed");
    // Now and then a part is lost between a kill and the resume: its
    // condition is searched again, to the same decisions.
    let kills = common::killed_and_resumed(KILLED, &out, 7, Duration::from_millis(700), 4);
    assert_eq!(decisions(&out), expected, "after {kills} kills");
    assert_eq!(trials(&out), written, "after {kills} kills");
}

#[test]
fn final_trials_are_fresh_and_paired_with_the_control() {
    let sweep = Sweep::load(Path::new(SMOKE)).unwrap();
    let role = |t: &hfsweep::sweep::Trial| sweep.cells[t.cell as usize].tuned.map(|c| c.role);
    let of = |r: Role| -> Vec<&hfsweep::sweep::Trial> {
        sweep.trials.iter().filter(|t| role(t) == Some(r)).collect()
    };
    let (tuning, finals) = (of(Role::Tune), of(Role::Final));
    assert_eq!((tuning.len(), finals.len()), (4 * 8 * 2, 4 * 8 * 4));
    let ids =
        |ts: &[&hfsweep::sweep::Trial]| ts.iter().map(|t| t.trial_id).collect::<BTreeSet<_>>();
    let seeds = |ts: &[&hfsweep::sweep::Trial]| ts.iter().map(|t| t.seed).collect::<BTreeSet<_>>();
    assert!(ids(&tuning).is_disjoint(&ids(&finals)));
    assert!(seeds(&tuning).is_disjoint(&seeds(&finals)));
    // Tuning replicate r draws the same noise in every configuration, and a
    // paired group's finals the control's replicates'.
    assert_eq!(seeds(&tuning).len(), 2);
    let control: Vec<&hfsweep::sweep::Trial> =
        sweep.trials.iter().filter(|t| role(t).is_none()).collect();
    assert_eq!(seeds(&finals), seeds(&control));
    // Each condition is dealt to one shard whole, by its key.
    let conditions: BTreeSet<(u64, u64)> = tuning
        .iter()
        .chain(&finals)
        .map(|t| {
            (
                sweep.cells[t.cell as usize].tuned.unwrap().condition,
                t.deal,
            )
        })
        .collect();
    assert_eq!(conditions.len(), 4);
    assert!(
        conditions.iter().all(|(c, deal)| c == deal),
        "{conditions:?}"
    );
}

#[test]
fn a_directory_keeps_its_search_and_grows_only_its_finals() {
    let out = scratch("tune-grow");
    run(SMOKE, &out, &["--backend", "cpu"]);
    let text = std::fs::read_to_string(SMOKE).unwrap();
    let file = out.with_extension("toml");
    let resume = |text: &str| {
        std::fs::write(&file, text).unwrap();
        let args = [
            "run",
            file.to_str().unwrap(),
            "--backend",
            "cpu",
            "--resume",
            "--out",
            out.to_str().unwrap(),
        ];
        hfsweep(&args).output().unwrap()
    };
    let o = resume(&text.replace("keep = 0.34", "keep = 0.5"));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("changes the search of tuned group `coach`")
            && stderr.contains("keep = 0.5"),
        "{stderr}"
    );
    let before = (decisions(&out), trials(&out));
    let o = resume(&text.replace("final_replicates = 4", "final_replicates = 6"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let after = trials(&out);
    assert_eq!(decisions(&out), before.0, "the search stands");
    assert!(
        before.1.iter().all(|(id, t)| after.get(id) == Some(t)),
        "every trial kept"
    );
    let finals = after.values().filter(|t| t.0 == "final").count();
    assert_eq!((finals, after.len() - before.1.len()), (4 * 6, 4 * 2));
}

#[test]
fn a_population_the_device_cannot_hold_is_refused_with_what_fits() {
    if common::gpu(None).is_none() {
        return;
    }
    let out = scratch("tune-too-large");
    let o = hfsweep(&[
        "run",
        SMOKE,
        "--backend",
        "gpu",
        "--gpu-memory",
        "4MiB",
        "--out",
        out.to_str().unwrap(),
    ])
    .output()
    .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("64 tuning trials") && stderr.contains(" fit; lower"),
        "{stderr}"
    );
    assert!(!out.exists(), "nothing is written");
}

#[test]
fn groups_are_aggregated_over_conditions_as_rliable_defines_it() {
    let out = scratch("tune-aggregates");
    run(SMOKE, &out, &["--backend", "cpu"]);
    let o = hfsweep(&[
        "summarize",
        out.to_str().unwrap(),
        "--compare",
        "coach,control",
        "--format",
        "json",
    ])
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let got: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // From the trials table: each condition's final trials of the winner,
    // and the control's.
    let mut coach: BTreeMap<(i64, u64), Vec<f64>> = BTreeMap::new();
    let mut control = Vec::new();
    for b in read_table(&out, TRIALS).unwrap() {
        let delay: &arrow_array::Int64Array = col(&b, "feedback_delay");
        let p: &arrow_array::Float64Array = col(&b, "p_correct");
        let error: &arrow_array::Float64Array = col(&b, "final_error");
        let role: &DictionaryArray<Int32Type> = col(&b, "role");
        let names: &StringArray = role.values().as_any().downcast_ref().unwrap();
        let p_feedback: &arrow_array::Float64Array = col(&b, "p_feedback");
        for r in 0..b.num_rows() {
            match role.key(r).map(|k| names.value(k)) {
                Some("final") => coach
                    .entry((delay.value(r), p.value(r).to_bits()))
                    .or_default()
                    .push(error.value(r)),
                None if p_feedback.value(r) == 0.0 => control.push(error.value(r)),
                _ => {}
            }
        }
    }
    let iqm = |xs: &mut Vec<f64>| {
        xs.sort_by(f64::total_cmp);
        let cut = xs.len() / 4;
        xs[cut..xs.len() - cut].iter().sum::<f64>() / (xs.len() - 2 * cut) as f64
    };
    let mut pooled: Vec<f64> = coach.values().flatten().copied().collect();
    let below = |x: &[f64], y: &[f64]| {
        let pairs = x.iter().flat_map(|a| y.iter().map(move |b| (a, b)));
        pairs
            .map(|(a, b)| {
                if a < b {
                    1.0
                } else if a == b {
                    0.5
                } else {
                    0.0
                }
            })
            .sum::<f64>()
            / (x.len() * y.len()) as f64
    };
    let p = coach.values().map(|x| below(x, &control)).sum::<f64>() / coach.len() as f64;
    // The rows over all the conditions: each group's IQM, the pair's P.
    let overall = |row: &str, group: &str, column: &str| -> f64 {
        let rows = got.as_array().unwrap().iter();
        let mut found =
            rows.filter(|r| r["scope"] == "all" && r["row"] == row && r["group"] == group);
        found.next().unwrap()[column].as_f64().unwrap()
    };
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(
        close(iqm(&mut pooled), overall("group", "coach", "value")),
        "{got}"
    );
    assert!(
        close(
            iqm(&mut control.clone()),
            overall("group", "control", "value")
        ),
        "{got}"
    );
    assert!(close(p, overall("pair", "coach", "p_improvement")), "{got}");
    let rows = got.as_array().unwrap();
    let conditions = rows
        .iter()
        .filter(|r| r["scope"] == "condition" && r["row"] == "pair");
    assert_eq!(conditions.count(), 4, "{got}");
    let (lo, hi) = (
        overall("pair", "coach", "pi_low"),
        overall("pair", "coach", "pi_high"),
    );
    assert!(lo <= p && p <= hi && lo < hi, "{got}");
    // Its importance is over its conditions: the tuned keys, chosen in
    // each, are not weighed, and the shares split the variance whole.
    let (shares, err) = importance(&out);
    assert!(
        err.contains("tuned groups `coach` (alpha_coach, coach_lambda)"),
        "{err}"
    );
    // Across the conditions (the shares within each condition's search
    // carry it).
    let coach: Vec<&serde_json::Value> = shares
        .iter()
        .filter(|r| r["group"] == "coach" && r["condition"].is_null())
        .collect();
    let effects: Vec<&str> = coach
        .iter()
        .map(|r| r["effect"].as_str().unwrap())
        .collect();
    assert_eq!(
        effects,
        [
            "p_correct",
            "feedback_delay",
            "p_correct × feedback_delay",
            "replicates"
        ],
        "{effects:?}"
    );
    let total: f64 = coach.iter().map(|r| r["share"].as_f64().unwrap()).sum();
    assert!((total - 1.0).abs() < 1e-9, "{total}");
}

#[test]
fn each_search_is_drawn_and_the_report_compares_the_tuned_groups() {
    let out = scratch("tune-drawn");
    run(SMOKE, &out, &["--backend", "cpu"]);
    let dir = out.to_str().unwrap();
    assert!(hfsweep(&["plot", dir]).output().unwrap().status.success());
    // One row per rung of each of the four conditions, each with its
    // winner's fresh trials.
    let csv = std::fs::read_to_string(out.join("figures/tuning.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 4 * 3, "{csv}");
    assert!(
        rows.iter()
            .all(|r| r.ends_with(|c: char| c.is_ascii_digit()) && r.contains(",4,")),
        "{csv}"
    );
    assert!(hfsweep(&["report", dir]).output().unwrap().status.success());
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        page.contains("<h2>Tuned groups</h2>")
            && page.contains(
                "<th>p_correct</th><th>feedback_delay</th><th>coach</th><th>control</th>"
            )
            && page.contains("<tr><td>coach</td><td>control</td><td>0.")
            && page.contains("compare.csv"),
        "no tuned section"
    );
    assert!(
        page.contains("The groups in each condition"),
        "no figure of them"
    );
    assert!(page.contains("tuning-ladder.csv") && page.contains("tuning.csv"));
}

#[test]
fn a_sharded_tuned_sweep_grows_as_an_unsharded_one() {
    // Grown by a value of the fastest key, which came before the old
    // conditions' places: they stay in their shards, the new go to theirs.
    let dir = scratch("tune-grow-sharded");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(SMOKE).unwrap();
    let grown = dir.join("grown.toml");
    std::fs::write(
        &grown,
        text.replace("p_correct = [0.6, 0.9]", "p_correct = [0.6, 0.75, 0.9]"),
    )
    .unwrap();
    let (smoke, grown) = (SMOKE.to_string(), grown.to_str().unwrap().to_string());
    let out = dir.join("sharded");
    for sweep in [&smoke, &grown] {
        for k in 1..=2 {
            let shard = format!("{k}/2");
            run(
                sweep,
                &out,
                &["--backend", "cpu", "--resume", "--shard", &shard],
            );
        }
    }
    let unsharded = dir.join("unsharded");
    run(&smoke, &unsharded, &["--backend", "cpu"]);
    run(&grown, &unsharded, &["--backend", "cpu", "--resume"]);
    assert_eq!(decisions(&out), decisions(&unsharded));
    assert_eq!(
        decisions(&out).len(),
        6 * 3,
        "six conditions, two rungs and the end each"
    );
    assert_eq!(trials(&out), trials(&unsharded));
}

#[test]
fn a_condition_whose_every_configuration_diverges_is_said_to() {
    let dir = scratch("tune-diverged");
    let text = r#"
name = "diverged"
seed = 1
steps = 400
fail_above = 0.76
bin_steps = 50
[[group]]
name = "g"
p_correct = [0.6, 0.9]
[group.tune]
rungs = [100]
final_replicates = 2
alpha_v = [1e20, 1e38]
"#;
    let out = common::run_text(&dir, "diverged", text);
    let o = hfsweep(&["summarize", out.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr
            .contains("every configuration diverged in `g` at p_correct=0.6, `g` at p_correct=0.9"),
        "{stderr}"
    );
    let o = hfsweep(&["summarize", out.to_str().unwrap(), "--tuning"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains("diverged; winner"));
}

#[test]
fn a_merge_of_a_repaired_shard_names_its_winners() {
    // A shard's manifest lost and rebuilt by `repair`, which keeps no
    // ladder: its conditions were decided all the same, by the winners
    // whose finals it holds.
    let shards = two_shards("repaired");
    std::fs::remove_file(shards[1].join("manifest-s02of02.json")).unwrap();
    let o = hfsweep(&["repair", shards[1].to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let merged = scratch("tune-repaired-merged");
    hfsweep::merge::merge(&shards, &merged, false, None).unwrap();
    let o = hfsweep(&[
        "summarize",
        merged.to_str().unwrap(),
        "--tuning",
        "--format",
        "csv",
    ])
    .output()
    .unwrap();
    let csv = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!csv.contains("not yet decided"), "{csv}");
    let winners = csv.lines().filter(|l| l.contains("winner")).count();
    let lost = csv
        .lines()
        .filter(|l| l.contains("winner (its ladder was lost"))
        .count();
    assert_eq!(winners, 4, "a winner per condition: {csv}");
    assert!((1..4).contains(&lost), "{csv}");
}

#[test]
fn check_counts_the_decisions_the_backends_make_differently() {
    let args = ["--backend", "cpu", "--trials", "4", "--steps", "50"];
    let o = succeeds(&[&["check", SMOKE][..], &args].concat());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("decisions (the tuned searches run on both, 12 rungs compared)")
            && text.contains("decided alike: 12; differently: 0 (0 winners at the last rung)"),
        "{text}"
    );
}

#[test]
fn a_winner_at_the_end_of_its_grid_is_named_by_the_run_the_ladder_and_the_report() {
    // Step sizes all far too small: the largest wins, at the grid's end.
    let (dir, sweep) = sweep_file(
        "tune-edge",
        "edge.toml",
        "name = 'edge'\nseed = 4\nsteps = 1000\nfail_above = 0.76\nbin_steps = 100\n[base]\np_feedback = 0.0\n\
         [[group]]\nname = 'tuned'\n[group.tune]\nreplicates = 2\nrungs = [400]\nfinal_replicates = 2\n\
         alpha_mu = [0.00001, 0.00003, 0.0001]\n",
    );
    let out = dir.join("out");
    let o = run(&sweep, &out, &["--backend", "cpu"]);
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(
        said.contains("warning: 1 winner lies at the edge of the tuned range"),
        "{said}"
    );
    let d = out.to_str().unwrap();
    let o = hfsweep(&["summarize", d, "--tuning"]).output().unwrap();
    let ladder = String::from_utf8_lossy(&o.stdout);
    assert!(
        ladder.contains("winner; at the edge of its range: alpha_mu = 0.0001, an end of its grid"),
        "{ladder}"
    );
    assert!(hfsweep(&["report", d]).output().unwrap().status.success());
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        page.contains("1 winner lies at the edge of the tuned range, where a wider range may hold a better one: `tuned`: alpha_mu = 0.0001")
            && !page.contains("--compare:"),
        "no note in the report"
    );
}

#[test]
fn a_repeated_search_runs_on_seeds_of_its_own_the_same_in_every_batch_and_shard() {
    let text = std::fs::read_to_string(SMOKE).unwrap();
    let repeated = text.replace(
        "final_replicates = 4",
        "final_replicates = 4\nsearch_repeats = 2",
    );
    let (dir, sweep) = sweep_file("tune-repeats", "repeated.toml", &repeated);
    let sweep = sweep.as_str();
    let reference = dir.join("reference");
    run(sweep, &reference, &["--backend", "cpu"]);
    let expected = decisions(&reference);
    assert_eq!(
        expected.len(),
        2 * 4 * 3,
        "two searches of four conditions, three rungs each"
    );
    let batch = dir.join("batch");
    run(sweep, &batch, &["--backend", "cpu", "--batch", "3"]);
    assert_eq!(decisions(&batch), expected, "--batch 3");
    assert_eq!(trials(&batch), trials(&reference), "--batch 3");
    let shards: Vec<_> = (1..=2).map(|k| dir.join(format!("shard-{k}"))).collect();
    for (k, out) in shards.iter().enumerate() {
        run(
            sweep,
            out,
            &["--backend", "cpu", "--shard", &format!("{}/2", k + 1)],
        );
    }
    let merged = dir.join("merged");
    hfsweep::merge::merge(&shards, &merged, false, None).unwrap();
    assert_eq!(decisions(&merged), expected, "two shards, merged");
    assert_eq!(trials(&merged), trials(&reference), "two shards, merged");

    // Each repeat tunes on seeds of its own and measures its winner afresh;
    // the first repeat is the search without repeats, trial for trial.
    let mut seeds: BTreeMap<(String, u32), BTreeSet<u64>> = BTreeMap::new();
    for b in read_table(&reference, TRIALS).unwrap() {
        let role: &DictionaryArray<Int32Type> = col(&b, "role");
        let names: &StringArray = role.values().as_any().downcast_ref().unwrap();
        let repeat: &UInt32Array = col(&b, "search_repeat");
        let seed: &UInt64Array = col(&b, "seed");
        for r in 0..b.num_rows() {
            if let Some(k) = role.key(r) {
                let key = (names.value(k).to_string(), repeat.value(r));
                seeds.entry(key).or_default().insert(seed.value(r));
            }
        }
    }
    assert_eq!(seeds.len(), 4, "tune and final, in each of two repeats");
    for role in ["tune", "final"] {
        let (first, second) = (&seeds[&(role.into(), 0)], &seeds[&(role.into(), 1)]);
        assert!(first.is_disjoint(second), "{role}: the repeats share seeds");
    }
    let plain = scratch("tune-repeats-plain");
    run(SMOKE, &plain, &["--backend", "cpu"]);
    let once = trials(&plain);
    let repeated = trials(&reference);
    assert!(once.iter().all(|(id, t)| repeated.get(id) == Some(t)));
    // The tables say which search each winner is of, and how often each
    // configuration won.
    let o = hfsweep(&["summarize", reference.to_str().unwrap(), "--tuning"])
        .output()
        .unwrap();
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(
        out.lines().next().unwrap().contains("search_repeat"),
        "{out}"
    );
    assert_eq!(
        err.matches("2 searches chose configurations").count(),
        4,
        "{err}"
    );
    assert!(err.contains("(sd across searches) beside ±"), "{err}");
    let o = hfsweep(&["summarize", reference.to_str().unwrap(), "--format", "json"])
        .output()
        .unwrap();
    let rows: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let repeats: BTreeSet<u64> = rows
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|r| r["search_repeat"].as_u64())
        .collect();
    assert_eq!(repeats, [0, 1].into());
}

#[test]
fn importance_weighs_the_tuned_keys_inside_each_conditions_search() {
    // The action's clip decides how far the arm can move; the EMG's lead of
    // one step or three hardly matters.
    let (dir, sweep) = sweep_file(
        "tune-importance",
        "planted.toml",
        "name = 'planted'\nseed = 3\nsteps = 2000\nfail_above = 10\n[base]\np_feedback = 0.3\n\
         [[group]]\nname = 'reward'\np_correct = [0.6, 0.9]\n\
         [group.tune]\nreplicates = 3\nrungs = [1000]\nkeep = 0.5\nfinal_replicates = 2\n\
         action_clip = [0.002, 0.1]\nemg_lead = [1, 3]\n",
    );
    let out = dir.join("planted");
    run(&sweep, &out, &["--backend", "cpu"]);
    let (rows, err) = importance(&out);
    assert!(err.contains("first rung (1000 steps)"), "{err}");
    let share = |condition: &str, effect: &str| {
        rows.iter()
            .find(|r| r["condition"] == condition && r["effect"] == effect)
            .unwrap_or_else(|| panic!("no {effect} at {condition}: {rows:?}"))["share"]
            .as_f64()
            .unwrap()
    };
    for condition in ["p_correct=0.6", "p_correct=0.9"] {
        let (clip, lead) = (
            share(condition, "action_clip"),
            share(condition, "emg_lead"),
        );
        assert!(
            clip > 0.3 && clip > 5.0 * lead,
            "{condition}: {clip} against {lead}"
        );
        let total: f64 = [
            "action_clip",
            "emg_lead",
            "action_clip × emg_lead",
            "replicates",
        ]
        .iter()
        .map(|e| share(condition, e))
        .sum();
        assert!(
            (total - 1.0).abs() < 1e-9,
            "{condition}: a grid's shares sum to {total}"
        );
    }
    // The shares across conditions stay as they were: no condition there.
    let across = rows.iter().filter(|r| r["condition"].is_null());
    assert!(
        across.clone().any(|r| r["effect"] == "p_correct"),
        "{rows:?}"
    );
}

//! Population-based training (docs/PBT.md): a run is the same trial for
//! trial across batch sizes and shards and after kills at random moments;
//! the fast backend decides as the dense reference does and follows it;
//! the lineage replays; bad tables are refused before any work.

mod common;

use arrow_array::{Array, Float32Array, Float64Array, UInt64Array};
use common::{command, scratch};
use hfsweep::backend::cpu_ref::CpuRef;
use hfsweep::backend::lazy::{Lazy, DEFAULT_CUTOFF};
use hfsweep::backend::trial::Stepper;
use hfsweep::backend::{Backend, Exploit};
use hfsweep::model::params::{Params, Value};
use hfsweep::output::{read_table, CURVES, TRIALS};
use hfsweep::sweep::Sweep;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

const SWEEP: &str = r#"name = "pbt"
seed = 11
steps = 1200
bin_steps = 100
fail_above = 10
[[group]]
name = "control"
control = true
replicates = 2
[[group]]
name = "learn"
p_feedback = [0.2]
p_correct = [0.7, 1.0]
[group.pbt]
population = 6
interval = 400
smear = { dist = "uniform", low = 0.0, high = 0.95 }
alpha_mu = { dist = "loguniform", low = 0.002, high = 0.05 }
"#;

/// Each decision of a directory's manifests: (group, condition, steps) →
/// (members best first, their objectives, (member, parent, values) copied).
type Decisions =
    BTreeMap<(String, String, u32), (Vec<u32>, Vec<Option<f64>>, Vec<(u32, u32, Vec<f64>)>)>;

fn decisions(out: &Path) -> Decisions {
    let mut all = Decisions::new();
    for m in common::manifests(out) {
        for d in m["pbt"].as_array().into_iter().flatten() {
            let key = (
                d["group"].as_str().unwrap().to_string(),
                d["condition"].as_str().unwrap().to_string(),
                d["steps"].as_u64().unwrap() as u32,
            );
            let ranked = d["ranked"].as_array().unwrap();
            let copies = d["copies"].as_array().unwrap().iter().map(|c| {
                let values = c["values"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap());
                let n = |k: &str| c[k].as_u64().unwrap() as u32;
                (n("member"), n("parent"), values.collect())
            });
            let value = (
                ranked
                    .iter()
                    .map(|x| x[0].as_u64().unwrap() as u32)
                    .collect(),
                ranked.iter().map(|x| x[1].as_f64()).collect(),
                copies.collect(),
            );
            assert!(all.insert(key, value).is_none(), "a decision made twice");
        }
    }
    all
}

/// Each trial's final error and its curve's tracking errors, by id.
fn trials(out: &Path) -> BTreeMap<u64, (Option<f64>, Vec<f32>)> {
    let mut all: BTreeMap<u64, (Option<f64>, Vec<f32>)> = BTreeMap::new();
    for b in read_table(out, TRIALS).unwrap() {
        let ids: &UInt64Array = col(&b, "trial_id");
        let error: &Float64Array = col(&b, "final_error");
        for r in 0..b.num_rows() {
            let e = error.is_valid(r).then(|| error.value(r));
            assert!(
                all.insert(ids.value(r), (e, Vec::new())).is_none(),
                "a trial written twice"
            );
        }
    }
    for b in read_table(out, CURVES).unwrap() {
        let ids: &UInt64Array = col(&b, "trial_id");
        let error: &Float32Array = col(&b, "tracking_error");
        for r in 0..b.num_rows() {
            all.get_mut(&ids.value(r)).unwrap().1.push(error.value(r));
        }
    }
    all
}

fn col<'a, T: 'static>(b: &'a arrow_array::RecordBatch, name: &str) -> &'a T {
    b.column_by_name(name)
        .unwrap()
        .as_any()
        .downcast_ref()
        .unwrap()
}

fn run(dir: &Path, name: &str, text: &str, extra: &[&str]) -> std::path::PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, text).unwrap();
    let out = dir.join(name);
    let mut args = vec![
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    let o = command(&args).output().unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

#[test]
fn populations_are_the_same_across_batch_sizes_and_shards() {
    let dir = scratch("pbt-same");
    let whole = run(&dir, "whole", SWEEP, &["--backend", "cpu", "--batch", "64"]);
    let (expected, written) = (decisions(&whole), trials(&whole));
    assert_eq!(expected.len(), 2 * 2, "two populations, two decisions each");
    assert_eq!(
        written.len(),
        2 + 2 * 6 + 2 * 10,
        "controls, members and finals"
    );
    assert!(expected
        .values()
        .all(|(ranked, _, copies)| ranked.len() == 6 && copies.len() == 1));
    let small = run(&dir, "small", SWEEP, &["--backend", "cpu", "--batch", "2"]);
    assert_eq!(decisions(&small), expected, "batches of 2");
    assert_eq!(trials(&small), written, "batches of 2");
    let sharded = dir.join("sharded");
    for shard in ["1/3", "2/3", "3/3"] {
        run(
            &dir,
            "sharded",
            SWEEP,
            &["--backend", "cpu", "--shard", shard, "--resume"],
        );
    }
    assert_eq!(decisions(&sharded), expected, "three shards");
    assert_eq!(trials(&sharded), written, "three shards");
}

/// The sweep with its learned group using `rule` and learning `keys`
/// (their TOML lines) instead.
fn with_rule(rule: &str, keys: &str) -> String {
    let learned = "smear = { dist = \"uniform\", low = 0.0, high = 0.95 }\nalpha_mu = { dist = \"loguniform\", low = 0.002, high = 0.05 }\n";
    SWEEP
        .replace(
            "p_feedback = [0.2]",
            &format!("p_feedback = [0.2]\nfeedback_model = \"{rule}\""),
        )
        .replace(learned, keys)
}

#[test]
fn every_backend_decides_as_the_fast_one_and_follows_it() {
    let scale = "feedback_scale = { dist = \"uniform\", low = 0.5, high = 2.0 }\n";
    let alpha = "alpha_mu = { dist = \"loguniform\", low = 0.002, high = 0.05 }\n";
    // The reference within rounding; a GPU (lavapipe in CI) within the
    // tolerance of its own arithmetic (loose transcendentals, fused
    // multiply-adds).
    let mut others = vec![("cpu-ref", 1e-5, 1e-4)];
    if common::gpu(None).is_some() {
        others.push(("gpu", 1e-3, 2e-3));
    }
    // Each rule, learning a step size the lazy method folds into its sums
    // (COACH's own scales with feedback_scale).
    // And a layout of fewer features than the ring has slots (the GPU's
    // copies go through one buffer of the largest region's size).
    let tiny = with_rule("coach", &format!("{scale}{alpha}")).replace(
        "fail_above = 10\n",
        "fail_above = 10\n[base]\ntile_resolutions = [2]\ntilings = 1\n",
    );
    for (name, text) in [
        ("reward", SWEEP.to_string()),
        ("coach", with_rule("coach", &format!("{scale}{alpha}"))),
        ("tamer", with_rule("tamer", &format!("{scale}{alpha}"))),
        ("tiny", tiny),
    ] {
        let dir = scratch(&format!("pbt-backends-{name}"));
        let fast = run(&dir, "fast", &text, &["--backend", "cpu"]);
        for &(backend, objective, error) in &others {
            let other = run(&dir, backend, &text, &["--backend", backend]);
            let what = format!("{name} on {backend}");
            follows(&fast, &other, &what, objective, error);
        }
    }
}

/// Whether the run in `other` made `fast`'s decisions, with objectives
/// within `objective`, and its trials' final errors and curves within
/// `error`.
fn follows(fast: &Path, other: &Path, what: &str, objective: f64, error: f64) {
    let (ours, theirs) = (decisions(fast), decisions(other));
    assert_eq!(
        ours.keys().collect::<Vec<_>>(),
        theirs.keys().collect::<Vec<_>>()
    );
    assert!(
        ours.values().any(|(_, _, copies)| !copies.is_empty()),
        "{what}: no copy"
    );
    for (key, (ranked, objectives, copies)) in &ours {
        let (r, o, c) = &theirs[key];
        assert_eq!((ranked, copies), (r, c), "{what}: {key:?}");
        for (a, b) in objectives.iter().zip(o) {
            assert!(
                (a.unwrap() - b.unwrap()).abs() < objective,
                "{what}: {key:?}: {a:?} against {b:?}"
            );
        }
    }
    let (ours, theirs) = (trials(fast), trials(other));
    assert_eq!(ours.len(), theirs.len(), "{what}");
    for (id, (e, curve)) in &ours {
        let (f, c) = &theirs[id];
        // (None: the trial diverged on both.)
        assert!(
            e.zip(*f).map_or(e == f, |(e, f)| (e - f).abs() < error),
            "{what}: trial {id}: {e:?} against {f:?}"
        );
        for (a, b) in curve.iter().zip(c) {
            assert!((a - b).abs() < error as f32, "{what}: trial {id}'s curve");
        }
    }
}

#[test]
fn check_passes_on_a_sweep_of_populations_on_every_backend() {
    // Its members are cells of one trial, which the statistical check pools.
    let mut backends = vec!["cpu"];
    if common::gpu(None).is_some() {
        backends.push("gpu");
    }
    for backend in backends {
        let o = common::hfsweep(&["check", "sweeps/pbt-smoke.toml", "--backend", backend]);
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            text.contains("cells of under two trials, trial by trial")
                && text.contains("check passed"),
            "{backend}: {text}"
        );
    }
}

#[test]
fn paired_members_draw_noise_of_their_own_shared_across_conditions() {
    let dir = scratch("pbt-paired");
    let text = SWEEP.replace(
        "[[group]]\nname = \"learn\"",
        "[[group]]\nname = \"learn\"\npaired = true",
    );
    let out = run(&dir, "paired", &text, &["--backend", "cpu"]);
    let sweep = Sweep::parse(&text, "paired").unwrap();
    let mut seeds: BTreeMap<u32, Vec<u64>> = BTreeMap::new();
    for t in &sweep.trials {
        if let Some(m) = sweep.cells[t.cell as usize].member() {
            seeds.entry(m.configuration).or_default().push(t.seed);
        }
    }
    assert_eq!(seeds.len(), 6);
    for (m, s) in &seeds {
        assert_eq!(s.len(), 2, "member {m} in both conditions");
        assert_eq!(s[0], s[1], "member {m} shares its noise across conditions");
    }
    let firsts: std::collections::BTreeSet<u64> = seeds.values().map(|s| s[0]).collect();
    assert_eq!(firsts.len(), 6, "each member its own noise");
    let finals: Vec<Option<f64>> = trials(&out).values().map(|(e, _)| *e).collect();
    let distinct: std::collections::BTreeSet<u64> =
        finals.iter().map(|e| e.unwrap().to_bits()).collect();
    assert!(distinct.len() > 6, "members' outcomes differ");
}

#[test]
fn the_lineage_replays_from_its_decisions() {
    let dir = scratch("pbt-replay");
    let out = run(&dir, "reference", SWEEP, &["--backend", "cpu-ref"]);
    let (recorded, written) = (decisions(&out), trials(&out));
    let sweep = Sweep::parse(SWEEP, "pbt").unwrap();
    let group = sweep.groups.iter().find(|g| g.name == "learn").unwrap();
    let pbt = group.pbt.as_ref().unwrap();
    let by_condition = |hex: &str| {
        let mut members: Vec<_> = sweep
            .trials
            .iter()
            .filter(|t| {
                let c = &sweep.cells[t.cell as usize];
                c.member()
                    .is_some_and(|m| format!("{:016x}", m.condition) == hex)
            })
            .copied()
            .collect();
        members.sort_by_key(|t| sweep.cells[t.cell as usize].member().unwrap().configuration);
        members
    };
    let conditions: std::collections::BTreeSet<String> =
        recorded.keys().map(|(_, c, _)| c.clone()).collect();
    for hex in conditions {
        let members = by_condition(&hex);
        let mut values: Vec<Vec<Value>> = members
            .iter()
            .map(|t| sweep.cells[t.cell as usize].values.clone())
            .collect();
        let mut resident = CpuRef.start(&sweep, &members).unwrap();
        for ((_, _, at), (ranked, _, copies)) in recorded.range(
            ("learn".to_string(), hex.clone(), 0)..=("learn".to_string(), hex.clone(), u32::MAX),
        ) {
            // Every parent is a live member of the top, every copy one of the bottom.
            let k = pbt.replaced().min(ranked.len() / 2);
            for (member, parent, vs) in copies {
                assert!(
                    ranked[..k].contains(parent),
                    "{hex} at {at}: parent {parent}"
                );
                assert!(
                    ranked[ranked.len() - k..].contains(member),
                    "{hex} at {at}: {member}"
                );
                for (l, v) in pbt.learned.iter().zip(vs) {
                    values[*member as usize][l.index] = Value::Real(*v);
                }
            }
            resident.advance(*at, &|_| {}).unwrap();
            let exploits: Vec<Exploit> = copies
                .iter()
                .map(|(member, parent, _)| Exploit {
                    to: *member as usize,
                    from: Some(*parent as usize),
                    params: Params::from_values(&values[*member as usize]),
                })
                .collect();
            resident.exploit(&exploits).unwrap();
        }
        resident.advance(sweep.steps, &|_| {}).unwrap();
        let outcomes = resident.finish().unwrap();
        for (t, o) in members.iter().zip(outcomes) {
            assert_eq!(
                o.final_error, written[&t.trial_id].0,
                "{hex}: trial {}",
                t.trial_id
            );
        }
    }
}

#[test]
fn a_member_that_takes_a_parents_state_goes_on_from_its_weights() {
    let sweep = Sweep::parse(SWEEP, "pbt").unwrap();
    let members: Vec<_> = sweep
        .trials
        .iter()
        .filter(|t| sweep.cells[t.cell as usize].member().is_some())
        .take(2)
        .collect();
    let models: Vec<_> = members.iter().map(|t| sweep.model(t)).collect();
    let mut states: Vec<Lazy> = models
        .iter()
        .map(|m| Lazy::new(m, DEFAULT_CUTOFF, 1200))
        .collect();
    for t in 0..300 {
        for (s, m) in states.iter_mut().zip(&models) {
            s.step(m, t).unwrap();
        }
    }
    let (a, b) = states.split_at_mut(1);
    let (theta, active) = (a[0].theta, a[0].active().to_vec());
    // Its records and sums are its parent's; carried over to its own step
    // sizes, they give its parent's weights (but for rounding).
    let gap = |x: &Lazy, y: &Lazy| {
        let (wx, wy) = (x.weights(&models[0]), y.weights(&models[1]));
        let pairs = wx.iter().flatten().zip(wy.iter().flatten());
        pairs.map(|(p, q)| (p - q).abs()).fold(0.0f32, f32::max)
    };
    assert!(gap(&a[0], &b[0]) > 1e-4);
    a[0].take_learned(&b[0], &models[0], 300);
    assert!(
        gap(&a[0], &b[0]) > 1e-6,
        "the parent's sums under the child's step sizes"
    );
    a[0].retune(&models[1], &models[0]);
    assert!(gap(&a[0], &b[0]) < 1e-7, "{}", gap(&a[0], &b[0]));
    // It keeps its own arm and its own s_t.
    assert_eq!((a[0].theta, a[0].active()), (theta, &active[..]));
    a[0].step(&models[0], 300).unwrap();
}

#[test]
fn a_killed_population_trains_again_to_the_same_decisions() {
    let text = SWEEP.replace("steps = 1200", "steps = 2400").replace(
        "p_correct = [0.7, 1.0]",
        "p_correct = [0.6, 0.7, 0.8, 0.9, 1.0]",
    );
    let dir = scratch("pbt-killed");
    let reference = run(
        &dir,
        "reference",
        &text,
        &["--backend", "cpu", "--batch", "2"],
    );
    let (expected, written) = (decisions(&reference), trials(&reference));
    let file = dir.join("killed.toml");
    std::fs::write(&file, &text).unwrap();
    let out = dir.join("killed");
    let kills = common::killed_and_resumed(
        file.to_str().unwrap(),
        &out,
        5,
        Duration::from_millis(300),
        2,
    );
    assert_eq!(decisions(&out), expected, "after {kills} kills");
    assert_eq!(trials(&out), written, "after {kills} kills");
}

#[test]
fn bad_population_tables_are_refused_before_any_work() {
    let dir = scratch("pbt-bad");
    std::fs::create_dir_all(&dir).unwrap();
    let cases: [(&str, &str, &str); 12] = [
        ("name = \"learn\"", "name = \"learn\"\ncontrol = true", "key `control`: not for a population-trained group"),
        ("high = 0.95", "high = 1.5", "out of range"),
        ("population = 6", "population = \"6\"", "\"6\" is not a whole number"),
        ("population = 6", "population = 3", "key `population`: 3 is out of range"),
        ("interval = 400", "interval = 300", "not a multiple of 2 × bin_steps = 200"),
        ("interval = 400", "interval = 1200", "strictly between 0 and the sweep's steps (1200)"),
        ("interval = 400", "interval = 400\nperturb = [0.8, 0.0]", "0.0 is not a factor > 0"),
        ("interval = 400", "interval = 400\ntilings = { dist = \"choice\", values = [10, 20] }", "key `tilings`: cannot change during a trial: the tile layout"),
        ("interval = 400", "interval = 400\ncalibration_steps = { dist = \"choice\", values = [100, 200] }", "key `calibration_steps`: cannot change during a trial"),
        ("interval = 400", "interval = 400\nfeedback_model = { dist = \"choice\", values = [\"reward\", \"coach\"] }", "key `feedback_model`: cannot change during a trial"),
        ("interval = 400", "interval = 400\nquantile = 0.75", "key `quantile`: 0.75 is out of range"),
        ("[group.pbt]", "[group.tune]\nconfigurations = 2\nalpha_v = { dist = \"uniform\", low = 0.05, high = 0.2 }\n[group.pbt]", "[group.pbt] beside [group.tune]"),
    ];
    for (from, to, says) in cases {
        let text = SWEEP.replacen(from, to, 1);
        let file = dir.join("bad.toml");
        std::fs::write(&file, &text).unwrap();
        let out = dir.join("bad");
        let o = command(&[
            "run",
            file.to_str().unwrap(),
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{to}: {err}");
        assert!(
            err.contains(says) && err.contains("bad.toml:"),
            "{to}: {err}"
        );
        assert!(!out.exists(), "{to}: wrote {}", out.display());
    }
}

#[test]
fn the_lineage_table_and_the_best_schedules_follow_the_decisions() {
    let dir = scratch("pbt-lineage");
    let out = run(&dir, "run", SWEEP, &["--backend", "cpu"]);
    let recorded = decisions(&out);
    let path = out.join(hfsweep::output::LINEAGE);
    let bytes = bytes::Bytes::from(std::fs::read(&path).unwrap());
    let batches = hfsweep::output::read_parquet(&path, &bytes).unwrap();
    let b = arrow_select::concat::concat_batches(&batches[0].schema(), &batches).unwrap();
    // Two populations of 6, each at step 0 and its two decisions, and
    // their 10 finals over the three stretches of the schedule they replay.
    assert_eq!(b.num_rows(), 2 * 6 * 3 + 2 * 10 * 3);
    let text = |name: &str| -> Vec<String> {
        let a = b.column_by_name(name).unwrap();
        (0..b.num_rows())
            .map(|r| {
                hfsweep::table::batch::text(b.schema().field_with_name(name).unwrap(), a, r)
                    .unwrap()
            })
            .collect()
    };
    let role = text("role");
    let (condition, member, trial, step, parent, smear) = (
        text("condition"),
        text("member"),
        text("trial_id"),
        text("step"),
        text("parent"),
        text("smear"),
    );
    let trial_of: BTreeMap<(String, String), String> = (0..b.num_rows())
        .filter(|&r| role[r] == "member")
        .map(|r| ((condition[r].clone(), member[r].clone()), trial[r].clone()))
        .collect();
    for r in (0..b.num_rows()).filter(|&r| role[r] == "member") {
        let s: u32 = step[r].parse().unwrap();
        let x: f64 = smear[r].parse().unwrap();
        assert!((0.0..=0.95).contains(&x), "smear {x} out of its range");
        if s == 0 {
            assert_eq!(parent[r], trial[r], "a member starts from itself");
            continue;
        }
        let (_, _, copies) = &recorded[&("learn".to_string(), condition[r].clone(), s)];
        let m: u32 = member[r].parse().unwrap();
        match copies.iter().find(|c| c.0 == m) {
            Some((_, p, values)) => {
                assert_eq!(parent[r], trial_of[&(condition[r].clone(), p.to_string())]);
                assert_eq!(x, values[pbt_index("smear")]);
            }
            None => assert_eq!(
                parent[r], trial[r],
                "a member that took no state is its own parent"
            ),
        }
    }
    // `summarize --pbt`: each population's best member, interval by interval.
    let o = command(&[
        "summarize",
        out.to_str().unwrap(),
        "--pbt",
        "--format",
        "json",
    ])
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows: Vec<serde_json::Value> = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(rows.len(), 2 * 3, "two populations, three intervals each");
    let finals = trials(&out);
    for r in &rows {
        let best = r["final_error"].as_f64().unwrap();
        assert_eq!(r["population_min"].as_f64().unwrap(), best);
        let smear = r["smear"].as_f64().unwrap();
        assert!(
            r["smear_min"].as_f64().unwrap() <= smear && smear <= r["smear_max"].as_f64().unwrap()
        );
        assert!(finals.values().any(|(e, _)| *e == Some(best)));
    }
    let (first, last) = (&rows[0], &rows[2]);
    assert_eq!(
        (first["from_step"].as_u64(), last["to_step"].as_u64()),
        (Some(0), Some(1200))
    );
    // A sweep that trains no population is told so.
    let control = "name = \"plain\"\nseed = 1\nsteps = 400\nfail_above = 10\n[[group]]\nname = \"control\"\ncontrol = true\n";
    let plain = run(&dir, "plain", control, &["--backend", "cpu"]);
    let o = command(&["summarize", plain.to_str().unwrap(), "--pbt"])
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("trains no population"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A learned key's place among the sweep's learned keys (sorted).
#[test]
fn the_population_figure_and_the_report_show_every_members_schedule() {
    let dir = scratch("pbt-figure");
    let out = run(&dir, "run", SWEEP, &["--backend", "cpu"]);
    let figures = dir.join("figures");
    common::hfsweep(&[
        "plot",
        out.to_str().unwrap(),
        "--pbt",
        "--out",
        figures.to_str().unwrap(),
    ]);
    assert!(std::fs::metadata(figures.join("pbt.png")).unwrap().len() > 10_000);
    // A row per population, key, member and interval, each the value the
    // lineage table gives that member from that step on.
    let lineage = lineage_values(&out);
    let csv = std::fs::read_to_string(figures.join("pbt.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<String>> = lines.map(split_csv).collect();
    assert_eq!(rows.len(), 2 * 2 * 6 * 3);
    let mut best = BTreeMap::<(String, String), Vec<String>>::new();
    for r in &rows {
        let key = (r[at("condition")].clone(), r[at("key")].clone());
        let member: u32 = r[at("member")].parse().unwrap();
        let from: u32 = r[at("from_step")].parse().unwrap();
        let value: f64 = r[at("value")].parse().unwrap();
        let (group, condition) = (&r[at("group")], &r[at("condition")]);
        assert_eq!(group, "learn");
        let expected = lineage
            .iter()
            .find(|l| {
                l.0 == member && l.1 == from && condition.contains(&format!("p_correct={}", l.2))
            })
            .map(|l| if key.1 == "smear" { l.3 } else { l.4 });
        assert_eq!(Some(value), expected, "{r:?}");
        if r[at("best")] == "true" {
            best.entry(key).or_default().push(r[at("member")].clone());
        }
    }
    assert_eq!(
        best.len(),
        4,
        "every population's every key has a best member"
    );
    for members in best.values() {
        assert!(members.windows(2).all(|w| w[0] == w[1]) && members.len() == 3);
    }
    // The report shows the populations' section and the same figure.
    let page = dir.join("report.html");
    common::hfsweep(&[
        "report",
        out.to_str().unwrap(),
        "--out",
        page.to_str().unwrap(),
    ]);
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(html.contains("Each condition of <code>learn</code> trains a population"));
    assert!(html.contains("download=\"pbt.csv\"") && html.contains("download=\"lineage.csv\""));
    assert!(
        html.contains("black: the best member&#39;s schedule")
            || html.contains("black: the best member's schedule")
    );
    // A directory without populations is told so.
    let plain = run(&dir, "plain", "name = \"plain\"\nseed = 1\nsteps = 200\nfail_above = 10\n[[group]]\nname = \"g\"\nreplicates = 2\n", &["--backend", "cpu"]);
    let refused = command(&["plot", plain.to_str().unwrap(), "--pbt"])
        .output()
        .unwrap();
    assert!(!refused.status.success());
    let why = String::from_utf8_lossy(&refused.stderr);
    assert!(
        why.contains("holds no trained population ([group.pbt]"),
        "{why}"
    );
}

/// The lineage table's member rows: (member, step, p_correct of its
/// condition, smear, alpha_mu).
fn lineage_values(out: &Path) -> Vec<(u32, u32, f64, f64, f64)> {
    let path = out.join(hfsweep::output::LINEAGE);
    let bytes = bytes::Bytes::from(std::fs::read(&path).unwrap());
    let batches = hfsweep::output::read_parquet(&path, &bytes).unwrap();
    let sweep = Sweep::parse(SWEEP, "pbt").unwrap();
    let mut rows = Vec::new();
    for b in &batches {
        let text = |name: &str, r: usize| {
            let a = b.column_by_name(name).unwrap();
            hfsweep::table::batch::text(b.schema().field_with_name(name).unwrap(), a, r).unwrap()
        };
        for r in 0..b.num_rows() {
            if text("role", r) != "member" {
                continue;
            }
            let trial: u64 = text("trial_id", r).parse().unwrap();
            let t = sweep.trials.iter().find(|t| t.trial_id == trial).unwrap();
            let p_correct = hfsweep::model::params::SPECS
                .iter()
                .position(|s| s.name == "p_correct")
                .map(|i| sweep.cells[t.cell as usize].values[i].number().unwrap())
                .unwrap();
            rows.push((
                text("member", r).parse().unwrap(),
                text("step", r).parse().unwrap(),
                p_correct,
                text("smear", r).parse().unwrap(),
                text("alpha_mu", r).parse().unwrap(),
            ));
        }
    }
    rows
}

/// A CSV line's fields, quotes removed (no field holds a comma in quotes
/// but the condition, which this splits around).
fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let (mut field, mut quoted) = (String::new(), false);
    for ch in line.chars() {
        match ch {
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut field)),
            c => field.push(c),
        }
    }
    out.push(field);
    out
}

fn pbt_index(key: &str) -> usize {
    ["alpha_mu", "smear"]
        .iter()
        .position(|k| *k == key)
        .unwrap()
}

/// `run FILE --resume` into `out` on the fast CPU backend.
fn resume(file: &Path, out: &Path) -> std::process::Output {
    let (file, out) = (file.to_str().unwrap(), out.to_str().unwrap());
    command(&["run", file, "--backend", "cpu", "--out", out, "--resume"])
        .output()
        .unwrap()
}

#[test]
fn a_written_population_keeps_its_training_and_its_conditions_may_grow() {
    let dir = scratch("pbt-grow");
    let out = run(&dir, "grow", SWEEP, &["--backend", "cpu"]);
    let (before, written) = (decisions(&out), trials(&out));
    let file = dir.join("grow.toml");
    // Another training is refused, with what differs.
    std::fs::write(&file, SWEEP.replace("population = 6", "population = 8")).unwrap();
    let o = resume(&file, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains("changes the training of population-trained group `learn`"),
        "{err}"
    );
    assert!(err.contains("population = 8"), "{err}");
    // A new condition trains a population of its own; the others stay as written.
    std::fs::write(
        &file,
        SWEEP.replace("p_correct = [0.7, 1.0]", "p_correct = [0.7, 0.85, 1.0]"),
    )
    .unwrap();
    let o = resume(&file, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (after, grown) = (decisions(&out), trials(&out));
    assert_eq!(after.len(), before.len() + 2);
    assert!(before.iter().all(|(k, v)| after.get(k) == Some(v)));
    assert_eq!(grown.len(), written.len() + 6 + 10);
    assert!(written.iter().all(|(k, v)| grown.get(k) == Some(v)));
}

#[test]
fn each_populations_best_schedule_is_replayed_on_fresh_final_trials() {
    let dir = scratch("pbt-finals");
    let out = run(&dir, "finals", SWEEP, &["--backend", "cpu-ref"]);
    let (recorded, written) = (decisions(&out), trials(&out));
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    let sweep = Sweep::parse(SWEEP, "pbt").unwrap();
    let pbt = sweep
        .groups
        .iter()
        .find(|g| g.name == "learn")
        .unwrap()
        .pbt
        .clone()
        .unwrap();
    for t in manifest["trained"].as_array().unwrap() {
        let hex = t["condition"].as_str().unwrap();
        let of = |role: hfsweep::sweep::Role| -> Vec<&hfsweep::sweep::Trial> {
            let mut ts: Vec<_> = sweep
                .trials
                .iter()
                .filter(|x| {
                    sweep.cells[x.cell as usize]
                        .tuned
                        .is_some_and(|c| c.role == role && format!("{:016x}", c.condition) == hex)
                })
                .collect();
            ts.sort_by_key(|x| {
                (
                    sweep.cells[x.cell as usize].tuned.unwrap().configuration,
                    x.replicate,
                )
            });
            ts
        };
        let (members, finals) = (
            of(hfsweep::sweep::Role::Member),
            of(hfsweep::sweep::Role::Final),
        );
        assert_eq!((members.len(), finals.len()), (6, 10));
        // The best is the member of the lowest final error.
        let errors: Vec<f64> = members
            .iter()
            .map(|m| written[&m.trial_id].0.unwrap())
            .collect();
        let best = t["best"].as_u64().unwrap() as usize;
        assert!(
            errors.iter().all(|&e| e >= errors[best]),
            "{errors:?}, best {best}"
        );
        // Its schedule, read back through its parents from the decisions.
        let ours: Vec<_> = recorded.iter().filter(|((_, c, _), _)| c == hex).collect();
        let mut schedule: Vec<(u32, Vec<f64>)> = Vec::new();
        let mut holder = best as u32;
        let first = |m: u32| -> Vec<f64> {
            let v = &sweep.cells[members[m as usize].cell as usize].values;
            pbt.learned
                .iter()
                .map(|l| v[l.index].number().unwrap())
                .collect()
        };
        // The settings member m ran with after decision k (k = 0: its first).
        let settings = |m: u32, k: usize| -> Vec<f64> {
            let mut now = first(m);
            for (_, (_, _, copies)) in &ours[..k] {
                if let Some(c) = copies.iter().find(|c| c.0 == m) {
                    now = c.2.clone();
                }
            }
            now
        };
        for k in (0..=ours.len()).rev() {
            let from = if k == 0 { 0 } else { ours[k - 1].0 .2 };
            schedule.push((from, settings(holder, k)));
            if k > 0 {
                if let Some(c) = ours[k - 1].1 .2.iter().find(|c| c.0 == holder) {
                    holder = c.1;
                }
            }
        }
        schedule.reverse();
        // Replayed from step 0, without copies, on the finals' own seeds.
        let finals_owned: Vec<hfsweep::sweep::Trial> = finals.iter().map(|t| **t).collect();
        let mut resident = CpuRef.start(&sweep, &finals_owned).unwrap();
        let mut values = sweep.cells[finals[0].cell as usize].values.clone();
        for (from, vs) in &schedule {
            resident.advance(*from, &|_| {}).unwrap();
            for (l, v) in pbt.learned.iter().zip(vs) {
                values[l.index] = Value::Real(*v);
            }
            let params = Params::from_values(&values);
            let all: Vec<Exploit> = (0..finals.len())
                .map(|to| Exploit {
                    to,
                    from: None,
                    params: params.clone(),
                })
                .collect();
            resident.exploit(&all).unwrap();
        }
        resident.advance(sweep.steps, &|_| {}).unwrap();
        for (t, o) in finals.iter().zip(resident.finish().unwrap()) {
            assert_eq!(
                o.final_error, written[&t.trial_id].0,
                "{hex}: final {}",
                t.trial_id
            );
        }
        let seeds: std::collections::BTreeSet<u64> =
            members.iter().chain(&finals).map(|t| t.seed).collect();
        assert_eq!(seeds.len(), 16, "every final draws seeds of its own");
    }
}

//! The feedback log and `hfsweep fit` (docs/PEOPLE.md): a run that records
//! its feedback writes `feedback/` and `paths/` under its manifest; merge
//! and repair keep them; the fit recovers simulated trainers, its sweep
//! around a person plans and runs; bad logs are refused, writing nothing.

mod common;

use common::{command, hfsweep, run_cpu, scratch};
use hfsweep::output::feedback::{read_logs, write_log, Event, TrialLog};
use hfsweep::output::{Dataset, FEEDBACK, PATHS};
use std::path::Path;

const ONE: &str = "name = \"one\"\nseed = 3\nsteps = 3000\nfail_above = 10.0\nrecord_feedback = true\n\
[[group]]\nname = \"person\"\nreplicates = 2\np_feedback = 0.2\np_correct = 0.8\nfeedback_delay = 6\n\
[[group]]\nname = \"quiet\"\nrecord_feedback = false\nreplicates = 1\np_feedback = 0.2\n";

fn write(dir: &Path, name: &str, text: &str) -> String {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

fn logs_of(dir: &Path) -> Vec<TrialLog> {
    let data = Dataset::open(dir).unwrap();
    read_logs(
        "x",
        &data.read(FEEDBACK).unwrap(),
        &data.read(PATHS).unwrap(),
    )
    .unwrap()
}

/// The largest difference between two logs' arm angles.
fn apart(a: &TrialLog, b: &TrialLog) -> f32 {
    a.theta
        .iter()
        .zip(&b.theta)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f32::max)
}

/// The fit's JSON rows for one parameter: (estimate, lo, hi).
fn row(json: &serde_json::Value, parameter: &str) -> (f64, f64, f64) {
    let r = json
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["parameter"] == parameter)
        .unwrap_or_else(|| panic!("no row for {parameter}"));
    let num = |k: &str| match &r[k] {
        serde_json::Value::String(s) if s == "inf" => f64::INFINITY,
        v => v.as_f64().unwrap_or(f64::NAN),
    };
    (num("estimate"), num("lo"), num("hi"))
}

#[test]
fn a_recording_run_writes_the_log_that_the_trainer_gave() {
    let dir = scratch("fit-record");
    let sweep = write(&dir, "one.toml", ONE);
    for backend in ["cpu-ref", "cpu"] {
        let out = dir.join(backend);
        hfsweep(&[
            "run",
            &sweep,
            "--backend",
            backend,
            "--out",
            out.to_str().unwrap(),
        ]);
        let logs = logs_of(&out);
        // The recording group's trials only, each its whole path.
        assert_eq!(logs.len(), 2);
        for log in &logs {
            assert_eq!(log.steps(), 3000);
            let rate = log.events.len() as f64 / 3000.0;
            assert!((rate - 0.2).abs() < 0.03, "{rate}");
            // Every event arrived exactly d = 6 steps after the step it judged.
            assert!(log.events.iter().all(|e| e.about == Some(e.step - 6)));
            assert!(log.events.windows(2).all(|w| w[0].step <= w[1].step));
        }
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("dataset.json")).unwrap()).unwrap();
        assert_eq!(json["tables"]["feedback"], "feedback/*.parquet");
    }
    // The report links the log's parts beside the trials' and curves'.
    let cpu = dir.join("cpu");
    hfsweep(&["report", cpu.to_str().unwrap()]);
    let page = std::fs::read_to_string(cpu.join("report.html")).unwrap();
    assert!(
        page.contains("feedback/: 1 Parquet parts") && page.contains("paths/: 1 Parquet parts")
    );
    // Both CPU backends saw the same arm.
    let (a, b) = (logs_of(&dir.join("cpu-ref")), logs_of(&dir.join("cpu")));
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.events.len(), y.events.len());
        let most = apart(x, y);
        assert!(most < 1e-4, "{most}");
    }
}

#[test]
fn merge_and_repair_keep_the_log() {
    let dir = scratch("fit-keep");
    let sweep = write(&dir, "one.toml", ONE);
    let out = dir.join("run");
    let o = out.to_str().unwrap();
    hfsweep(&[
        "run",
        &sweep,
        "--backend",
        "cpu",
        "--out",
        o,
        "--batch",
        "1",
    ]);
    let merged = dir.join("merged");
    hfsweep(&["merge", o, "--out", merged.to_str().unwrap()]);
    assert_eq!(logs_of(&merged), logs_of(&out));
    // A lost manifest is rebuilt with each part's log.
    let before = logs_of(&out);
    std::fs::remove_file(out.join("manifest.json")).unwrap();
    hfsweep(&["repair", o]);
    assert_eq!(logs_of(&out), before);
    // A part whose log went missing is removed, and its trials run again.
    let part = std::fs::read_dir(out.join(PATHS))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    std::fs::remove_file(out.join("manifest.json")).unwrap();
    std::fs::remove_file(&part).unwrap();
    let repaired = hfsweep(&["repair", o]);
    let said = String::from_utf8_lossy(&repaired.stderr);
    assert!(said.contains("paths/ file is missing"), "{said}");
    hfsweep(&["run", &sweep, "--backend", "cpu", "--out", o, "--resume"]);
    assert_eq!(logs_of(&out), before);
}

#[test]
fn the_gpu_writes_the_log_the_cpu_writes() {
    if common::gpu(None).is_none() {
        return;
    }
    let dir = scratch("fit-gpu");
    let sweep = write(&dir, "one.toml", ONE);
    let (gpu, cpu) = (dir.join("gpu"), dir.join("cpu"));
    hfsweep(&[
        "run",
        &sweep,
        "--backend",
        "gpu",
        "--out",
        gpu.to_str().unwrap(),
    ]);
    run_cpu(&sweep, &cpu);
    // The same events, on paths equal within the backends' tolerance
    // (WGSL's loose bounds on sin and exp).
    for (g, c) in logs_of(&gpu).iter().zip(&logs_of(&cpu)) {
        assert_eq!(g.trial_id, c.trial_id);
        assert_eq!(g.steps(), c.steps());
        let same = g
            .events
            .iter()
            .zip(&c.events)
            .filter(|(a, b)| a == b)
            .count();
        assert!(
            same as f64 >= 0.99 * c.events.len() as f64,
            "{same} of {}",
            c.events.len()
        );
        let most = apart(g, c);
        assert!(most < 1e-3, "{most}");
    }
}

#[test]
fn the_fit_recovers_a_late_trainer_and_its_sweep_runs() {
    let dir = scratch("fit-one");
    // The quiet group records too, and gives no feedback: it is not fitted.
    let text = ONE.replace(
        "record_feedback = false\nreplicates = 1\np_feedback = 0.2",
        "replicates = 1\np_feedback = 0.0",
    );
    let sweep = write(&dir, "one.toml", &text);
    let out = dir.join("run");
    run_cpu(&sweep, &out);
    let person = dir.join("person.toml");
    let o = hfsweep(&[
        "fit",
        out.to_str().unwrap(),
        "--model",
        "delay",
        "--format",
        "json",
        "--out",
        person.to_str().unwrap(),
    ]);
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(
        said.contains("gave no feedback, so it is not fitted"),
        "{said}"
    );
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(json
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r["group"] == "person"));
    for (key, truth) in [
        ("p_feedback", 0.2),
        ("p_correct", 0.8),
        ("feedback_delay", 6.0),
        ("delay_jitter", 0.0),
    ] {
        let (at, lo, hi) = row(&json, key);
        assert!(
            lo <= truth && truth <= hi,
            "{key}: {truth} outside [{lo}, {hi}] (estimate {at})"
        );
    }
    // The sweep around the person plans and runs as it is.
    let text = std::fs::read_to_string(&person).unwrap();
    assert!(
        text.contains("name = \"run-person\"")
            && text.contains("feedback_delay = 6")
            && text.contains("[group.cross]"),
        "{text}"
    );
    hfsweep(&["plan", person.to_str().unwrap()]);
    let around = dir.join("around");
    run_cpu(person.to_str().unwrap(), &around);
    // An existing --out is kept.
    let o = command(&[
        "fit",
        out.to_str().unwrap(),
        "--out",
        person.to_str().unwrap(),
    ])
    .output()
    .unwrap();
    assert!(!o.status.success());
    assert_eq!(std::fs::read_to_string(&person).unwrap(), text);
}

/// 50 people drawn over the trainer model's ranges (sweeps/people-fit.toml,
/// one 3000-step trial each): the fit's estimates lie near the truth and its
/// 95 % intervals cover it at about the rates docs/PEOPLE.md reports.
#[test]
fn the_fit_recovers_fifty_simulated_people() {
    let dir = scratch("fit-fifty");
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/sweeps/people-fit.toml"
    ))
    .unwrap()
    .replace("steps = 4000", "steps = 3000")
    .replace("replicates = 2", "replicates = 1");
    let sweep = write(&dir, "people.toml", &text);
    let out = dir.join("run");
    run_cpu(&sweep, &out);
    let o = hfsweep(&["fit", out.to_str().unwrap(), "--format", "json"]);
    let rows: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let data = Dataset::open(&out).unwrap();
    let truth = |cell: u64, key: &str| -> f64 {
        let c = data.sweep.cells.iter().find(|c| c.key == cell).unwrap();
        let i = hfsweep::model::params::SPECS
            .iter()
            .position(|s| s.name == key)
            .unwrap();
        c.values[i].to_string().parse().unwrap()
    };
    // (parameter, least coverage, most median error)
    let bounds = [
        ("p_feedback", 0.7, 0.03),
        ("p_correct", 0.65, 0.04),
        ("feedback_delay", 0.75, 0.5),
        ("delay_jitter", 0.6, 0.5),
        ("trainer_horizon", 0.55, 0.5),
        ("perception_threshold", 0.4, 0.004),
        ("trainer_noise", 0.75, 0.01),
        ("attention_on", 0.8, 150.0),
        ("feedback_half_life", 0.85, f64::INFINITY),
    ];
    for (key, least, most) in bounds {
        let mut covered = Vec::new();
        let mut errors = Vec::new();
        for r in rows
            .as_array()
            .unwrap()
            .iter()
            .filter(|r| r["parameter"] == key)
        {
            let Some(at) = r["estimate"]
                .as_f64()
                .or(r["estimate"].as_str().map(|_| f64::INFINITY))
            else {
                continue;
            };
            let (_, lo, hi) = row(&serde_json::Value::Array(vec![r.clone()]), key);
            let t = truth(r["cell"].as_u64().unwrap(), key);
            covered.push(lo <= t + 1e-9 && t <= hi + 1e-9);
            errors.push((at - t).abs());
        }
        assert!(
            covered.len() >= 40,
            "{key}: only {} identified",
            covered.len()
        );
        let coverage = covered.iter().filter(|&&c| c).count() as f64 / covered.len() as f64;
        errors.sort_by(f64::total_cmp);
        let median = errors[errors.len() / 2];
        eprintln!(
            "{key}: coverage {coverage:.2} of {}, median error {median:.4}",
            covered.len()
        );
        assert!(coverage >= least, "{key}: coverage {coverage}");
        assert!(median <= most, "{key}: median error {median}");
    }
}

fn log() -> TrialLog {
    let theta: Vec<f32> = (0..=300).map(|t| (t as f32 * 0.05).sin()).collect();
    TrialLog {
        trial_id: 1,
        target: vec![0.0; theta.len()],
        events: (0..60)
            .map(|i| Event {
                step: i * 5,
                sign: if i % 3 == 0 { -1 } else { 1 },
                about: None,
            })
            .collect(),
        theta,
    }
}

fn refused(dir: &Path, words: &str) {
    let person = dir.join("person.toml");
    let o = command(&[
        "fit",
        dir.to_str().unwrap(),
        "--out",
        person.to_str().unwrap(),
    ])
    .output()
    .unwrap();
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && said.contains(words),
        "{words}: {said}"
    );
    assert!(!person.exists(), "{words}: wrote person.toml");
}

#[test]
fn bad_logs_are_refused_and_nothing_is_written() {
    let dir = scratch("fit-bad");
    let case = |name: &str, edit: &dyn Fn(&mut TrialLog)| {
        let mut l = log();
        edit(&mut l);
        let d = dir.join(name);
        write_log(&d, &[l]).unwrap();
        d
    };
    refused(&case("none", &|l| l.events.clear()), "no feedback events");
    refused(&case("order", &|l| l.events.swap(3, 4)), "comes after step");
    refused(
        &case("sign", &|l| l.events[2].sign = 2),
        "a sign is +1 or −1",
    );
    // Too short for the largest model, parameter by parameter; a smaller
    // model fits.
    let short = case("short", &|_| {});
    refused(
        &short,
        "attention_on needs at least 20 events over 500 steps",
    );
    let o = command(&["fit", short.to_str().unwrap(), "--model", "judgment"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // A missing column, named.
    let cut = dir.join("cut");
    write_log(&cut, &[log()]).unwrap();
    let feedback = cut.join("feedback.parquet");
    let bytes = std::fs::read(&feedback).unwrap();
    let batches = hfsweep::output::read_parquet(&feedback, &bytes.into()).unwrap();
    let without = batches[0].project(&[0, 1, 3, 4, 5]).unwrap();
    let mut w = parquet::arrow::ArrowWriter::try_new(Vec::new(), without.schema(), None).unwrap();
    w.write(&without).unwrap();
    std::fs::write(&feedback, w.into_inner().unwrap()).unwrap();
    refused(&cut, "no `sign` column");
    refused(&dir.join("nowhere"), "neither a results directory");
    // A run that recorded nothing.
    let quiet = dir.join("quiet");
    let sweep = write(
        &dir,
        "quiet.toml",
        &ONE.replace("record_feedback = true\n", ""),
    );
    run_cpu(&sweep, &quiet);
    refused(&quiet, "record_feedback = true");
}

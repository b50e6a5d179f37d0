//! What successive halving saves: a tuned study run as its file says, and
//! again with every configuration run to the end (no rungs), on the fast
//! CPU backend, each with its trial-steps, wall time and its winners'
//! interquartile mean on their fresh trials; and on a GPU adapter, where
//! there is one, the host's time per rung decision (reading the curves so
//! far, ranking, stopping and writing).
//!
//! `cargo bench --bench tuning` measures `sweeps/trainers-tuned.toml` (about
//! a minute on 2 cores). `-- --test` (CI) measures `sweeps/tune-smoke.toml`
//! once: it shows the benchmark works and asserts nothing about speed.

use hfsweep::analysis::summary::{self, Summary};
use hfsweep::backend::{self, Backend};
use hfsweep::output::{read_table, Dataset, TRIALS};
use hfsweep::progress::Progress;
use hfsweep::run::{self, RunOptions};
use hfsweep::sweep::Sweep;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// One run of `sweep` into a fresh directory: its report, wall seconds and
/// the trial-steps its trials ran.
fn measure(sweep: &Sweep, backend: &dyn Backend, out: &Path) -> (run::RunReport, f64, u64) {
    let _ = std::fs::remove_dir_all(out);
    let opts = RunOptions::default();
    let began = Instant::now();
    let claim = run::claim(out, sweep, &opts).unwrap();
    let batch = opts.batch_size(backend, sweep);
    let stop = AtomicBool::new(false);
    let report = run::run(
        sweep,
        backend,
        claim,
        batch,
        true,
        &Progress::hidden(),
        &stop,
    )
    .unwrap();
    let seconds = began.elapsed().as_secs_f64();
    let steps = read_table(out, TRIALS)
        .unwrap()
        .iter()
        .map(|b| {
            let s: &arrow_array::UInt32Array = b
                .column_by_name("steps")
                .unwrap()
                .as_any()
                .downcast_ref()
                .unwrap();
            s.values().iter().map(|&x| u64::from(x)).sum::<u64>()
        })
        .sum();
    (report, seconds, steps)
}

/// Each tuned group's IQM of its winners' fresh trials.
fn winners(out: &Path) -> Vec<(String, f64)> {
    let summary: Summary =
        summary::summarize(&Dataset::open(out).unwrap(), summary::Options::default()).unwrap();
    let control = summary
        .groups
        .iter()
        .find(|g| g.control)
        .map(|g| g.name.clone())
        .unwrap();
    summary
        .groups
        .iter()
        .filter(|g| g.tune.is_some())
        .map(|g| {
            (
                g.name.clone(),
                summary
                    .versus(&[g.name.clone(), control.clone()])
                    .unwrap()
                    .overall
                    .iqm[0]
                    .0,
            )
        })
        .collect()
}

fn main() {
    hfsweep::backend::gpu::quiet_loader();
    let test = std::env::args().any(|a| a == "--test");
    let file = match test {
        true => "sweeps/tune-smoke.toml",
        false => "sweeps/trainers-tuned.toml",
    };
    let text = std::fs::read_to_string(file).unwrap();
    let tuned = Sweep::parse(&text, file).unwrap();
    // The same configurations, each run to the end: no rung but the last.
    let rungs = without_rungs(&text);
    let full = Sweep::parse(&rungs, &format!("{file} without rungs")).unwrap();
    let scratch = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let cpu = backend::cpu::Cpu {
        cutoff: backend::lazy::DEFAULT_CUTOFF,
    };
    println!("{file} on cpu:");
    let mut rows = Vec::new();
    for (name, sweep) in [
        ("successive halving", &tuned),
        ("every configuration to the end", &full),
    ] {
        let out = scratch.join(format!("bench-tuning-{}", name.len()));
        let (report, seconds, steps) = measure(sweep, &cpu, &out);
        let best: Vec<String> = winners(&out)
            .iter()
            .map(|(g, x)| format!("{g} {x:.4}"))
            .collect();
        println!(
            "  {name:<31} {steps:>11} trial-steps  {seconds:>7.2} s  ({} trials; winners' IQM: {})",
            report.trials,
            best.join(", ")
        );
        rows.push((steps, seconds));
    }
    println!(
        "  ratio                           {:>11.2}×             {:>7.2}×",
        rows[0].0 as f64 / rows[1].0 as f64,
        rows[0].1 / rows[1].1
    );
    match backend::gpu::Gpu::new(None, None) {
        Ok(gpu) => {
            let smoke = Sweep::load(Path::new("sweeps/tune-smoke.toml")).unwrap();
            let (report, seconds, _) = measure(&smoke, &gpu, &scratch.join("bench-tuning-gpu"));
            let d = report.decided;
            println!(
                "sweeps/tune-smoke.toml on {}: {seconds:.2} s; {} rung decisions, {:.2} ms each on the host",
                gpu.label(),
                d.rungs,
                1e3 * d.seconds / d.rungs.max(1) as f64
            );
        }
        Err(e) => println!("no GPU adapter ({e:#}): no rung decisions timed on one"),
    }
}

/// The sweep text with every `rungs = […]` line emptied.
fn without_rungs(text: &str) -> String {
    text.lines()
        .map(|l| match l.trim_start().starts_with("rungs =") {
            true => "rungs = []",
            false => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

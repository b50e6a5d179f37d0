//! The fast CPU backend with the multiply-adds the shaders write fused, as a
//! GPU driver may fuse them (`hfsweep check --fused`, src/model/fused.rs):
//! the reference's tolerances still hold, and the fusing is real. Built only
//! with `--features fused` (scripts/test runs it so).
#![cfg(feature = "fused")]

use hfsweep::backend::cpu::{Cpu, FusedCpu};
use hfsweep::backend::lazy::DEFAULT_CUTOFF;
use hfsweep::backend::run_in_batches;
use hfsweep::check::{self, Subject};
use hfsweep::sweep::Sweep;
use std::path::Path;

fn sweep(name: &str) -> Sweep {
    Sweep::load(Path::new(&format!("sweeps/{name}.toml"))).unwrap()
}

#[test]
fn the_check_passes_with_every_multiply_add_fused() {
    for name in ["smoke", "trainers-smoke", "people-smoke"] {
        let s = sweep(name);
        let fused = Subject::Cpu {
            cutoff: DEFAULT_CUTOFF,
            fused: true,
        };
        let report = check::check(&fused, &s, 8, 400).unwrap();
        assert!(report.passed, "{name}: {}", report.text);
        assert!(
            report.text.contains("multiply-adds fused"),
            "{}",
            report.text
        );
    }
}

#[test]
fn fusing_changes_the_last_bits_of_the_results() {
    let s = sweep("smoke");
    let cpu = Cpu {
        cutoff: DEFAULT_CUTOFF,
    };
    let plain = run_in_batches(&cpu, &s, &s.trials).unwrap();
    let fused = run_in_batches(&FusedCpu(cpu), &s, &s.trials).unwrap();
    let finals = |o: &[hfsweep::backend::TrialOutcome]| -> Vec<f64> {
        o.iter()
            .map(|t| t.final_error.expect("no smoke trial diverges"))
            .collect()
    };
    let (plain, fused) = (finals(&plain), finals(&fused));
    let differ = plain.iter().zip(&fused).filter(|(a, b)| a != b).count();
    assert!(differ > 0, "no trial's final error changed");
    // Within the statistical check's reach: the mean final errors agree.
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    let (a, b) = (mean(&plain), mean(&fused));
    assert!((a - b).abs() < 0.05 * a, "{a} vs {b}");
}

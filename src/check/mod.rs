//! `hfsweep check`: the GPU or the fast CPU backend against the CPU reference.
//!
//! - *one-step*: CPU states at several steps are copied into the GPU and both
//!   step once; every scalar and vector must agree within `ONE_STEP_TOL`. A
//!   wrong formula shows here however chaotic the run is later. Reference
//!   states go into the dense kernel, fast-CPU states into the lazy one.
//! - *lockstep*: the same trials from step 0 on both; the largest differences
//!   in θ, μ, σ, H and the weights are reported at checkpoints, with the first
//!   step beyond `LOCKSTEP_TOL`.
//! - *statistical*: whole runs on both; per cell the difference of mean final
//!   errors must lie within 3 combined standard errors, and a two-sample
//!   Kolmogorov–Smirnov test over all trials must not reject at 1 %.
//!
//! Why tolerances: every backend computes in f32 with the same Philox words
//! and the same polynomials for the normals, but WGSL allows FMA contraction
//! and bounds exp (σ) and sin (the target) only to a few ULP, and the fast
//! CPU backend sums the same terms in another order; the tile boundaries, the
//! reward threshold and the joint clamps can turn such last-bit differences
//! into O(1) differences after thousands of steps. So one step is compared
//! tightly, short horizons loosely, and whole runs statistically.

mod lockstep;
mod one_step;
mod statistical;

pub use lockstep::{lockstep, Copies, Subject};
pub use one_step::{one_step, one_step_lazy};
pub use statistical::{decisions, statistical};

use crate::backend::cpu::Cpu;
use crate::backend::dense::{dot, State};
use crate::backend::Backend;
use crate::model::Model;
use crate::sweep::{Sweep, Trial};
use rayon::prelude::*;
use std::fmt::Write;

/// One step from the same state: |gpu − cpu| ≤ tol · (1 + |cpu|).
pub const ONE_STEP_TOL: f32 = 1e-4;
/// Short horizons from step 0: the same bound on θ, μ, σ, H and every weight.
pub const LOCKSTEP_TOL: f32 = 1e-3;
/// The horizon the lockstep check decides on. Later checkpoints are reported
/// but not judged: a rounding difference that lands on a tile boundary, the
/// reward threshold or a feedback tie sends the two copies of a trial apart,
/// and that is the statistical check's to judge. The normals' ln, sin and cos
/// are the same polynomials on both sides, but σ's exp and the target's sin
/// are WGSL's own, bounded to a few ULP only, and an adapter may fuse
/// multiply-adds; so the horizon is short. (On lavapipe the paper sweep's
/// first step over the tolerance is 1 582.)
pub const LOCKSTEP_HORIZON: u32 = 20;
/// Why `--fused` cannot run in this build.
const NO_FUSED: &str =
    "check --fused needs a build with the `fused` feature: cargo build --release --features fused";

pub struct CheckReport {
    pub text: String,
    pub passed: bool,
}

/// Trials spread evenly through the sweep, `n` of them.
pub fn spread(sweep: &Sweep, n: usize) -> Vec<Trial> {
    let total = sweep.trials.len();
    let n = n.clamp(1, total);
    (0..n).map(|k| sweep.trials[k * total / n]).collect()
}

fn models(sweep: &Sweep, trials: &[Trial]) -> Vec<Model> {
    trials.par_iter().map(|t| sweep.model(t)).collect()
}

fn scaled(a: f32, b: f32) -> f32 {
    let d = (a - b).abs() / (1.0 + b.abs());
    if d.is_nan() {
        f32::INFINITY
    } else {
        d
    }
}

/// The largest scaled difference between two vectors, element by element.
fn largest(copy: &[f32], reference: &[f32]) -> f32 {
    copy.iter()
        .zip(reference)
        .map(|(&g, &c)| scaled(g, c))
        .fold(0.0, f32::max)
}

/// A table row: the step, then each value as `{:>9.2e}`.
fn row(step: u32, values: &[f32]) -> String {
    let cells: Vec<String> = values.iter().map(|v| format!("{v:>9.2e}")).collect();
    format!("  {step:>6}  {}", cells.join("  "))
}

/// A table header: `step`, then each column right-aligned as the rows are.
fn header(columns: &[&str]) -> String {
    let cells: Vec<String> = columns.iter().map(|c| format!("{c:>9}")).collect();
    format!("  {:>6}  {}", "step", cells.join("  "))
}

/// Largest differences between a copy and the reference state: θ, μ, σ, H,
/// and the weights (w_μ, w_σ, v back to back in `weights`, and the rule's
/// weights, `Rule::WEIGHTS`, in `rule`).
fn differences(model: &Model, cpu: &State, copy: &Snapshot) -> [f32; 5] {
    let n = model.layout.features;
    let g = |k: usize| &copy.vectors[k * n..(k + 1) * n];
    let weights = [&cpu.w_mu, &cpu.w_sigma, &cpu.v]
        .iter()
        .enumerate()
        .map(|(k, c)| largest(g(k), c))
        .fold(0.0f32, f32::max)
        .max(largest(&copy.rule, &model.agent.rule.own_weights(&cpu.own)));
    let mu = scaled(dot(g(0), &cpu.active), dot(&cpu.w_mu, &cpu.active));
    let sigma = scaled(
        model.agent.sigma(dot(g(1), &cpu.active)),
        model.agent.sigma(dot(&cpu.w_sigma, &cpu.active)),
    );
    [
        scaled(copy.theta, cpu.theta),
        mu,
        sigma,
        scaled(copy.human, cpu.human),
        weights,
    ]
}

/// The one-step checks' points, which must increase: the CPU side runs on
/// from each to the next.
fn increasing(points: &[u32]) -> std::slice::Iter<'_, u32> {
    assert!(
        points.windows(2).all(|w| w[0] < w[1]),
        "one-step points must increase: {points:?}"
    );
    points.iter()
}

/// What a backend's copy of one trial holds at a checkpoint.
pub struct Snapshot {
    pub theta: f32,
    pub human: f32,
    /// w_μ, w_σ and v back to back.
    pub vectors: Vec<f32>,
    /// The weights in the rule's own state (`AnyRule::own_weights`).
    pub rule: Vec<f32>,
    /// The active features of s_t.
    pub active: Vec<u32>,
}

/// The checks `hfsweep check` runs: on the GPU all three; on the fast CPU
/// backend lockstep and statistical (its state is not the reference's, so
/// there is no state to copy across for the one-step check).
pub fn check(
    subject: &Subject,
    sweep: &Sweep,
    trials: usize,
    steps: u32,
) -> anyhow::Result<CheckReport> {
    if let Subject::Cpu { fused: true, .. } = subject {
        if !cfg!(feature = "fused") {
            anyhow::bail!(NO_FUSED);
        }
    }
    let picked = spread(sweep, trials);
    let mut text = format!(
        "check `{}` on {} against cpu-ref\n\n",
        sweep.name,
        subject.name()
    );
    let mut passed = true;
    if let Subject::Gpu(gpu) = subject {
        let points = [0, 1, 10, 100, 1000, 5000];
        let (a, pa) = one_step(gpu, sweep, &picked, &points)?;
        let (l, pl) = one_step_lazy(gpu, sweep, &picked, &points)?;
        text += &a;
        text.push('\n');
        text += &l;
        text.push('\n');
        passed &= pa && pl;
    }
    let (b, pb) = lockstep(subject, sweep, &picked, steps)?;
    let (c, pc) = match subject {
        Subject::Gpu(gpu) => statistical(*gpu, sweep, &sweep.trials)?,
        Subject::Cpu { cutoff, fused } => {
            statistical(&*fast_cpu(*cutoff, *fused)?, sweep, &sweep.trials)?
        }
    };
    text += &b;
    text.push('\n');
    text += &c;
    passed &= pb && pc;
    if sweep.groups.iter().any(|g| g.tune.is_some()) {
        text.push('\n');
        text += &match subject {
            Subject::Gpu(gpu) => decisions(*gpu, sweep)?,
            Subject::Cpu { cutoff, fused } => decisions(&*fast_cpu(*cutoff, *fused)?, sweep)?,
        };
    }
    let _ = writeln!(
        text,
        "\n{}",
        if passed {
            "check passed"
        } else {
            "check FAILED"
        }
    );
    Ok(CheckReport { text, passed })
}

/// The fast CPU backend, its multiply-adds fused where `fused`.
fn fast_cpu(cutoff: f64, fused: bool) -> anyhow::Result<Box<dyn Backend>> {
    let cpu = Cpu { cutoff };
    match fused {
        false => Ok(Box::new(cpu)),
        #[cfg(feature = "fused")]
        true => Ok(Box::new(crate::backend::cpu::FusedCpu(cpu))),
        #[cfg(not(feature = "fused"))]
        true => anyhow::bail!(NO_FUSED),
    }
}

#[cfg(test)]
mod tests {
    use super::lockstep::checkpoints;

    #[test]
    fn checkpoints_are_log_spaced() {
        assert_eq!(checkpoints(100), vec![1, 2, 5, 10, 20, 50, 100]);
        assert_eq!(checkpoints(30), vec![1, 2, 5, 10, 20, 30]);
    }
}

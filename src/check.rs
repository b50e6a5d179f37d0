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

use crate::backend::cpu::Cpu;
use crate::backend::cpu_ref::CpuRef;
use crate::backend::dense::{dot, State};
use crate::backend::gpu::layout::{vectors, E_MU, E_SIGMA, E_V, V, VECTORS, W_MU, W_SIGMA};
use crate::backend::gpu::{Batch, Gpu, Initial};
use crate::backend::lazy::Lazy;
use crate::backend::trial::step_all;
use crate::backend::{run_in_batches, Backend, TrialOutcome};
use crate::model::Model;
use crate::output::stats::mean_sem;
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

/// The one-step check at each of `points` (increasing).
pub fn one_step(
    gpu: &Gpu,
    sweep: &Sweep,
    trials: &[Trial],
    points: &[u32],
) -> anyhow::Result<(String, bool)> {
    let models = models(sweep, trials);
    let mut text = String::from(
        "one-step (CPU states copied into the GPU's dense kernel, one step on both; scaled |Δ|):\n",
    );
    let _ = writeln!(
        text,
        "{}",
        header(&["θ", "μ", "σ", "H", "weights", "traces"])
    );
    let mut passed = true;
    // The reference runs on from one point to the next (`points` increase).
    let mut states: Vec<State> = models.iter().map(State::new).collect();
    let mut alive = vec![true; states.len()];
    let mut at = 0;
    for &t in increasing(points).filter(|&&t| t < sweep.steps) {
        step_all(&models, &mut states, &mut alive, at, t)?;
        let mut batch = gpu.upload(
            &models,
            Initial::from_states(&models, &states, t),
            sweep.steps,
            sweep.bin_steps,
        )?;
        gpu.advance(&mut batch, t + 1, &|_| ())?;
        let back = gpu.read_back(&batch)?;
        let vecs = gpu.read_vectors(&batch)?;
        let own = gpu.read_own(&batch, |k| states[k].own.len())?;
        let mut worst = [0.0f32; 6];
        let n = models[0].layout.features;
        step_all(&models, &mut states, &mut alive, t, t + 1)?;
        at = t + 1;
        for (i, (s, m)) in states
            .iter()
            .zip(&models)
            .enumerate()
            .filter(|(i, _)| alive[*i])
        {
            let g = &vecs[i * VECTORS * n..(i + 1) * VECTORS * n];
            let v = |k: usize| &g[k * n..(k + 1) * n];
            let copy = Snapshot {
                theta: back.states[i].theta,
                human: back.states[i].human,
                vectors: [v(W_MU), v(W_SIGMA), v(V)].concat(),
                rule: m.agent.rule.own_weights(&own[i]),
                active: Vec::new(),
            };
            let d = differences(m, s, &copy);
            // e_μ, e_σ, e_v and the rule's whole own state.
            let traces = vectors(s)
                .iter()
                .enumerate()
                .filter(|&(k, _)| [E_MU, E_SIGMA, E_V].contains(&k))
                .map(|(k, c)| largest(v(k), c))
                .fold(largest(&own[i], &s.own), f32::max);
            for (w, x) in worst.iter_mut().zip(d.iter().chain([&traces])) {
                *w = w.max(*x);
            }
        }
        let ok = worst.iter().all(|&w| w <= ONE_STEP_TOL);
        passed &= ok;
        let _ = writeln!(
            text,
            "{}  {}",
            row(t, &worst),
            if ok { "ok" } else { "FAIL" }
        );
    }
    let _ = writeln!(
        text,
        "  tolerance {ONE_STEP_TOL:.0e}: {}",
        if passed { "pass" } else { "FAIL" }
    );
    Ok((text, passed))
}

/// The one-step check of the lazy kernel: fast-CPU states at each of
/// `points` (increasing) copied into it (the same records and ring), one step on both;
/// θ, H, the weights and the traces must agree within `ONE_STEP_TOL`, and
/// every feature's last-active step exactly.
pub fn one_step_lazy(
    gpu: &Gpu,
    sweep: &Sweep,
    trials: &[Trial],
    points: &[u32],
) -> anyhow::Result<(String, bool)> {
    let models = models(sweep, trials);
    let mut text = String::from(
        "one-step, lazy kernel (fast-CPU states copied into it, one step on both; scaled |Δ|):\n",
    );
    let _ = writeln!(
        text,
        "{}  {:>7}",
        header(&["θ", "H", "weights", "traces"]),
        "τ≠"
    );
    let mut passed = true;
    let mut states: Vec<Lazy> = models
        .iter()
        .map(|m| Lazy::following(m, gpu.follow(sweep, &m.layout)))
        .collect();
    let mut alive = vec![true; states.len()];
    let mut at = 0;
    for &t in increasing(points).filter(|&&t| t < sweep.steps) {
        step_all(&models, &mut states, &mut alive, at, t)?;
        let mut batch =
            gpu.upload_lazy_states(&models, &states, t, sweep.steps, sweep.bin_steps)?;
        gpu.advance(&mut batch, t + 1, &|_| ())?;
        let back = gpu.read_back(&batch)?;
        let weights = gpu.read_lazy_weights(&batch, &models)?;
        let records = gpu.read_records(&batch)?;
        let own = gpu.read_own(&batch, |k| states[k].own.len())?;
        step_all(&models, &mut states, &mut alive, t, t + 1)?;
        at = t + 1;
        let mut worst = [0.0f32; 4];
        let mut other_tau = 0;
        for (i, (s, m)) in states
            .iter()
            .zip(&models)
            .enumerate()
            .filter(|(i, _)| alive[*i])
        {
            let n = m.layout.features;
            let rule = &m.agent.rule;
            let cpu_weights = [s.weights(m).concat(), rule.own_weights(&s.own)].concat();
            let gpu_weights = [
                &weights[i * 3 * n..(i + 1) * 3 * n],
                &rule.own_weights(&own[i]),
            ]
            .concat();
            let gpu_records = &records[i * n..(i + 1) * n];
            let d = [
                scaled(back.states[i].theta, s.theta),
                scaled(back.states[i].human, s.human),
                largest(&gpu_weights, &cpu_weights),
                gpu_records
                    .iter()
                    .zip(s.records())
                    .flat_map(|(g, c)| [scaled(g.e_mu, c.e_mu), scaled(g.e_sigma, c.e_sigma)])
                    .fold(largest(&own[i], &s.own), f32::max),
            ];
            other_tau += gpu_records
                .iter()
                .zip(s.records())
                .filter(|(g, c)| g.since() != c.since())
                .count();
            for (w, x) in worst.iter_mut().zip(d) {
                *w = w.max(x);
            }
        }
        let ok = worst.iter().all(|&w| w <= ONE_STEP_TOL) && other_tau == 0;
        passed &= ok;
        let verdict = if ok { "ok" } else { "FAIL" };
        let _ = writeln!(text, "{}  {other_tau:>7}  {verdict}", row(t, &worst));
    }
    let _ = writeln!(
        text,
        "  tolerance {ONE_STEP_TOL:.0e}, τ exact: {}",
        if passed { "pass" } else { "FAIL" }
    );
    Ok((text, passed))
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

/// A backend's copies of the trials, stepped from step 0 beside the reference.
pub trait Copies {
    fn advance(&mut self, to: u32) -> anyhow::Result<()>;
    fn snapshots(&self) -> anyhow::Result<Vec<Snapshot>>;
}

/// The trials resident on the GPU, in the lazy kernel that runs sweeps.
struct GpuCopies<'a> {
    gpu: &'a Gpu,
    models: &'a [Model],
    batch: Batch,
}

impl Copies for GpuCopies<'_> {
    fn advance(&mut self, to: u32) -> anyhow::Result<()> {
        self.gpu.advance(&mut self.batch, to, &|_| ())
    }

    fn snapshots(&self) -> anyhow::Result<Vec<Snapshot>> {
        let back = self.gpu.read_back(&self.batch)?;
        let weights = self.gpu.read_lazy_weights(&self.batch, self.models)?;
        let active = self.gpu.read_active(&self.batch)?;
        let n = self.models[0].layout.features;
        let own = self
            .gpu
            .read_own(&self.batch, |k| self.models[k].agent.rule.own_len(n))?;
        let trials = back.states.len();
        let (n3, m) = (weights.len() / trials, active.len() / trials);
        Ok(back
            .states
            .iter()
            .enumerate()
            .map(|(i, s)| Snapshot {
                theta: s.theta,
                human: s.human,
                vectors: weights[i * n3..(i + 1) * n3].to_vec(),
                rule: self.models[i].agent.rule.own_weights(&own[i]),
                active: active[i * m..(i + 1) * m].to_vec(),
            })
            .collect())
    }
}

/// The trials on the fast CPU backend.
struct LazyCopies<'a> {
    models: &'a [Model],
    fused: bool,
    states: Vec<Lazy>,
    alive: Vec<bool>,
    t: u32,
}

impl Copies for LazyCopies<'_> {
    fn advance(&mut self, to: u32) -> anyhow::Result<()> {
        if self.fused {
            self.advance_fused(to)?;
        } else {
            step_all(self.models, &mut self.states, &mut self.alive, self.t, to)?;
        }
        self.t = to;
        Ok(())
    }

    fn snapshots(&self) -> anyhow::Result<Vec<Snapshot>> {
        Ok(self
            .states
            .iter()
            .zip(self.models)
            .map(|(s, m)| Snapshot {
                theta: s.theta,
                human: s.human,
                vectors: s.weights(m).concat(),
                rule: m.agent.rule.own_weights(&s.own),
                active: s.active().to_vec(),
            })
            .collect())
    }
}

impl LazyCopies<'_> {
    #[cfg(feature = "fused")]
    fn advance_fused(&mut self, to: u32) -> anyhow::Result<()> {
        let mut fused: Vec<_> = self
            .states
            .iter_mut()
            .map(crate::backend::cpu::Fused)
            .collect();
        step_all(self.models, &mut fused, &mut self.alive, self.t, to)
    }

    #[cfg(not(feature = "fused"))]
    fn advance_fused(&mut self, _to: u32) -> anyhow::Result<()> {
        anyhow::bail!(NO_FUSED)
    }
}

/// Why `--fused` cannot run in this build.
const NO_FUSED: &str =
    "check --fused needs a build with the `fused` feature: cargo build --release --features fused";

/// Which backend the check compares with the reference.
pub enum Subject<'a> {
    Gpu(&'a Gpu),
    /// The fast CPU backend; `fused`: with the multiply-adds the shaders
    /// write fused, as a GPU driver may (`model::fused`, a build with the
    /// `fused` feature).
    Cpu {
        cutoff: f64,
        fused: bool,
    },
}

impl Subject<'_> {
    fn name(&self) -> String {
        match self {
            Subject::Gpu(g) => g.label(),
            Subject::Cpu { fused: false, .. } => "cpu".into(),
            Subject::Cpu { fused: true, .. } => "cpu, its multiply-adds fused".into(),
        }
    }

    fn copies<'m>(
        &'m self,
        sweep: &Sweep,
        models: &'m [Model],
    ) -> anyhow::Result<Box<dyn Copies + 'm>> {
        Ok(match self {
            Subject::Gpu(gpu) => Box::new(GpuCopies {
                gpu,
                models,
                batch: gpu.upload_lazy(
                    models,
                    sweep.steps,
                    sweep.bin_steps,
                    gpu.follow(sweep, &models[0].layout),
                )?,
            }),
            Subject::Cpu { cutoff, fused } => Box::new(LazyCopies {
                models,
                fused: *fused,
                states: models
                    .iter()
                    .map(|m| Lazy::new(m, *cutoff, sweep.steps))
                    .collect(),
                alive: vec![true; models.len()],
                t: 0,
            }),
        })
    }
}

/// The same trials from step 0 on the reference and on another backend.
struct Pair<'m> {
    models: &'m [Model],
    copies: Box<dyn Copies + 'm>,
    states: Vec<State>,
    alive: Vec<bool>,
    t: u32,
}

impl<'m> Pair<'m> {
    fn new(subject: &'m Subject, sweep: &Sweep, models: &'m [Model]) -> anyhow::Result<Pair<'m>> {
        Ok(Pair {
            models,
            copies: subject.copies(sweep, models)?,
            states: models.iter().map(State::new).collect(),
            alive: vec![true; models.len()],
            t: 0,
        })
    }

    fn advance(&mut self, to: u32) -> anyhow::Result<()> {
        self.copies.advance(to)?;
        step_all(self.models, &mut self.states, &mut self.alive, self.t, to)?;
        self.t = to;
        Ok(())
    }

    /// The largest differences over the trials still running, and how many
    /// of them have other active tiles than the reference.
    fn compare(&self) -> anyhow::Result<([f32; 5], usize)> {
        let copies = self.copies.snapshots()?;
        let mut worst = [0.0f32; 5];
        let mut other_tiles = 0;
        for (i, ((s, model), c)) in self.states.iter().zip(self.models).zip(&copies).enumerate() {
            if !self.alive[i] {
                continue;
            }
            let d = differences(model, s, c);
            for (w, x) in worst.iter_mut().zip(d) {
                *w = w.max(x);
            }
            other_tiles += usize::from(c.active != s.active);
        }
        Ok((worst, other_tiles))
    }
}

/// The lockstep check over the first `steps` steps, at checkpoints 1, 2, 5,
/// 10, 20, 50, …; where a checkpoint first exceeds the tolerance, the run is
/// repeated and compared step by step since the previous checkpoint, to name
/// the first step over it.
pub fn lockstep(
    subject: &Subject,
    sweep: &Sweep,
    trials: &[Trial],
    steps: u32,
) -> anyhow::Result<(String, bool)> {
    let models = models(sweep, trials);
    let mut pair = Pair::new(subject, sweep, &models)?;
    let steps = steps.min(sweep.steps);
    let mut text = format!(
        "lockstep ({} trials from step 0; largest scaled |Δ| at each checkpoint, and trials\n  whose active tiles differ):\n",
        trials.len()
    );
    let _ = writeln!(
        text,
        "{}  {:>7}",
        header(&["θ", "μ", "σ", "H", "weights"]),
        "tiles≠"
    );
    let over = |w: &[f32; 5]| w.iter().any(|&w| w > LOCKSTEP_TOL);
    let mut first_over = None;
    let mut last_within = 0;
    for checkpoint in checkpoints(steps) {
        pair.advance(checkpoint)?;
        let (worst, other_tiles) = pair.compare()?;
        if over(&worst) && first_over.is_none() {
            first_over = Some(checkpoint);
        }
        if first_over.is_none() {
            last_within = checkpoint;
        }
        let mark = if over(&worst) { "  over" } else { "" };
        let _ = writeln!(text, "{}  {other_tiles:>7}{mark}", row(checkpoint, &worst));
    }
    let first = match first_over {
        None => None,
        Some(c) => {
            let mut replay = Pair::new(subject, sweep, &models)?;
            replay.advance(last_within)?;
            let mut first = c;
            for t in last_within + 1..=c {
                replay.advance(t)?;
                if over(&replay.compare()?.0) {
                    first = t;
                    break;
                }
            }
            Some(first)
        }
    };
    let passed = first.is_none_or(|f| f > LOCKSTEP_HORIZON);
    let verdict = if passed { "pass" } else { "FAIL" };
    let first = match first {
        None => format!("no trial over it in {steps} steps"),
        Some(f) => format!("first exceeded at step {f}"),
    };
    let _ = writeln!(text, "  tolerance {LOCKSTEP_TOL:.0e} over the first {LOCKSTEP_HORIZON} steps: {verdict} ({first})");
    Ok((text, passed))
}

fn checkpoints(steps: u32) -> Vec<u32> {
    let mut c: Vec<u32> = (0..10)
        .flat_map(|e| [1, 2, 5].map(|m| m * 10u32.pow(e)))
        .take_while(|&x| x < steps)
        .collect();
    c.push(steps);
    c
}

/// Whole runs on `backend` and on the reference, compared per cell and over all trials.
pub fn statistical(
    backend: &dyn Backend,
    sweep: &Sweep,
    trials: &[Trial],
) -> anyhow::Result<(String, bool)> {
    let gpu_out = run_in_batches(backend, sweep, trials)?;
    let cpu_out = run_in_batches(&CpuRef, sweep, trials)?;
    let mut text = format!(
        "statistical ({} trials × {} steps on both; final error per cell):\n",
        trials.len(),
        sweep.steps
    );
    let _ = writeln!(
        text,
        "  {:>5}  {:>10}  {:>10}  {:>10}  {:>10}  {:>9}",
        "cell", "ref mean", "mean", "|Δ|", "3·SE", ""
    );
    let mut passed = true;
    let mut cells: Vec<u32> = trials.iter().map(|t| t.cell).collect();
    cells.dedup();
    let finals = |o: &[TrialOutcome], cell: u32| -> Vec<f64> {
        trials
            .iter()
            .zip(o)
            .filter(|(t, _)| t.cell == cell)
            .filter_map(|(_, o)| o.final_error)
            .collect()
    };
    for cell in cells {
        let (c, g) = (finals(&cpu_out, cell), finals(&gpu_out, cell));
        let ((cm, cs), (gm, gs)) = (mean_sem(&c), mean_sem(&g));
        let (Some(cm), Some(gm)) = (cm, gm) else {
            continue;
        };
        let bound = 3.0 * (cs.unwrap_or(0.0).powi(2) + gs.unwrap_or(0.0).powi(2)).sqrt();
        let ok = (cm - gm).abs() <= bound.max(1e-9);
        passed &= ok;
        let _ = writeln!(
            text,
            "  {cell:>5}  {cm:>10.5}  {gm:>10.5}  {:>10.2e}  {bound:>10.2e}  {:>9}",
            (cm - gm).abs(),
            if ok { "ok" } else { "FAIL" }
        );
    }
    let all = |o: &[TrialOutcome]| -> Vec<f64> { o.iter().filter_map(|o| o.final_error).collect() };
    let (d, p) = ks_two_sample(&all(&cpu_out), &all(&gpu_out));
    let ks_ok = p >= 0.01;
    passed &= ks_ok;
    let div = |o: &[TrialOutcome]| o.iter().filter(|o| o.diverged).count();
    let _ = writeln!(
        text,
        "  diverged: ref {}, {} {}",
        div(&cpu_out),
        backend.name(),
        div(&gpu_out)
    );
    let _ = writeln!(
        text,
        "  Kolmogorov–Smirnov over all trials: D = {d:.4}, p = {p:.3} {}",
        if ks_ok { "ok" } else { "FAIL" }
    );
    Ok((text, passed))
}

/// A tuned sweep's searches run on `backend` and on the reference, each as
/// `hfsweep run` runs them (into a scratch directory, removed after), and
/// their decisions compared rung by rung: which configurations each kept.
/// Reported, not judged: where two configurations' objectives lie closer
/// than the backends' tolerance, amplified by a chaotic landscape, the two
/// may keep different ones (docs/TUNING.md).
pub fn decisions(backend: &dyn Backend, sweep: &Sweep) -> anyhow::Result<String> {
    let tuned = sweep.only(|c| c.tuned.is_some());
    let ours = ladder(backend, &tuned)?;
    let theirs: std::collections::HashMap<_, _> = ladder(&CpuRef, &tuned)?
        .into_iter()
        .map(|r| ((r.group.clone(), r.condition.clone(), r.steps), r))
        .collect();
    let kept = |r: &crate::output::manifest::Rung| {
        let mut k: Vec<u32> = r.ranked[..r.kept].iter().map(|x| x.0).collect();
        k.sort_unstable();
        k
    };
    let (mut alike, mut flipped, mut winners) = (0, 0, 0);
    let mut closest = f64::INFINITY;
    for r in &ours {
        let Some(t) = theirs.get(&(r.group.clone(), r.condition.clone(), r.steps)) else {
            // A rung the reference never reached: an earlier one differed.
            continue;
        };
        if kept(r) == kept(t) {
            alike += 1;
            continue;
        }
        flipped += 1;
        winners += usize::from(r.steps == sweep.steps);
        // How close the configurations on either side of the cut were (a
        // diverged one, ranked last, has no objective).
        if let (Some(a), Some(b)) = (
            r.ranked[r.kept - 1].1,
            r.ranked.get(r.kept).and_then(|x| x.1),
        ) {
            closest = closest.min((b - a).abs());
        }
    }
    let mut text = format!(
        "decisions (the tuned searches run on both, {} rungs compared):\n  decided alike: {alike}; differently: {flipped} ({} at the last rung)\n",
        alike + flipped,
        crate::output::plural(winners, "winner")
    );
    if flipped > 0 {
        let _ = writeln!(
            text,
            "  the closest objectives on either side of a differing cut: {closest:.2e} apart; the backends agree to a tolerance, which a chaotic landscape amplifies (docs/TUNING.md)"
        );
    }
    Ok(text)
}

/// The tuned sweep `sweep` run on `backend` into a scratch directory; its
/// ladder.
fn ladder(
    backend: &dyn Backend,
    sweep: &Sweep,
) -> anyhow::Result<Vec<crate::output::manifest::Rung>> {
    static RUNS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let out = std::env::temp_dir().join(format!("hfsweep-check-{}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let ran = (|| {
        let opts = crate::run::RunOptions {
            trace_cutoff: backend.trace_cutoff(),
            ..Default::default()
        };
        let claim = crate::run::claim(&out, sweep, &opts)?;
        let batch = opts.batch_size(backend, sweep);
        let stop = std::sync::atomic::AtomicBool::new(false);
        let progress = crate::progress::Progress::hidden();
        crate::run::run(sweep, backend, claim, batch, true, &progress, &stop)?;
        let manifest = crate::output::manifest::Manifest::load(&out, None)?;
        anyhow::Ok(manifest.map(|m| m.ladder).unwrap_or_default())
    })();
    let _ = std::fs::remove_dir_all(&out);
    ran
}

/// The two-sample Kolmogorov–Smirnov statistic and its asymptotic p-value.
pub fn ks_two_sample(a: &[f64], b: &[f64]) -> (f64, f64) {
    if a.is_empty() || b.is_empty() {
        return (0.0, 1.0);
    }
    let mut a = a.to_vec();
    let mut b = b.to_vec();
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let (mut i, mut j, mut d) = (0, 0, 0.0f64);
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        d = d.max((i as f64 / a.len() as f64 - j as f64 / b.len() as f64).abs());
    }
    let ne = (a.len() * b.len()) as f64 / (a.len() + b.len()) as f64;
    let lambda = (ne.sqrt() + 0.12 + 0.11 / ne.sqrt()) * d;
    // Q_KS(λ) = 2 Σ (−1)^{k−1} exp(−2k²λ²).
    let p: f64 = if lambda < 1e-3 {
        1.0
    } else {
        (1..=100)
            .map(|k| {
                let k = k as f64;
                2.0 * (-1f64).powf(k - 1.0) * (-2.0 * k * k * lambda * lambda).exp()
            })
            .sum()
    };
    (d, p.clamp(0.0, 1.0))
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
    use super::*;

    #[test]
    fn ks_distinguishes() {
        let a: Vec<f64> = (0..200).map(|i| i as f64 / 200.0).collect();
        let shifted: Vec<f64> = a.iter().map(|x| x + 0.5).collect();
        assert!(ks_two_sample(&a, &a).1 > 0.99);
        assert!(ks_two_sample(&a, &shifted).1 < 1e-6);
    }

    #[test]
    fn checkpoints_are_log_spaced() {
        assert_eq!(checkpoints(100), vec![1, 2, 5, 10, 20, 50, 100]);
        assert_eq!(checkpoints(30), vec![1, 2, 5, 10, 20, 30]);
    }
}

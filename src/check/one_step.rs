//! The one-step checks: CPU states copied into a GPU kernel, one step on
//! both, every scalar and vector within `ONE_STEP_TOL`. One loop serves
//! both kernels; each says what it copies and what it compares (`Kernel`).

use super::{
    differences, header, increasing, largest, models, row, scaled, Snapshot, ONE_STEP_TOL,
};
use crate::backend::dense::State;
use crate::backend::gpu::layout::{vectors, E_MU, E_SIGMA, E_V, V, VECTORS, W_MU, W_SIGMA};
use crate::backend::gpu::{Gpu, Initial, Readback};
use crate::backend::lazy::{Lazy, Record};
use crate::backend::trial::{step_all, Stepper};
use crate::model::Model;
use crate::sweep::{Sweep, Trial};
use std::fmt::Write;

/// What a one-step check of one kernel copies and compares.
trait Kernel {
    /// The CPU state the kernel's trials start from.
    type State: Stepper + Send;
    /// What the GPU holds after its step, beyond every kernel's scalars.
    type Read;
    const TITLE: &'static str;
    const COLUMNS: &'static [&'static str];
    /// Whether the check also counts features whose last-active step τ
    /// differs, which must agree exactly.
    const EXACT_TAU: bool;

    fn start(gpu: &Gpu, sweep: &Sweep, model: &Model) -> Self::State;
    fn own(state: &Self::State) -> &[f32];
    fn upload(
        gpu: &Gpu,
        sweep: &Sweep,
        models: &[Model],
        states: &[Self::State],
        t: u32,
    ) -> anyhow::Result<crate::backend::gpu::Batch>;
    fn read(
        gpu: &Gpu,
        batch: &crate::backend::gpu::Batch,
        models: &[Model],
    ) -> anyhow::Result<Self::Read>;
    /// Trial `i`'s scaled differences, one per column, and its features
    /// whose τ differs, from the GPU's `back`, `read` and `own` and the
    /// CPU's state after the same step.
    fn compare(
        i: usize,
        model: &Model,
        cpu: &Self::State,
        back: &Readback,
        read: &Self::Read,
        own: &[f32],
    ) -> (Vec<f32>, usize);
}

/// The dense kernel: the reference's states, its vectors compared.
struct Dense;

impl Kernel for Dense {
    type State = State;
    type Read = Vec<f32>;
    const TITLE: &'static str =
        "one-step (CPU states copied into the GPU's dense kernel, one step on both; scaled |Δ|)";
    const COLUMNS: &'static [&'static str] = &["θ", "μ", "σ", "H", "weights", "traces"];
    const EXACT_TAU: bool = false;

    fn start(_gpu: &Gpu, _sweep: &Sweep, model: &Model) -> State {
        State::new(model)
    }

    fn own(state: &State) -> &[f32] {
        &state.own
    }

    fn upload(
        gpu: &Gpu,
        sweep: &Sweep,
        models: &[Model],
        states: &[State],
        t: u32,
    ) -> anyhow::Result<crate::backend::gpu::Batch> {
        let initial = Initial::from_states(models, states, t);
        gpu.upload(models, initial, sweep.steps, sweep.bin_steps)
    }

    fn read(
        gpu: &Gpu,
        batch: &crate::backend::gpu::Batch,
        _models: &[Model],
    ) -> anyhow::Result<Vec<f32>> {
        gpu.read_vectors(batch)
    }

    fn compare(
        i: usize,
        model: &Model,
        cpu: &State,
        back: &Readback,
        vecs: &Self::Read,
        own: &[f32],
    ) -> (Vec<f32>, usize) {
        let n = model.layout.features;
        let g = &vecs[i * VECTORS * n..(i + 1) * VECTORS * n];
        let v = |k: usize| &g[k * n..(k + 1) * n];
        let copy = Snapshot {
            theta: back.states[i].theta,
            human: back.states[i].human,
            vectors: [v(W_MU), v(W_SIGMA), v(V)].concat(),
            rule: model.agent.rule.own_weights(own),
            active: Vec::new(),
        };
        let d = differences(model, cpu, &copy);
        // e_μ, e_σ, e_v and the rule's whole own state.
        let traces = vectors(cpu)
            .iter()
            .enumerate()
            .filter(|&(k, _)| [E_MU, E_SIGMA, E_V].contains(&k))
            .map(|(k, c)| largest(v(k), c))
            .fold(largest(own, &cpu.own), f32::max);
        (d.iter().copied().chain([traces]).collect(), 0)
    }
}

/// The lazy kernel: the fast CPU backend's states (the same records and
/// ring), its weights, traces and each feature's τ compared.
struct LazyKernel;

impl Kernel for LazyKernel {
    type State = Lazy;
    /// The weights, and the records.
    type Read = (Vec<f32>, Vec<Record>);
    const TITLE: &'static str =
        "one-step, lazy kernel (fast-CPU states copied into it, one step on both; scaled |Δ|)";
    const COLUMNS: &'static [&'static str] = &["θ", "H", "weights", "traces"];
    const EXACT_TAU: bool = true;

    fn start(gpu: &Gpu, sweep: &Sweep, model: &Model) -> Lazy {
        Lazy::following(model, gpu.follow(sweep, &model.layout))
    }

    fn own(state: &Lazy) -> &[f32] {
        &state.own
    }

    fn upload(
        gpu: &Gpu,
        sweep: &Sweep,
        models: &[Model],
        states: &[Lazy],
        t: u32,
    ) -> anyhow::Result<crate::backend::gpu::Batch> {
        gpu.upload_lazy_states(models, states, t, sweep.steps, sweep.bin_steps)
    }

    fn read(
        gpu: &Gpu,
        batch: &crate::backend::gpu::Batch,
        models: &[Model],
    ) -> anyhow::Result<Self::Read> {
        Ok((
            gpu.read_lazy_weights(batch, models)?,
            gpu.read_records(batch)?,
        ))
    }

    fn compare(
        i: usize,
        model: &Model,
        cpu: &Lazy,
        back: &Readback,
        (weights, records): &Self::Read,
        own: &[f32],
    ) -> (Vec<f32>, usize) {
        let n = model.layout.features;
        let rule = &model.agent.rule;
        let cpu_weights = [cpu.weights(model).concat(), rule.own_weights(&cpu.own)].concat();
        let gpu_weights = [&weights[i * 3 * n..(i + 1) * 3 * n], &rule.own_weights(own)].concat();
        let gpu_records = &records[i * n..(i + 1) * n];
        let d = vec![
            scaled(back.states[i].theta, cpu.theta),
            scaled(back.states[i].human, cpu.human),
            largest(&gpu_weights, &cpu_weights),
            gpu_records
                .iter()
                .zip(cpu.records())
                .flat_map(|(g, c)| [scaled(g.e_mu, c.e_mu), scaled(g.e_sigma, c.e_sigma)])
                .fold(largest(own, &cpu.own), f32::max),
        ];
        let other_tau = gpu_records
            .iter()
            .zip(cpu.records())
            .filter(|(g, c)| g.since() != c.since())
            .count();
        (d, other_tau)
    }
}

/// The dense kernel's one-step check at each of `points` (increasing).
pub fn one_step(
    gpu: &Gpu,
    sweep: &Sweep,
    trials: &[Trial],
    points: &[u32],
) -> anyhow::Result<(String, bool)> {
    check::<Dense>(gpu, sweep, trials, points)
}

/// The lazy kernel's one-step check at each of `points` (increasing): θ,
/// H, the weights and the traces within `ONE_STEP_TOL`, and every
/// feature's last-active step exactly.
pub fn one_step_lazy(
    gpu: &Gpu,
    sweep: &Sweep,
    trials: &[Trial],
    points: &[u32],
) -> anyhow::Result<(String, bool)> {
    check::<LazyKernel>(gpu, sweep, trials, points)
}

/// The check of kernel `K`: the CPU runs on from one point to the next
/// (`points` increase); at each, its states are copied into the kernel and
/// both take one step.
fn check<K: Kernel>(
    gpu: &Gpu,
    sweep: &Sweep,
    trials: &[Trial],
    points: &[u32],
) -> anyhow::Result<(String, bool)> {
    let models = models(sweep, trials);
    let mut text = format!("{}:\n", K::TITLE);
    let tau_column = if K::EXACT_TAU {
        format!("  {:>7}", "τ≠")
    } else {
        String::new()
    };
    let _ = writeln!(text, "{}{tau_column}", header(K::COLUMNS));
    let mut passed = true;
    let mut states: Vec<K::State> = models.iter().map(|m| K::start(gpu, sweep, m)).collect();
    let mut alive = vec![true; states.len()];
    let mut at = 0;
    for &t in increasing(points).filter(|&&t| t < sweep.steps) {
        step_all(&models, &mut states, &mut alive, at, t)?;
        let mut batch = K::upload(gpu, sweep, &models, &states, t)?;
        gpu.advance(&mut batch, t + 1, &|_| ())?;
        let back = gpu.read_back(&batch)?;
        let read = K::read(gpu, &batch, &models)?;
        let own = gpu.read_own(&batch, |k| K::own(&states[k]).len())?;
        step_all(&models, &mut states, &mut alive, t, t + 1)?;
        at = t + 1;
        let mut worst = vec![0.0f32; K::COLUMNS.len()];
        let mut other_tau = 0;
        for (i, (s, m)) in states
            .iter()
            .zip(&models)
            .enumerate()
            .filter(|(i, _)| alive[*i])
        {
            let (d, tau) = K::compare(i, m, s, &back, &read, &own[i]);
            other_tau += tau;
            for (w, x) in worst.iter_mut().zip(d) {
                *w = w.max(x);
            }
        }
        let ok = worst.iter().all(|&w| w <= ONE_STEP_TOL) && other_tau == 0;
        passed &= ok;
        let tau = if K::EXACT_TAU {
            format!("  {other_tau:>7}")
        } else {
            String::new()
        };
        let verdict = if ok { "ok" } else { "FAIL" };
        let _ = writeln!(text, "{}{tau}  {verdict}", row(t, &worst));
    }
    let exact = if K::EXACT_TAU { ", τ exact" } else { "" };
    let _ = writeln!(
        text,
        "  tolerance {ONE_STEP_TOL:.0e}{exact}: {}",
        if passed { "pass" } else { "FAIL" }
    );
    Ok((text, passed))
}

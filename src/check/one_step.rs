//! The one-step checks: CPU states copied into a GPU kernel, one step on
//! both, every scalar and vector within `ONE_STEP_TOL`.

use super::{
    differences, header, increasing, largest, models, row, scaled, Snapshot, ONE_STEP_TOL,
};
use crate::backend::dense::State;
use crate::backend::gpu::layout::{vectors, E_MU, E_SIGMA, E_V, V, VECTORS, W_MU, W_SIGMA};
use crate::backend::gpu::{Gpu, Initial};
use crate::backend::lazy::Lazy;
use crate::backend::trial::step_all;
use crate::sweep::{Sweep, Trial};
use std::fmt::Write;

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

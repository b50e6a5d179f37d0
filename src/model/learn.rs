//! MODEL.md §4.3–6: the TD error and the per-feature updates of the traces
//! and weights, with TRAINERS.md §B's COACH traces and TAMER's estimate,
//! stated once for every CPU backend (shaders/learn.wgsl is their mirror for
//! both GPU kernels). The dense reference applies the
//! updates to every feature, the lazy method to the features of s_t and in
//! closed form to the others; they differ in which features they visit,
//! never in this arithmetic.

use super::agent::Agent;

/// §4.3: δ = r + γ·vᵀx(s_{t+1}) − vᵀx(s_t), with r = r_{t+1} plus what the
/// feedback adds to it (`shaping`: H_{t+1}, Ĥ(s_t, a_t) or 0, TRAINERS.md §C).
#[inline(always)]
pub fn td_error(mdp_reward: f32, shaping: f32, gamma: f32, v_next: f32, v_now: f32) -> f32 {
    mdp_reward + shaping + gamma * v_next - v_now
}

/// What §4.4–6 apply to every feature at one step: each weight's step α·δ,
/// and the actor traces' gradients a − μ and (a − μ)² − σ²; for COACH, the
/// step α_c·β·h_{t+1} of w_μ and w_σ along z_μ and z_σ.
#[derive(Clone, Copy, Debug)]
pub struct Update {
    pub delta: f32,
    pub step_v: f32,
    pub step_mu: f32,
    pub step_sigma: f32,
    pub deviation: f32,
    pub spread: f32,
    pub step_coach: f32,
}

impl Update {
    /// `feedback` is h_{t+1}, the feedback received after the step.
    #[inline(always)]
    pub fn new(
        agent: &Agent,
        delta: f32,
        action: f32,
        mu: f32,
        sigma: f32,
        feedback: f32,
    ) -> Update {
        let deviation = action - mu;
        Update {
            delta,
            step_v: agent.alpha_v * delta,
            step_mu: agent.alpha_mu * delta,
            step_sigma: agent.alpha_sigma * delta,
            deviation,
            spread: deviation * deviation - sigma * sigma,
            step_coach: agent.coach_step * feedback,
        }
    }
}

/// §4.4: e_v ← min(1, λ_v·γ·e_v + x), for one feature.
#[inline(always)]
pub fn critic_trace(critic_decay: f32, e_v: f32, x: f32) -> f32 {
    (critic_decay * e_v + x).min(1.0)
}

/// §4.5–6: e ← λ_w·e + g·x, g the trace's gradient, for one feature; with
/// λ_c for COACH's z_μ and z_σ (TRAINERS.md §B), which share e's gradients.
#[inline(always)]
pub fn actor_trace(lambda_w: f32, e: f32, gradient: f32, x: f32) -> f32 {
    lambda_w * e + gradient * x
}

/// §4.4–6: w ← w + α·δ·e, for one feature, `step` = α·δ; and COACH's
/// w ← w + α_c·β·h·z, `step` = α_c·β·h.
#[inline(always)]
pub fn weight(w: f32, step: f32, e: f32) -> f32 {
    w + step * e
}

/// TRAINERS.md §B `tamer`: Ĥ(s, a) = (uᵀx(s))·â.
#[inline(always)]
pub fn tamer_estimate(u_x: f32, applied: f32) -> f32 {
    u_x * applied
}

/// TAMER's step of u at every feature of s_k, for feedback h credited to
/// step k: α_T·c·(β·h − Ĥ(s_k, a_k))·â_k.
#[inline(always)]
pub fn tamer_step(agent: &Agent, h: f32, estimate: f32, applied: f32) -> f32 {
    agent.tamer_rate * (agent.tamer_scale * h - estimate) * applied
}

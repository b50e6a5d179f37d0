//! MODEL.md §4.3–6: the TD error and the per-feature updates of the traces
//! and weights, stated once for every CPU backend and for the rules' own
//! updates (shaders/learn.wgsl is their mirror for both GPU kernels). The
//! dense reference applies the
//! updates to every feature, the lazy method to the features of s_t and in
//! closed form to the others; they differ in which features they visit,
//! never in this arithmetic.

use super::fused::mad;

/// §4.3: δ = r + γ·vᵀx(s_{t+1}) − vᵀx(s_t), with r = r_{t+1} plus what the
/// feedback adds to it (`shaping`, the rule's: TRAINERS.md §B–C).
#[inline(always)]
pub fn td_error(mdp_reward: f32, shaping: f32, gamma: f32, v_next: f32, v_now: f32) -> f32 {
    mad(gamma, v_next, mdp_reward + shaping) - v_now
}

/// What §4.4–6 apply to every feature at one step: each weight's step α·δ,
/// and the actor traces' gradients a − μ and (a − μ)² − σ²; and the rule's
/// step along its own traces (`Rule::step`).
#[derive(Clone, Copy, Debug)]
pub struct Update {
    pub delta: f32,
    pub step_v: f32,
    pub step_mu: f32,
    pub step_sigma: f32,
    pub deviation: f32,
    pub spread: f32,
    pub step_rule: f32,
}

/// §4.4: e_v ← min(1, λ_v·γ·e_v + x), for one feature.
#[inline(always)]
pub fn critic_trace(critic_decay: f32, e_v: f32, x: f32) -> f32 {
    mad(critic_decay, e_v, x).min(1.0)
}

/// §4.5–6: e ← λ_w·e + g·x, g the trace's gradient, for one feature (a
/// rule's traces decay by their own λ).
#[inline(always)]
pub fn actor_trace(lambda_w: f32, e: f32, gradient: f32, x: f32) -> f32 {
    mad(lambda_w, e, gradient * x)
}

/// §4.4–6: w ← w + α·δ·e, for one feature, `step` = α·δ (or a rule's step).
#[inline(always)]
pub fn weight(w: f32, step: f32, e: f32) -> f32 {
    mad(step, e, w)
}

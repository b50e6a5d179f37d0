//! TRAINERS.md §B `coach`: the feedback as the actor's advantage. Each
//! feature keeps two traces of its own, z_μ and z_σ, with the actor's
//! gradients and decay λ_c, and w moves by α_c·β·h along them; nothing is
//! added to the reward. Mirrored by shaders/rules/coach.wgsl.

use super::Rule;
use crate::model::feedback::Trainer;
use crate::model::learn::{self, Update};
use crate::model::params::Params;

#[derive(Clone, Debug)]
pub struct Coach {
    /// λ_c.
    pub lambda: f32,
    /// α_c·β, the step of w by z per unit of feedback, α_c = alpha_coach / m.
    pub step: f32,
}

impl Rule for Coach {
    const NAME: &'static str = "coach";
    /// (z_μ, z_σ).
    const WIDTH: usize = 2;

    fn new(p: &Params, m: f32) -> Coach {
        Coach {
            lambda: p.coach_lambda,
            step: p.alpha_coach / m * p.feedback_scale,
        }
    }

    fn pack(&self) -> [f32; 4] {
        [self.lambda, self.step, 0.0, 0.0]
    }

    fn decay(&self) -> f32 {
        self.lambda
    }

    #[inline(always)]
    fn shaping(&self, _: &Trainer, _: f32, _: f32, _: f32, _: f32) -> [f32; 2] {
        [0.0; 2]
    }

    #[inline(always)]
    fn step(&self, feedback: f32) -> f32 {
        self.step * feedback
    }

    /// z ← λ_c·z + g·x with the actor's gradients g, then w ← w + α_c·β·h·z.
    #[inline(always)]
    fn learn(&self, z: &mut [f32], w: &mut [f32; 2], u: &Update, x: f32) {
        z[0] = learn::actor_trace(self.lambda, z[0], u.deviation, x);
        w[0] = learn::weight(w[0], u.step_rule, z[0]);
        z[1] = learn::actor_trace(self.lambda, z[1], u.spread, x);
        w[1] = learn::weight(w[1], u.step_rule, z[1]);
    }

    /// w moves by α_c·β·z(τ)·A_h(τ, s).
    #[inline(always)]
    fn fold(&self, z: &[f32], a_h: f32, w: &mut [f32; 3]) {
        w[0] += self.step * z[0] * a_h;
        w[1] += self.step * z[1] * a_h;
    }

    #[inline(always)]
    fn idle(&self, z: &mut [f32], pow: f32) {
        z[0] *= pow;
        z[1] *= pow;
    }

    /// Dropped with the actor's traces.
    #[inline(always)]
    fn settle(&self, z: &mut [f32]) {
        z.fill(0.0);
    }
}

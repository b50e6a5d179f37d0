//! TRAINERS.md §B `coach`: the feedback as the actor's advantage. Each
//! feature keeps two traces of its own, z_μ and z_σ, with the actor's
//! gradients and decay λ_c, and w moves by α_c·β·h along them; nothing is
//! added to the reward. Mirrored by shaders/rules/coach.wgsl.

use super::Rule;
use crate::model::feedback::Trainer;
use crate::model::fused::mad;
use crate::model::learn::{self, Update};
use crate::model::params::Params;

super::constants! {
    pub struct Coach {
        /// λ_c.
        pub lambda: f32,
        /// α_c·β, the step of w by z per unit of feedback, α_c = alpha_coach / m.
        pub step: f32,
    }
}

impl Rule for Coach {
    const NAME: &'static str = "coach";
    /// (z_μ, z_σ).
    const WIDTH: usize = 2;
    const LEARNS: bool = true;

    fn new(p: &Params, m: f32) -> Coach {
        Coach {
            lambda: p.coach_lambda,
            step: p.alpha_coach / m * p.feedback_scale,
        }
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
        w[0] = mad(self.step * z[0], a_h, w[0]);
        w[1] = mad(self.step * z[1], a_h, w[1]);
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

#[cfg(test)]
mod tests {
    use crate::backend::dense::State;
    use crate::backend::lazy::{Lazy, DEFAULT_CUTOFF};
    use crate::backend::trial::Stepper;
    use crate::sweep::Sweep;

    #[test]
    fn one_step_by_hand_dense_and_lazy() {
        // One tiling of a 3 × 3 grid and the bias: m = 2. Feedback after every step.
        let s = Sweep::parse(
            "name='c'\nseed=3\nsteps=10\nbin_steps=10\n[base]\nfeedback_model='coach'\n\
             p_feedback=1.0\ntile_resolutions=[2]\ntilings=1\nalpha_coach=0.4\n\
             [[group]]\nreplicates=1\n",
            "c",
        )
        .unwrap();
        let model = s.model(&s.trials[0]);
        let mut dense = State::new(&model);
        let mut lazy = Lazy::new(&model, DEFAULT_CUTOFF, 10);
        let active = dense.active.clone();
        let r = dense.step(&model, 0).unwrap();
        assert_eq!(Stepper::step(&mut lazy, &model, 0), Some(r));
        // At step 0 every weight is 0: μ = 0, σ = max(0.01, e⁰) = 1, V = 0,
        // and COACH adds nothing to the reward, so δ = r_1.
        let a = model.agent.action(0.0, 1.0, model.key, 0);
        let (delta, h) = (r.mdp_reward, r.feedback_received);
        assert_eq!(h.abs(), 1.0);
        assert_eq!(r.human_reward, 0.0);
        // z = e = the gradient (a − μ or (a − μ)² − σ²), and
        // w = α/m·δ·e + α_c/m·β·h·z with β = 1.
        let (g_mu, g_sigma) = (a, a * a - 1.0);
        let want_mu = 0.01 / 2.0 * delta * g_mu + 0.4 / 2.0 * h * g_mu;
        let want_sigma = 0.01 / 2.0 * delta * g_sigma + 0.4 / 2.0 * h * g_sigma;
        let close =
            |x: f32, y: f32| assert!((x - y).abs() <= 1e-6 * y.abs().max(1.0), "{x} vs {y}");
        let [w_mu, w_sigma, _] = lazy.weights(&model);
        for i in 0..dense.x.len() {
            let (mu, sigma, z_mu, z_sigma) = if active.contains(&(i as u32)) {
                (want_mu, want_sigma, g_mu, g_sigma)
            } else {
                (0.0, 0.0, 0.0, 0.0)
            };
            close(dense.w_mu[i], mu);
            close(dense.w_sigma[i], sigma);
            close(dense.own[2 * i], z_mu);
            close(dense.own[2 * i + 1], z_sigma);
            close(w_mu[i], mu);
            close(w_sigma[i], sigma);
        }
    }
}

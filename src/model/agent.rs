//! MODEL.md §4.1–2: the continuous actor-critic's constants and its policy.
//! The TD error and the weight and trace updates are in `learn.rs`; how it
//! uses the feedback it receives is its rule's (`rules/`, TRAINERS.md §B).

use super::fused::mad;
use super::learn::Update;
use super::params::Params;
use super::rng::{draw, normal_pair, Purpose};
use super::rules::AnyRule;

crate::twin::twin_struct! {
    /// The agent's numbers for one trial, step sizes already divided by m,
    /// as the kernels read them too.
    pub struct AgentConstants {
        pub gamma: f32,
        pub lambda_w: f32,
        /// λ_v·γ: the critic trace's decay, scaled by γ as the paper states.
        pub critic_decay: f32,
        pub alpha_v: f32,
        pub alpha_mu: f32,
        pub alpha_sigma: f32,
        pub sigma_min: f32,
    }
}

/// The agent's constants for one trial (read as `agent.gamma`, …, through
/// its numbers) and its rule.
#[derive(Clone, Debug)]
pub struct Agent {
    pub constants: AgentConstants,
    /// How it uses the feedback it receives, with the rule's constants.
    pub rule: AnyRule,
}

impl std::ops::Deref for Agent {
    type Target = AgentConstants;

    fn deref(&self) -> &AgentConstants {
        &self.constants
    }
}

impl Agent {
    pub fn new(p: &Params, active: usize) -> Agent {
        let m = active as f32;
        Agent {
            constants: AgentConstants {
                gamma: p.gamma,
                lambda_w: p.lambda_w,
                critic_decay: p.lambda_v * p.gamma,
                alpha_v: p.alpha_v / m,
                alpha_mu: p.alpha_mu / m,
                alpha_sigma: p.alpha_sigma / m,
                sigma_min: p.sigma_min,
            },
            rule: AnyRule::new(p, m),
        }
    }

    /// The slowest decay of any of the trial's traces: λ_v·γ, λ_w, and the rule's own.
    pub fn slowest_decay(&self) -> f32 {
        self.critic_decay.max(self.lambda_w).max(self.rule.decay())
    }

    /// What §4.4–6 apply to every feature at a step of TD error `delta`
    /// and action `action` from the policy (μ, σ); `step_rule` is the
    /// rule's step at this step (`Rule::step`).
    #[inline(always)]
    pub fn update(&self, step_rule: f32, delta: f32, action: f32, mu: f32, sigma: f32) -> Update {
        let deviation = action - mu;
        Update {
            delta,
            step_v: self.alpha_v * delta,
            step_mu: self.alpha_mu * delta,
            step_sigma: self.alpha_sigma * delta,
            deviation,
            spread: mad(deviation, deviation, -(sigma * sigma)),
            step_rule,
        }
    }

    /// σ = max(σ_min, exp(w_σᵀx)).
    pub fn sigma(&self, w_sigma_x: f32) -> f32 {
        self.sigma_min.max(w_sigma_x.exp())
    }

    /// a ~ N(μ, σ²), from the step's policy draw.
    #[inline(always)]
    pub fn action(&self, mu: f32, sigma: f32, key: [u32; 2], t: u32) -> f32 {
        let w = draw(key, t, Purpose::Policy, 0);
        mad(sigma, normal_pair(w[0], w[1]).0, mu)
    }
}

/// â = clip(a, −clip, clip)/clip ∈ [−1, 1]: the applied displacement,
/// normalised, as a rule's model of the human may read the action.
#[inline(always)]
pub fn applied(action: f32, action_clip: f32) -> f32 {
    action.clamp(-action_clip, action_clip) / action_clip
}

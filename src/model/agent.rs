//! MODEL.md §4.1–2: the continuous actor-critic's constants and its policy,
//! and how it uses the feedback it receives (TRAINERS.md §B). The TD error
//! and the weight and trace updates are in `learn.rs`.

use super::params::{Params, FEEDBACK_MODELS};
use super::rng::{draw, normal_pair, Purpose};

/// How the agent uses the feedback it receives (TRAINERS.md §B); the GPU
/// reads it as this number.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum FeedbackModel {
    /// Smeared into the reward (MODEL.md §5, the paper).
    Reward = 0,
    /// As the actor's advantage, through traces z_μ, z_σ (COACH).
    Coach = 1,
    /// Through a learned model Ĥ of the human's reward, added to the reward (TAMER+RL).
    Tamer = 2,
}

impl FeedbackModel {
    const ALL: [FeedbackModel; 3] = [
        FeedbackModel::Reward,
        FeedbackModel::Coach,
        FeedbackModel::Tamer,
    ];

    /// The model a `feedback_model` value names.
    pub fn named(name: &str) -> FeedbackModel {
        let i = FEEDBACK_MODELS
            .iter()
            .position(|n| *n == name)
            .expect("a checked feedback_model");
        FeedbackModel::ALL[i]
    }

    /// Its `feedback_model` value.
    pub fn name(self) -> &'static str {
        FEEDBACK_MODELS[self as usize]
    }

    /// The WGSL constants that name each model (`MODEL_REWARD`, …).
    pub fn wgsl_constants() -> String {
        FeedbackModel::ALL
            .iter()
            .map(|m| {
                format!(
                    "const MODEL_{}: u32 = {}u;\n",
                    m.name().to_ascii_uppercase(),
                    *m as u32
                )
            })
            .collect()
    }
}

/// The agent's constants for one trial, step sizes already divided by m.
#[derive(Clone, Debug)]
pub struct Agent {
    pub gamma: f32,
    pub lambda_w: f32,
    /// λ_v·γ: the critic trace's decay, scaled by γ as the paper states.
    pub critic_decay: f32,
    pub alpha_v: f32,
    pub alpha_mu: f32,
    pub alpha_sigma: f32,
    pub sigma_min: f32,
    pub model: FeedbackModel,
    /// COACH: λ_c, and α_c·β, the step of w by z per unit of feedback.
    pub coach_lambda: f32,
    pub coach_step: f32,
    /// TAMER: the window [lo, hi] of delays, β, and α_T·c with c = 1/(hi − lo + 1).
    pub tamer_window: [u32; 2],
    pub tamer_scale: f32,
    pub tamer_rate: f32,
}

impl Agent {
    pub fn new(p: &Params, active: usize) -> Agent {
        let m = active as f32;
        Agent {
            gamma: p.gamma,
            lambda_w: p.lambda_w,
            critic_decay: p.lambda_v * p.gamma,
            alpha_v: p.alpha_v / m,
            alpha_mu: p.alpha_mu / m,
            alpha_sigma: p.alpha_sigma / m,
            sigma_min: p.sigma_min,
            model: FeedbackModel::named(p.feedback_model),
            coach_lambda: p.coach_lambda,
            coach_step: p.alpha_coach / m * p.feedback_scale,
            tamer_window: [p.tamer_window[0], p.tamer_window[1]],
            tamer_scale: p.feedback_scale,
            tamer_rate: p.alpha_tamer / m / (p.tamer_window[1] - p.tamer_window[0] + 1) as f32,
        }
    }

    /// The slowest decay of any of the trial's traces: λ_v·γ, λ_w, and λ_c for COACH.
    pub fn slowest_decay(&self) -> f32 {
        let coach = match self.model {
            FeedbackModel::Coach => self.coach_lambda,
            _ => 0.0,
        };
        self.critic_decay.max(self.lambda_w).max(coach)
    }

    /// σ = max(σ_min, exp(w_σᵀx)).
    pub fn sigma(&self, w_sigma_x: f32) -> f32 {
        self.sigma_min.max(w_sigma_x.exp())
    }

    /// a ~ N(μ, σ²), from the step's policy draw.
    #[inline(always)]
    pub fn action(&self, mu: f32, sigma: f32, key: [u32; 2], t: u32) -> f32 {
        let w = draw(key, t, Purpose::Policy, 0);
        mu + sigma * normal_pair(w[0], w[1]).0
    }
}

/// â = clip(a, −clip, clip)/clip ∈ [−1, 1]: the applied displacement,
/// normalised, as TAMER's model of the human reads the action.
#[inline(always)]
pub fn applied(action: f32, action_clip: f32) -> f32 {
    action.clamp(-action_clip, action_clip) / action_clip
}

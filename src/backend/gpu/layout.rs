//! The GPU's buffers, laid out byte for byte as the structs of shaders/layout.wgsl.

use crate::backend::dense::State;
use crate::backend::twin::twin_struct;
use crate::model::emg::CHANNELS;
use crate::model::feedback::{Memory, PENDING};
use crate::model::Model;

/// Resolutions a layout may have on the GPU (`Config.resolution`).
pub const MAX_RESOLUTIONS: usize = 64;

twin_struct! {
    pub struct Config {
        pub trials: u32,
        pub features: u32,
        pub active_count: u32,
        pub tilings: u32,
        pub resolutions: u32,
        pub t_begin: u32,
        pub t_end: u32,
        pub bin_steps: u32,
        pub final_from: u32,
        pub bins: u32,
        /// The lazy kernel's K (steps a feature is followed) and ring slots.
        pub follow: u32,
        pub slots: u32,
        /// Floats of its rule's own state in each trial's share of `floats`.
        pub rule_stride: u32,
        /// Floats of its past angles there: `HISTORY` where a trial
        /// of the batch judges in hindsight, else 1 (unused).
        pub past_stride: u32,
        /// Floats of each trial's share of `floats`: its rule's own state,
        /// its past angles, then its bins (layout.wgsl's `own_at`).
        pub float_stride: u32,
        /// A uniform buffer's arrays start on 16 bytes.
        pub pad: u32,
        /// Read as vectors of four: a uniform buffer's array elements are
        /// 16 bytes apart (tiles.wgsl).
        pub resolution: [u32; MAX_RESOLUTIONS] as "array<vec4<u32>, 16>",
        pub base: [u32; MAX_RESOLUTIONS] as "array<vec4<u32>, 16>",
    }
}

twin_struct! {
    pub struct TrialParams {
        pub key: [u32; 2],
        pub theta_lo: f32,
        pub theta_hi: f32,
        pub center: f32,
        pub amplitude: f32,
        pub period: f32,
        pub action_clip: f32,
        pub error_threshold: f32,
        pub gain_flex: [f32; CHANNELS],
        pub gain_ext: [f32; CHANNELS],
        pub emg_tone: f32,
        pub emg_beta: f32,
        pub samples_per_step: u32,
        pub emg_lead: u32,
        pub pc: [f32; CHANNELS],
        pub pc_mean: [f32; CHANNELS],
        pub y_min: f32,
        pub y_max: f32,
        pub gamma: f32,
        pub lambda_w: f32,
        pub critic_decay: f32,
        pub alpha_v: f32,
        pub alpha_mu: f32,
        pub alpha_sigma: f32,
        pub sigma_min: f32,
        pub p_feedback: f32,
        pub p_correct: f32,
        pub smear: f32,
        pub feedback_scale: f32,
        pub perception_threshold: f32,
        pub feedback_delay: u32,
        pub delay_jitter: u32,
        /// TRAINERS.md §E, as model/feedback.rs's `Trainer` holds it.
        pub trainer_horizon: u32,
        pub trainer_noise: f32,
        pub attention_leave: f32,
        pub attention_back: f32,
        pub ln_p_feedback: f32,
        pub fatigue: f32,
        /// The trial's rule (`rules::AnyRule::number`) and its constants (`Rule::pack`).
        pub rule: u32,
        pub rule_params: [f32; 4],
        /// The lazy kernel's first entry of this trial's powers (the trials
        /// of a batch with the same decays share them).
        pub powers: u32,
    }
}

impl TrialParams {
    pub fn new(m: &Model) -> TrialParams {
        let (task, emg, cal, agent, trainer) =
            (&m.task, &m.emg, &m.calibration, &m.agent, &m.trainer);
        TrialParams {
            key: m.key,
            theta_lo: task.theta_lo,
            theta_hi: task.theta_hi,
            center: task.center,
            amplitude: task.amplitude,
            period: task.period,
            action_clip: task.action_clip,
            error_threshold: task.error_threshold,
            gain_flex: emg.gain_flex,
            gain_ext: emg.gain_ext,
            emg_tone: emg.tone,
            emg_beta: emg.beta,
            samples_per_step: emg.samples_per_step,
            emg_lead: emg.lead,
            pc: cal.pc,
            pc_mean: cal.mean,
            y_min: cal.y_min,
            y_max: cal.y_max,
            gamma: agent.gamma,
            lambda_w: agent.lambda_w,
            critic_decay: agent.critic_decay,
            alpha_v: agent.alpha_v,
            alpha_mu: agent.alpha_mu,
            alpha_sigma: agent.alpha_sigma,
            sigma_min: agent.sigma_min,
            p_feedback: trainer.p_feedback,
            p_correct: trainer.p_correct,
            smear: trainer.smear,
            feedback_scale: trainer.scale,
            perception_threshold: trainer.threshold,
            feedback_delay: trainer.delay,
            delay_jitter: trainer.jitter,
            trainer_horizon: trainer.horizon,
            trainer_noise: trainer.noise,
            attention_leave: trainer.leave,
            attention_back: trainer.back,
            ln_p_feedback: trainer.ln_p,
            fatigue: trainer.fade,
            rule: agent.rule.number(),
            rule_params: agent.rule.pack(),
            powers: 0,
        }
    }
}

twin_struct! {
    pub struct TrialState {
        pub theta: f32,
        pub human: f32,
        pub smoothed: [f32; CHANNELS],
        pub steps_run: u32,
        pub stopped: u32,
        pub weights_bad: u32,
        pub final_sum: f32,
        pub final_comp: f32,
        /// Whether the trainer is attentive (1) or not (0) at the current step.
        pub attentive: u32,
        /// The feedback on its way (model/feedback.rs's `Memory`; its past
        /// angles are in the `past` buffer, touched only in hindsight).
        pub pending: [f32; PENDING],
    }
}

impl TrialState {
    /// A trial's scalars after `t` steps.
    pub fn new(
        theta: f32,
        human: f32,
        trainer: &Memory,
        smoothed: [f32; CHANNELS],
        t: u32,
    ) -> TrialState {
        TrialState {
            theta,
            human,
            attentive: u32::from(trainer.attentive),
            pending: trainer.pending,
            smoothed,
            steps_run: t,
            stopped: 0,
            weights_bad: 0,
            final_sum: 0.0,
            final_comp: 0.0,
        }
    }
}

/// The dense kernel's vectors per trial, in this order (shaders/step.wgsl
/// reads the same constants, generated by `wgsl_constants`).
pub const W_MU: usize = 0;
pub const W_SIGMA: usize = 1;
pub const V: usize = 2;
pub const E_MU: usize = 3;
pub const E_SIGMA: usize = 4;
pub const E_V: usize = 5;
pub const X: usize = 6;
pub const VECTORS: usize = 7;

/// The vectors' constants for the dense kernel.
pub fn wgsl_constants() -> String {
    [
        ("W_MU", W_MU),
        ("W_SIGMA", W_SIGMA),
        ("V", V),
        ("E_MU", E_MU),
        ("E_SIGMA", E_SIGMA),
        ("E_V", E_V),
        ("X", X),
        ("VECTORS", VECTORS),
    ]
    .iter()
    .map(|(name, v)| format!("const {name}: u32 = {v}u;\n"))
    .collect()
}

/// The dense vectors of a CPU state, in the shader's order.
pub fn vectors(s: &State) -> [&[f32]; VECTORS] {
    [&s.w_mu, &s.w_sigma, &s.v, &s.e_mu, &s.e_sigma, &s.e_v, &s.x].map(Vec::as_slice)
}

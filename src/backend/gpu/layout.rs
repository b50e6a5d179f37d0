//! The GPU's buffers, laid out byte for byte as the structs of shaders/layout.wgsl.

use crate::backend::dense::State;
use crate::model::feedback::PENDING;
use crate::model::Model;
use bytemuck::{Pod, Zeroable};

/// Resolutions a layout may have on the GPU (`Config.resolution`).
pub const MAX_RESOLUTIONS: usize = 64;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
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
    pub resolution: [u32; MAX_RESOLUTIONS],
    pub base: [u32; MAX_RESOLUTIONS],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct TrialParams {
    pub key: [u32; 2],
    pub theta_lo: f32,
    pub theta_hi: f32,
    pub center: f32,
    pub amplitude: f32,
    pub period: f32,
    pub action_clip: f32,
    pub error_threshold: f32,
    pub gain_flex: [f32; 8],
    pub gain_ext: [f32; 8],
    pub emg_tone: f32,
    pub emg_beta: f32,
    pub samples_per_step: u32,
    pub emg_lead: u32,
    pub pc: [f32; 8],
    pub pc_mean: [f32; 8],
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
    pub feedback_model: u32,
    pub coach_lambda: f32,
    pub coach_step: f32,
    pub tamer_lo: u32,
    pub tamer_hi: u32,
    pub tamer_scale: f32,
    pub tamer_rate: f32,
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
            feedback_model: agent.model as u32,
            coach_lambda: agent.coach_lambda,
            coach_step: agent.coach_step,
            tamer_lo: agent.tamer_window[0],
            tamer_hi: agent.tamer_window[1],
            tamer_scale: agent.tamer_scale,
            tamer_rate: agent.tamer_rate,
        }
    }
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct TrialState {
    pub theta: f32,
    pub human: f32,
    pub smoothed: [f32; 8],
    pub steps_run: u32,
    pub stopped: u32,
    pub weights_bad: u32,
    pub final_sum: f32,
    pub final_comp: f32,
    pub pad: u32,
    /// The feedback on its way (model/feedback.rs).
    pub pending: [f32; PENDING],
}

impl TrialState {
    /// A trial's scalars after `t` steps.
    pub fn new(
        theta: f32,
        human: f32,
        pending: [f32; PENDING],
        smoothed: [f32; 8],
        t: u32,
    ) -> TrialState {
        TrialState {
            theta,
            human,
            pending,
            smoothed,
            steps_run: t,
            stopped: 0,
            weights_bad: 0,
            final_sum: 0.0,
            final_comp: 0.0,
            pad: 0,
        }
    }
}

/// The dense kernel's vectors per trial (shaders/step.wgsl's `VECTORS`).
pub const VECTORS: usize = 10;

/// The dense vectors of a CPU state, in the shader's order; a feedback
/// model's vectors are empty in the states of the other models.
pub fn vectors(s: &State) -> [&[f32]; VECTORS] {
    [
        &s.w_mu, &s.w_sigma, &s.v, &s.e_mu, &s.e_sigma, &s.e_v, &s.x, &s.z_mu, &s.z_sigma, &s.u,
    ]
    .map(Vec::as_slice)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_match_the_wgsl_structs() {
        assert_eq!(
            std::mem::size_of::<Config>(),
            (12 + 2 * MAX_RESOLUTIONS) * 4
        );
        assert_eq!(std::mem::size_of::<TrialParams>(), 68 * 4);
        assert_eq!(std::mem::size_of::<crate::backend::lazy::Record>(), 32);
        assert_eq!(std::mem::size_of::<crate::backend::lazy::Slot>(), 24);
        assert_eq!(std::mem::size_of::<TrialState>(), (16 + PENDING) * 4);
    }
}

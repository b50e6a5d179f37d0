//! The CPU reference: MODEL.md §4's literal algorithm with dense traces, one
//! trial at a time, in f32. It is the oracle the other backends are checked
//! against, so it is written to be read beside the paper's Algorithm 1.

use super::trial::{self, run_all, Stepper};
use super::{Backend, TrialOutcome};
use crate::model::rng::Purpose;
use crate::model::{emg::CHANNELS, Model, Transition};
use crate::sweep::{Sweep, Trial};

/// The reference backend: trials in parallel across all cores, each dense.
pub struct CpuRef;

impl Backend for CpuRef {
    fn name(&self) -> String {
        "cpu-ref".into()
    }

    fn bytes_per_trial(&self, sweep: &Sweep) -> u64 {
        let features = sweep
            .cells
            .iter()
            .map(|c| c.layout().features)
            .max()
            .unwrap_or(0) as u64;
        // Six weight and trace vectors and the dense x, in f32.
        7 * 4 * features
    }

    fn batch_size(&self, _sweep: &Sweep) -> usize {
        trial::batch_size()
    }

    fn run(
        &self,
        sweep: &Sweep,
        trials: &[Trial],
        progress: &(dyn Fn(u64) + Sync),
    ) -> anyhow::Result<Vec<TrialOutcome>> {
        run_all(sweep, trials, progress, &State::new)
    }
}

/// What one step reports (MODEL.md §6).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepReport {
    pub error: f32,
    pub mdp_reward: f32,
    pub human_reward: f32,
    pub feedback: bool,
    pub sigma: f32,
}

impl StepReport {
    pub fn new(tr: &Transition, sigma: f32) -> StepReport {
        StepReport {
            error: tr.error,
            mdp_reward: tr.mdp_reward,
            human_reward: tr.human,
            feedback: tr.feedback != 0.0,
            sigma,
        }
    }
}

/// What a trial knows before step 0 besides its zero vectors: θ_0 = c, the
/// EMG filtered over the samples of step 0, and the active features of s_0.
pub struct Start {
    pub theta: f32,
    pub smoothed: [f32; CHANNELS],
    /// s_0, the tile coder's input, and its active features.
    pub s: [f32; 2],
    pub active: Vec<u32>,
}

impl Start {
    pub fn new(model: &Model) -> Start {
        let (task, emg) = (&model.task, &model.emg);
        let mut smoothed = [0.0f32; CHANNELS];
        emg.advance(
            &mut smoothed,
            emg.posture(task, 0),
            model.key,
            0,
            Purpose::Emg,
        );
        let theta = task.center;
        let s = [model.calibration.observe(&smoothed), task.normalize(theta)];
        let mut active = vec![0u32; model.layout.active];
        model.layout.active_features(s, &mut active);
        Start {
            theta,
            smoothed,
            s,
            active,
        }
    }
}

/// The dense state of one trial.
#[derive(Clone, Debug)]
pub struct State {
    pub w_mu: Vec<f32>,
    pub w_sigma: Vec<f32>,
    pub v: Vec<f32>,
    pub e_mu: Vec<f32>,
    pub e_sigma: Vec<f32>,
    pub e_v: Vec<f32>,
    /// x(s_t) as a dense 0/1 vector, and its active indices.
    pub x: Vec<f32>,
    pub active: Vec<u32>,
    active_next: Vec<u32>,
    pub theta: f32,
    /// The EMG's moving averages m_c.
    pub smoothed: [f32; CHANNELS],
    /// H_t, the smeared human reward.
    pub human: f32,
}

impl State {
    /// The state before step 0: zero weights and traces, and [`Start`].
    pub fn new(model: &Model) -> State {
        let n = model.layout.features;
        let Start {
            theta,
            smoothed,
            active,
            ..
        } = Start::new(model);
        let mut x = vec![0.0f32; n];
        for &i in &active {
            x[i as usize] = 1.0;
        }
        State {
            w_mu: vec![0.0; n],
            w_sigma: vec![0.0; n],
            v: vec![0.0; n],
            e_mu: vec![0.0; n],
            e_sigma: vec![0.0; n],
            e_v: vec![0.0; n],
            x,
            active_next: active.clone(),
            active,
            theta,
            smoothed,
            human: 0.0,
        }
    }

    /// Step `t` of Algorithm 1. `None` when the trial diverges (a non-finite μ,
    /// σ or δ); the state is then left as it was before the step.
    pub fn step(&mut self, model: &Model, t: u32) -> Option<StepReport> {
        let agent = &model.agent;
        // §4.1: the policy at s_t.
        let mu = dot(&self.w_mu, &self.active);
        let w_sigma_x = dot(&self.w_sigma, &self.active);
        let sigma = agent.sigma(w_sigma_x);
        if !(mu.is_finite() && w_sigma_x.is_finite() && sigma.is_finite()) {
            return None;
        }
        // §4.2, §1, §5, §2, §3: act, move, feedback, and s_{t+1}.
        let tr = model.transition(t, self.theta, self.human, &self.smoothed, mu, sigma);
        model.layout.active_features(tr.s, &mut self.active_next);

        // §4.3: the TD error of r = r_{t+1} + H_{t+1}.
        let r = tr.mdp_reward + tr.human;
        let delta = r + agent.gamma * dot(&self.v, &self.active_next) - dot(&self.v, &self.active);
        if !delta.is_finite() {
            return None;
        }
        // §4.4–6 on every feature, as written.
        let n = self.x.len();
        let (x, e_v, v) = (&self.x[..n], &mut self.e_v[..n], &mut self.v[..n]);
        let (e_mu, w_mu) = (&mut self.e_mu[..n], &mut self.w_mu[..n]);
        let (e_sigma, w_sigma) = (&mut self.e_sigma[..n], &mut self.w_sigma[..n]);
        let deviation = tr.action - mu;
        let spread = deviation * deviation - sigma * sigma;
        let (step_v, step_mu, step_sigma) = (
            agent.alpha_v * delta,
            agent.alpha_mu * delta,
            agent.alpha_sigma * delta,
        );
        for i in 0..n {
            e_v[i] = (agent.critic_decay * e_v[i] + x[i]).min(1.0);
            v[i] += step_v * e_v[i];
            e_mu[i] = agent.lambda_w * e_mu[i] + deviation * x[i];
            w_mu[i] += step_mu * e_mu[i];
            e_sigma[i] = agent.lambda_w * e_sigma[i] + spread * x[i];
            w_sigma[i] += step_sigma * e_sigma[i];
        }

        // s_t ← s_{t+1}.
        for &i in &self.active {
            self.x[i as usize] = 0.0;
        }
        for &i in &self.active_next {
            self.x[i as usize] = 1.0;
        }
        std::mem::swap(&mut self.active, &mut self.active_next);
        self.theta = tr.theta;
        self.smoothed = tr.smoothed;
        self.human = tr.human;
        Some(StepReport::new(&tr, sigma))
    }
}

impl Stepper for State {
    fn step(&mut self, model: &Model, t: u32) -> Option<StepReport> {
        State::step(self, model, t)
    }

    fn weights_finite(&mut self, _model: &Model) -> bool {
        [&self.w_mu, &self.w_sigma, &self.v]
            .iter()
            .all(|w| w.iter().all(|x| x.is_finite()))
    }
}

/// wᵀx for a binary x given by its active indices, summed in index order
/// (the same sum as the dense product: the other terms are exact zeros).
pub fn dot(w: &[f32], active: &[u32]) -> f32 {
    let mut s = 0.0f32;
    for &i in active {
        s += w[i as usize];
    }
    s
}

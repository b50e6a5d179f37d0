//! The dense method: MODEL.md §4's literal algorithm, every feature's six
//! weight and trace values (and its rule's slot) updated every step, in
//! f32, written to be read beside the paper's Algorithm 1. The CPU reference runs it; the GPU's
//! dense kernel (shaders/step.wgsl) mirrors it.

use super::trial::Stepper;
use super::StepReport;
use crate::model::emg::CHANNELS;
use crate::model::feedback::Memory;
use crate::model::learn;
use crate::model::rules::{self, with_rule, Rule};
use crate::model::{Model, Start};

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
    /// Room for the active features of one s, for the rule's `after`.
    room: Vec<u32>,
    pub theta: f32,
    /// The EMG's moving averages m_c.
    pub smoothed: [f32; CHANNELS],
    /// H_t, the smeared human reward.
    pub human: f32,
    /// What the trainer carries from step to step (TRAINERS.md §A, §E).
    pub trainer: Memory,
    /// The rule's own state: its head, then a slot per feature (`rules`).
    pub own: Vec<f32>,
}

impl State {
    /// The state before step 0: zero weights and traces, and [`Start`].
    pub fn new(model: &Model) -> State {
        let n = model.layout.features;
        let Start {
            theta,
            smoothed,
            s,
            active,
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
            room: active.clone(),
            active,
            theta,
            smoothed,
            human: 0.0,
            trainer: Memory::new(theta),
            own: model.agent.rule.start(n, s),
        }
    }

    /// Step `t` of Algorithm 1. `None` when the trial diverges (a non-finite μ,
    /// σ or δ); the state is then left as it was before the step.
    pub fn step(&mut self, model: &Model, t: u32) -> Option<StepReport> {
        with_rule!(&model.agent.rule, r => self.step_as(model, t, r))
    }

    fn step_as<R: Rule>(&mut self, model: &Model, t: u32, rule: &R) -> Option<StepReport> {
        let agent = &model.agent;
        // §4.1: the policy at s_t, and what the rule reads of s_t.
        let mu = dot(&self.w_mu, &self.active);
        let w_sigma_x = dot(&self.w_sigma, &self.active);
        let sigma = agent.sigma(w_sigma_x);
        if !(mu.is_finite() && w_sigma_x.is_finite() && sigma.is_finite()) {
            return None;
        }
        let mut read = 0.0f32;
        if R::READS {
            for &i in &self.active {
                read += rules::slot::<R>(&self.own, i)[0];
            }
        }
        // §4.2, §1, §5, §2, §3: act, move, feedback, and s_{t+1}.
        let tr = model.transition(
            rule,
            t,
            self.theta,
            self.human,
            &self.trainer,
            &self.smoothed,
            mu,
            sigma,
            read,
        );
        model.layout.active_features(tr.s, &mut self.active_next);

        // §4.3: the TD error.
        let v_next = dot(&self.v, &self.active_next);
        let v_now = dot(&self.v, &self.active);
        let delta = learn::td_error(tr.mdp_reward, tr.shaping, agent.gamma, v_next, v_now);
        if !delta.is_finite() {
            return None;
        }
        rule.act(&mut self.own[..R::HEAD], t, tr.applied);
        // §4.4–6 on every feature, as written, and the rule's slot.
        let u = agent.update(rule.step(tr.feedback), delta, tr.action, mu, sigma);
        self.learn_every_feature(agent, &u);
        // The rule's slots in a loop of their own, each feature's after its
        // own update as the kernel has it.
        if R::LEARNS {
            let n = self.x.len();
            let (x, w_mu, w_sigma) = (&self.x[..n], &mut self.w_mu[..n], &mut self.w_sigma[..n]);
            let slots = &mut self.own[R::HEAD..R::HEAD + R::WIDTH * n];
            for (i, slot) in slots.chunks_exact_mut(R::WIDTH).enumerate() {
                let mut w = [w_mu[i], w_sigma[i]];
                rule.learn(slot, &mut w, &u, x[i]);
                [w_mu[i], w_sigma[i]] = w;
            }
        }
        // ... and whatever the rule does after the step.
        rule.after(model, &mut self.own, t, tr.feedback, tr.s, &mut self.room);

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
        self.trainer
            .moved_on(t, tr.theta, &tr.pending, tr.attentive);
        Some(StepReport::of(&tr, sigma))
    }
}

impl State {
    /// §4.4–6 on every feature: apart from the rule's step and compiled
    /// once, so that the loop is vectorised whatever the rule inlines beside it.
    #[inline(never)]
    fn learn_every_feature(&mut self, agent: &crate::model::agent::Agent, u: &learn::Update) {
        let n = self.x.len();
        let (x, e_v, v) = (&self.x[..n], &mut self.e_v[..n], &mut self.v[..n]);
        let (e_mu, w_mu) = (&mut self.e_mu[..n], &mut self.w_mu[..n]);
        let (e_sigma, w_sigma) = (&mut self.e_sigma[..n], &mut self.w_sigma[..n]);
        for i in 0..n {
            e_v[i] = learn::critic_trace(agent.critic_decay, e_v[i], x[i]);
            v[i] = learn::weight(v[i], u.step_v, e_v[i]);
            e_mu[i] = learn::actor_trace(agent.lambda_w, e_mu[i], u.deviation, x[i]);
            w_mu[i] = learn::weight(w_mu[i], u.step_mu, e_mu[i]);
            e_sigma[i] = learn::actor_trace(agent.lambda_w, e_sigma[i], u.spread, x[i]);
            w_sigma[i] = learn::weight(w_sigma[i], u.step_sigma, e_sigma[i]);
        }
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

    fn take_learned(&mut self, from: &State, model: &Model, _t: u32) {
        let head = model.agent.rule.shape()[0];
        for (to, from) in [
            (&mut self.w_mu[..], &from.w_mu[..]),
            (&mut self.w_sigma, &from.w_sigma),
            (&mut self.v, &from.v),
            (&mut self.e_mu, &from.e_mu),
            (&mut self.e_sigma, &from.e_sigma),
            (&mut self.e_v, &from.e_v),
            (&mut self.own[head..], &from.own[head..]),
        ] {
            to.copy_from_slice(from);
        }
        self.human = from.human;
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

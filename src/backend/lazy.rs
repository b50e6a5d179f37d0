//! The lazy method: Algorithm 1 with §4.4–6 applied lazily. The dense
//! reference touches every feature every step, yet a feature outside s_t only
//! sees its traces decay. So each feature keeps the step τ it was last active
//! (its critic trace was then exactly 1) with its weights and actor traces as
//! they were then; while it stays inactive its weights move by
//!
//!   v(s)  = v(τ)  + α_v·A_c(τ, s),         A_c(τ, s) = Σ_{τ<u≤s} δ_u c^{u−τ},  c = λ_v·γ
//!   w(s)  = w(τ)  + α·e(τ)·A_λ(τ, s),      A_λ likewise with λ_w,
//!
//! and it is brought up to date only when s_t next contains it. A rule with
//! traces of its own (decay λ_r, `Rule::decay`) keeps them the same way, as
//! of τ, and folds in A_h(τ, s), the sum of the feedback h_u λ_r^{u−τ}
//! (`Rule::fold`); a rule's weights are written where they change. The sums A
//! are kept for the last K values of τ, K the least with max(c, λ_w, λ_r)^K ≤ the
//! cutoff; a feature idle for K steps is settled with its K-term sums and its
//! traces dropped. What that drops is a tail below cutoff·|e|·Σ|δ_u| c^{u−τ−K}:
//! with the default cutoff 1e-7 it is below f32's resolution of the weights.
//! About 4·m records are touched per step, whatever the number of features.
//!
//! Ring slot τ & mask holds s_τ and (A_c(τ, t), A_λ(τ, t), A_h(τ, t)); at the start of
//! step t, slot t holds s_t with empty sums. The fast CPU backend steps this
//! state; the GPU's lazy kernel (shaders/lazy.wgsl) holds the same records
//! and ring, slot for slot, so states move between them unchanged.

use super::trial::Stepper;
use super::StepReport;
use crate::model::agent::Agent;
use crate::model::feedback::Memory;
use crate::model::fused::mad;
use crate::model::learn::{self, Update};
use crate::model::params::Params;
use crate::model::rules::{self, traces, with_rule, AnyRule, Rule};
use crate::model::tiles::Layout;
use crate::model::{emg::CHANNELS, Model, Start, Transition};
use crate::twin::twin_struct;

/// The default truncation of the lazy sums (see the module's comment).
pub const DEFAULT_CUTOFF: f64 = 1e-7;

/// K: steps a feature's traces are followed after it was last active, the
/// least with `decay`^K ≤ `cutoff` for the slowest of its traces' decays
/// (`Agent::slowest_decay`), or the whole run when they never decay that far.
pub fn follow_len(decay: f32, cutoff: f64, steps: u32) -> u32 {
    let decay = f64::from(decay);
    let whole_run = f64::from(steps) + 1.0;
    let k = if decay <= 0.0 {
        1.0
    } else if decay >= 1.0 {
        whole_run
    } else {
        (cutoff.ln() / decay.ln()).ceil().clamp(1.0, whole_run)
    };
    k as u32
}

/// K for a trial of parameters `p` (the decays do not depend on m).
pub fn follow_of(p: &Params, cutoff: f64, steps: u32) -> u32 {
    follow_len(Agent::new(p, 1).slowest_decay(), cutoff, steps)
}

/// x^j for j in 0..=K, by repeated multiplication.
pub fn powers(x: f32, k: u32) -> Vec<f32> {
    let mut p = vec![1.0f32; k as usize + 1];
    for j in 1..p.len() {
        p[j] = p[j - 1] * x;
    }
    p
}

/// Ring slots for K followed steps and the current one: a power of two, so
/// that a step's slot is a mask, and at least two, so that the GPU's slots'
/// states fill whole entries ([`ring_entries`]).
pub fn ring_len(k: u32) -> u32 {
    (k.max(1) + 1).next_power_of_two()
}

/// Entries of a trial's ring as the GPU's lazy kernel holds it
/// ([`Lazy::ring`]): per slot its sums (A_c, A_λ, A_h, 0), 16 bytes, so the
/// K that each step adds to are read and written whole and one read at
/// random is one sector; then the slots' s_τ, two an entry.
pub fn ring_entries(slots: u32) -> usize {
    (slots + slots / 2) as usize
}

/// The sums (A_c, A_λ, A_h) of a feature last active at τ = since − 1, read
/// from one trial's ring sums (its first `slots` entries).
pub fn ring_sums(sums: &[[f32; 4]], since: u32) -> [f32; 3] {
    match since {
        0 => [0.0; 3],
        since => {
            let [a_c, a_lambda, a_h, _] = sums[(since - 1) as usize & (sums.len() - 1)];
            [a_c, a_lambda, a_h]
        }
    }
}

twin_struct! {
    /// One feature's learning state at its step τ, in one 32-byte record (its
    /// rule's slot is apart, in the trial's own state). The GPU's lazy kernel
    /// holds the same bytes.
    pub struct Record {
        pub w_mu: f32,
        pub w_sigma: f32,
        pub v: f32,
        pub e_mu: f32,
        pub e_sigma: f32,
        /// τ + 1, or 0 for a feature with no live trace (so that zeroed memory
        /// is the state before step 0).
        since: u32,
        /// To 32 bytes, so that a record read at random is one 32-byte
        /// sector on a GPU, where 24 bytes straddle two half the time.
        pad: [u32; 2],
    }
}

/// One trial's state for the lazy updates.
pub struct Lazy {
    records: Vec<Record>,
    active: Vec<u32>,
    active_next: Vec<u32>,
    /// The active features of the step being settled (recomputed from its s).
    settling: Vec<u32>,
    ring: Ring,
    pub theta: f32,
    pub smoothed: [f32; CHANNELS],
    pub human: f32,
    /// What the trainer carries from step to step (TRAINERS.md §A, §E).
    pub trainer: Memory,
    /// The rule's own state: its head, then a slot per feature (`rules`);
    /// a slot's traces are as of its feature's τ, its weights current.
    pub own: Vec<f32>,
}

/// The last K steps' sums, at slot τ & mask (the ring holds more than K slots).
struct Ring {
    /// K, the steps a feature is followed (see `follow_len`).
    k: u32,
    mask: u32,
    /// Per slot: s_τ, (A_c(τ, t), A_λ(τ, t)) and the rule's A_h(τ, t); the sums
    /// have one more entry, always zero, for the features with no live trace.
    s: Vec<[f32; 2]>,
    sums: Vec<[f32; 2]>,
    feedback_sums: Vec<f32>,
    /// c^j, λ_w^j and λ_r^j for j in 0..=K.
    pow_c: Vec<f32>,
    pow_lambda: Vec<f32>,
    pow_rule: Vec<f32>,
}

impl Ring {
    fn new(agent: &Agent, k: u32) -> Ring {
        let slots = ring_len(k) as usize;
        Ring {
            k,
            mask: slots as u32 - 1,
            s: vec![[0.0; 2]; slots],
            sums: vec![[0.0; 2]; slots + 1],
            feedback_sums: vec![0.0; slots + 1],
            pow_c: powers(agent.critic_decay, k),
            pow_lambda: powers(agent.lambda_w, k),
            pow_rule: powers(agent.rule.decay(), k),
        }
    }

    /// The entry of the sums of a feature last active at τ = since − 1.
    /// Whether a feature has a live trace is as good as random, so this
    /// selects the zero entry rather than branching.
    #[inline(always)]
    fn entry(&self, since: u32) -> usize {
        let slot = since.wrapping_sub(1) & self.mask;
        let zero = self.mask + 1;
        (if since == 0 { zero } else { slot }) as usize
    }

    /// The sums (A_c, A_λ, A_h) of a feature last active at τ = since − 1, up
    /// to the last step; A_h only for a rule with traces (0 otherwise).
    #[inline(always)]
    fn sums(&self, since: u32, traces: bool) -> [f32; 3] {
        let e = self.entry(since);
        // SAFETY: `entry` is at most mask + 1, the last of the sums' slots + 1.
        let [a_c, a_lambda] = *unsafe { self.sums.get_unchecked(e) };
        [
            a_c,
            a_lambda,
            // SAFETY: as above; the feedback sums have as many entries.
            if traces {
                *unsafe { self.feedback_sums.get_unchecked(e) }
            } else {
                0.0
            },
        ]
    }

    /// λ_w^(t − since) and λ_r^(t − since): the actor's and the rule's
    /// traces' decay since a feature's step τ (any power for a feature with
    /// no live trace, whose traces are zero).
    #[inline(always)]
    fn decay(&self, since: u32, t: u32) -> [f32; 2] {
        let j = t.wrapping_sub(since).min(self.k) as usize;
        // SAFETY: j ≤ K, and the powers' tables hold j in 0..=K.
        unsafe {
            [
                *self.pow_lambda.get_unchecked(j),
                *self.pow_rule.get_unchecked(j),
            ]
        }
    }
}

impl Record {
    /// τ + 1 of the step the feature was last active, or 0.
    pub fn since(&self) -> u32 {
        self.since
    }

    /// Folds in the sums `a` = (A_c, A_λ, A_h) since τ, with the rule's
    /// `slot`: the weights after the last step.
    #[inline(always)]
    pub fn weights(&self, agent: &Agent, slot: &[f32], a: [f32; 3]) -> [f32; 3] {
        with_rule!(&agent.rule, r => self.weights_as(agent, r, slot, a))
    }

    /// [`Record::weights`] for a rule of its own type.
    #[inline(always)]
    fn weights_as<R: Rule>(&self, agent: &Agent, rule: &R, slot: &[f32], a: [f32; 3]) -> [f32; 3] {
        let mut w = [
            mad(agent.alpha_mu * self.e_mu, a[1], self.w_mu),
            mad(agent.alpha_sigma * self.e_sigma, a[1], self.w_sigma),
            mad(agent.alpha_v, a[0], self.v),
        ];
        rule.fold(slot, a[2], &mut w);
        w
    }

    /// The feature brought to step t − 1 with no live trace left behind:
    /// its weights take the sums, its actor traces (and the rule's) decay
    /// for the idle steps. Without a branch: a feature with no live trace
    /// has zero sums and zero traces, so it comes out as it went in.
    #[inline(always)]
    fn catch_up<R: Rule>(
        &mut self,
        agent: &Agent,
        rule: &R,
        slot: &mut [f32],
        ring: &Ring,
        t: u32,
    ) {
        let a = ring.sums(self.since, traces::<R>());
        let w = self.weights_as(agent, rule, slot, a);
        let [decay, decay_rule] = ring.decay(self.since, t);
        rule.idle(slot, decay_rule);
        *self = Record::resting(w, [self.e_mu * decay, self.e_sigma * decay]);
    }

    /// A record of weights `w` and actor traces `e` with no live trace
    /// (since = 0), as the catch-up and the settle leave one.
    #[inline(always)]
    fn resting([w_mu, w_sigma, v]: [f32; 3], [e_mu, e_sigma]: [f32; 2]) -> Record {
        Record {
            w_mu,
            w_sigma,
            v,
            e_mu,
            e_sigma,
            since: 0,
            pad: [0; 2],
        }
    }
}

/// Feature `i`'s record, for an `i` from the tile coder of the records'
/// layout (checked by `Lazy::step`; here in debug builds only).
#[inline(always)]
fn at(records: &mut [Record], i: u32) -> &mut Record {
    debug_assert!((i as usize) < records.len());
    // SAFETY: `i` < `records.len()`, as above.
    unsafe { records.get_unchecked_mut(i as usize) }
}

impl Lazy {
    /// A trial's state before step 0, its features followed for K steps as
    /// `cutoff` decides for a run of `steps`.
    pub fn new(model: &Model, cutoff: f64, steps: u32) -> Lazy {
        let k = follow_len(model.agent.slowest_decay(), cutoff, steps);
        Lazy::following(model, k)
    }

    /// The state before step 0 with features followed for `k` steps (at
    /// least the trial's own K: the GPU's, shared by a sweep's trials).
    pub fn following(model: &Model, k: u32) -> Lazy {
        let agent = &model.agent;
        let Start {
            theta,
            smoothed,
            s,
            active,
        } = Start::new(model);
        let mut ring = Ring::new(agent, k);
        ring.s[0] = s;
        let features = model.layout.features;
        Lazy {
            records: vec![bytemuck::Zeroable::zeroed(); features],
            active_next: active.clone(),
            settling: active.clone(),
            active,
            ring,
            theta,
            smoothed,
            human: 0.0,
            trainer: Memory::new(theta),
            own: agent.rule.start(features, s),
        }
    }

    /// Bytes of one trial's state for a layout, ring length and rule.
    pub fn bytes(layout: &Layout, slots: u32, rule: &AnyRule) -> u64 {
        let records = std::mem::size_of::<Record>() as u64 * layout.features as u64;
        let own = 4 * rule.own_len(layout.features) as u64;
        let active = 3 * 4 * layout.active as u64;
        // s and sums per slot, the zero entry, and the three powers' tables.
        let ring = u64::from(slots) * (8 + 12) + 12 + 3 * 4 * (u64::from(slots) + 1);
        records + own + active + ring + std::mem::size_of::<Memory>() as u64
    }

    /// Each feature's current (w_μ, w_σ, v), in feature order.
    fn current<'a>(&'a self, agent: &'a Agent) -> impl Iterator<Item = [f32; 3]> + 'a {
        let traces = agent.rule.traces();
        current_weights(agent, &self.records, &self.own, move |since| {
            self.ring.sums(since, traces)
        })
    }

    /// The current weights (w_μ, w_σ, v) of every feature, as the dense
    /// reference holds them after the last step run.
    pub fn weights(&self, model: &Model) -> [Vec<f32>; 3] {
        let mut out = [Vec::new(), Vec::new(), Vec::new()];
        for w in self.current(&model.agent) {
            for (o, w) in out.iter_mut().zip(w) {
                o.push(w);
            }
        }
        out
    }

    /// The active features of s_t.
    pub fn active(&self) -> &[u32] {
        &self.active
    }

    /// K, the steps a feature is followed.
    pub fn follow(&self) -> u32 {
        self.ring.k
    }

    /// One record per feature.
    pub fn records(&self) -> &[Record] {
        &self.records
    }

    /// The ring as the GPU's lazy kernel holds it ([`ring_entries`]).
    pub fn ring(&self) -> Vec<[f32; 4]> {
        let ring = &self.ring;
        let sums = ring.sums.iter().zip(&ring.feedback_sums);
        let s = ring
            .s
            .chunks(2)
            .map(|p| [p[0][0], p[0][1], p[1][0], p[1][1]]);
        sums.map(|(&[a_c, a_lambda], &a_h)| [a_c, a_lambda, a_h, 0.0])
            .take(ring.s.len())
            .chain(s)
            .collect()
    }
}

/// Each feature's current (w_μ, w_σ, v): its record with the sums since its
/// τ (`sums` of its `since`) and its rule's slot folded in; the fast CPU
/// backend's state and the GPU's read-back alike.
pub fn current_weights<'a>(
    agent: &'a Agent,
    records: &'a [Record],
    own: &'a [f32],
    sums: impl Fn(u32) -> [f32; 3] + 'a,
) -> impl Iterator<Item = [f32; 3]> + 'a {
    records
        .iter()
        .enumerate()
        .map(move |(i, r)| r.weights(agent, agent.rule.slot(own, i), sums(r.since)))
}

impl Stepper for Lazy {
    #[inline(always)]
    fn step(&mut self, model: &Model, t: u32) -> Option<StepReport> {
        with_rule!(&model.agent.rule, r => self.step_as(model, t, r))
    }

    fn weights_finite(&mut self, model: &Model) -> bool {
        self.current(&model.agent)
            .all(|w| w.iter().all(|x| x.is_finite()))
    }

    /// The records, the rule's slots, H and the ring's sums are `from`'s;
    /// so are the ring's inputs of the steps before this one, which its
    /// records' features were active at (settle finds them there). The
    /// current step's slot keeps this trial's own s_t, whose features
    /// `active` holds, and the rule's head its own recent steps.
    fn take_learned(&mut self, from: &Lazy, model: &Model, t: u32) {
        assert_eq!(
            (self.ring.k, self.records.len()),
            (from.ring.k, from.records.len()),
            "members of one population follow their traces alike"
        );
        let head = model.agent.rule.shape()[0];
        self.records.copy_from_slice(&from.records);
        self.own[head..].copy_from_slice(&from.own[head..]);
        self.human = from.human;
        let (ring, theirs) = (&mut self.ring, &from.ring);
        ring.sums.copy_from_slice(&theirs.sums);
        ring.feedback_sums.copy_from_slice(&theirs.feedback_sums);
        let now = t & ring.mask;
        for (slot, (s, their)) in ring.s.iter_mut().zip(&theirs.s).enumerate() {
            if slot as u32 != now {
                *s = *their;
            }
        }
    }

    /// A feature last active at τ moves later by its sums since τ, taken
    /// whole with the step sizes current then (α·e(τ)·A(τ, s), and a
    /// rule's own folded step). So that the steps before this one keep the
    /// old sizes, each feature with a live trace takes now what its sums so
    /// far give under `old` less what they give under `new`: exact, but for
    /// rounding.
    fn retune(&mut self, old: &Model, new: &Model) {
        let traces = old.agent.rule.traces();
        for (i, r) in self.records.iter_mut().enumerate() {
            if r.since == 0 {
                continue;
            }
            let slot = old.agent.rule.slot(&self.own, i);
            let a = self.ring.sums(r.since, traces);
            let (was, now) = (
                r.weights(&old.agent, slot, a),
                r.weights(&new.agent, slot, a),
            );
            r.w_mu += was[0] - now[0];
            r.w_sigma += was[1] - now[1];
            r.v += was[2] - now[2];
        }
    }
}

impl Lazy {
    /// Step `t`, compiled once per rule so that each rule's step has no
    /// branch on the others. In named phases, as shaders/lazy.wgsl's `step_lazy`.
    #[inline(always)]
    fn step_as<R: Rule>(&mut self, model: &Model, t: u32, rule: &R) -> Option<StepReport> {
        // Every active set comes from this layout's tile coder, whose features
        // are all below `features` (`Layout::active_features`), so with one
        // record per feature `at` may skip the bounds check.
        assert_eq!(
            self.records.len(),
            model.layout.features,
            "a state of another layout"
        );
        let (mu, sigma, v_now, read) = self.policy(model, t, rule)?;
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
        let delta = self.td_error(model, &tr, v_now)?;
        rule.act(&mut self.own[..R::HEAD], t, tr.applied);
        let u = model
            .agent
            .update(rule.step(tr.feedback), delta, tr.action, mu, sigma);
        self.update_active(model, t, rule, &u);
        self.update_idle(t, delta, tr.feedback, traces::<R>());
        self.settle(model, t, rule);
        rule.after(
            model,
            &mut self.own,
            t,
            tr.feedback,
            tr.s,
            &mut self.settling,
        );
        // Slot t + 1 now holds s_{t+1} (its old step was settled), and s_t ← s_{t+1}.
        let ring = &mut self.ring;
        let slot = ((t + 1) & ring.mask) as usize;
        ring.s[slot] = tr.s;
        ring.sums[slot] = [0.0; 2];
        ring.feedback_sums[slot] = 0.0;
        std::mem::swap(&mut self.active, &mut self.active_next);
        self.theta = tr.theta;
        self.smoothed = tr.smoothed;
        self.human = tr.human;
        self.trainer
            .moved_on(t, tr.theta, &tr.pending, tr.attentive);
        Some(StepReport::of(&tr, sigma))
    }

    /// s_t's features, brought up to date, and §4.1's policy, V(s_t) and
    /// what the rule reads of s_t, read off them in one pass (sums in index
    /// order, as dense). `None` when μ or σ is not finite.
    #[inline(always)]
    fn policy<R: Rule>(&mut self, model: &Model, t: u32, rule: &R) -> Option<(f32, f32, f32, f32)> {
        let agent = &model.agent;
        let (mut mu, mut w_sigma_x, mut v_now, mut read) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
        for &i in self.active.iter() {
            let r = at(&mut self.records, i);
            let slot = rules::slot_mut::<R>(&mut self.own, i);
            r.catch_up(agent, rule, slot, &self.ring, t);
            mu += r.w_mu;
            w_sigma_x += r.w_sigma;
            v_now += r.v;
            if R::READS {
                read += slot[0];
            }
        }
        let sigma = agent.sigma(w_sigma_x);
        (mu.is_finite() && w_sigma_x.is_finite() && sigma.is_finite())
            .then_some((mu, sigma, v_now, read))
    }

    /// §4.3: the TD error, V(s_{t+1}) with the weights before this step's
    /// update; `None` when it is not finite.
    #[inline(always)]
    fn td_error(&mut self, model: &Model, tr: &Transition, v_now: f32) -> Option<f32> {
        let (agent, ring) = (&model.agent, &self.ring);
        let mut v_next = 0.0f32;
        for &i in self.active_next.iter() {
            let r = &*at(&mut self.records, i);
            v_next += mad(agent.alpha_v, ring.sums[ring.entry(r.since)][0], r.v);
        }
        let delta = learn::td_error(tr.mdp_reward, tr.shaping, agent.gamma, v_next, v_now);
        delta.is_finite().then_some(delta)
    }

    /// §4.4–6 where x = 1, whose critic trace is min(c·e_v + 1, 1) = 1, and
    /// the rule's slot.
    #[inline(always)]
    fn update_active<R: Rule>(&mut self, model: &Model, t: u32, rule: &R, u: &Update) {
        let agent = &model.agent;
        for &i in self.active.iter() {
            let r = at(&mut self.records, i);
            r.v = learn::weight(r.v, u.step_v, 1.0);
            r.e_mu = learn::actor_trace(agent.lambda_w, r.e_mu, u.deviation, 1.0);
            r.w_mu = learn::weight(r.w_mu, u.step_mu, r.e_mu);
            r.e_sigma = learn::actor_trace(agent.lambda_w, r.e_sigma, u.spread, 1.0);
            r.w_sigma = learn::weight(r.w_sigma, u.step_sigma, r.e_sigma);
            if R::LEARNS {
                let mut w = [r.w_mu, r.w_sigma];
                rule.learn(rules::slot_mut::<R>(&mut self.own, i), &mut w, u, 1.0);
                [r.w_mu, r.w_sigma] = w;
            }
            r.since = t + 1;
        }
    }

    /// ... and where x = 0, into the sums of the last K steps (A_h for a
    /// rule with traces, when feedback arrived).
    #[inline(always)]
    fn update_idle(&mut self, t: u32, delta: f32, feedback: f32, traces: bool) {
        let ring = &mut self.ring;
        let k = ring.k;
        for tau in t.saturating_sub(k)..t {
            let sums = &mut ring.sums[(tau & ring.mask) as usize];
            sums[0] = mad(delta, ring.pow_c[(t - tau) as usize], sums[0]);
            sums[1] = mad(delta, ring.pow_lambda[(t - tau) as usize], sums[1]);
        }
        if traces && feedback != 0.0 {
            for tau in t.saturating_sub(k)..t {
                let a_h = &mut ring.feedback_sums[(tau & ring.mask) as usize];
                *a_h = mad(feedback, ring.pow_rule[(t - tau) as usize], *a_h);
            }
        }
    }

    /// Step t − K leaves the ring: its features still idle since are settled.
    #[inline(always)]
    fn settle<R: Rule>(&mut self, model: &Model, t: u32, rule: &R) {
        let ring = &self.ring;
        if t < ring.k {
            return;
        }
        let tau = t - ring.k;
        let slot = (tau & ring.mask) as usize;
        model
            .layout
            .active_features(ring.s[slot], &mut self.settling);
        for &i in self.settling.iter() {
            let r = at(&mut self.records, i);
            if r.since == tau + 1 {
                let own = rules::slot_mut::<R>(&mut self.own, i);
                let a = ring.sums(tau + 1, traces::<R>());
                let w = r.weights_as(&model.agent, rule, own, a);
                rule.settle(own);
                *r = Record::resting(w, [0.0; 2]);
            }
        }
    }
}

//! The lazy method: Algorithm 1 with §4.4–6 applied lazily. The dense
//! reference touches every feature every step, yet a feature outside s_t only
//! sees its traces decay. So each feature keeps the step τ it was last active
//! (its critic trace was then exactly 1) with its weights and actor traces as
//! they were then; while it stays inactive its weights move by
//!
//!   v(s)  = v(τ)  + α_v·A_c(τ, s),         A_c(τ, s) = Σ_{τ<u≤s} δ_u c^{u−τ},  c = λ_v·γ
//!   w(s)  = w(τ)  + α·e(τ)·A_λ(τ, s),      A_λ likewise with λ_w,
//!
//! and it is brought up to date only when s_t next contains it. The sums A
//! are kept for the last K values of τ, K the least with max(c, λ_w)^K ≤ the
//! cutoff; a feature idle for K steps is settled with its K-term sums and its
//! traces dropped. What that drops is a tail below cutoff·|e|·Σ|δ_u| c^{u−τ−K}:
//! with the default cutoff 1e-7 it is below f32's resolution of the weights.
//! About 4·m records are touched per step, whatever the number of features.
//!
//! Ring slot τ & mask holds s_τ and (A_c(τ, t), A_λ(τ, t)); at the start of
//! step t, slot t holds s_t with empty sums. The fast CPU backend steps this
//! state; the GPU's lazy kernel (shaders/lazy.wgsl) holds the same records
//! and ring, slot for slot, so states move between them unchanged.

use super::trial::Stepper;
use super::StepReport;
use crate::model::agent::Agent;
use crate::model::feedback::PENDING;
use crate::model::learn::{self, Update};
use crate::model::tiles::Layout;
use crate::model::{emg::CHANNELS, Model, Start};

/// The default truncation of the lazy sums (see the module's comment).
pub const DEFAULT_CUTOFF: f64 = 1e-7;

/// K: steps a feature's traces are followed after it was last active, the
/// least with max(c, λ_w)^K ≤ `cutoff`, or the whole run when the traces
/// never decay that far.
pub fn follow_len(critic_decay: f32, lambda_w: f32, cutoff: f64, steps: u32) -> u32 {
    let decay = f64::from(critic_decay.max(lambda_w));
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

/// x^j for j in 0..=K, by repeated multiplication.
pub fn powers(x: f32, k: u32) -> Vec<f32> {
    let mut p = vec![1.0f32; k as usize + 1];
    for j in 1..p.len() {
        p[j] = p[j - 1] * x;
    }
    p
}

/// Ring slots for K followed steps and the current one: a power of two, so
/// that a step's slot is a mask.
pub fn ring_len(k: u32) -> u32 {
    (k + 1).next_power_of_two()
}

/// The sums (A_c, A_λ) of a feature last active at τ = since − 1, read from
/// one trial's ring as [`Lazy::ring`] and the GPU's lazy kernel hold it.
pub fn ring_sums(ring: &[[f32; 4]], since: u32) -> [f32; 2] {
    match since {
        0 => [0.0; 2],
        since => {
            let slot = ring[(since - 1) as usize & (ring.len() - 1)];
            [slot[2], slot[3]]
        }
    }
}

/// One feature's learning state at its step τ, in one 24-byte record so a
/// touch costs one cache line. The GPU's lazy kernel holds the same bytes.
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct Record {
    pub w_mu: f32,
    pub w_sigma: f32,
    pub v: f32,
    pub e_mu: f32,
    pub e_sigma: f32,
    /// τ + 1, or 0 for a feature with no live trace (so that zeroed memory
    /// is the state before step 0).
    since: u32,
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
    /// The feedback on its way (TRAINERS.md §A).
    pub pending: [f32; PENDING],
}

/// The last K steps' sums, at slot τ & mask (the ring holds more than K slots).
struct Ring {
    /// K, the steps a feature is followed (see `follow_len`).
    k: u32,
    mask: u32,
    /// Per slot: s_τ, and (A_c(τ, t), A_λ(τ, t)); `sums` has one more entry,
    /// always zero, for the features with no live trace.
    s: Vec<[f32; 2]>,
    sums: Vec<[f32; 2]>,
    /// c^j and λ_w^j for j in 0..=K.
    pow_c: Vec<f32>,
    pow_lambda: Vec<f32>,
}

impl Ring {
    fn new(critic_decay: f32, lambda_w: f32, cutoff: f64, steps: u32) -> Ring {
        let k = follow_len(critic_decay, lambda_w, cutoff, steps);
        let slots = ring_len(k) as usize;
        Ring {
            k,
            mask: slots as u32 - 1,
            s: vec![[0.0; 2]; slots],
            sums: vec![[0.0; 2]; slots + 1],
            pow_c: powers(critic_decay, k),
            pow_lambda: powers(lambda_w, k),
        }
    }

    /// The sums (A_c, A_λ) of a feature last active at τ = since − 1, up to
    /// the last step. Whether a feature has a live trace is as good as random,
    /// so this selects the zero entry rather than branching.
    #[inline(always)]
    fn sums(&self, since: u32) -> [f32; 2] {
        let slot = since.wrapping_sub(1) & self.mask;
        let zero = self.mask + 1;
        self.sums[if since == 0 { zero } else { slot } as usize]
    }

    /// λ_w^(t − since): the actor traces' decay since a feature's step τ
    /// (any power for a feature with no live trace, whose traces are zero).
    #[inline(always)]
    fn decay(&self, since: u32, t: u32) -> f32 {
        self.pow_lambda[t.wrapping_sub(since).min(self.k) as usize]
    }
}

impl Record {
    /// τ + 1 of the step the feature was last active, or 0.
    pub fn since(&self) -> u32 {
        self.since
    }

    /// Folds in the sums `a` = (A_c, A_λ) since τ: the weights after the last step.
    #[inline(always)]
    pub fn weights(&self, agent: &Agent, a: [f32; 2]) -> [f32; 3] {
        [
            self.w_mu + agent.alpha_mu * self.e_mu * a[1],
            self.w_sigma + agent.alpha_sigma * self.e_sigma * a[1],
            self.v + agent.alpha_v * a[0],
        ]
    }

    /// The feature brought to step t − 1 with no live trace left behind:
    /// its weights take the sums, its actor traces decay for the idle steps.
    /// Without a branch: a feature with no live trace has zero sums and
    /// zero actor traces, so it comes out as it went in.
    #[inline(always)]
    fn catch_up(&mut self, agent: &Agent, ring: &Ring, t: u32) {
        let [w_mu, w_sigma, v] = self.weights(agent, ring.sums(self.since));
        let decay = ring.decay(self.since, t);
        *self = Record {
            w_mu,
            w_sigma,
            v,
            e_mu: self.e_mu * decay,
            e_sigma: self.e_sigma * decay,
            since: 0,
        };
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
    pub fn new(model: &Model, cutoff: f64, steps: u32) -> Lazy {
        let agent = &model.agent;
        let Start {
            theta,
            smoothed,
            s,
            active,
        } = Start::new(model);
        let mut ring = Ring::new(agent.critic_decay, agent.lambda_w, cutoff, steps);
        ring.s[0] = s;
        Lazy {
            records: vec![bytemuck::Zeroable::zeroed(); model.layout.features],
            active_next: active.clone(),
            settling: active.clone(),
            active,
            ring,
            theta,
            smoothed,
            human: 0.0,
            pending: [0.0; PENDING],
        }
    }

    /// Bytes of one trial's state for a layout and ring length.
    pub fn bytes(layout: &Layout, slots: u32) -> u64 {
        let records = std::mem::size_of::<Record>() as u64 * layout.features as u64;
        let active = 3 * 4 * layout.active as u64;
        // s and sums per slot, the zero entry, and the two powers' tables.
        let ring = u64::from(slots) * (8 + 8) + 8 + 2 * 4 * (u64::from(slots) + 1);
        let pending = 4 * PENDING as u64;
        records + active + ring + pending
    }

    /// Each feature's current (w_μ, w_σ, v), in feature order.
    fn current<'a>(&'a self, agent: &'a Agent) -> impl Iterator<Item = [f32; 3]> + 'a {
        self.records
            .iter()
            .map(|r| r.weights(agent, self.ring.sums(r.since)))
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

    /// Per ring slot: s_τ, A_c and A_λ, as the GPU's lazy kernel holds it.
    pub fn ring(&self) -> Vec<[f32; 4]> {
        self.ring
            .s
            .iter()
            .zip(&self.ring.sums)
            .map(|(s, a)| [s[0], s[1], a[0], a[1]])
            .collect()
    }
}

impl Stepper for Lazy {
    #[inline(always)]
    fn step(&mut self, model: &Model, t: u32) -> Option<StepReport> {
        let agent = &model.agent;
        let Lazy {
            records,
            active,
            active_next,
            settling,
            ring,
            ..
        } = self;
        // Every active set comes from this layout's tile coder, whose features
        // are all below `features` (`Layout::active_features`), so with one
        // record per feature `at` may skip the bounds check.
        assert_eq!(
            records.len(),
            model.layout.features,
            "a state of another layout"
        );
        let records = &mut records[..];
        // s_t's features, brought up to date, and §4.1's policy and V(s_t)
        // read off them in one pass (three sums in index order, as dense).
        let (mut mu, mut w_sigma_x, mut v_now) = (0.0f32, 0.0f32, 0.0f32);
        for &i in active.iter() {
            let r = at(records, i);
            r.catch_up(agent, ring, t);
            mu += r.w_mu;
            w_sigma_x += r.w_sigma;
            v_now += r.v;
        }
        let sigma = agent.sigma(w_sigma_x);
        if !(mu.is_finite() && w_sigma_x.is_finite() && sigma.is_finite()) {
            return None;
        }
        // §4.2, §1, §5, §2, §3: act, move, feedback, and s_{t+1}.
        let tr = model.transition(
            t,
            self.theta,
            self.human,
            &self.pending,
            &self.smoothed,
            mu,
            sigma,
        );
        model.layout.active_features(tr.s, active_next);

        // §4.3: the TD error, V(s_{t+1}) with the weights before this step's update.
        let mut v_next = 0.0f32;
        for &i in active_next.iter() {
            let r = &*at(records, i);
            v_next += r.v + agent.alpha_v * ring.sums(r.since)[0];
        }
        let delta = learn::td_error(tr.mdp_reward, tr.human, agent.gamma, v_next, v_now);
        if !delta.is_finite() {
            return None;
        }
        // §4.4–6 where x = 1, whose critic trace is min(c·e_v + 1, 1) = 1.
        let u = Update::new(agent, delta, tr.action, mu, sigma);
        for &i in active.iter() {
            let r = at(records, i);
            r.v = learn::weight(r.v, u.step_v, 1.0);
            r.e_mu = learn::actor_trace(agent.lambda_w, r.e_mu, u.deviation, 1.0);
            r.w_mu = learn::weight(r.w_mu, u.step_mu, r.e_mu);
            r.e_sigma = learn::actor_trace(agent.lambda_w, r.e_sigma, u.spread, 1.0);
            r.w_sigma = learn::weight(r.w_sigma, u.step_sigma, r.e_sigma);
            r.since = t + 1;
        }
        // ... and where x = 0, into the sums of the last K steps.
        let k = ring.k;
        for tau in t.saturating_sub(k)..t {
            let sums = &mut ring.sums[(tau & ring.mask) as usize];
            sums[0] += delta * ring.pow_c[(t - tau) as usize];
            sums[1] += delta * ring.pow_lambda[(t - tau) as usize];
        }
        // Step t − K leaves the ring: its features still idle since are settled.
        if t >= k {
            let tau = t - k;
            let slot = (tau & ring.mask) as usize;
            model.layout.active_features(ring.s[slot], settling);
            for &i in settling.iter() {
                let r = at(records, i);
                if r.since == tau + 1 {
                    let [w_mu, w_sigma, v] = r.weights(agent, ring.sums[slot]);
                    *r = Record {
                        w_mu,
                        w_sigma,
                        v,
                        e_mu: 0.0,
                        e_sigma: 0.0,
                        since: 0,
                    };
                }
            }
        }
        // Slot t + 1 now holds s_{t+1} (its old step was settled), and s_t ← s_{t+1}.
        let slot = ((t + 1) & ring.mask) as usize;
        ring.s[slot] = tr.s;
        ring.sums[slot] = [0.0; 2];
        std::mem::swap(&mut self.active, &mut self.active_next);
        self.theta = tr.theta;
        self.smoothed = tr.smoothed;
        self.human = tr.human;
        self.pending = tr.pending;
        Some(StepReport::of(&tr, sigma))
    }

    fn weights_finite(&mut self, model: &Model) -> bool {
        self.current(&model.agent)
            .all(|w| w.iter().all(|x| x.is_finite()))
    }
}

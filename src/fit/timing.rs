//! When feedback comes (TRAINERS.md §E): an attentive trainer speaks about
//! step t with probability P(feedback)·2^(−t/T) where it can see the change;
//! attention is a two-state Markov chain, attentive at step 0, fitted as a
//! hidden Markov model by forward–backward. The chain runs over the
//! origins u = s − d of the steps s at which feedback may arrive.

use super::evidence::Evidence;
use super::optimize::{golden, logistic, nelder_mead};

/// P(feedback), 1/`attention_on`, 1/`attention_off` and 1/T: the chance
/// to speak, to tire of attending, to return, and the fatigue's rate.
pub type Timing = [f64; 4];

/// Which of a timing's parameters a model has: P(feedback) always.
#[derive(Clone, Copy, Debug)]
pub struct Free {
    pub attends: bool,
    pub tires: bool,
}

impl Free {
    fn active(self) -> Vec<usize> {
        let mut v = vec![0];
        if self.attends {
            v.extend([1, 2]);
        }
        if self.tires {
            v.push(3);
        }
        v
    }
}

/// The most 1/T a fit considers: a half-life of 10 steps.
pub const MOST_FADE: f64 = 0.1;

/// One trial's arrivals and their chances, attentive, under a timing.
struct Chain<'a> {
    arrivals: &'a [u32],
    attentive: Vec<f64>,
}

fn chains<'a>(evidence: &'a [Evidence], x: &Timing) -> Vec<Chain<'a>> {
    evidence
        .iter()
        .map(|e| Chain {
            arrivals: &e.arrivals,
            attentive: e.emissions(x[0], x[3]),
        })
        .collect()
}

/// Expected counts of the chain's moves, and each step's P(attentive).
struct Posterior {
    leave: f64,
    stay: f64,
    back: f64,
    away: f64,
    attentive: Vec<Vec<f64>>,
}

/// The log-likelihood of every chain, and (`smooth`) its posterior.
fn forward_backward(
    chains: &[Chain],
    x: &Timing,
    attends: bool,
    smooth: bool,
) -> (f64, Option<Posterior>) {
    let (leave, back) = (if attends { x[1] } else { 0.0 }, x[2]);
    let mut ll = 0.0;
    let mut post = Posterior {
        leave: 0.0,
        stay: 0.0,
        back: 0.0,
        away: 0.0,
        attentive: Vec::new(),
    };
    for ch in chains {
        let m = ch.arrivals.len();
        let e1 = &ch.attentive;
        let e0 = |u: usize| f64::from(u8::from(ch.arrivals[u] == 0));
        if !attends {
            ll += e1.iter().map(|e| e.ln()).sum::<f64>();
            if smooth {
                post.attentive.push(vec![1.0; m]);
            }
            continue;
        }
        let mut alpha = Vec::with_capacity(m);
        let mut scale = Vec::with_capacity(m);
        let (mut a1, mut a0) = (1.0, 0.0);
        for u in 0..m {
            if u > 0 {
                (a1, a0) = (
                    a1 * (1.0 - leave) + a0 * back,
                    a1 * leave + a0 * (1.0 - back),
                );
            }
            (a1, a0) = (a1 * e1[u], a0 * e0(u));
            let c = a1 + a0;
            if c <= 0.0 {
                return (f64::NEG_INFINITY, None);
            }
            ll += c.ln();
            (a1, a0) = (a1 / c, a0 / c);
            alpha.push([a1, a0]);
            scale.push(c);
        }
        if !smooth {
            continue;
        }
        let mut attentive = vec![0.0; m];
        let (mut b1, mut b0) = (1.0, 1.0);
        for u in (0..m).rev() {
            attentive[u] = alpha[u][0] * b1;
            if u > 0 {
                let [p1, p0] = alpha[u - 1];
                let c = scale[u];
                post.stay += p1 * (1.0 - leave) * e1[u] * b1 / c;
                post.leave += p1 * leave * e0(u) * b0 / c;
                post.back += p0 * back * e1[u] * b1 / c;
                post.away += p0 * (1.0 - back) * e0(u) * b0 / c;
                (b1, b0) = (
                    ((1.0 - leave) * e1[u] * b1 + leave * e0(u) * b0) / c,
                    (back * e1[u] * b1 + (1.0 - back) * e0(u) * b0) / c,
                );
            }
        }
        post.attentive.push(attentive);
    }
    (ll, smooth.then_some(post))
}

/// The log-likelihood of the arrivals under `x`.
pub fn log_likelihood(evidence: &[Evidence], x: &Timing, free: Free) -> f64 {
    forward_backward(&chains(evidence, x), x, free.attends, false).0
}

/// P(feedback) that maximises the expected log-likelihood, given each
/// step's P(attentive) (EM's M-step): the binomial's share of the origins
/// that spoke, where the trainer does not tire; else searched on its logit.
fn best_p(evidence: &[Evidence], x: &Timing, attentive: &[Vec<f64>]) -> f64 {
    if x[3] == 0.0 {
        let (mut said, mut could) = (0.0, 0.0);
        for (e, w) in evidence.iter().zip(attentive) {
            for u in 0..e.arrivals.len() {
                said += w[u] * f64::from(e.arrivals[u]);
                could += w[u] * f64::from(e.window[u]);
            }
        }
        let share = f64::from(evidence[0].shape.jitter + 1);
        return (share * said / could.max(1e-300)).clamp(1e-12, 1.0);
    }
    let expected = |z: f64| {
        let mut y = *x;
        y[0] = logistic(z);
        chains(evidence, &y)
            .iter()
            .zip(attentive)
            .map(|(ch, w)| {
                ch.attentive
                    .iter()
                    .zip(w)
                    .filter(|(_, &w)| w > 0.0)
                    .map(|(e, w)| w * e.max(1e-300).ln())
                    .sum::<f64>()
            })
            .sum::<f64>()
    };
    logistic(golden(expected, -20.0, 20.0, 50))
}

/// EM at the fatigue `x[3]`: P(feedback) and, where the trainer
/// `attends`, the chain's two chances, from `x`.
fn expectation_maximisation(evidence: &[Evidence], mut x: Timing, attends: bool) -> (Timing, f64) {
    let mut last = f64::NEG_INFINITY;
    for _ in 0..200 {
        let (ll, post) = forward_backward(&chains(evidence, &x), &x, attends, true);
        let Some(post) = post else { break };
        x[0] = best_p(evidence, &x, &post.attentive);
        if attends {
            x[1] = (post.leave / (post.leave + post.stay).max(1e-300)).clamp(1e-6, 1.0);
            x[2] = (post.back / (post.back + post.away).max(1e-300)).clamp(1e-6, 1.0);
        }
        if (ll - last).abs() < 1e-8 * (1.0 + ll.abs()) || !attends {
            break;
        }
        last = ll;
    }
    let ll = forward_backward(&chains(evidence, &x), &x, attends, false).0;
    (x, ll)
}

/// The maximum-likelihood timing of the parameters `free` leaves free,
/// from `start` (the others held there), and its log-likelihood: EM at
/// `start`'s fatigue, then, where the trainer may tire, the simplex from
/// the best of a few half-lives.
pub fn best(evidence: &[Evidence], start: Timing, free: Free) -> (Timing, f64) {
    let mut found = expectation_maximisation(evidence, start, free.attends);
    if free.tires {
        // Half-lives from a tenth of the longest trial to ten times it,
        // each with P(feedback) and the chain refitted.
        let steps = evidence
            .iter()
            .map(|e| e.arrivals.len())
            .max()
            .unwrap_or(1)
            .max(1) as f64;
        for half in [0.1, 0.3, 1.0, 3.0, 10.0] {
            let mut x = found.0;
            x[3] = (1.0 / (half * steps)).min(MOST_FADE);
            let tired = expectation_maximisation(evidence, x, free.attends);
            if tired.1 > found.1 {
                found = tired;
            }
        }
    }
    if free.attends || free.tires {
        found = polish(evidence, found, free, None);
    }
    found
}

/// Coordinates in which the simplex moves freely: logits of the chances,
/// the logarithm of the fatigue.
fn to_free(i: usize, v: f64) -> f64 {
    match i {
        3 => v.max(1e-12).ln(),
        _ => {
            let v = v.clamp(1e-12, 1.0 - 1e-12);
            (v / (1.0 - v)).ln()
        }
    }
}

fn from_free(i: usize, z: f64) -> f64 {
    match i {
        3 => z.exp().min(MOST_FADE),
        _ => logistic(z),
    }
}

/// The simplex from `found`, with parameter `held` (index, value) fixed.
pub fn polish(
    evidence: &[Evidence],
    found: (Timing, f64),
    free: Free,
    held: Option<(usize, f64)>,
) -> (Timing, f64) {
    let moving: Vec<usize> = free
        .active()
        .into_iter()
        .filter(|&i| held.is_none_or(|(h, _)| h != i))
        .collect();
    let mut base = found.0;
    if let Some((h, v)) = held {
        base[h] = v;
    }
    let place = |z: &[f64]| {
        let mut x = base;
        for (k, &i) in moving.iter().enumerate() {
            x[i] = from_free(i, z[k]);
        }
        x
    };
    let start: Vec<f64> = moving.iter().map(|&i| to_free(i, base[i])).collect();
    let (z, ll) = nelder_mead(|z| log_likelihood(evidence, &place(z), free), &start, 0.3);
    let x = place(&z);
    match held {
        None if found.1 > ll => found,
        _ => (x, ll),
    }
}

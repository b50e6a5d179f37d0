//! Which sign a feedback has (TRAINERS.md §E, then §5): the trainer
//! believes +1 with probability π(Δ) = σ(Δ/τ) (τ = 0: +1 iff Δ > 0) and is
//! right with probability c = P(correct). An event whose origin is not
//! known (a jitter) is a mixture over the origins it may have come from,
//! each as likely where the trainer could see it.

use super::evidence::Evidence;
use super::optimize::{bisect_decreasing, golden, logistic};

/// The most τ a fit considers, rad: ten times the largest step the arm
/// takes (the action's clip, 0.1 rad), far beyond which every sign is a coin.
pub const MOST_NOISE: f64 = 1.0;

fn believed(delta: f32, tau: f64) -> f64 {
    if tau == 0.0 {
        f64::from(u8::from(delta > 0.0))
    } else {
        logistic(f64::from(delta) / tau)
    }
}

/// For each event, x = P(the trainer believed its sign correct | its
/// origins), so that P(sign) = (1 − x) + c·(2x − 1).
pub fn beliefs(evidence: &[Evidence], tau: f64) -> Vec<f64> {
    let mut xs = Vec::new();
    for ev in evidence {
        for &(sign, lo, hi) in &ev.events {
            let (mut plus, mut seen) = (0.0, 0.0);
            for t in lo..=hi {
                if ev.seen[t] {
                    plus += believed(ev.delta[t], tau);
                    seen += 1.0;
                }
            }
            let x = plus / seen;
            xs.push(if sign > 0 { x } else { 1.0 - x });
        }
    }
    xs
}

/// The log-likelihood of the signs at P(correct) `c`.
pub fn log_likelihood(xs: &[f64], c: f64) -> f64 {
    xs.iter()
        .map(|&x| ((1.0 - x) + c * (2.0 * x - 1.0)).max(0.0).ln())
        .sum()
}

/// The c in [0, 1] that maximises it (the log-likelihood is concave in c).
pub fn best_correct(xs: &[f64]) -> f64 {
    let slope = |c: f64| -> f64 {
        xs.iter()
            .map(|&x| (2.0 * x - 1.0) / ((1.0 - x) + c * (2.0 * x - 1.0)).max(1e-300))
            .sum()
    };
    if slope(1.0) >= 0.0 {
        return 1.0;
    }
    if slope(0.0) <= 0.0 {
        return 0.0;
    }
    bisect_decreasing(slope, 0.0, 1.0)
}

/// (c, τ, log-likelihood) at their best, τ free when `noisy`, else 0; or
/// with τ held at `tau`.
pub fn best(evidence: &[Evidence], noisy: bool, tau: Option<f64>) -> (f64, f64, f64) {
    let at = |tau: f64| {
        let xs = beliefs(evidence, tau);
        let c = best_correct(&xs);
        (c, tau, log_likelihood(&xs, c))
    };
    match tau {
        Some(tau) => at(tau),
        None => noisiest(noisy, at, |r| r.2),
    }
}

/// The best log-likelihood with c held at `c` and τ free (or 0).
pub fn with_correct(evidence: &[Evidence], c: f64, noisy: bool) -> f64 {
    noisiest(
        noisy,
        |tau| log_likelihood(&beliefs(evidence, tau), c),
        |&ll| ll,
    )
}

/// What `at` gives at τ = 0 or, where the trainer may be `noisy`, at the
/// τ on a log scale from 10⁻⁵ rad to `MOST_NOISE` whose `score` is best,
/// if that is better.
fn noisiest<T>(noisy: bool, at: impl Fn(f64) -> T, score: impl Fn(&T) -> f64) -> T {
    let sharp = at(0.0);
    if !noisy {
        return sharp;
    }
    let x = golden(|x| score(&at(x.exp())), 1e-5f64.ln(), MOST_NOISE.ln(), 40);
    let soft = at(x.exp());
    if score(&soft) > score(&sharp) {
        soft
    } else {
        sharp
    }
}

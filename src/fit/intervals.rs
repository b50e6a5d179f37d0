//! 95 % intervals by profile likelihood: the values of a parameter at
//! which the log-likelihood, the other parameters refitted, stays within
//! χ²₁(0.95)/2 = 1.92 of its maximum.

use super::estimate::{self, Estimate, Family, Person};
use super::evidence::Evidence;
use super::signs;
use super::timing;
use crate::model::params::{MAX_HORIZON, MAX_LATENESS};

/// Half the 95 % quantile of χ² with one degree of freedom.
pub const DROP: f64 = 3.841_458_820_694_124 / 2.0;

/// An interval's ends, each either where the profile falls `DROP` below
/// `top` or the range's own end: found along a ladder of fractions of
/// the way from `at` to the end, then by bisection.
pub fn continuous(prof: impl Fn(f64) -> f64, at: f64, [lo, hi]: [f64; 2], top: f64) -> [f64; 2] {
    let target = top - DROP;
    let side = |end: f64| -> f64 {
        if (end - at).abs() <= f64::EPSILON * end.abs().max(1.0) {
            return end;
        }
        let mut inside = at;
        for f in [1e-4, 1e-3, 1e-2, 0.03, 0.1, 0.2, 0.35, 0.5, 0.7, 0.85, 1.0] {
            let x = at + (end - at) * f;
            if prof(x) < target {
                let (mut a, mut b) = (inside, x);
                for _ in 0..14 {
                    let m = 0.5 * (a + b);
                    if prof(m) >= target {
                        a = m;
                    } else {
                        b = m;
                    }
                }
                return 0.5 * (a + b);
            }
            inside = x;
        }
        end
    };
    [side(lo), side(hi)]
}

/// The threshold's drop: no event can lie below ε, so the truth is never
/// above the largest threshold its events allow, and the whole 5 % lies
/// below: the m speakable steps just under that end are all silent with
/// chance (1 − x)^m, which reaches 5 % where the log-likelihood has
/// fallen by −ln 0.05.
pub const ONE_SIDED: f64 = 2.995_732_273_553_991;

/// The hull of the values whose profile stays within `drop` of `top`.
pub fn discrete(profile: &[(f64, f64)], top: f64, drop: f64) -> [f64; 2] {
    let inside: Vec<f64> = profile
        .iter()
        .filter(|(_, ll)| *ll >= top - drop)
        .map(|(v, _)| *v)
        .collect();
    let lo = inside.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = inside.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    [lo, hi]
}

/// Each parameter's interval at the estimate `e` of `family`, in the
/// fit's own units (the chances, not the spells; 1/T), with its range;
/// `None` for a parameter the family does not have.
pub fn all(person: &Person, e: &Estimate, family: Family) -> Vec<Found> {
    let ev: Vec<Evidence> = person.evidence(e.shape).expect("the estimate gave the log");
    let top = e.ll();
    let free = family.free();
    let mut out = Vec::new();
    let timing_at = |i: usize, v: f64| {
        e.signs_ll + timing::polish(&ev, (e.timing, e.timing_ll), free, Some((i, v))).1
    };
    let mut timing_row = |name, i, range: [f64; 2]| {
        let at = e.timing[i];
        out.push((
            name,
            at,
            continuous(|v| timing_at(i, v), at, range, top),
            range,
        ));
    };
    timing_row("p_feedback", 0, [1e-9, 1.0]);
    if family.attends {
        timing_row("attention_on", 1, [1e-6, 1.0]);
        timing_row("attention_off", 2, [1e-6, 1.0]);
    }
    if family.tires {
        timing_row("feedback_half_life", 3, [0.0, timing::MOST_FADE]);
    }
    let range = [0.0, 1.0];
    let c = continuous(
        |v| signs::with_correct(&ev, v, family.judges) + e.timing_ll,
        e.correct,
        range,
        top,
    );
    out.push(("p_correct", e.correct, c, range));
    if family.judges {
        let range = [0.0, signs::MOST_NOISE];
        let tau = continuous(
            |v| signs::best(&ev, true, Some(v)).2 + e.timing_ll,
            e.noise,
            range,
            top,
        );
        out.push(("trainer_noise", e.noise, tau, range));
    }
    out.extend(
        estimate::parts(family)
            .into_iter()
            .map(|part| shape_row(person, e, family, part)),
    );
    out
}

/// One part of the shape's row: its name, estimate, interval and range.
fn shape_row(person: &Person, e: &Estimate, family: Family, part: usize) -> Found {
    let prof = estimate::profile(person, e, family, part);
    // Each one's whole range; a threshold's has no end.
    let (most, shape) = (f64::from(MAX_LATENESS), e.shape);
    let (name, at, range) = match part {
        0 => (
            "feedback_delay",
            shape.delay,
            [0.0, most - f64::from(shape.jitter)],
        ),
        1 => (
            "delay_jitter",
            shape.jitter,
            [0.0, most - f64::from(shape.delay)],
        ),
        2 => (
            "trainer_horizon",
            shape.horizon,
            [1.0, f64::from(MAX_HORIZON)],
        ),
        _ => {
            let top = e.ll().max(max_of(&prof));
            let at = f64::from(shape.threshold);
            let [lo, hi] = discrete(&prof, top, ONE_SIDED);
            let interval = [lo.min(at), hi.max(at)];
            return ("perception_threshold", at, interval, [0.0, f64::INFINITY]);
        }
    };
    let top = e.ll().max(max_of(&prof));
    // The profiles refit less than the search did: the estimate stays in.
    let (at, [lo, hi]) = (f64::from(at), discrete(&prof, top, DROP));
    (name, at, [lo.min(at), hi.max(at)], range)
}

/// A parameter's name, estimate, interval and range, in the fit's units.
pub type Found = (&'static str, f64, [f64; 2], [f64; 2]);

fn max_of(profile: &[(f64, f64)]) -> f64 {
    profile
        .iter()
        .map(|p| p.1)
        .fold(f64::NEG_INFINITY, f64::max)
}

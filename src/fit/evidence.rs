//! A log as the likelihood reads it (docs/PEOPLE.md), for one trainer
//! shape: the delay d and jitter j, the horizon k and the threshold ε. Each
//! step t is an origin the trainer may judge (TRAINERS.md §A, §E: Δ_t from
//! θ_{t+1−k}, θ_{t+1} and θ*(t+1), silent where |Δ_t| < ε); each event, at
//! the step s it arrived, came from one of the origins s − d − j … s − d.

use crate::output::feedback::TrialLog;

/// The discrete part of a trainer, and ε.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shape {
    pub delay: u32,
    pub jitter: u32,
    pub horizon: u32,
    pub threshold: f32,
}

impl Shape {
    /// §5's trainer: on time, judging the last step, seeing every change.
    pub const PROMPT: Shape = Shape {
        delay: 0,
        jitter: 0,
        horizon: 1,
        threshold: 0.0,
    };
}

/// Δ_t = |θ_{t+1−k} − θ*(t+1)| − |θ_{t+1} − θ*(t+1)| for every step t of
/// `log`, in f32 as the trainer computes it (θ_j = θ_0 for j < 0).
pub fn improvements(log: &TrialLog, horizon: u32) -> Vec<f32> {
    (0..log.steps())
        .map(|t| {
            let target = log.target[t + 1];
            let before = log.theta[(t + 1).saturating_sub(horizon as usize)];
            (before - target).abs() - (log.theta[t + 1] - target).abs()
        })
        .collect()
}

/// One trial under one shape.
pub struct Evidence {
    /// Δ_t of every origin, and whether the trainer could see it.
    pub delta: Vec<f32>,
    pub seen: Vec<bool>,
    /// Each event's sign and its origins' range [lo, hi].
    pub events: Vec<(i8, usize, usize)>,
    /// Events arrived at each step s = d + u, for u = 0 … n − 1 − d: the
    /// arrivals the log can show; and how many origins of each one's window
    /// could see their change.
    pub arrivals: Vec<u32>,
    pub window: Vec<u32>,
    pub shape: Shape,
}

impl Evidence {
    /// `None` where an event arrived before the delay allows, or every
    /// origin of one is below the threshold: this shape cannot have given it.
    pub fn new(log: &TrialLog, delta: &[f32], shape: Shape) -> Option<Evidence> {
        let (d, j) = (shape.delay as usize, shape.jitter as usize);
        let n = log.steps();
        let seen: Vec<bool> = delta.iter().map(|x| x.abs() >= shape.threshold).collect();
        let mut arrivals = vec![0u32; n.saturating_sub(d)];
        let mut events = Vec::with_capacity(log.events.len());
        for e in &log.events {
            let s = e.step as usize;
            let hi = s.checked_sub(d)?;
            let lo = hi.saturating_sub(j);
            if !seen[lo..=hi].contains(&true) {
                return None;
            }
            arrivals[hi] += 1;
            events.push((e.sign, lo, hi));
        }
        let mut window = vec![0u32; arrivals.len()];
        let mut count = 0u32;
        for u in 0..arrivals.len() {
            count += u32::from(seen[u]);
            if u > j {
                count -= u32::from(seen[u - j - 1]);
            }
            window[u] = count;
        }
        Some(Evidence {
            delta: delta.to_vec(),
            seen,
            events,
            arrivals,
            window,
            shape,
        })
    }

    /// The chance of what arrived at each step d + u, the trainer
    /// attentive: each origin t of its window that could see its change
    /// speaks with probability P(feedback)·2^(−t/T) and sends its feedback
    /// to one of the window's j + 1 steps, so the count is binomial over
    /// those origins (exactly §5's single draw where j = 0; the fatigue
    /// taken at the window's middle).
    pub fn emissions(&self, p: f64, fade: f64) -> Vec<f64> {
        let j = self.shape.jitter as f64;
        let share = p / (j + 1.0);
        (0..self.arrivals.len())
            .map(|u| {
                let x = if fade == 0.0 {
                    share
                } else {
                    share * (-fade * (u as f64 - 0.5 * j).max(0.0)).exp2()
                };
                binomial(self.window[u], self.arrivals[u], x.min(1.0 - 1e-12))
            })
            .collect()
    }
}

/// P(exactly n of k draws of chance x succeed).
fn binomial(k: u32, n: u32, x: f64) -> f64 {
    if n > k {
        return 0.0;
    }
    let ways: f64 = (0..n)
        .map(|i| f64::from(k - i) / f64::from(i + 1))
        .product();
    ways * x.powi(n as i32) * (1.0 - x).powi((k - n) as i32)
}

//! Groups aggregated over the conditions they share, as rliable does
//! (Agarwal, Schwarzer, Castro, Courville & Bellemare, "Deep Reinforcement
//! Learning at the Edge of the Statistical Precipice", NeurIPS 2021):
//!
//! - the interquartile mean (IQM) of each group's final errors, every
//!   condition's trials pooled: the mean of the middle half, as scipy's
//!   `trim_mean(x, 0.25)` (⌊n/4⌋ cut from each end), which rliable uses;
//! - the probability of improvement P(A < B) of each pair: in each
//!   condition, the Mann–Whitney statistic U/(n_A·n_B) of A's errors below
//!   B's (a tie counts ½), averaged over the conditions (rliable's
//!   `probability_of_improvement`, with lower error as better);
//! - 95 % percentile intervals of each by the stratified bootstrap: each
//!   condition's trials resampled on their own (rliable's
//!   `StratifiedBootstrap`), 2 000 resamples.
//!
//! A group of one cell (a control) stands in every condition: its trials
//! are counted once, and resampled once a draw.

use crate::analysis::stats::{self, RESAMPLES};
use rand::SeedableRng;

/// A value and its 95 % interval (none where the draws are not finite).
pub type Interval = (f64, Option<(f64, f64)>);

/// Each group's final errors in each condition: `errors[group][condition]`.
pub(super) struct Strata {
    pub errors: Vec<Vec<Vec<f64>>>,
    /// Whether a group is of one cell, the same errors in every condition.
    pub single: Vec<bool>,
}

/// The groups' aggregates over the conditions.
#[derive(Clone, Debug)]
pub struct Aggregates {
    /// Each group's trials counted (a group of one cell once).
    pub n: Vec<usize>,
    /// Each group's IQM and its interval.
    pub iqm: Vec<Interval>,
    /// Each pair's P(A < B) and its interval, in the pairs' order.
    pub improvement: Vec<Interval>,
}

impl Strata {
    /// Group `g`'s errors pooled over the conditions (a group of one cell's
    /// once).
    fn pooled(&self, errors: &[Vec<Vec<f64>>], g: usize) -> Vec<f64> {
        match self.single[g] {
            true => errors[g][0].clone(),
            false => errors[g].concat(),
        }
    }

    /// Each group's IQM, then each pair's P(A < B).
    fn figures(&self, errors: &[Vec<Vec<f64>>], pairs: &[(usize, usize)]) -> Vec<f64> {
        let iqm = (0..errors.len()).map(|g| stats::iqm(&self.pooled(errors, g)));
        let improvement = pairs.iter().map(|&(a, b)| {
            let at = errors[a].iter().zip(&errors[b]);
            at.map(|(x, y)| stats::below(x, y)).sum::<f64>() / errors[a].len() as f64
        });
        iqm.chain(improvement).collect()
    }

    /// The aggregates of the groups and of `pairs`, their intervals drawn
    /// from a generator seeded by `seed`.
    pub(super) fn aggregates(&self, pairs: &[(usize, usize)], seed: u64) -> Aggregates {
        let point = self.figures(&self.errors, pairs);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut draws: Vec<Vec<f64>> = vec![Vec::with_capacity(RESAMPLES); point.len()];
        for _ in 0..RESAMPLES {
            let resampled: Vec<Vec<Vec<f64>>> = self
                .errors
                .iter()
                .zip(&self.single)
                .map(|(group, &single)| match single {
                    true => vec![stats::resample(&group[0], &mut rng); group.len()],
                    false => group.iter().map(|x| stats::resample(x, &mut rng)).collect(),
                })
                .collect();
            for (d, v) in draws.iter_mut().zip(self.figures(&resampled, pairs)) {
                d.push(v);
            }
        }
        let mut intervals = point.into_iter().zip(draws).map(|(x, mut d)| {
            d.sort_by(f64::total_cmp);
            let bound = |q| stats::quantile(&d, q).filter(|v: &f64| !v.is_nan());
            (x, bound(0.025).zip(bound(0.975)))
        });
        let groups = self.errors.len();
        Aggregates {
            n: (0..groups)
                .map(|g| self.pooled(&self.errors, g).len())
                .collect(),
            iqm: intervals.by_ref().take(groups).collect(),
            improvement: intervals.collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_probability_of_improvement_is_mann_whitneys_u_over_the_pairs() {
        // Pairs (a, b) with a < b: 1 of (1,0) (1,2) (3,0) (3,2), and a tie.
        assert_eq!(stats::below(&[1.0, 3.0], &[0.0, 2.0]), 0.25);
        assert_eq!(stats::below(&[1.0], &[1.0]), 0.5);
        // U of scipy's mannwhitneyu([0, 2], [1, 3]) is 1: P(x > y) = 1/4.
        let (u, _) = stats::mann_whitney(&[0.0, 2.0], &[1.0, 3.0]).unwrap();
        assert_eq!(1.0 - stats::below(&[0.0, 2.0], &[1.0, 3.0]), u / 4.0);
    }

    #[test]
    fn a_group_of_one_cell_is_counted_once() {
        let strata = Strata {
            errors: vec![
                vec![vec![0.1, 0.2, 0.3, 0.4], vec![0.5, 0.6, 0.7, 0.8]],
                vec![vec![1.0, 2.0, 3.0, 4.0], vec![1.0, 2.0, 3.0, 4.0]],
            ],
            single: vec![false, true],
        };
        let got = strata.aggregates(&[(0, 1)], 7);
        assert_eq!(got.n, [8, 4]);
        assert!((got.iqm[0].0 - 0.45).abs() < 1e-12);
        assert_eq!(got.iqm[1].0, 2.5);
        assert_eq!(got.improvement[0].0, 1.0);
        let (lo, hi) = got.iqm[1].1.unwrap();
        assert!(lo <= 2.5 && 2.5 <= hi && lo >= 1.0 && hi <= 4.0);
    }
}

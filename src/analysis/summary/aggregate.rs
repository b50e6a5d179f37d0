//! Two groups compared across the conditions they share, as rliable does
//! (Agarwal, Schwarzer, Castro, Courville & Bellemare, "Deep Reinforcement
//! Learning at the Edge of the Statistical Precipice", NeurIPS 2021):
//!
//! - the interquartile mean (IQM) of each group's final errors, every
//!   condition's trials pooled: the mean of the middle half, as scipy's
//!   `trim_mean(x, 0.25)` (⌊n/4⌋ cut from each end), which rliable uses;
//! - the probability of improvement P(A < B): in each condition, the
//!   Mann–Whitney statistic U/(n_A·n_B) of A's errors below B's (a tie
//!   counts ½), averaged over the conditions (rliable's
//!   `probability_of_improvement`, with lower error as better);
//! - 95 % percentile intervals of each by the stratified bootstrap: each
//!   condition's trials resampled on their own (rliable's
//!   `StratifiedBootstrap`), 2 000 resamples.
//!
//! A tuned group enters as its winners' final trials (the summary's cells
//! of it); a group of one cell (a control) stands in every condition.

use super::{CellSummary, Summary};
use crate::analysis::stats::{self, RESAMPLES};
use crate::model::params::SPECS;
use crate::sweep::InputError;
use crate::table::batch::Columns;
use arrow_array::RecordBatch;
use rand::{RngCore, SeedableRng};
use std::collections::HashMap;

/// A value and its 95 % interval.
type Interval = (f64, (f64, f64));

/// The two groups' aggregates and the probability that A's error is below B's.
#[derive(Clone, Debug)]
pub struct Aggregates {
    pub groups: [String; 2],
    /// The conditions compared: the values of the keys the groups vary.
    pub conditions: Vec<String>,
    /// Each group's trials counted (a group of one cell is counted once,
    /// though it stands in every condition).
    pub n: [usize; 2],
    /// Each group's IQM and its interval.
    pub iqm: [Interval; 2],
    /// P(A < B) and its interval.
    pub improvement: Interval,
}

/// Each condition's errors of each group: (condition, A's, B's).
type Strata = Vec<(String, Vec<f64>, Vec<f64>)>;

/// The trials of one side (0: A, 1: B) in the conditions compared, a
/// group of one cell, which stands in every condition, counted once.
fn counted(strata: &Strata, side: usize, single: bool) -> usize {
    let of = |s: &(String, Vec<f64>, Vec<f64>)| if side == 0 { s.1.len() } else { s.2.len() };
    match single {
        true => strata.first().map_or(0, of),
        false => strata.iter().map(of).sum(),
    }
}

impl Summary {
    /// Groups `a` and `b` compared over the conditions they share.
    pub fn aggregates(&self, a: &str, b: &str) -> Result<Aggregates, InputError> {
        let (strata, single) = self.strata(a, b)?;
        let pooled = |s: &Strata, which: usize| -> Vec<f64> {
            s.iter()
                .flat_map(|(_, x, y)| if which == 0 { x } else { y })
                .copied()
                .collect()
        };
        let improvement =
            |s: &Strata| s.iter().map(|(_, x, y)| below(x, y)).sum::<f64>() / s.len() as f64;
        let figures = |s: &Strata| {
            [
                stats::iqm(&pooled(s, 0)),
                stats::iqm(&pooled(s, 1)),
                improvement(s),
            ]
        };
        let point = figures(&strata);
        // Seeded by the groups' names: the same intervals on every run.
        let seed = crate::sweep::xxh3(format!("aggregates\0{a}\0{b}\0").as_bytes());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
            u64::from_str_radix(&seed, 16).expect("a hex checksum"),
        );
        let mut draws: [Vec<f64>; 3] = Default::default();
        for _ in 0..RESAMPLES {
            let resampled: Strata = strata
                .iter()
                .map(|(c, x, y)| (c.clone(), resample(x, &mut rng), resample(y, &mut rng)))
                .collect();
            for (d, v) in draws.iter_mut().zip(figures(&resampled)) {
                d.push(v);
            }
        }
        let interval = |d: &mut Vec<f64>| {
            d.sort_by(f64::total_cmp);
            (
                stats::quantile(d, 0.025).unwrap_or(f64::NAN),
                stats::quantile(d, 0.975).unwrap_or(f64::NAN),
            )
        };
        let [da, db, dp] = &mut draws;
        Ok(Aggregates {
            groups: [a.to_string(), b.to_string()],
            conditions: strata.iter().map(|s| s.0.clone()).collect(),
            n: [
                counted(&strata, 0, single[0]),
                counted(&strata, 1, single[1]),
            ],
            iqm: [(point[0], interval(da)), (point[1], interval(db))],
            improvement: (point[2], interval(dp)),
        })
    }

    /// The registry indices of the keys that vary among `cells`, the
    /// tuned keys of groups `a` and `b` aside: a tuned group's winners differ
    /// in their tuned values, and those are not the condition.
    fn condition_keys(&self, a: &str, b: &str, cells: &[&CellSummary]) -> Vec<usize> {
        let tuned: Vec<&str> = self
            .groups
            .iter()
            .filter(|g| g.name == a || g.name == b)
            .filter_map(|g| g.tune.as_ref())
            .flat_map(|(_, keys)| keys.iter().map(String::as_str))
            .collect();
        (0..SPECS.len())
            .filter(|&i| !tuned.contains(&SPECS[i].name))
            .filter(|&i| cells.iter().any(|c| c.values[i] != cells[0].values[i]))
            .collect()
    }

    /// Each condition the two groups share, with each one's errors there,
    /// and whether each group is of one cell.
    /// Conditions are the values of the keys that vary among either group's
    /// cells; both must vary the same keys, unless one has a single cell,
    /// which then stands in every condition.
    fn strata(&self, a: &str, b: &str) -> Result<(Strata, [bool; 2]), InputError> {
        let cells = |g: &str| -> Result<Vec<&CellSummary>, InputError> {
            let cells: Vec<&CellSummary> = self.cells.iter().filter(|c| c.group == g).collect();
            match cells.is_empty() {
                true => Err(InputError::new(format!(
                    "--compare: no cells of a group `{g}` (the groups: {})",
                    self.groups
                        .iter()
                        .map(|g| g.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))),
                false => Ok(cells),
            }
        };
        if a == b {
            return Err(InputError::new(format!(
                "--compare: `{a}` twice; compare two different groups"
            )));
        }
        let (ca, cb) = (cells(a)?, cells(b)?);
        let varying = |cells: &[&CellSummary]| self.condition_keys(a, b, cells);
        let (ka, kb) = (varying(&ca), varying(&cb));
        let keys = match (ca.len(), cb.len()) {
            (_, 1) => ka,
            (1, _) => kb,
            _ if ka == kb => ka,
            _ => {
                let names = |k: &[usize]| {
                    k.iter()
                        .map(|&i| SPECS[i].name)
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                return Err(InputError::new(format!(
                    "--compare: `{a}` varies {} and `{b}` varies {}; compare groups whose conditions are the same keys",
                    names(&ka),
                    names(&kb)
                )));
            }
        };
        let condition = |c: &CellSummary| {
            keys.iter()
                .map(|&i| format!("{}={}", SPECS[i].name, c.values[i]))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let errors = |cells: &[&CellSummary], at: &str| -> Vec<f64> {
            cells
                .iter()
                .filter(|c| cells.len() == 1 || condition(c) == at)
                .flat_map(|c| c.errors.iter().copied())
                .collect()
        };
        let mut strata = Strata::new();
        for c in if ca.len() >= cb.len() { &ca } else { &cb } {
            let at = condition(c);
            let (x, y) = (errors(&ca, &at), errors(&cb, &at));
            if !x.is_empty() && !y.is_empty() && !strata.iter().any(|s| s.0 == at) {
                strata.push((at, x, y));
            }
        }
        if strata.is_empty() {
            return Err(InputError::new(format!(
                "--compare: `{a}` and `{b}` share no condition with trials in both"
            )));
        }
        Ok((strata, [ca.len() == 1, cb.len() == 1]))
    }
}

/// P(x < y) for one draw of each, ties counted ½: U/(n_x·n_y).
fn below(x: &[f64], y: &[f64]) -> f64 {
    let mut count = 0.0;
    for a in x {
        for b in y {
            count += match a.total_cmp(b) {
                std::cmp::Ordering::Less => 1.0,
                std::cmp::Ordering::Equal => 0.5,
                std::cmp::Ordering::Greater => 0.0,
            };
        }
    }
    count / (x.len() * y.len()) as f64
}

/// `xs` resampled with replacement.
fn resample(xs: &[f64], rng: &mut impl RngCore) -> Vec<f64> {
    let n = xs.len() as u64;
    (0..xs.len())
        .map(|_| xs[((rng.next_u32() as u64 * n) >> 32) as usize])
        .collect()
}

impl Aggregates {
    /// The aggregates and their intervals (`aggregate`, `value`, `ci_low`,
    /// `ci_high`), with the groups, conditions and trial counts as JSON in
    /// the schema's metadata (`groups`, `conditions`, `n`).
    pub fn batch(&self) -> RecordBatch {
        let rows = self.rows();
        let mut c = Columns::default();
        c.text("aggregate", rows.iter().map(|r| Some(&r.0)));
        c.number("value", rows.iter().map(|r| Some(r.1 .0)));
        c.number("ci_low", rows.iter().map(|r| Some(r.1 .1 .0)));
        c.number("ci_high", rows.iter().map(|r| Some(r.1 .1 .1)));
        let json = |v: serde_json::Value| v.to_string();
        c.batch(HashMap::from([
            ("groups".to_string(), json(serde_json::json!(self.groups))),
            (
                "conditions".to_string(),
                json(serde_json::json!(self.conditions)),
            ),
            ("n".to_string(), json(serde_json::json!(self.n))),
        ]))
    }

    /// Each aggregate's name, value and interval.
    fn rows(&self) -> [(String, Interval); 3] {
        let [a, b] = &self.groups;
        [
            (format!("IQM final error, {a}"), self.iqm[0]),
            (format!("IQM final error, {b}"), self.iqm[1]),
            (format!("P({a} below {b})"), self.improvement),
        ]
    }

    /// The comparison as the terminal shows it, with what it is over.
    pub fn text(&self) -> String {
        let mut table = vec![vec![
            "aggregate".to_string(),
            "value".into(),
            "95 % interval".into(),
        ]];
        for (name, (x, (lo, hi))) in &self.rows() {
            table.push(vec![
                name.clone(),
                format!("{x:.4}"),
                format!("[{lo:.4}, {hi:.4}]"),
            ]);
        }
        format!(
            "{} over {} conditions ({} and {} trials; stratified bootstrap, {RESAMPLES} resamples):\n{}",
            self.groups.join(" against "),
            self.conditions.len(),
            self.n[0],
            self.n[1],
            crate::table::aligned(&table, &[0], "  ")
        )
    }

    /// The comparison as one JSON object: its groups, conditions and
    /// counts, and each aggregate with its interval.
    pub fn json(&self) -> String {
        let f = crate::output::json_float;
        let interval = |x: f64, (lo, hi): (f64, f64)| serde_json::json!({"value": f(x), "ci_low": f(lo), "ci_high": f(hi)});
        let json = serde_json::json!({
            "groups": self.groups,
            "conditions": self.conditions,
            "n": self.n,
            "iqm": self.iqm.iter().map(|&(x, ci)| interval(x, ci)).collect::<Vec<_>>(),
            "p_improvement": interval(self.improvement.0, self.improvement.1),
        });
        serde_json::to_string_pretty(&json).expect("values serialise") + "\n"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_probability_of_improvement_is_mann_whitneys_u_over_the_pairs() {
        // Pairs (a, b) with a < b: 1 of (1,0) (1,2) (3,0) (3,2), and a tie.
        assert_eq!(below(&[1.0, 3.0], &[0.0, 2.0]), 0.25);
        assert_eq!(below(&[1.0], &[1.0]), 0.5);
        // U of scipy's mannwhitneyu([0, 2], [1, 3]) is 1: P(x > y) = 1/4.
        let (u, _) = stats::mann_whitney(&[0.0, 2.0], &[1.0, 3.0]).unwrap();
        assert_eq!(1.0 - below(&[0.0, 2.0], &[1.0, 3.0]), u / 4.0);
    }
}

//! Each cell against the control group: by the difference of the means
//! (Welch) or of the ranks (Mann–Whitney), or, where the cell's trials share
//! their seeds with the control's (`paired = true`), by the paired
//! difference (the paired t-test, Wilcoxon's signed-rank test); Holm's
//! correction across the cells compared.

use super::{CellSummary, Summary, Test};
use crate::analysis::stats;
use std::collections::BTreeMap;

/// A sample's independent values: its errors, or where trials share seeds
/// (paired cells pooled into one level) the mean of each seed's, one per
/// paired replicate, in seed order.
pub(super) fn units(errors: &[f64], seeds: &[u64]) -> Vec<f64> {
    match shares_seeds(seeds) {
        false => errors.to_vec(),
        true => by_seed(errors, seeds).into_values().collect(),
    }
}

/// Whether a sample's trials share seeds (paired cells pooled into one
/// level), so that its figures are over one mean per seed.
pub(super) fn shares_seeds(seeds: &[u64]) -> bool {
    let mut distinct = seeds.to_vec();
    distinct.sort_unstable();
    distinct.dedup();
    distinct.len() != seeds.len()
}

/// The mean error of each seed's trials in a sample: one value per paired
/// replicate, however many cells a pooled level holds at it.
pub(super) fn by_seed(errors: &[f64], seeds: &[u64]) -> BTreeMap<u64, f64> {
    let mut sums: BTreeMap<u64, (f64, f64)> = BTreeMap::new();
    for (&e, &s) in errors.iter().zip(seeds) {
        let t = sums.entry(s).or_default();
        *t = (t.0 + e, t.1 + 1.0);
    }
    sums.into_iter().map(|(s, (sum, n))| (s, sum / n)).collect()
}

/// The paired differences of a cell from another sample (`control`, by
/// seed), seed by seed, over the seeds both have; two diverged trials under
/// `--failures worst` tie.
pub(super) fn differences(cell: &CellSummary, control: &BTreeMap<u64, f64>) -> Vec<f64> {
    by_seed(&cell.errors, &cell.seeds)
        .into_iter()
        .filter_map(|(s, e)| {
            let c = control.get(&s)?;
            Some(if e == *c { 0.0 } else { e - c })
        })
        .collect()
}

/// The test of sample `a` against `b`: of their paired differences `d`,
/// where they have any (seeds are shared only by design: one in common is
/// a pairing), else of their independent values; its name and two-sided p.
pub(super) fn tested(d: &[f64], a: &[f64], b: &[f64], test: Test) -> Option<(&'static str, f64)> {
    match (d.is_empty(), test) {
        (true, Test::T) => stats::welch(a, b).map(|(_, _, p)| ("welch", p)),
        (true, Test::Rank) => stats::mann_whitney(a, b).map(|(_, p)| ("mann-whitney", p)),
        (false, Test::T) => stats::paired_t(d).map(|(_, _, p)| ("paired t", p)),
        (false, Test::Rank) => stats::wilcoxon(d).map(|(_, p)| ("wilcoxon", p)),
    }
}

/// A control sample as a comparison reads it: its independent values, their
/// mean, and its errors by seed.
struct Control {
    units: Vec<f64>,
    base: Option<f64>,
    by_seed: BTreeMap<u64, f64>,
}

impl Control {
    fn of(errors: &[f64], seeds: &[u64]) -> Control {
        let units = units(errors, seeds);
        Control {
            base: stats::mean_sem(&units).0,
            units,
            by_seed: by_seed(errors, seeds),
        }
    }
}

impl Summary {
    /// Fills each non-control cell's comparison with the control sample (a
    /// random group's cell with its own sample's control cells, where it
    /// has them) and Holm-adjusts the p-values across them; says which
    /// were paired.
    pub(super) fn compare(&mut self) {
        if self.control_errors.is_empty() {
            return;
        }
        let pooled = Control::of(&self.control_errors, &self.control_seeds);
        // A cell's own: its sample's control at its values of the keys that
        // shape learning; a level pooled over them (`--by sample`), all of
        // its sample's control.
        let mut own: BTreeMap<(&str, u32, Option<Vec<String>>), Control> = BTreeMap::new();
        for ((group, sample), at) in &self.sample_controls {
            let (mut errors, mut seeds) = (Vec::new(), Vec::new());
            for (values, (e, s)) in at {
                own.insert((group, *sample, Some(values.clone())), Control::of(e, s));
                errors.extend(e);
                seeds.extend(s);
            }
            own.insert((group, *sample, None), Control::of(&errors, &seeds));
        }
        let learning: Vec<Option<Vec<String>>> = self
            .cells
            .iter()
            .map(|c| (c.cell != 0).then(|| self.learning(c)))
            .collect();
        let test = self.options.test;
        let (mut tested, mut paired) = (Vec::new(), 0);
        for (k, c) in self.cells.iter_mut().enumerate() {
            if c.control {
                continue;
            }
            let control = c
                .sample
                .and_then(|s| own.get(&(c.group.as_str(), s, learning[k].clone())))
                .unwrap_or(&pooled);
            let d = differences(c, &control.by_seed);
            let sample = units(&c.errors, &c.seeds);
            let outcome = self::tested(&d, &sample, &control.units, test);
            // (+∞ less +∞, under --failures worst, is no difference to show.)
            c.vs_control = match d.is_empty() {
                true => c.mean.zip(control.base).map(|(m, b)| m - b),
                false => stats::mean_sem(&d).0,
            }
            .filter(|v| !v.is_nan());
            paired += usize::from(!d.is_empty());
            if let Some((name, p)) = outcome {
                (c.test, c.p) = (Some(name), Some(p));
                tested.push(k);
            }
        }
        let p: Vec<f64> = tested
            .iter()
            .map(|&k| self.cells[k].p.expect("tested"))
            .collect();
        for (&k, adjusted) in tested.iter().zip(stats::holm(&p)) {
            self.cells[k].p_holm = Some(adjusted);
        }
        let compared = self.cells.iter().filter(|c| !c.control).count();
        if paired > 0 {
            let how = match test {
                Test::T => "the paired t-test",
                Test::Rank => "Wilcoxon's signed-rank test",
            };
            self.notes.push(format!(
                "{paired} of {compared} cells are paired with the control (their replicates share its seeds): compared by the paired difference, replicate by replicate, with {how}; vs_control is the mean paired difference"
            ));
        }
    }

    /// The same summary with every comparison made again (after cells were
    /// pooled or left out), against the same control sample.
    pub fn recompared(mut self) -> Summary {
        for c in &mut self.cells {
            (c.vs_control, c.test, c.p, c.p_holm) = (None, None, None, None);
        }
        self.notes
            .retain(|n| !n.contains("are paired with the control"));
        self.compare();
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell(errors: &[f64], seeds: &[u64], control: bool) -> CellSummary {
        let mut c = CellSummary::empty(seeds[0], "g", Vec::new());
        (c.errors, c.seeds, c.control) = (errors.to_vec(), seeds.to_vec(), control);
        c.finish();
        c
    }

    fn summary(cells: Vec<CellSummary>) -> Summary {
        let mut s = Summary::of(cells);
        s.pool_control();
        s.compare();
        s
    }

    #[test]
    fn a_paired_cell_is_compared_by_its_differences() {
        // The cell is the control plus 0.01 with a little noise: paired,
        // the shift is plain; unpaired, the control's spread hides it.
        let control = [0.20, 0.25, 0.18, 0.30, 0.22];
        let shifted = [0.211, 0.259, 0.192, 0.309, 0.232];
        let s = summary(vec![
            cell(&shifted, &[1, 2, 3, 4, 5], false),
            cell(&control, &[1, 2, 3, 4, 5], true),
        ]);
        let c = &s.cells[0];
        assert_eq!(c.test, Some("paired t"));
        assert!((c.vs_control.unwrap() - 0.0106).abs() < 1e-12);
        assert!(c.p.unwrap() < 1e-4, "{:?}", c.p);
        assert!(
            s.notes[0].contains("1 of 1 cells are paired"),
            "{:?}",
            s.notes
        );
        let s = summary(vec![
            cell(&shifted, &[11, 12, 13, 14, 15], false),
            cell(&control, &[1, 2, 3, 4, 5], true),
        ]);
        assert_eq!(s.cells[0].test, Some("welch"));
        assert!(s.cells[0].p.unwrap() > 0.5, "{:?}", s.cells[0].p);
        assert!(s.notes.is_empty());
    }

    #[test]
    fn paired_trials_pooled_are_one_value_per_seed() {
        assert_eq!(units(&[1.0, 3.0, 5.0], &[1, 1, 2]), [2.0, 5.0]);
        assert_eq!(units(&[1.0, 3.0], &[9, 2]), [1.0, 3.0], "as they are");
        // A pooled level's SEM is over its replicates, not its trials.
        let c = cell(&[1.0, 1.1, 3.0, 3.1], &[1, 1, 2, 2], false);
        let (_, sem) = stats::mean_sem(&[1.05, 3.05]);
        assert_eq!((c.mean, c.sem), (Some(2.05), sem));
    }

    #[test]
    fn pooled_trials_of_one_seed_are_one_pair() {
        let c = cell(&[1.0, 3.0, 5.0], &[1, 1, 2], false);
        let control = BTreeMap::from([(1, 1.0), (2, 4.0), (3, 9.0)]);
        assert_eq!(differences(&c, &control), [1.0, 1.0]);
        // Both diverged under --failures worst: a tie, not NaN.
        let c = cell(&[f64::INFINITY, 2.0], &[1, 2], false);
        let control = BTreeMap::from([(1, f64::INFINITY), (2, 1.0)]);
        assert_eq!(differences(&c, &control), [0.0, 1.0]);
    }
}

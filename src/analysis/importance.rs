//! `summarize --importance`: how much of the variance of the final error
//! each swept key explains, per group.
//!
//! Cells count equally (the uniform measure over a group's points), so the
//! variance of the final error splits into the variance of the cell means
//! and the replicate noise within cells. On a full grid the cell means split
//! further by functional ANOVA: a key's main effect is the variance of its
//! levels' means, a pair's interaction the variance of what their joint
//! means add to both main effects; the rest is higher-order interaction.
//! A group that is not a full grid of at most `--bins` levels per key (a
//! random group, a dense range) gets, per numeric key, a binned main effect: the variance of the means of its cells in quantile
//! bins of the key, an estimate that the noise in each bin's mean inflates.
//! The uncertainty is the standard deviation over bootstrap resamples of
//! each cell's replicates. Noise alone gives an effect of d degrees of
//! freedom a share of about d/C · mean(s²/n) over the total variance (C
//! cells, s² and n each cell's variance and trials): the `noise` column, the
//! share below which an effect cannot be told from the replicates' noise.

use super::summary::{Bins, CellSummary, Summary};
use crate::model::params::SPECS;
use crate::table::batch::Columns;
use arrow_array::RecordBatch;
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;

/// Bootstrap resamples behind each share's uncertainty.
const RESAMPLES: usize = 200;

/// One row: a share of the variance of the final error within a group.
#[derive(Clone, Debug, PartialEq)]
pub struct Share {
    pub group: String,
    /// A tuned group's condition, for a share within its search (the
    /// tuned keys' over its configurations); `None` across conditions.
    pub condition: Option<String>,
    /// A key, `a × b` for an interaction, or what is left.
    pub effect: String,
    /// `main`, `interaction`, `binned main`, `higher order` or `replicates`.
    pub kind: &'static str,
    /// The effect's levels (bins for a binned key; cells for the rest).
    pub levels: usize,
    pub share: f64,
    /// Its standard deviation over the bootstrap resamples.
    pub sd: f64,
    /// The share noise alone would give it (none for the noise itself).
    pub noise: Option<f64>,
}

/// The groups' shares, and why a group was left out.
pub struct Importance {
    pub shares: Vec<Share>,
    pub notes: Vec<String>,
}

/// A group's cells: each one's value of every key it varies, and errors.
pub(super) struct Group<'a> {
    pub(super) name: String,
    pub(super) keys: Vec<usize>,
    pub(super) cells: Vec<&'a CellSummary>,
}

/// The importance of every key swept within each group of `summary` other
/// than the control, with `bins` quantile bins for keys of random groups.
pub fn importance(summary: &Summary, bins: usize) -> Importance {
    let mut groups: BTreeMap<&str, Vec<&CellSummary>> = BTreeMap::new();
    let mut order = Vec::new();
    for c in summary.cells.iter().filter(|c| !c.control) {
        if !groups.contains_key(c.group.as_str()) {
            order.push(c.group.as_str());
        }
        groups.entry(&c.group).or_default().push(c);
    }
    let mut out = Importance {
        shares: Vec::new(),
        notes: Vec::new(),
    };
    // Tuned groups' and populations' keys chosen inside each condition.
    let (mut chosen, mut learned) = (Vec::new(), Vec::new());
    for name in order {
        let cells = &groups[name];
        // A tuned group's cells are its conditions' winners: their tuned
        // values were chosen in each condition, not swept across them.
        let tuned: Vec<&str> = summary.group(name).map_or(Vec::new(), |g| g.chosen_keys());
        let keys: Vec<usize> = (0..SPECS.len())
            .filter(|&i| !tuned.contains(&SPECS[i].name))
            .filter(|&i| cells.iter().any(|c| c.values[i] != cells[0].values[i]))
            .collect();
        if !tuned.is_empty() {
            let trains = summary.group(name).is_some_and(|g| g.pbt.is_some());
            let list = if trains { &mut learned } else { &mut chosen };
            list.push(format!("`{name}` ({})", tuned.join(", ")));
        }
        if keys.is_empty() {
            out.notes.push(format!("group `{name}` varies no key"));
            continue;
        }
        if let Some(c) = cells.iter().find(|c| c.errors.is_empty()) {
            out.notes.push(format!(
                "group `{name}` has a cell with no finished trial ({}); its keys are not weighed",
                describe(c, &keys)
            ));
            continue;
        }
        if cells.iter().any(|c| c.errors.len() < 2) {
            out.notes.push(format!(
                "group `{name}` has cells with one finished trial: the replicates' noise cannot be measured there, so its shares' SDs understate their uncertainty and no noise share is given"
            ));
        }
        let group = Group {
            name: name.to_string(),
            keys,
            cells: cells.clone(),
        };
        if !group.is_full_grid(bins) {
            for &k in &group.keys {
                if group
                    .cells
                    .iter()
                    .any(|c| c.values[k].parse::<f64>().is_err())
                {
                    out.notes.push(format!(
                        "group `{name}` is not a grid of at most {bins} levels per key, and `{}` is not a number: it has no binned effect",
                        SPECS[k].name
                    ));
                }
            }
        }
        let shares = group.shares(bins);
        out.notes.extend(overlap_note(name, &shares));
        out.shares.extend(shares);
    }
    out.notes.extend(chosen_notes(&chosen, &learned));
    out
}

/// What the groups whose keys were chosen inside each condition are
/// weighed over: `tuned` groups and `learned` populations, each named with
/// its keys.
fn chosen_notes(tuned: &[String], learned: &[String]) -> Vec<String> {
    let mut notes = Vec::new();
    if !tuned.is_empty() {
        notes.push(format!(
            "tuned groups {}: their shares are over their conditions, each its winner's fresh trials; the tuned keys were chosen inside each condition, and are not weighed as keys swept across them",
            tuned.join(", ")
        ));
    }
    if !learned.is_empty() {
        notes.push(format!(
            "population-trained groups {}: their shares are over their conditions, each its members; the learned keys changed as each population trained, and are not weighed as keys swept across them",
            learned.join(", ")
        ));
    }
    notes
}

/// Where a group's binned main effects sum to more than the variance,
/// why they may.
fn overlap_note(group: &str, shares: &[Share]) -> Option<String> {
    let binned = shares.iter().filter(|s| s.kind == "binned main");
    let explained: f64 = binned.map(|s| s.share).sum();
    (explained > 1.0).then(|| {
        format!(
            "group `{group}`'s binned main effects sum to {:.0} % of the variance: each is estimated on its own, from bins whose means the replicates' noise spreads, and keys drawn together share what each explains; read each against its noise share",
            100.0 * explained
        )
    })
}

fn describe(c: &CellSummary, keys: &[usize]) -> String {
    keys.iter()
        .map(|&i| format!("{} = {}", SPECS[i].name, c.values[i]))
        .collect::<Vec<_>>()
        .join(", ")
}

impl Group<'_> {
    /// Whether every combination of the keys' levels is a cell, once, with
    /// at most `bins` levels per key: a key with more is continuous (a
    /// random group's, a dense range), binned as `--by` pools it.
    fn is_full_grid(&self, bins: usize) -> bool {
        let counts: Vec<usize> = self.keys.iter().map(|&k| self.levels(k).len()).collect();
        if counts.iter().any(|&n| n > bins) {
            return false;
        }
        let Some(levels) = counts.iter().try_fold(1usize, |a, &n| a.checked_mul(n)) else {
            return false;
        };
        let points: std::collections::BTreeSet<Vec<&str>> = self
            .cells
            .iter()
            .map(|c| self.keys.iter().map(|&k| c.values[k].as_str()).collect())
            .collect();
        points.len() == self.cells.len() && levels == self.cells.len()
    }

    fn levels(&self, key: usize) -> Vec<&str> {
        let mut v: Vec<&str> = self.cells.iter().map(|c| c.values[key].as_str()).collect();
        v.sort();
        v.dedup();
        v
    }

    /// Each effect's share, from the cells' replicates as they are and from
    /// `RESAMPLES` bootstrap resamples of them.
    pub(super) fn shares(&self, bins: usize) -> Vec<Share> {
        let grid = self.is_full_grid(bins);
        let effects = if grid {
            self.grid_effects()
        } else {
            self.binned_effects(bins)
        };
        let observed: Vec<Vec<f64>> = self.cells.iter().map(|c| c.errors.clone()).collect();
        let point = shares_of(&effects, &observed);
        let single = observed.iter().any(|e| e.len() < 2);
        let noise: Vec<Option<f64>> = noise_floor(&effects, &observed)
            .into_iter()
            .map(|n| n.filter(|_| !single))
            .collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let resampled: Vec<Vec<f64>> = (0..RESAMPLES)
            .map(|_| {
                let errors: Vec<Vec<f64>> = observed
                    .iter()
                    .map(|e| {
                        (0..e.len())
                            .map(|_| e[rng.random_range(0..e.len())])
                            .collect()
                    })
                    .collect();
                shares_of(&effects, &errors)
            })
            .collect();
        effects
            .iter()
            .enumerate()
            .map(|(k, e)| {
                let xs: Vec<f64> = resampled.iter().map(|r| r[k]).collect();
                let mean = xs.iter().sum::<f64>() / xs.len() as f64;
                let var =
                    xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (xs.len() - 1) as f64;
                Share {
                    group: self.name.clone(),
                    condition: None,
                    effect: e.name.clone(),
                    kind: e.kind,
                    levels: e.levels,
                    share: point[k],
                    sd: var.sqrt(),
                    noise: noise[k],
                }
            })
            .collect()
    }

    /// A full grid's main effects, pairwise interactions, what higher
    /// orders leave, and the replicates' noise.
    fn grid_effects(&self) -> Vec<Effect> {
        let mut effects = Vec::new();
        let part = |keys: &[usize]| -> Vec<usize> {
            let mut index = BTreeMap::new();
            self.cells
                .iter()
                .map(|c| {
                    let key: Vec<&str> = keys.iter().map(|&k| c.values[k].as_str()).collect();
                    let n = index.len();
                    *index.entry(key).or_insert(n)
                })
                .collect()
        };
        let mains: Vec<Vec<usize>> = self.keys.iter().map(|&k| part(&[k])).collect();
        for (i, &k) in self.keys.iter().enumerate() {
            let levels = self.levels(k).len();
            effects.push(Effect {
                name: SPECS[k].name.to_string(),
                kind: "main",
                levels,
                df: levels - 1,
                parts: vec![(mains[i].clone(), 1.0)],
            });
        }
        for i in 0..self.keys.len() {
            for j in i + 1..self.keys.len() {
                let (a, b) = (self.keys[i], self.keys[j]);
                let (la, lb) = (self.levels(a).len(), self.levels(b).len());
                effects.push(Effect {
                    name: format!("{} × {}", SPECS[a].name, SPECS[b].name),
                    kind: "interaction",
                    levels: la * lb,
                    df: (la - 1) * (lb - 1),
                    // f_ab = m_ab − m_a − m_b + μ.
                    parts: vec![
                        (part(&[a, b]), 1.0),
                        (mains[i].clone(), -1.0),
                        (mains[j].clone(), -1.0),
                    ],
                });
            }
        }
        if self.keys.len() > 2 {
            let lower: usize = effects.iter().map(|e| e.df).sum();
            effects.push(Effect {
                name: "higher-order interactions".into(),
                kind: "higher order",
                levels: self.cells.len(),
                df: self.cells.len() - 1 - lower,
                parts: Vec::new(),
            });
        }
        effects.push(Effect::replicates(self.cells.len()));
        effects
    }

    /// A random group's binned main effect per numeric key, and the noise.
    fn binned_effects(&self, bins: usize) -> Vec<Effect> {
        let mut effects = Vec::new();
        for &k in &self.keys {
            let values: Option<Vec<f64>> = self
                .cells
                .iter()
                .map(|c| c.values[k].parse().ok())
                .collect();
            let Some(values) = values else { continue };
            let (part, levels) = match Bins::of(&values, bins) {
                Some(b) => (
                    values.iter().map(|&v| b.of_value(v)).collect(),
                    b.labels.len(),
                ),
                None => {
                    let mut distinct = values.clone();
                    distinct.sort_by(f64::total_cmp);
                    distinct.dedup();
                    let part = values
                        .iter()
                        .map(|v| distinct.iter().position(|d| d == v).expect("a value"))
                        .collect();
                    (part, distinct.len())
                }
            };
            effects.push(Effect {
                name: SPECS[k].name.to_string(),
                kind: "binned main",
                levels,
                df: levels - 1,
                parts: vec![(part, 1.0)],
            });
        }
        effects.push(Effect::replicates(self.cells.len()));
        effects
    }
}

/// One effect: a signed sum of partitions of the cells, whose per-cell value
/// (the mean of the cell means in its part, less the grand mean) is squared
/// and averaged over the cells. With no parts, what the others leave of the
/// cell means; `replicates`, the noise within cells.
struct Effect {
    name: String,
    kind: &'static str,
    levels: usize,
    /// Degrees of freedom: what noise alone gives it.
    df: usize,
    parts: Vec<(Vec<usize>, f64)>,
}

impl Effect {
    fn replicates(cells: usize) -> Effect {
        Effect {
            name: "replicates".into(),
            kind: "replicates",
            levels: cells,
            df: 0,
            parts: Vec::new(),
        }
    }
}

/// Each cell's mean, the grand mean, the variance of the cell means, the
/// mean variance within cells, and the mean variance of a cell's mean.
fn moments(errors: &[Vec<f64>]) -> (Vec<f64>, f64, f64, f64, f64) {
    let n = errors.len() as f64;
    let means: Vec<f64> = errors
        .iter()
        .map(|e| e.iter().sum::<f64>() / e.len() as f64)
        .collect();
    let grand = means.iter().sum::<f64>() / n;
    let between = means.iter().map(|m| (m - grand).powi(2)).sum::<f64>() / n;
    let variances: Vec<f64> = errors
        .iter()
        .zip(&means)
        .map(|(e, m)| match e.len() {
            1 => 0.0,
            k => e.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (k - 1) as f64,
        })
        .collect();
    let within = variances.iter().sum::<f64>() / n;
    let of_mean = variances
        .iter()
        .zip(errors)
        .map(|(v, e)| v / e.len() as f64)
        .sum::<f64>()
        / n;
    (means, grand, between, within, of_mean)
}

/// The share noise alone would give each effect: df/C · mean(s²/n) / total.
fn noise_floor(effects: &[Effect], errors: &[Vec<f64>]) -> Vec<Option<f64>> {
    let (_, _, between, within, of_mean) = moments(errors);
    let total = between + within;
    effects
        .iter()
        .map(|e| {
            (e.kind != "replicates" && total > 0.0)
                .then(|| e.df as f64 / errors.len() as f64 * of_mean / total)
        })
        .collect()
}

/// Each effect's share of the variance of the final error, for the cells'
/// `errors`: V_effect / (V_cell means + V_within).
fn shares_of(effects: &[Effect], errors: &[Vec<f64>]) -> Vec<f64> {
    let n = errors.len() as f64;
    let (means, grand, between, within, _) = moments(errors);
    let total = between + within;
    let mut explained = 0.0;
    let mut out: Vec<f64> = effects
        .iter()
        .map(|e| {
            if e.parts.is_empty() {
                return 0.0;
            }
            // Each part adds ±(its level's mean − μ): for an interaction,
            // (m_ab − μ) − (m_a − μ) − (m_b − μ) = m_ab − m_a − m_b + μ.
            let mut f = vec![0.0; errors.len()];
            for (part, sign) in &e.parts {
                let levels = part.iter().max().map_or(0, |m| m + 1);
                let mut sum = vec![0.0; levels];
                let mut count = vec![0.0; levels];
                for (&p, m) in part.iter().zip(&means) {
                    sum[p] += m;
                    count[p] += 1.0;
                }
                for (x, &p) in f.iter_mut().zip(part) {
                    *x += sign * (sum[p] / count[p] - grand);
                }
            }
            let v = f.iter().map(|x| x * x).sum::<f64>() / n;
            explained += v;
            v / total
        })
        .collect();
    for (e, s) in effects.iter().zip(out.iter_mut()) {
        match e.kind {
            "replicates" => *s = within / total,
            "higher order" => *s = (between - explained).max(0.0) / total,
            _ => {}
        }
    }
    if total == 0.0 {
        out.iter_mut().for_each(|s| *s = 0.0);
    }
    out
}

/// The shares' columns (`summarize --importance`'s, and the importance
/// figure's CSV): `group`, `condition` (where a share is within a tuned
/// condition's search), `effect`, `kind`, `levels`, `share`, `sd`, `noise`.
pub fn batch(shares: &[Share]) -> RecordBatch {
    let mut c = Columns::default();
    c.text("group", shares.iter().map(|s| Some(&s.group)));
    if shares.iter().any(|s| s.condition.is_some()) {
        c.text("condition", shares.iter().map(|s| s.condition.as_ref()));
    }
    c.text("effect", shares.iter().map(|s| Some(&s.effect)));
    c.text("kind", shares.iter().map(|s| Some(s.kind)));
    c.count("levels", shares.iter().map(|s| Some(s.levels as u64)));
    c.number("share", shares.iter().map(|s| Some(s.share)));
    c.number("sd", shares.iter().map(|s| Some(s.sd)));
    c.number("noise", shares.iter().map(|s| s.noise));
    c.batch(Default::default())
}

impl Importance {
    /// The shares as an aligned table, in percent, under the names of
    /// their `batch`.
    pub fn text(&self, batch: &RecordBatch) -> String {
        let header = batch
            .schema()
            .fields()
            .iter()
            .map(|f| f.name().clone())
            .collect();
        let mut rows = vec![header];
        let conditions = self.shares.iter().any(|s| s.condition.is_some());
        rows.extend(self.shares.iter().map(|s| {
            let condition = conditions.then(|| s.condition.clone().unwrap_or_default());
            [s.group.clone()]
                .into_iter()
                .chain(condition)
                .chain([
                    s.effect.clone(),
                    s.kind.to_string(),
                    s.levels.to_string(),
                    format!("{:.1} %", 100.0 * s.share),
                    format!("± {:.1}", 100.0 * s.sd),
                    s.noise
                        .map_or(String::new(), |x| format!("{:.1} %", 100.0 * x)),
                ])
                .collect()
        }));
        let left: &[usize] = if conditions {
            &[0, 1, 2, 3]
        } else {
            &[0, 1, 2]
        };
        crate::table::aligned(&rows, left, "")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::defaults;

    /// A cell of group `g` at `keys` (name, value), with these final errors.
    fn cell(g: &str, keys: &[(&str, &str)], errors: &[f64]) -> CellSummary {
        let mut values: Vec<String> = defaults().iter().map(|v| v.to_string()).collect();
        for (k, v) in keys {
            values[crate::model::params::spec(k).unwrap().0] = v.to_string();
        }
        let mut c = CellSummary::empty(0, g, values);
        c.errors = errors.to_vec();
        c.finish();
        c
    }

    fn summary(cells: Vec<CellSummary>) -> Summary {
        Summary::of(cells)
    }

    #[test]
    fn an_additive_grid_splits_exactly() {
        // f = a + b with a ∈ {0, 2}, b ∈ {0, 1, 2}, and replicates ±1 around it.
        let mut cells = Vec::new();
        for (a, x) in [("0.1", 0.0), ("0.2", 2.0)] {
            for (b, y) in [("0.3", 0.0), ("0.4", 1.0), ("0.5", 2.0)] {
                let m: f64 = x + y;
                let keys = [("p_feedback", a), ("smear", b)];
                cells.push(cell("g", &keys, &[m - 1.0, m + 1.0]));
            }
        }
        let shares = importance(&summary(cells), 8).shares;
        let by: BTreeMap<&str, f64> = shares
            .iter()
            .map(|s| (s.effect.as_str(), s.share))
            .collect();
        // Var(a) = 1, Var(b) = 2/3, no interaction; within-cell variance 2.
        let total = 1.0 + 2.0 / 3.0 + 2.0;
        let close = |x: f64, y: f64| assert!((x - y).abs() < 1e-12, "{x} vs {y}");
        close(by["p_feedback"], 1.0 / total);
        close(by["smear"], 2.0 / 3.0 / total);
        close(by["p_feedback × smear"], 0.0);
        close(by["replicates"], 2.0 / total);
        assert_eq!(shares[0].kind, "main");
        // Noise alone: d/C · mean(s²/n) / total, d = 1 for p_feedback, C = 6.
        close(shares[0].noise.unwrap(), 1.0 / 6.0 * (2.0 / 2.0) / total);
    }

    #[test]
    fn a_pure_interaction_has_no_main_effects() {
        // f = +1 on the diagonal, −1 off it (exact cells, no noise).
        let cells = [
            ("0.1", "0.3", 1.0),
            ("0.1", "0.4", -1.0),
            ("0.2", "0.3", -1.0),
            ("0.2", "0.4", 1.0),
        ]
        .iter()
        .map(|&(a, b, m)| cell("g", &[("p_feedback", a), ("smear", b)], &[m, m]))
        .collect();
        let shares = importance(&summary(cells), 8).shares;
        let s: Vec<f64> = shares.iter().map(|s| s.share).collect();
        assert_eq!(s, [0.0, 0.0, 1.0, 0.0]);
        assert!(shares.iter().all(|s| s.sd == 0.0));
    }

    #[test]
    fn groups_without_a_grid_or_finished_trials_say_so() {
        let mut cells: Vec<CellSummary> = (0..20)
            .map(|i| {
                let v = format!("{}", 0.01 * f64::from(i + 1));
                cell(
                    "random",
                    &[("p_feedback", &v)],
                    &[f64::from(i), f64::from(i) + 1.0],
                )
            })
            .collect();
        cells.push(cell("broken", &[("smear", "0.5")], &[]));
        cells.push(cell("broken", &[("smear", "0.6")], &[1.0]));
        cells.push(cell("once", &[("smear", "0.5")], &[1.0]));
        cells.push(cell("once", &[("smear", "0.6")], &[2.0, 3.0]));
        let out = importance(&summary(cells), 4);
        assert_eq!(out.shares[0].kind, "binned main");
        let once: Vec<_> = out.shares.iter().filter(|s| s.group == "once").collect();
        assert!(once.iter().all(|s| s.noise.is_none()), "{once:?}");
        assert!(out
            .notes
            .iter()
            .any(|n| n.contains("`once` has cells with one finished trial")));
        assert_eq!(out.shares[0].levels, 4);
        assert!(out.notes[0].contains("`broken`") && out.notes[0].contains("smear = 0.5"));
    }
}

//! Groups compared with one another inside every condition they share
//! (`summarize --compare A,B,C…`). In each condition: each group's mean
//! final error (its median under `--test rank`) and rank, and each pair's
//! difference with its interval, its test (paired where the two share
//! seeds) and its probability of improvement, Holm's correction taken over
//! every pair of every condition. Over all the conditions: each group's
//! IQM, its wins and ties, and each pair's probability of improvement, as
//! rliable aggregates them (`aggregate`).
//!
//! A condition is a combination of values of the keys that vary inside the
//! compared groups, their tuned keys aside (a tuned group's cells are its
//! winners' final trials, which differ in their tuned values); a group of
//! one cell (a control) stands in every condition.

mod groups;
mod table;

use super::aggregate::{Aggregates, Interval, Strata};
use super::{compare, CellSummary, Summary, Test};
use crate::analysis::stats;
use crate::model::params::SPECS;
use crate::sweep::InputError;

/// A difference is told apart from none where its Holm-adjusted p is below.
pub const ALPHA: f64 = 0.05;

/// The groups compared in every condition, and over all of them.
pub struct Versus {
    pub groups: Vec<String>,
    /// The keys that tell the conditions apart, in registry order.
    pub keys: Vec<String>,
    pub conditions: Vec<Condition>,
    /// Every pair of groups (a before b in the order given).
    pub pairs: Vec<(usize, usize)>,
    pub test: Test,
    /// Over all the conditions: each group's IQM, each pair's P(A < B).
    pub overall: Aggregates,
    /// Per group, the conditions where it alone ranks first, and where it
    /// shares the first rank.
    pub wins: Vec<(usize, usize)>,
    /// What a reader should know: conditions left out, pairs paired.
    pub notes: Vec<String>,
}

/// One condition: the keys' values and the groups' figures there.
pub struct Condition {
    /// The keys' values, as the trials table writes them.
    pub values: Vec<String>,
    /// The same values as read (the fewest digits that tell them apart).
    pub shown: Vec<String>,
    /// Each group's standing, in the groups' order.
    pub groups: Vec<Standing>,
    /// Each pair's comparison, in the pairs' order.
    pub pairs: Vec<Pair>,
}

/// A group in one condition.
pub struct Standing {
    pub n: usize,
    /// Its mean (median under `--test rank`) and the interval of that.
    pub location: Option<f64>,
    pub ci: Option<(f64, f64)>,
    /// 1 + the groups whose location is lower and told apart from its.
    pub rank: usize,
}

/// Two groups in one condition, A against B.
pub struct Pair {
    pub n: [usize; 2],
    pub paired: bool,
    /// A − B: the difference of the locations, or the location of the
    /// paired differences; and its interval.
    pub difference: Option<f64>,
    pub ci: Option<(f64, f64)>,
    /// P(A < B), over the pairs where paired, and its interval.
    pub improvement: Interval,
    pub test: Option<&'static str>,
    pub p: Option<f64>,
    pub p_holm: Option<f64>,
}

/// The statistic groups are ranked by: the mean, or the median under
/// `--test rank`.
fn location(test: Test) -> fn(&[f64]) -> Option<f64> {
    match test {
        Test::T => |xs| stats::mean_sem(xs).0,
        Test::Rank => stats::median,
    }
}

/// A generator's seed named by `parts`, so that intervals are the same on
/// every run.
fn seed_of(parts: &[&str]) -> u64 {
    let hex = crate::sweep::xxh3(parts.join("\0").as_bytes());
    u64::from_str_radix(&hex, 16).expect("a hex checksum")
}

impl Summary {
    /// The groups `given` names (two or more, each once, or `all`)
    /// compared in every condition they share, and over all of them.
    pub fn versus(&self, given: &[String]) -> Result<Versus, InputError> {
        let (names, cells, keys, (kept, missing)) = self.conditions(given)?;
        let names = &names;
        let pairs: Vec<(usize, usize)> = (0..names.len())
            .flat_map(|a| (a + 1..names.len()).map(move |b| (a, b)))
            .collect();
        let test = self.options.test;
        let shown = self.shown();
        let mut conditions: Vec<Condition> = kept
            .iter()
            .map(|(at, samples)| {
                let label = self.named(&keys, at);
                Condition {
                    shown: keys
                        .iter()
                        .zip(at)
                        .map(|(&i, v)| {
                            let key = (SPECS[i].name.to_string(), v.clone());
                            shown.get(&key).cloned().unwrap_or_else(|| v.clone())
                        })
                        .collect(),
                    values: at.clone(),
                    groups: samples.iter().map(|s| standing(s, test)).collect(),
                    pairs: pairs
                        .iter()
                        .map(|&(a, b)| {
                            let seed = seed_of(&["versus", &label, &names[a], &names[b]]);
                            pair(&samples[a], &samples[b], test, seed)
                        })
                        .collect(),
                }
            })
            .collect();
        holm(&mut conditions);
        let wins = rank(&mut conditions, &pairs, names.len());
        let strata = Strata {
            errors: (0..names.len())
                .map(|g| kept.iter().map(|(_, s)| s[g].errors.clone()).collect())
                .collect(),
            single: cells.iter().map(|c| c.len() == 1).collect(),
        };
        let mut parts = vec!["aggregates"];
        parts.extend(names.iter().map(String::as_str));
        let overall = strata.aggregates(&pairs, seed_of(&parts));
        let mut notes = Vec::new();
        if !missing.is_empty() {
            notes.push(format!(
                "--compare: {} left out, where not every group compared has trials: {}",
                crate::output::plural(missing.len(), "condition"),
                missing.join(", ")
            ));
        }
        notes.extend(paired_note(&conditions, test));
        Ok(Versus {
            groups: names.to_vec(),
            keys: keys.iter().map(|&i| SPECS[i].name.to_string()).collect(),
            conditions,
            pairs,
            test,
            overall,
            wins,
            notes,
        })
    }
}

impl Summary {
    /// Whether the groups `given` names can be compared (as `versus`
    /// refuses them), without the comparison's tests and bootstraps.
    pub fn comparable(&self, given: &[String]) -> Result<(), InputError> {
        self.conditions(given).map(|_| ())
    }

    /// The groups `given` names, their cells, the keys that tell their
    /// conditions apart, and the conditions they share with each group's
    /// trials there (and those left out).
    fn conditions(&self, given: &[String]) -> Result<Conditions<'_>, InputError> {
        let names = self.group_names(given)?;
        let cells = self.compared(&names)?;
        let keys = self.condition_keys(&names, &cells)?;
        let samples = self.samples(&names, &cells, &keys)?;
        Ok((names, cells, keys, samples))
    }
}

/// What `Summary::conditions` finds.
type Conditions<'a> = (
    Vec<String>,
    Vec<Vec<&'a CellSummary>>,
    Vec<usize>,
    (groups::Samples, Vec<String>),
);

/// A group's figures in one condition (its rank comes later).
fn standing(sample: &CellSummary, test: Test) -> Standing {
    let mut s = sample.clone();
    let units = s.finish_means();
    let at = location(test);
    let seed = seed_of(&["standing", &sample.group]) ^ sample.trials.iter().fold(0, |a, t| a ^ t);
    Standing {
        n: units.len(),
        location: at(&units),
        ci: stats::bootstrap(&[&units], seed, |d| at(&d[0]).unwrap_or(f64::NAN)),
        rank: 0,
    }
}

/// A against B in one condition: by the paired differences where the two
/// share seeds, else by their independent values.
fn pair(a: &CellSummary, b: &CellSummary, test: Test, seed: u64) -> Pair {
    let d = compare::differences(a, &compare::by_seed(&b.errors, &b.seeds));
    let (ua, ub) = (
        compare::units(&a.errors, &a.seeds),
        compare::units(&b.errors, &b.seeds),
    );
    let at = location(test);
    let nan = |x: Option<f64>| x.unwrap_or(f64::NAN);
    let (difference, ci, improvement) = match d.is_empty() {
        false => (
            at(&d),
            stats::bootstrap(&[&d], seed, |s| nan(at(&s[0]))),
            (
                stats::below(&d, &[0.0]),
                stats::bootstrap(&[&d], seed, |s| stats::below(&s[0], &[0.0])),
            ),
        ),
        true => (
            at(&ua).zip(at(&ub)).map(|(x, y)| x - y),
            stats::bootstrap(&[&ua, &ub], seed, |s| nan(at(&s[0])) - nan(at(&s[1]))),
            (
                stats::below(&ua, &ub),
                stats::bootstrap(&[&ua, &ub], seed, |s| stats::below(&s[0], &s[1])),
            ),
        ),
    };
    let outcome = compare::tested(&d, &ua, &ub, test);
    Pair {
        n: [ua.len(), ub.len()],
        paired: !d.is_empty(),
        // (+∞ less +∞, under --failures worst, is no difference to show.)
        difference: difference.filter(|v| !v.is_nan()),
        ci,
        improvement,
        test: outcome.map(|o| o.0),
        p: outcome.map(|o| o.1),
        p_holm: None,
    }
}

/// Holm's adjustment over every pair of every condition tested.
fn holm(conditions: &mut [Condition]) {
    let tested: Vec<&mut Pair> = conditions
        .iter_mut()
        .flat_map(|c| c.pairs.iter_mut())
        .filter(|p| p.p.is_some())
        .collect();
    let p: Vec<f64> = tested.iter().map(|t| t.p.expect("tested")).collect();
    for (t, adjusted) in tested.into_iter().zip(stats::holm(&p)) {
        t.p_holm = Some(adjusted);
    }
}

/// Each group's rank in each condition: 1 + the groups of a lower location
/// whose Holm-adjusted difference from it is below `ALPHA`; and per group,
/// the conditions it alone ranks first in, and those it shares the first
/// rank in.
fn rank(
    conditions: &mut [Condition],
    pairs: &[(usize, usize)],
    groups: usize,
) -> Vec<(usize, usize)> {
    let mut wins = vec![(0, 0); groups];
    for c in conditions.iter_mut() {
        let apart = |g: usize, h: usize| {
            let k = pairs
                .iter()
                .position(|&p| p == (g.min(h), g.max(h)))
                .expect("every pair");
            c.pairs[k].p_holm.is_some_and(|p| p < ALPHA)
        };
        let ranks: Vec<usize> = (0..groups)
            .map(|g| {
                let lower = |h: usize| match (c.groups[h].location, c.groups[g].location) {
                    (Some(x), Some(y)) => x < y,
                    _ => false,
                };
                1 + (0..groups).filter(|&h| lower(h) && apart(g, h)).count()
            })
            .collect();
        let first = ranks.iter().filter(|&&r| r == 1).count();
        for (g, r) in ranks.into_iter().enumerate() {
            c.groups[g].rank = r;
            match (r, first) {
                (1, 1) => wins[g].0 += 1,
                (1, _) => wins[g].1 += 1,
                _ => {}
            }
        }
    }
    wins
}

/// How many pairs were paired, and by which test.
fn paired_note(conditions: &[Condition], test: Test) -> Option<String> {
    let all: Vec<&Pair> = conditions.iter().flat_map(|c| &c.pairs).collect();
    let paired = all.iter().filter(|p| p.paired).count();
    let (with, without) = match test {
        Test::T => ("the paired t-test", "Welch's test"),
        Test::Rank => ("Wilcoxon's signed-rank test", "Mann–Whitney's test"),
    };
    let others = match paired < all.len() {
        true => format!("; the others by {without}"),
        false => String::new(),
    };
    (paired > 0).then(|| {
        format!(
            "{paired} of {} pairs compared are paired (their replicates share seeds): compared by the paired difference with {with}, P(A below B) over the pairs{others}",
            all.len()
        )
    })
}

//! A group's `[group.tune]` table: what is searched inside each of its
//! conditions and how (successive halving, docs/TUNING.md).

use super::locate::{shown, Entries, Locator, Within};
use crate::error::InputError;
use crate::model::record::COLUMNS;

/// What a tuned configuration is ranked by at a rung.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Objective {
    /// The mean tracking error over the second half of the steps run so far.
    FinalError,
    /// A curve column's mean over the second half of the steps run so far
    /// (its index in `COLUMNS`).
    Column(usize),
}

impl Objective {
    /// The curve column it is read from.
    pub fn column(&self) -> &'static str {
        match *self {
            Objective::FinalError => "tracking_error",
            Objective::Column(c) => COLUMNS[c].name,
        }
    }

    pub fn name(&self) -> &'static str {
        match *self {
            Objective::FinalError => "final_error",
            Objective::Column(c) => COLUMNS[c].name,
        }
    }
}

/// How a configuration's replicates make its objective at a rung.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Aggregate {
    Mean,
    Median,
    /// The worst replicate's.
    Worst,
    /// The mean of the worst fraction (`cvar`) of the replicates, at least one.
    Cvar(f64),
}

impl Aggregate {
    /// The aggregate of `values` (a configuration's replicates, none
    /// missing): the worst are the highest where `maximise` is false.
    pub fn of(self, values: &[f64], maximise: bool) -> f64 {
        let n = values.len() as f64;
        let mut worst_first = values.to_vec();
        worst_first.sort_by(|a, b| match maximise {
            false => b.total_cmp(a),
            true => a.total_cmp(b),
        });
        match self {
            // (Summed in replicate order, as every mean before this choice.)
            Aggregate::Mean => values.iter().sum::<f64>() / n,
            Aggregate::Median => {
                // (As the analysis's median: the two middle values' mean.)
                let mut sorted = values.to_vec();
                sorted.sort_by(f64::total_cmp);
                let (lower, upper) = (sorted[(sorted.len() - 1) / 2], sorted[sorted.len() / 2]);
                lower + (upper - lower) * 0.5
            }
            Aggregate::Worst => worst_first[0],
            Aggregate::Cvar(q) => {
                let k = ((q * n).ceil() as usize).clamp(1, values.len());
                worst_first[..k].iter().sum::<f64>() / k as f64
            }
        }
    }

    /// As the file writes it.
    pub fn name(self) -> String {
        match self {
            Aggregate::Mean => "mean".into(),
            Aggregate::Median => "median".into(),
            Aggregate::Worst => "worst".into(),
            Aggregate::Cvar(q) => format!("cvar({q})"),
        }
    }
}

/// A tuned group's search, as its `[group.tune]` table gives it.
#[derive(Clone, Debug, PartialEq)]
pub struct Tune {
    /// Configurations drawn from the distributions (`None` where every
    /// tuned key is a list or one value: the configurations are their grid).
    pub configurations: Option<u32>,
    /// Trials per configuration while tuning.
    pub replicates: u32,
    /// The steps at which configurations are compared, the sweep's steps last.
    pub ladder: Vec<u32>,
    /// The fraction kept at each rung.
    pub keep: f64,
    /// Fresh trials for each condition's winner.
    pub final_replicates: u32,
    pub objective: Objective,
    pub maximise: bool,
    /// How the replicates' objectives make a configuration's.
    pub aggregate: Aggregate,
    /// The share of a configuration's replicates that may fail or diverge
    /// at a rung before it ranks below every configuration within it.
    pub max_failed: f64,
    /// How many times the whole search runs in each condition, each on
    /// tuning seeds of its own, with its own winner and finals.
    pub search_repeats: u32,
}

impl Tune {
    /// Whether `failed` of a configuration's replicates failing or
    /// diverging rank it below every configuration within `max_failed`.
    pub fn too_many_failed(&self, failed: usize) -> bool {
        // (0.29 · 100 is 28.999…: the allowance is the whole replicates
        // the share names.)
        let allowed = (self.max_failed * f64::from(self.replicates) + 1e-9).floor();
        failed as f64 > allowed
    }

    /// How many of `n` configurations continue past a rung: ⌈keep·n⌉, at least one.
    pub fn kept(&self, n: usize) -> usize {
        ((self.keep * n as f64).ceil() as usize).clamp(1, n.max(1))
    }

    /// Everything that decides the tuning: a tuned group that has written
    /// trials may change only its `final_replicates`.
    pub fn decides(&self) -> String {
        // (The defaults of keys added later are left unsaid: directories
        // tuned before them keep their identity.)
        let aggregate = match self.aggregate {
            Aggregate::Mean => String::new(),
            other => format!(" aggregate={}", other.name()),
        };
        let max_failed = match self.max_failed {
            0.0 => String::new(),
            x => format!(" max_failed={x}"),
        };
        let repeats = match self.search_repeats {
            1 => String::new(),
            k => format!(" search_repeats={k}"),
        };
        format!(
            "configurations={:?} replicates={} ladder={:?} keep={} objective={} maximise={}{aggregate}{max_failed}{repeats}",
            self.configurations,
            self.replicates,
            self.ladder,
            self.keep,
            self.objective.name(),
            self.maximise
        )
    }

    /// Trial-steps a condition of `configurations` spends on its ladder.
    pub fn ladder_steps(&self, configurations: usize) -> u64 {
        let (mut alive, mut from, mut spent) = (configurations, 0u64, 0u64);
        for &rung in &self.ladder {
            spent += alive as u64 * u64::from(self.replicates) * (u64::from(rung) - from);
            from = u64::from(rung);
            alive = self.kept(alive);
        }
        spent
    }
}

/// The keys of a `[group.tune]` table besides the tuned parameters.
pub(super) const TUNE_KEYS: [&str; 11] = [
    "configurations",
    "replicates",
    "rungs",
    "keep",
    "final_replicates",
    "objective",
    "maximise",
    "aggregate",
    "cvar",
    "max_failed",
    "search_repeats",
];

/// A group's `[group.tune]` table read (`entries`, each with its place):
/// the search and the tuned keys, which the caller checks as parameters.
pub(super) fn parse(
    loc: &Locator,
    group: &str,
    entries: &Entries,
    steps: u32,
    bin_steps: u32,
) -> Result<(Tune, Entries), InputError> {
    let table = Table {
        loc,
        group,
        name: "tune",
        entries,
    };
    let (objective, maximise) = table.ranking()?;
    let tune = Tune {
        configurations: table.whole("configurations")?,
        replicates: table.whole("replicates")?.unwrap_or(1),
        ladder: table.ladder(steps, bin_steps)?,
        keep: table.keep()?,
        final_replicates: table.whole("final_replicates")?.unwrap_or(10),
        objective,
        maximise,
        aggregate: table.aggregate()?,
        max_failed: table.fraction("max_failed")?,
        search_repeats: table.repeats()?,
    };
    let params: Entries = entries
        .iter()
        .filter(|(key, _)| !TUNE_KEYS.contains(&key.as_str()))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    Ok((tune, params))
}

/// A `[group.tune]` (or `[group.pbt]`) table as read, for its keys one at a time.
pub(super) struct Table<'a> {
    pub loc: &'a Locator<'a>,
    pub group: &'a str,
    /// `tune` or `pbt`.
    pub name: &'static str,
    pub entries: &'a Entries,
}

/// The most configurations, replicates or final replicates a table may ask for.
const MOST: i64 = 1_000_000;

/// The most times a search may be repeated.
const MOST_REPEATS: u32 = 100;

impl Table<'_> {
    pub fn get(&self, key: &str) -> Option<(std::ops::Range<usize>, &toml::Value)> {
        self.entries.get(key).map(|v| (v.span(), v.get_ref()))
    }

    pub fn at(&self, span: std::ops::Range<usize>, key: &str, message: String) -> InputError {
        self.loc
            .key_at(span, &Within::Table(self.group, self.name), key, message)
    }

    /// A count in [1, MOST], if given.
    pub fn whole(&self, key: &str) -> Result<Option<u32>, InputError> {
        match self.get(key) {
            None => Ok(None),
            Some((span, v)) => match v.as_integer() {
                Some(n) if (1..=MOST).contains(&n) => Ok(Some(n as u32)),
                _ => Err(self.at(
                    span,
                    key,
                    format!(
                        "{} is out of range (allowed: a whole number in [1, {MOST}])",
                        shown(v)
                    ),
                )),
            },
        }
    }

    /// `rungs`, each checked, then the sweep's steps.
    fn ladder(&self, steps: u32, bin_steps: u32) -> Result<Vec<u32>, InputError> {
        let mut ladder = Vec::new();
        if let Some((span, v)) = self.get("rungs") {
            let bad = |why: String| self.at(span.clone(), "rungs", why);
            let Some(list) = v.as_array() else {
                return Err(bad(format!("{} is not a list of steps", shown(v))));
            };
            for r in list {
                let n = r
                    .as_integer()
                    .ok_or_else(|| bad(format!("{} is not a whole number of steps", shown(r))))?;
                let last = ladder.last().copied().unwrap_or(0);
                if n <= i64::from(last) || n >= i64::from(steps) {
                    return Err(bad(format!("{n}: rungs must rise and lie strictly between 0 and the sweep's steps ({steps}), which end the ladder")));
                }
                if n % (2 * i64::from(bin_steps)) != 0 {
                    return Err(bad(format!("{n} is not a multiple of 2 × bin_steps = {}: a rung's second half must start and end on a bin's edge, so that its objective is exact", 2 * bin_steps)));
                }
                ladder.push(n as u32);
            }
        }
        ladder.push(steps);
        Ok(ladder)
    }

    fn keep(&self) -> Result<f64, InputError> {
        match self.get("keep") {
            None => Ok(1.0 / 3.0),
            Some((span, v)) => match v.as_float().or(v.as_integer().map(|i| i as f64)) {
                Some(k) if k > 0.0 && k <= 1.0 => Ok(k),
                Some(_) => Err(self.at(
                    span,
                    "keep",
                    format!("{} is out of range (allowed range (0, 1])", shown(v)),
                )),
                None => Err(self.at(
                    span,
                    "keep",
                    format!("{} is not a number (allowed range (0, 1])", shown(v)),
                )),
            },
        }
    }

    /// `objective` and `maximise`: final_error, an error, is never maximised.
    pub fn ranking(&self) -> Result<(Objective, bool), InputError> {
        let (objective, maximise) = (self.objective()?, self.maximise()?);
        if maximise && objective == Objective::FinalError {
            let (span, _) = self.get("maximise").expect("maximise = true was read");
            return Err(self.at(span, "maximise", "the objective is final_error, an error, which is minimised; maximise = true is for a curve column to maximise, such as objective = \"mdp_reward\"".into()));
        }
        Ok((objective, maximise))
    }

    fn objective(&self) -> Result<Objective, InputError> {
        let Some((span, v)) = self.get("objective") else {
            return Ok(Objective::FinalError);
        };
        match v.as_str() {
            Some("final_error") => Ok(Objective::FinalError),
            Some(name) if COLUMNS.iter().any(|c| c.name == name) => Ok(Objective::Column(
                COLUMNS.iter().position(|c| c.name == name).expect("found"),
            )),
            _ => {
                let names: Vec<&str> = std::iter::once("final_error")
                    .chain(COLUMNS.iter().map(|c| c.name))
                    .collect();
                Err(self.at(
                    span,
                    "objective",
                    format!(
                        "{} is not allowed (allowed: {})",
                        shown(v),
                        names.join(", ")
                    ),
                ))
            }
        }
    }

    /// `aggregate`, and `cvar` (the fraction, 0.25 by default), which only
    /// `aggregate = "cvar"` takes.
    fn aggregate(&self) -> Result<Aggregate, InputError> {
        let cvar = match self.get("cvar") {
            None => None,
            Some((span, v)) => match v.as_float().or(v.as_integer().map(|i| i as f64)) {
                Some(q) if q > 0.0 && q <= 1.0 => Some((span, q)),
                _ => {
                    return Err(self.at(
                        span,
                        "cvar",
                        format!("{} is out of range (allowed: a number in (0, 1], the fraction of the worst replicates averaged; 0.25 by default)", shown(v)),
                    ))
                }
            },
        };
        let aggregate = match self.get("aggregate") {
            None => Aggregate::Mean,
            Some((span, v)) => match v.as_str() {
                Some("mean") => Aggregate::Mean,
                Some("median") => Aggregate::Median,
                Some("worst") => Aggregate::Worst,
                Some("cvar") => Aggregate::Cvar(cvar.as_ref().map_or(0.25, |c| c.1)),
                _ => {
                    return Err(self.at(
                        span,
                        "aggregate",
                        format!(
                        "{} is not allowed (allowed: \"mean\", \"median\", \"worst\", \"cvar\")",
                        shown(v)
                    ),
                    ))
                }
            },
        };
        match (cvar, aggregate) {
            (Some((span, _)), a) if !matches!(a, Aggregate::Cvar(_)) => Err(self.at(
                span,
                "cvar",
                format!("the fraction `cvar` is for aggregate = \"cvar\" (this table's aggregate is {}); set aggregate = \"cvar\" or remove `cvar`", a.name()),
            )),
            _ => Ok(aggregate),
        }
    }

    /// `search_repeats`: 1 to MOST_REPEATS, 1 where not given.
    fn repeats(&self) -> Result<u32, InputError> {
        match self.get("search_repeats") {
            None => Ok(1),
            Some((span, v)) => match v.as_integer() {
                Some(n) if (1..=i64::from(MOST_REPEATS)).contains(&n) => Ok(n as u32),
                _ => Err(self.at(
                    span,
                    "search_repeats",
                    format!("{} is out of range (allowed: a whole number in [1, {MOST_REPEATS}], the times the search runs in each condition on seeds of its own; 1 by default)", shown(v)),
                )),
            },
        }
    }

    /// A fraction in [0, 1], 0 where not given.
    fn fraction(&self, key: &str) -> Result<f64, InputError> {
        match self.get(key) {
            None => Ok(0.0),
            Some((span, v)) => match v.as_float().or(v.as_integer().map(|i| i as f64)) {
                Some(x) if (0.0..=1.0).contains(&x) => Ok(x),
                _ => Err(self.at(
                    span,
                    key,
                    format!("{} is out of range (allowed: a fraction in [0, 1] of a configuration's replicates that may fail or diverge at a rung; 0 by default)", shown(v)),
                )),
            },
        }
    }

    fn maximise(&self) -> Result<bool, InputError> {
        match self.get("maximise") {
            None => Ok(false),
            Some((span, v)) => v.as_bool().ok_or_else(|| {
                self.at(
                    span,
                    "maximise",
                    format!("{} is not allowed (allowed: true, false)", shown(v)),
                )
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replicates_aggregate_as_named() {
        let xs = [0.3, 0.1, 0.4, 0.2];
        assert!((Aggregate::Mean.of(&xs, false) - 0.25).abs() < 1e-15);
        assert!((Aggregate::Median.of(&xs, false) - 0.25).abs() < 1e-15);
        assert_eq!(Aggregate::Worst.of(&xs, false), 0.4);
        assert_eq!(
            Aggregate::Worst.of(&xs, true),
            0.1,
            "the worst of a maximised column is its lowest"
        );
        assert!((Aggregate::Cvar(0.5).of(&xs, false) - 0.35).abs() < 1e-15);
        // ⌈0.25 · 4⌉ = 1, and never fewer than one.
        assert_eq!(Aggregate::Cvar(0.25).of(&xs, false), 0.4);
        assert_eq!(Aggregate::Cvar(0.01).of(&xs, true), 0.1);
        let all = Aggregate::Cvar(1.0).of(&xs, false);
        assert!((all - Aggregate::Mean.of(&xs, false)).abs() < 1e-15);
    }
}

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
    pub fn name(&self) -> &'static str {
        match *self {
            Objective::FinalError => "final_error",
            Objective::Column(c) => COLUMNS[c].name,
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
}

impl Tune {
    /// How many of `n` configurations continue past a rung: ⌈keep·n⌉, at least one.
    pub fn kept(&self, n: usize) -> usize {
        ((self.keep * n as f64).ceil() as usize).clamp(1, n.max(1))
    }

    /// Everything that decides the tuning: a tuned group that has written
    /// trials may change only its `final_replicates`.
    pub fn decides(&self) -> String {
        format!(
            "configurations={:?} replicates={} ladder={:?} keep={} objective={} maximise={}",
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
pub(super) const TUNE_KEYS: [&str; 7] = [
    "configurations",
    "replicates",
    "rungs",
    "keep",
    "final_replicates",
    "objective",
    "maximise",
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
        entries,
    };
    let tune = Tune {
        configurations: table.whole("configurations")?,
        replicates: table.whole("replicates")?.unwrap_or(1),
        ladder: table.ladder(steps, bin_steps)?,
        keep: table.keep()?,
        final_replicates: table.whole("final_replicates")?.unwrap_or(10),
        objective: table.objective()?,
        maximise: table.maximise()?,
    };
    if tune.maximise && tune.objective == Objective::FinalError {
        let (span, _) = table.get("maximise").expect("maximise = true was read");
        return Err(table.at(span, "maximise", "the objective is final_error, an error, which is minimised; maximise = true is for a curve column to maximise, such as objective = \"mdp_reward\"".into()));
    }
    let params: Entries = entries
        .iter()
        .filter(|(key, _)| !TUNE_KEYS.contains(&key.as_str()))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    Ok((tune, params))
}

/// A `[group.tune]` table as read, for its keys one at a time.
struct Table<'a> {
    loc: &'a Locator<'a>,
    group: &'a str,
    entries: &'a Entries,
}

/// The most configurations, replicates or final replicates a table may ask for.
const MOST: i64 = 1_000_000;

impl Table<'_> {
    fn get(&self, key: &str) -> Option<(std::ops::Range<usize>, &toml::Value)> {
        self.entries.get(key).map(|v| (v.span(), v.get_ref()))
    }

    fn at(&self, span: std::ops::Range<usize>, key: &str, message: String) -> InputError {
        self.loc
            .key_at(span, &Within::Table(self.group, "tune"), key, message)
    }

    /// A count in [1, MOST], if given.
    fn whole(&self, key: &str) -> Result<Option<u32>, InputError> {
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

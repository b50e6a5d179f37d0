//! A group's `[group.pbt]` table: population-based training inside each of
//! its conditions (docs/PBT.md). A population trains in lockstep; at every
//! decision its worst members take the learned state of its best and
//! perturb their settings.

use super::locate::{shown, Entries, Locator};
use super::tune::Table;
use super::{Objective, Span};
use crate::error::InputError;
use crate::model::params::{self, Kind, Value};
use rand::Rng;

/// A group's population-based training, as its `[group.pbt]` table gives it.
#[derive(Clone, Debug, PartialEq)]
pub struct Pbt {
    /// Members per condition.
    pub population: u32,
    /// Steps between two decisions.
    pub interval: u32,
    /// The share of the population replaced at each decision.
    pub quantile: f64,
    /// The factors a perturbed real value is multiplied by, one drawn per key.
    pub perturb: Vec<f64>,
    /// The probability that a replaced member draws a key afresh instead.
    pub resample: f64,
    /// What members are ranked by, over the last interval.
    pub objective: Objective,
    pub maximise: bool,
    /// Fresh trials replaying each condition's best member's schedule.
    pub final_replicates: u32,
    /// The learned keys, sorted, each with its range: the initial draw's,
    /// which bounds every perturbed value too.
    pub learned: Vec<Learned>,
}

/// A key a population learns.
#[derive(Clone, Debug, PartialEq)]
pub struct Learned {
    pub key: String,
    /// Its index in the registry.
    pub index: usize,
    pub span: Span,
}

/// The keys of a `[group.pbt]` table besides the learned parameters.
pub(super) const PBT_KEYS: [&str; 8] = [
    "population",
    "interval",
    "quantile",
    "perturb",
    "resample",
    "objective",
    "maximise",
    "final_replicates",
];

/// The keys a population may learn: read at every step, so that a member
/// may change them between two steps and go on exactly. (The lazy method
/// folds α_v, α_μ and α_σ into its sums; a change is carried over exactly,
/// `Stepper::retune`.)
pub const LEARNABLE: [&str; 6] = [
    "alpha_v",
    "alpha_mu",
    "alpha_sigma",
    "sigma_min",
    "smear",
    "feedback_scale",
];

/// Why a parameter cannot be learned, for the message that refuses it.
fn not_learnable(key: &str) -> String {
    let why = match key {
        "tile_resolutions" | "tilings" => "the tile layout fixes a trial's records",
        "calibration_steps" => "the calibration is run before step 0",
        "feedback_model" => "a trial's rule and its state are fixed",
        "gamma" | "lambda_w" | "lambda_v" => {
            "it is a trace's decay, which the lazy method folds into the sums of the steps before"
        }
        _ if params::spec(key).is_some_and(|(_, s)| s.section == 5) => {
            "the trainer and the rule's own settings are the condition a population learns under"
        }
        _ => "the arm and the EMG are the world a population learns in, and every member keeps its own",
    };
    format!(
        "cannot change during a trial: {why}; a population learns {}",
        LEARNABLE.join(", ")
    )
}

impl Pbt {
    /// The steps at which the population decides: every `interval` before the end.
    pub fn decisions(&self, steps: u32) -> Vec<u32> {
        (1..)
            .map(|k| k * self.interval)
            .take_while(|&d| d < steps)
            .collect()
    }

    /// The learned keys' values among a cell's `values`, in the group's
    /// order (a learned key is a number).
    pub fn learned_values(&self, values: &[Value]) -> Vec<f64> {
        let number = |v: &Value| v.number().expect("a learned key is a number");
        self.learned
            .iter()
            .map(|l| number(&values[l.index]))
            .collect()
    }

    /// How many members are replaced at a decision: ⌊quantile · population⌋,
    /// at least one.
    pub fn replaced(&self) -> usize {
        ((self.quantile * f64::from(self.population)).floor() as usize).max(1)
    }

    /// Everything that decides the training: a group that has written
    /// trials may change none of it (but `final_replicates`).
    pub fn decides(&self) -> String {
        let learned: Vec<String> = self
            .learned
            .iter()
            .map(|l| format!("{}={:?}", l.key, l.span))
            .collect();
        format!(
            "population={} interval={} quantile={} perturb={:?} resample={} objective={} maximise={} learned=[{}]",
            self.population,
            self.interval,
            self.quantile,
            self.perturb,
            self.resample,
            self.objective.name(),
            self.maximise,
            learned.join(", ")
        )
    }

    /// A replaced member's value of `learned`, from its parent's `value`:
    /// drawn afresh with probability `resample`, else perturbed (a real
    /// multiplied by a drawn factor, an integer or a choice moved one step
    /// to a neighbour), and kept within the key's range.
    pub fn explore(&self, learned: &Learned, value: &Value, rng: &mut impl Rng) -> Value {
        let is_int = params::SPECS[learned.index].kind == Kind::Int;
        if self.resample > 0.0 && rng.random_bool(self.resample) {
            return draw(&learned.span, is_int, rng);
        }
        match (&learned.span, value) {
            (Span::Values(values), v) => {
                let at = values.iter().position(|x| x == v).unwrap_or(0);
                let up = rng.random_bool(0.5);
                let next = match up {
                    true => (at + 1).min(values.len() - 1),
                    false => at.saturating_sub(1),
                };
                values[next].clone()
            }
            (Span::Interval { low, high, .. }, Value::Int(i)) => {
                let step = if rng.random_bool(0.5) { 1 } else { -1 };
                Value::Int((i + step).clamp(*low as i64, *high as i64))
            }
            (Span::Interval { low, high, .. }, Value::Real(x)) => {
                let factor = self.perturb[rng.random_range(0..self.perturb.len())];
                Value::Real((x * factor).clamp(*low, *high))
            }
            (_, other) => other.clone(),
        }
    }
}

/// A value drawn afresh from `span`.
fn draw(span: &Span, is_int: bool, rng: &mut impl Rng) -> Value {
    match *span {
        Span::Values(ref values) => values[rng.random_range(0..values.len())].clone(),
        Span::Interval { low, high, .. } if is_int => {
            Value::Int(rng.random_range(low as i64..=high as i64))
        }
        Span::Interval {
            low,
            high,
            log: true,
        } => Value::Real(rng.random_range(low.ln()..high.ln()).exp().clamp(low, high)),
        Span::Interval { low, high, .. } => Value::Real(rng.random_range(low..high)),
    }
}

/// A group's `[group.pbt]` table read (`entries`, each with its place):
/// the training, and its learned keys' distributions, which the caller
/// checks as parameters and draws each member's first values from.
pub(super) fn parse(
    loc: &Locator,
    (group, at): (&str, std::ops::Range<usize>),
    entries: &Entries,
    steps: u32,
    bin_steps: u32,
) -> Result<(Pbt, Entries), InputError> {
    let table = Table {
        loc,
        group,
        name: "pbt",
        entries,
    };
    let (objective, maximise) = table.ranking()?;
    let learned_entries: Entries = entries
        .iter()
        .filter(|(key, _)| !PBT_KEYS.contains(&key.as_str()))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    let pbt = Pbt {
        population: population(&table, &at)?,
        interval: interval(&table, &at, steps, bin_steps)?,
        quantile: number(&table, "quantile", 0.25, |q| q > 0.0 && q <= 0.5, "a share in (0, 0.5] of the population, replaced at each decision (the bottom copies the top, so at most half); 0.25 by default")?,
        perturb: perturb(&table)?,
        resample: number(&table, "resample", 0.0, |p| (0.0..=1.0).contains(&p), "a probability in [0, 1] of drawing a replaced member's key afresh instead of perturbing it; 0 by default")?,
        objective,
        maximise,
        final_replicates: table.whole("final_replicates")?.unwrap_or(10),
        learned: learned(&table, &at, &learned_entries)?,
    };
    Ok((pbt, learned_entries))
}

/// The most members a population may have.
const MOST_MEMBERS: i64 = 100_000;

/// An error about group `table.group`'s table as a whole, at `at`.
fn missing(table: &Table, at: &std::ops::Range<usize>, key: &str, message: String) -> InputError {
    let error = table.loc.at(
        at.clone(),
        format!("group `{}`, [group.pbt]: {message}", table.group),
    );
    error.group(table.group).key(key)
}

fn population(table: &Table, at: &std::ops::Range<usize>) -> Result<u32, InputError> {
    let Some((span, v)) = table.get("population") else {
        return Err(missing(
            table,
            at,
            "population",
            "`population` is missing: how many members train in each condition, at least 4".into(),
        ));
    };
    let allowed = format!("a whole number in [4, {MOST_MEMBERS}]: a decision needs a bottom and a top that do not meet");
    match v.as_integer() {
        Some(n) if (4..=MOST_MEMBERS).contains(&n) => Ok(n as u32),
        Some(_) => Err(table.at(
            span,
            "population",
            format!("{} is out of range (allowed: {allowed})", shown(v)),
        )),
        None => Err(table.at(
            span,
            "population",
            format!("{} is not a whole number (allowed: {allowed})", shown(v)),
        )),
    }
}

fn interval(
    table: &Table,
    at: &std::ops::Range<usize>,
    steps: u32,
    bin_steps: u32,
) -> Result<u32, InputError> {
    let Some((span, v)) = table.get("interval") else {
        return Err(missing(table, at, "interval", format!("`interval` is missing: the steps between two decisions, a multiple of 2 × bin_steps = {} below the sweep's steps ({steps})", 2 * bin_steps)));
    };
    let bad = |why: String| table.at(span.clone(), "interval", why);
    let n = v
        .as_integer()
        .ok_or_else(|| bad(format!("{} is not a whole number of steps", shown(v))))?;
    if n <= 0 || n >= i64::from(steps) {
        return Err(bad(format!("{n} is out of range: a decision must fall strictly between 0 and the sweep's steps ({steps})")));
    }
    if n % (2 * i64::from(bin_steps)) != 0 {
        return Err(bad(format!("{n} is not a multiple of 2 × bin_steps = {}: the interval and its second half must start and end on a bin's edge, as a rung's do", 2 * bin_steps)));
    }
    Ok(n as u32)
}

/// A number key with a default, refused unless `ok`.
fn number(
    table: &Table,
    key: &str,
    default: f64,
    ok: impl Fn(f64) -> bool,
    allowed: &str,
) -> Result<f64, InputError> {
    match table.get(key) {
        None => Ok(default),
        Some((span, v)) => match v.as_float().or(v.as_integer().map(|i| i as f64)) {
            Some(x) if ok(x) => Ok(x),
            Some(_) => Err(table.at(
                span,
                key,
                format!("{} is out of range (allowed: {allowed})", shown(v)),
            )),
            None => Err(table.at(
                span,
                key,
                format!("{} is not a number (allowed: {allowed})", shown(v)),
            )),
        },
    }
}

fn perturb(table: &Table) -> Result<Vec<f64>, InputError> {
    let Some((span, v)) = table.get("perturb") else {
        return Ok(vec![0.8, 1.25]);
    };
    let bad = |why: String| table.at(span.clone(), "perturb", why);
    let list = v.as_array().filter(|a| !a.is_empty()).ok_or_else(|| {
        bad(format!(
            "{} is not a list of factors, such as [0.8, 1.25]",
            shown(v)
        ))
    })?;
    list.iter()
        .map(|x| match x.as_float().or(x.as_integer().map(|i| i as f64)) {
            Some(f) if f > 0.0 && f.is_finite() => Ok(f),
            _ => Err(bad(format!("{} is not a factor > 0: a perturbed value is multiplied by one of them, drawn per key", shown(x)))),
        })
        .collect()
}

/// The learned keys: each a distribution over a key that may change during
/// a trial.
fn learned(
    table: &Table,
    at: &std::ops::Range<usize>,
    entries: &Entries,
) -> Result<Vec<Learned>, InputError> {
    if entries.is_empty() {
        return Err(missing(table, at, "pbt", "it learns no key: give at least one, such as smear = { dist = \"uniform\", low = 0.0, high = 0.99 }".into()));
    }
    let mut out = Vec::new();
    for (key, value) in entries {
        let Some((index, spec)) = params::spec(key) else {
            continue; // unknown keys are refused by the caller, with a suggestion
        };
        if !LEARNABLE.contains(&key.as_str()) {
            return Err(table.at(value.span(), key, not_learnable(key)));
        }
        let is_draw = value
            .get_ref()
            .as_table()
            .is_some_and(|t| t.contains_key("dist"));
        if !is_draw {
            return Err(table.at(value.span(), key, format!("{} is not a distribution: a learned key is drawn for each member and perturbed within its range, such as {{ dist = \"uniform\", low = 0.0, high = 0.99 }}", shown(value.get_ref()))));
        }
        // The distribution's own errors (its bounds against the key's
        // range), as a random group's draw words them.
        let one = Entries::from([(key.clone(), value.clone())]);
        super::values::random_draws(&one).map_err(|(span, key, e)| table.at(span, &key, e))?;
        let span = super::values::span(spec, value).expect("a distribution that draws");
        out.push(Learned {
            key: key.clone(),
            index,
            span,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn pbt(learned: Vec<Learned>) -> Pbt {
        Pbt {
            population: 8,
            interval: 400,
            quantile: 0.25,
            perturb: vec![0.8, 1.25],
            resample: 0.0,
            objective: Objective::FinalError,
            maximise: false,
            final_replicates: 10,
            learned,
        }
    }

    #[test]
    fn decisions_fall_every_interval_before_the_end_and_replace_a_quantile() {
        let p = pbt(vec![]);
        assert_eq!(p.decisions(2000), [400, 800, 1200, 1600]);
        assert_eq!(p.decisions(1600), [400, 800, 1200]);
        assert_eq!(p.replaced(), 2);
        let small = Pbt {
            population: 4,
            quantile: 0.1,
            ..p
        };
        assert_eq!(small.replaced(), 1);
    }

    #[test]
    fn explored_values_stay_in_range_and_choices_move_to_a_neighbour() {
        let (index, _) = params::spec("smear").unwrap();
        let real = Learned {
            key: "smear".into(),
            index,
            span: Span::Interval {
                low: 0.1,
                high: 0.9,
                log: false,
            },
        };
        let choice = Learned {
            span: Span::Values(vec![Value::Real(0.1), Value::Real(0.5), Value::Real(0.9)]),
            ..real.clone()
        };
        let p = pbt(vec![real.clone(), choice.clone()]);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..200 {
            let Value::Real(x) = p.explore(&real, &Value::Real(0.85), &mut rng) else {
                panic!("a real stays real")
            };
            assert!((0.1..=0.9).contains(&x) && [0.68, 0.9].contains(&x), "{x}");
            let v = p.explore(&choice, &Value::Real(0.5), &mut rng);
            assert!([Value::Real(0.1), Value::Real(0.9)].contains(&v), "{v:?}");
        }
        let always = Pbt { resample: 1.0, ..p };
        let drawn: Vec<Value> = (0..50)
            .map(|_| always.explore(&real, &Value::Real(0.5), &mut rng))
            .collect();
        assert!(drawn
            .iter()
            .any(|v| *v != Value::Real(0.4) && *v != Value::Real(0.625)));
    }
}

//! A key's values as a sweep file gives them: one value of its kind, a
//! grid's list or range, a random group's distribution and its draws.

use super::locate::{shown, Entries, Locator};
use crate::error::InputError;
use crate::model::params::{self, Kind, Spec, Value};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use toml::Spanned;

/// One value of a parameter's kind, in its range.
pub(super) fn single(spec: &Spec, v: &toml::Value) -> Result<Value, String> {
    let number = |v: &toml::Value| match v {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(f) => Some(*f),
        _ => None,
    };
    let list = |v: &toml::Value| v.as_array().cloned();
    if spec.kind == Kind::Choice {
        return match v.as_str() {
            Some(name) => spec.choose(name),
            None => Err(format!("{v} is not a string (allowed: {})", spec.allowed)),
        };
    }
    // −0 is 0: the same point, the same trial.
    let number = |v: &toml::Value| number(v).map(|x| if x == 0.0 { 0.0 } else { x });
    let value = match spec.kind {
        Kind::Real => number(v).map(Value::Real),
        Kind::Int => v.as_integer().map(Value::Int),
        Kind::RealList => list(v)
            .and_then(|xs| xs.iter().map(number).collect::<Option<Vec<_>>>())
            .map(Value::RealList),
        Kind::IntList => list(v)
            .and_then(|xs| {
                xs.iter()
                    .map(toml::Value::as_integer)
                    .collect::<Option<Vec<_>>>()
            })
            .map(Value::IntList),
        Kind::Choice => unreachable!("returned above"),
    }
    .ok_or_else(|| {
        format!(
            "{} is not {}",
            super::locate::shown(v),
            spec.kind.describe()
        )
    })?;
    spec.check(&value)?;
    Ok(value)
}

/// A grid axis: one value, a list of values, or `{ start, stop, num }`.
pub(super) fn grid_values(spec: &Spec, v: &Spanned<toml::Value>) -> Result<Vec<Value>, String> {
    let list_kind = matches!(spec.kind, Kind::RealList | Kind::IntList);
    match v.get_ref() {
        toml::Value::Table(t) => {
            if spec.kind != Kind::Real {
                return Err(format!("a {{ start, stop, num }} range needs a real-valued parameter; list the values of this one ({})", spec.kind.describe()));
            }
            let (start, stop, num, log) = range_fields(t)?;
            if num == 0 {
                return Err("num = 0: a range needs at least one value".into());
            }
            if stop < start || (stop == start && num > 1) {
                return Err(format!("stop = {stop} must be above start = {start}"));
            }
            if num == 1 && stop != start {
                return Err(format!("num = 1 gives one value, but start = {start} and stop = {stop} differ: give num ≥ 2 to span them, or start = stop (or the value alone)"));
            }
            if log && start <= 0.0 {
                return Err(format!(
                    "log = true spaces the values by equal ratios: start = {start} must be above 0"
                ));
            }
            (0..num)
                .map(|i| {
                    let x = if num == 1 {
                        start
                    } else if i == num - 1 {
                        stop
                    } else {
                        let f = i as f64 / (num - 1) as f64;
                        let x = match log {
                            true => (start.ln() + (stop.ln() - start.ln()) * f).exp(),
                            false => start + (stop - start) * f,
                        };
                        // To 15 digits, so that a range's 0.30000000000000004
                        // is the 0.3 a list would give.
                        format!("{x:.14e}")
                            .parse()
                            .expect("a formatted number parses")
                    };
                    let value = Value::Real(if x == 0.0 { 0.0 } else { x });
                    spec.check(&value).map(|_| value)
                })
                .collect()
        }
        toml::Value::Array(xs) if !list_kind || xs.first().is_some_and(toml::Value::is_array) => {
            if xs.is_empty() {
                return Err("the list of values is empty".into());
            }
            xs.iter().map(|x| single(spec, x)).collect()
        }
        other => Ok(vec![single(spec, other)?]),
    }
}

/// A range's `start`, `stop`, `num` and whether it is spaced by equal
/// ratios (`log = true`) rather than equal steps.
pub(super) fn range_fields(t: &toml::Table) -> Result<(f64, f64, u64, bool), String> {
    for key in t.keys() {
        if !["start", "stop", "num", "log"].contains(&key.as_str()) {
            return Err(format!(
                "unknown key `{key}` in a range (allowed: start, stop, num, log)"
            ));
        }
    }
    let log = match t.get("log") {
        None => false,
        Some(toml::Value::Boolean(b)) => *b,
        Some(other) => {
            return Err(format!(
                "`log` = {other} is not allowed (allowed: true, false)"
            ))
        }
    };
    let field = |k: &str| -> Result<f64, String> {
        match t.get(k) {
            Some(toml::Value::Integer(i)) => Ok(*i as f64),
            Some(toml::Value::Float(f)) if f.is_finite() => Ok(*f),
            Some(other) => Err(format!("`{k}` = {other} is not a finite number")),
            None => Err(format!(
                "a range needs `start`, `stop` and `num`; `{k}` is missing"
            )),
        }
    };
    let num = match t.get("num") {
        Some(toml::Value::Integer(n)) if (0..=1_000_000).contains(n) => *n as u64,
        Some(other) => {
            return Err(format!(
                "`num` = {other} is out of range (allowed: a whole number in [0, 1000000])"
            ))
        }
        None => return Err("a range needs `start`, `stop` and `num`; `num` is missing".into()),
    };
    Ok((field("start")?, field("stop")?, num, log))
}

/// Where a tuned key's values come from (already checked: None where
/// they do not parse).
pub(super) fn span(spec: &Spec, v: &Spanned<toml::Value>) -> Option<super::Span> {
    match v.get_ref() {
        toml::Value::Table(t) if t.contains_key("dist") => match distribution(spec, t).ok()? {
            Draw::Uniform(low, high) => Some(super::Span::Interval {
                low,
                high,
                log: false,
            }),
            Draw::LogUniform(low, high) => Some(super::Span::Interval {
                low,
                high,
                log: true,
            }),
            Draw::UniformInt(low, high) => Some(super::Span::Interval {
                low: low as f64,
                high: high as f64,
                log: false,
            }),
            Draw::Choice(values) => Some(super::Span::Values(values)),
            Draw::Fixed(_) => None,
        },
        _ => grid_values(spec, v).ok().map(super::Span::Values),
    }
}

/// A random group's parameter: a distribution or one fixed value.
pub(super) enum Draw {
    Fixed(Value),
    Uniform(f64, f64),
    LogUniform(f64, f64),
    UniformInt(i64, i64),
    /// One of these values, each as likely (`dist = "choice"`).
    Choice(Vec<Value>),
}

impl Draw {
    pub(super) fn draw(&self, rng: &mut ChaCha8Rng) -> Value {
        match *self {
            Draw::Fixed(ref v) => v.clone(),
            Draw::Uniform(lo, hi) => Value::Real(rng.random_range(lo..hi)),
            Draw::LogUniform(lo, hi) => {
                Value::Real(rng.random_range(lo.ln()..hi.ln()).exp().clamp(lo, hi))
            }
            Draw::UniformInt(lo, hi) => Value::Int(rng.random_range(lo..=hi)),
            Draw::Choice(ref values) => values[rng.random_range(0..values.len())].clone(),
        }
    }
}

pub(super) type DrawError = (std::ops::Range<usize>, String, String);

pub(super) fn random_draws(entries: &Entries) -> Result<Vec<(usize, Draw)>, DrawError> {
    let mut draws = Vec::new();
    for (key, value) in entries {
        let (index, spec) = params::spec(key).expect("keys checked when parsed");
        let fail = |e: String| (value.span(), key.clone(), e);
        let list_kind = matches!(spec.kind, Kind::RealList | Kind::IntList);
        let draw = match value.get_ref() {
            toml::Value::Table(t) => distribution(spec, t).map_err(fail)?,
            toml::Value::Array(a) if !list_kind || a.iter().any(toml::Value::is_array) => {
                return Err(fail(format!(
                    "{} is a list of values, and a drawn key takes one value or a distribution: draw from them as {{ dist = \"choice\", values = {} }}, or sweep them in [group.cross]",
                    super::locate::shown(value.get_ref()),
                    super::locate::shown(value.get_ref())
                )))
            }
            other => Draw::Fixed(single(spec, other).map_err(fail)?),
        };
        draws.push((index, draw));
    }
    Ok(draws)
}

pub(super) fn distribution(spec: &Spec, t: &toml::Table) -> Result<Draw, String> {
    if t.get("dist").and_then(toml::Value::as_str) == Some("choice") {
        return choice(spec, t);
    }
    for key in t.keys() {
        if !["dist", "low", "high"].contains(&key.as_str()) {
            return Err(format!(
                "unknown key `{key}` in a distribution (allowed: dist, low, high)"
            ));
        }
    }
    let dist = t
        .get("dist")
        .and_then(toml::Value::as_str)
        .ok_or("a distribution needs `dist` = \"uniform\", \"loguniform\" or \"choice\"")?;
    let bound = |k: &str| -> Result<f64, String> {
        match t.get(k) {
            Some(toml::Value::Integer(i)) => Ok(*i as f64),
            Some(toml::Value::Float(f)) if f.is_finite() => Ok(*f),
            Some(other) => Err(format!("`{k}` = {other} is not a finite number")),
            None => Err(format!(
                "a distribution needs `low` and `high`; `{k}` is missing"
            )),
        }
    };
    let (low, high) = (bound("low")?, bound("high")?);
    if high <= low {
        return Err(format!("high = {high} must be above low = {low}"));
    }
    let Some(r) = spec.range() else {
        return Err(format!(
            "a choice cannot be drawn from a distribution; give one of {} or use a grid group",
            spec.allowed
        ));
    };
    // Draws lie in [low, high), so `high` may sit on an open upper bound.
    if !r.contains(low) || !(r.contains(high) || (r.hi_open && high == r.hi)) {
        return Err(format!(
            "[{low}, {high}) is out of range (allowed range {r})"
        ));
    }
    match (spec.kind, dist) {
        (Kind::Real, "uniform") => Ok(Draw::Uniform(low, high)),
        (Kind::Real, "loguniform") if low > 0.0 => Ok(Draw::LogUniform(low, high)),
        (Kind::Real, "loguniform") => Err(format!("loguniform needs low > 0, got {low}")),
        (Kind::Int, "uniform") if low.fract() == 0.0 && high.fract() == 0.0 => Ok(Draw::UniformInt(low as i64, high as i64)),
        (Kind::Int, "uniform") => Err("a whole-number parameter needs whole-number bounds".into()),
        (Kind::Real | Kind::Int, other) => Err(format!("dist = {other:?} is not allowed (allowed: \"uniform\", \"loguniform\" for real-valued parameters, \"choice\" for any)")),
        _ => Err(format!("a list-valued parameter is drawn from its values: {{ dist = \"choice\", values = [...] }}, each value {}", spec.kind.describe())),
    }
}

/// `{ dist = "choice", values = [...] }`: one of the values, each as likely,
/// every one a value of the key (a list for a list-valued key, a name for
/// a choice).
fn choice(spec: &Spec, t: &toml::Table) -> Result<Draw, String> {
    if let Some(key) = t.keys().find(|k| !["dist", "values"].contains(&k.as_str())) {
        return Err(format!(
            "unknown key `{key}` in a choice (allowed: dist, values)"
        ));
    }
    let Some(values) = t.get("values").and_then(toml::Value::as_array) else {
        return Err("a choice needs `values`, a list of the values to draw from".into());
    };
    if values.is_empty() {
        return Err("a choice needs at least one value in `values`".into());
    }
    let values = values
        .iter()
        .map(|v| single(spec, v).map_err(|e| format!("values: {e}")))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Draw::Choice(values))
}

/// A flag `key` of the sweep, or of group `group`, or else false (or what
/// the sweep says, for a group).
pub(super) fn flag_or(
    loc: &Locator,
    v: Option<&Spanned<toml::Value>>,
    key: &str,
    group: Option<(&str, bool)>,
) -> Result<bool, InputError> {
    let Some(v) = v else {
        return Ok(group.is_some_and(|(_, sweep)| sweep));
    };
    match group {
        None => flag(loc, v, &format!("key `{key}`")).map_err(|e| e.key(key)),
        Some((name, _)) => flag(loc, v, &format!("group `{name}`, key `{key}`"))
            .map_err(|e| e.group(name).key(key)),
    }
}

fn flag(loc: &Locator, v: &Spanned<toml::Value>, what: &str) -> Result<bool, InputError> {
    v.get_ref().as_bool().ok_or_else(|| {
        loc.at(
            v.span(),
            format!(
                "{what}: {} is not allowed (allowed: true, false)",
                shown(v.get_ref())
            ),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::{spec, Allowed};

    fn toml_value(text: &str) -> Spanned<toml::Value> {
        let mut entries: Entries = toml::from_str(&format!("v = {text}")).unwrap();
        entries.remove("v").unwrap()
    }

    #[test]
    fn a_choice_is_swept_as_a_list_of_names() {
        let model = spec("feedback_model").unwrap().1;
        let values = grid_values(model, &toml_value("[\"reward\", \"tamer\"]")).unwrap();
        assert_eq!(values, [Value::Choice("reward"), Value::Choice("tamer")]);
        assert_eq!(
            grid_values(model, &toml_value("\"coach\"")).unwrap(),
            [Value::Choice("coach")]
        );
        let e = grid_values(model, &toml_value("[\"reward\", \"tamr\"]")).unwrap_err();
        assert!(e.contains("did you mean \"tamer\"?"), "{e}");
        let e = grid_values(model, &toml_value("1")).unwrap_err();
        assert!(e.contains("not a string"), "{e}");
        assert!(matches!(model.allowed, Allowed::OneOf(_)));
        let table: toml::Table = toml::from_str("dist = \"uniform\"\nlow = 0\nhigh = 1").unwrap();
        assert!(distribution(model, &table).is_err());
    }

    #[test]
    fn a_choice_draws_each_of_its_values_of_any_kind() {
        let table = |text: &str| -> toml::Table { toml::from_str(text).unwrap() };
        let window = spec("tamer_window").unwrap().1;
        let Draw::Choice(values) = distribution(
            window,
            &table("dist = \"choice\"\nvalues = [[0, 0], [0, 10]]"),
        )
        .unwrap() else {
            panic!("a choice")
        };
        assert_eq!(
            values,
            [Value::IntList(vec![0, 0]), Value::IntList(vec![0, 10])]
        );
        let model = spec("feedback_model").unwrap().1;
        let draw = distribution(
            model,
            &table("dist = \"choice\"\nvalues = [\"reward\", \"tamer\"]"),
        )
        .unwrap();
        let mut rng = <ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
        let drawn: std::collections::HashSet<String> =
            (0..64).map(|_| draw.draw(&mut rng).to_string()).collect();
        assert_eq!(drawn, ["reward", "tamer"].map(String::from).into());
        let smear = spec("smear").unwrap().1;
        for (text, why) in [
            ("dist = \"choice\"\nvalues = []", "at least one value"),
            ("dist = \"choice\"", "needs `values`"),
            (
                "dist = \"choice\"\nvalues = [0.5, 2.0]",
                "values: 2 is out of range",
            ),
            (
                "dist = \"choice\"\nvalues = [0.5]\nlow = 0",
                "unknown key `low` in a choice",
            ),
        ] {
            let Err(e) = distribution(smear, &table(text)) else {
                panic!("{text} is refused")
            };
            assert!(e.contains(why), "{text}: {e}");
        }
    }

    #[test]
    fn a_grown_random_group_keeps_its_choices() {
        let sweep = |samples: u32| {
            crate::sweep::Sweep::parse(
                &format!(
                    "name = 'c'\nseed = 3\nsteps = 100\n[[group]]\nname = 'r'\nmethod = 'random'\nsamples = {samples}\n\
                     feedback_model = {{ dist = 'choice', values = ['reward', 'coach', 'tamer'] }}\n\
                     tamer_window = {{ dist = 'choice', values = [[0, 0], [0, 10], [5, 20]] }}\n\
                     smear = {{ dist = 'uniform', low = 0.1, high = 0.9 }}\n"
                ),
                "c.toml",
            )
            .unwrap()
        };
        let (small, grown) = (sweep(6), sweep(40));
        let cells = |s: &crate::sweep::Sweep| {
            s.cells
                .iter()
                .map(|c| (c.key, c.values.clone()))
                .collect::<Vec<_>>()
        };
        assert_eq!(
            cells(&small)[..],
            cells(&grown)[..6],
            "the first samples stay as they were"
        );
        let models: std::collections::HashSet<String> = grown
            .cells
            .iter()
            .map(|c| c.params.feedback_model.to_string())
            .collect();
        assert_eq!(models.len(), 3, "every rule drawn: {models:?}");
    }
}

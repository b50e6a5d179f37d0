//! Groups → cells: parameter values read against the registry, grids
//! multiplied out, random groups drawn, each cell keyed by what it is
//! (`identity`). Keys are taken in sorted order, so a sweep's cells do not
//! depend on the order its keys are written in.

use super::file::{InputError, Raw, RawGroup};
use super::identity::{self, Made};
use super::locate::{Entries, Locator, Within};
use super::{Cell, Group, Method, Role, Tuned, MAX_CELLS, MAX_TRIALS};
use crate::memory;
use crate::model::params::{self, Kind, Params, Spec, Value};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use toml::Spanned;

/// Every check a sweep file must pass, then, once it is known to be valid,
/// whether it fits in this machine's memory: a file is valid or not the same
/// on every machine, and only a valid one can be too large for this one.
pub(super) fn cells(
    raw: &Raw,
    text: &str,
    origin: &str,
) -> Result<(Vec<Group>, Vec<Cell>), InputError> {
    let loc = Locator { text, origin };
    let base = base_values(raw, &loc)?;
    let (shapes, size) = shapes(raw, &loc)?;
    let fits = size.fits(origin);
    let mut cells = Vec::with_capacity(if fits.is_ok() { size.cells as usize } else { 0 });
    let mut checker = Checker {
        loc: &loc,
        raw,
        defaults: params::defaults(),
        seen: HashMap::new(),
    };
    for (g, (group, shape)) in raw.groups.iter().zip(&shapes).enumerate() {
        let mut each = |point: Point, values: Vec<Value>| -> Result<(), InputError> {
            let sample = match point {
                Point::Random(sample, _) => Some(sample),
                _ => None,
            };
            let (key, params, tuned) = checker.cell(g, point, &values)?;
            if fits.is_ok() {
                let id = cells.len() as u32;
                cells.push(Cell {
                    id,
                    key,
                    group: g,
                    values,
                    params,
                    tuned,
                    sample,
                });
            }
            Ok(())
        };
        points(raw.seed, group, shape, &base, &mut each)?;
    }
    fits?;
    let groups = raw
        .groups
        .iter()
        .map(|group| Group {
            name: group.name.clone(),
            method: group.method,
            replicates: group.replicates,
            control: group.control,
            paired: group.paired,
            keys: group
                .params
                .keys()
                .chain(group.tune.iter().flat_map(|(_, keys)| keys.keys()))
                .chain(group.cross.keys())
                .cloned()
                .collect::<std::collections::BTreeSet<_>>()
                .into_iter()
                .collect(),
            tune: group
                .tune
                .as_ref()
                .map(|(tune, keys)| (tune.clone(), keys.keys().cloned().collect())),
            cross: group.cross.keys().cloned().collect(),
        })
        .collect();
    Ok((groups, cells))
}

/// The `[base]` table over the registry's defaults.
fn base_values(raw: &Raw, loc: &Locator) -> Result<Vec<Value>, InputError> {
    let mut base = params::defaults();
    for (key, value) in &raw.base {
        let (index, spec) = params::spec(key).expect("keys checked when parsed");
        base[index] = single(spec, value.get_ref())
            .map_err(|e| loc.key_at(value.span(), &Within::Base, key, e))?;
    }
    Ok(base)
}

/// A sweep's size, known before any cell is made.
struct Size {
    cells: u64,
    trials: u64,
}

impl Size {
    /// The expanded sweep may take half of what is left: the run needs the rest.
    fn fits(&self, origin: &str) -> Result<(), InputError> {
        let needed =
            self.cells * CELL_BYTES + self.trials * std::mem::size_of::<super::Trial>() as u64;
        match memory::available() {
            Some(available) if needed > available.bytes / 2 => Err(InputError::in_origin(origin, format!(
                "its {} cells and {} trials need about {} to expand, more than half of the {} that {} leaves; split the sweep or lower `replicates`",
                self.cells,
                self.trials,
                memory::bytes(needed),
                available.limit,
                memory::bytes(available.bytes)
            ))),
            _ => Ok(()),
        }
    }
}

/// Every group's axes or distributions, and the sweep's size, refused if
/// larger than the limits.
fn shapes(raw: &Raw, loc: &Locator) -> Result<(Vec<Shape>, Size), InputError> {
    let mut shapes = Vec::with_capacity(raw.groups.len());
    let mut size = Size {
        cells: 0,
        trials: 0,
    };
    for group in &raw.groups {
        let within = Within::Group(&group.name);
        let (shape, count) = match group.method {
            Method::Grid => {
                let (axes, count) = grid(&group.params, loc, &within)?;
                (Shape::Grid(axes), count)
            }
            Method::Tune => {
                let (axes, conditions) = grid(&group.params, loc, &within)?;
                let configurations = configurations(raw.seed, group, loc)?;
                if configurations.len() < 2 {
                    return Err(loc.at(group.span.clone(), format!("group `{}`, [group.tune]: its tuned keys make one configuration, and a search compares two at least; list more values or draw `configurations` ≥ 2", group.name)).group(&group.name));
                }
                let count = conditions.saturating_mul(2 * configurations.len() as u64);
                (Shape::Tuned(axes, configurations), count)
            }
            Method::Random => {
                let draws = random_draws(&group.params)
                    .map_err(|(span, key, e)| loc.key_at(span, &within, &key, e))?;
                let cross = Within::Table(&group.name, "cross");
                let (axes, points) = grid(&group.cross, loc, &cross)?;
                let count = u64::from(group.samples).saturating_mul(points);
                (Shape::Random(draws, axes), count)
            }
        };
        size.cells = size.cells.saturating_add(count);
        let replicates = match &group.tune {
            // Half its cells tune, half are finals.
            Some((tune, _)) => (u64::from(tune.replicates) + u64::from(tune.final_replicates)) / 2,
            None => u64::from(group.replicates),
        };
        size.trials = size
            .trials
            .saturating_add(count.saturating_mul(replicates.max(1)));
        if size.cells > MAX_CELLS {
            return Err(loc.at(
                group.span.clone(),
                format!("group `{}`: its {count} cells bring the sweep to {} cells; at most {MAX_CELLS} are allowed", group.name, size.cells),
            )
            .group(&group.name));
        }
        if size.trials > MAX_TRIALS {
            return Err(loc.at(
                group.span.clone(),
                format!("group `{}`, key `replicates`: {count} cells × {} replicates bring the sweep to {} trials; at most {MAX_TRIALS} are allowed", group.name, group.replicates, size.trials),
            )
            .group(&group.name)
            .key("replicates"));
        }
        shapes.push(shape);
    }
    Ok((shapes, size))
}

/// One axis of a grid: a parameter's index and its values.
type Axis = (usize, Vec<Value>);

/// The axes of a grid's `entries`, and how many points they make
/// (`u64::MAX` past it); `within` says where they are, for messages.
fn grid(entries: &Entries, loc: &Locator, within: &Within) -> Result<(Vec<Axis>, u64), InputError> {
    let mut axes = Vec::new();
    for (key, value) in entries {
        let (index, spec) = params::spec(key).expect("keys checked when parsed");
        let values =
            grid_values(spec, value).map_err(|e| loc.key_at(value.span(), within, key, e))?;
        let mut seen = std::collections::HashSet::new();
        let twice = (0..values.len()).find(|&i| !seen.insert(format!("{:?}", values[i])));
        if let Some(i) = twice {
            return Err(loc.key_at(
                value.span(),
                within,
                key,
                format!("{} is listed twice; list each value once", values[i]),
            ));
        }
        axes.push((index, values));
    }
    let count = axes
        .iter()
        .try_fold(1u64, |n, (_, v)| n.checked_mul(v.len() as u64));
    Ok((axes, count.unwrap_or(u64::MAX)))
}

/// What `points` calls with each point: how it was made, and its values.
type Each<'a> = dyn FnMut(Point, Vec<Value>) -> Result<(), InputError> + 'a;

/// Each of a group's points, as full value vectors, one at a time (a grid is
/// never multiplied out in memory).
fn points(
    seed: u64,
    group: &RawGroup,
    shape: &Shape,
    base: &[Value],
    each: &mut Each,
) -> Result<(), InputError> {
    match shape {
        Shape::Grid(axes) => odometer(axes, base, &mut |values| each(Point::Grid, values)),
        Shape::Tuned(axes, configurations) => odometer(axes, base, &mut |condition| {
            for role in [Role::Tune, Role::Final] {
                for (c, configuration) in configurations.iter().enumerate() {
                    let mut values = condition.clone();
                    for (index, value) in configuration {
                        values[*index] = value.clone();
                    }
                    each(Point::Tuned(&condition, c as u32, role), values)?;
                }
            }
            Ok(())
        }),
        Shape::Random(draws, cross) => {
            let defaults = params::defaults();
            for sample in 0..group.samples {
                let mut rng =
                    ChaCha8Rng::seed_from_u64(identity::sample_seed(seed, &group.name, sample));
                let mut drawn = base.to_vec();
                for (index, draw) in draws {
                    drawn[*index] = draw.draw(&mut rng);
                }
                // Every sample at every point of the grid it crosses (none:
                // one point, the defaults).
                odometer(cross, &defaults, &mut |point| {
                    let mut values = drawn.clone();
                    for (index, _) in cross {
                        values[*index] = point[*index].clone();
                    }
                    each(Point::Random(sample, &point), values)
                })?;
            }
            Ok(())
        }
    }
}

/// Each point of a grid's axes over `base`, the last key turning fastest
/// (a grid is never multiplied out in memory).
fn odometer(
    axes: &[Axis],
    base: &[Value],
    each: &mut dyn FnMut(Vec<Value>) -> Result<(), InputError>,
) -> Result<(), InputError> {
    let mut digit = vec![0usize; axes.len()];
    loop {
        let mut values = base.to_vec();
        for ((index, levels), &d) in axes.iter().zip(&digit) {
            values[*index] = levels[d].clone();
        }
        each(values)?;
        let Some(turn) = (0..axes.len())
            .rev()
            .find(|&a| digit[a] + 1 < axes[a].1.len())
        else {
            return Ok(());
        };
        digit[turn] += 1;
        digit[turn + 1..].fill(0);
    }
}

/// A tuned group's configurations, the same in every condition: the grid
/// of its tuned lists, or `configurations` draws from its distributions,
/// each from a generator of its own (as a random group's samples).
fn configurations(
    seed: u64,
    group: &RawGroup,
    loc: &Locator,
) -> Result<Vec<Vec<(usize, Value)>>, InputError> {
    let (tune, entries) = group.tune.as_ref().expect("a tuned group");
    let within = Within::Table(&group.name, "tune");
    // A distribution is a table with `dist`; a list or a range is a grid axis.
    let is_draw = |v: &toml::Value| v.as_table().is_some_and(|t| t.contains_key("dist"));
    let is_axis = |k: &str, v: &toml::Value| {
        (v.is_array() && !is_list_kind(k)) || (v.is_table() && !is_draw(v))
    };
    let drawn = entries.values().any(|v| is_draw(v.get_ref()));
    if !drawn {
        if let Some(n) = tune.configurations {
            return Err(loc.key_at(group.span.clone(), &within, "configurations", format!("{n} draws, but no tuned key is a distribution; the tuned lists' grid gives the configurations, so leave `configurations` out")));
        }
        let (axes, count) = grid(entries, loc, &within)?;
        if count > 1_000_000 {
            return Err(loc.key_at(
                group.span.clone(),
                &within,
                "tune",
                format!("the tuned lists make {count} configurations; at most 1000000 are allowed"),
            ));
        }
        let mut all = Vec::new();
        odometer(&axes, &params::defaults(), &mut |values| {
            all.push(axes.iter().map(|(i, _)| (*i, values[*i].clone())).collect());
            Ok(())
        })?;
        return Ok(all);
    }
    let Some(n) = tune.configurations else {
        return Err(loc.key_at(
            group.span.clone(),
            &within,
            "configurations",
            "a tuned key is a distribution, so `configurations` must say how many to draw",
        ));
    };
    if let Some((key, v)) = entries.iter().find(|(k, v)| is_axis(k, v.get_ref())) {
        return Err(loc.key_at(v.span(), &within, key, "a list or range among distributions; draw every tuned key, or list every one (their grid gives the configurations)"));
    }
    let draws =
        random_draws(entries).map_err(|(span, key, e)| loc.key_at(span, &within, &key, e))?;
    Ok((0..n)
        .map(|c| {
            let mut rng = ChaCha8Rng::seed_from_u64(identity::sample_seed(seed, &group.name, c));
            draws.iter().map(|(i, d)| (*i, d.draw(&mut rng))).collect()
        })
        .collect())
}

/// Whether a parameter's one value is itself a list.
fn is_list_kind(key: &str) -> bool {
    params::spec(key).is_some_and(|(_, s)| matches!(s.kind, Kind::RealList | Kind::IntList))
}

/// How a cell was made, for its key.
enum Point<'a> {
    Grid,
    /// A random group's sample at a point of the grid it crosses (the
    /// defaults but for the crossed keys).
    Random(u32, &'a [Value]),
    /// A tuned group's configuration in a condition (its values).
    Tuned(&'a [Value], u32, Role),
}

/// What the cells are checked against: the file, the defaults, and the
/// keys so far, each with its group and a second hash of its text, which
/// tells a point listed twice from a collision of keys.
struct Checker<'a> {
    loc: &'a Locator<'a>,
    raw: &'a Raw,
    defaults: Vec<Value>,
    seen: HashMap<u64, (usize, u64)>,
}

impl Checker<'_> {
    /// One cell's key and parameters, refused if its point was listed
    /// before, its key collides with another cell's, or its values break a
    /// bound that ties parameters together.
    fn cell(
        &mut self,
        g: usize,
        point: Point,
        values: &[Value],
    ) -> Result<(u64, Params, Option<Tuned>), InputError> {
        let group = &self.raw.groups[g];
        let (made, tuned) = match point {
            Point::Grid => (Made::Grid(values), None),
            Point::Random(sample, cross) => (Made::Random { sample, cross }, None),
            Point::Tuned(condition, configuration, role) => (
                Made::Tuned {
                    condition,
                    configuration,
                    role,
                },
                Some(Tuned {
                    condition: identity::condition_key(&group.name, condition, &self.defaults),
                    configuration,
                    role,
                }),
            ),
        };
        let text = identity::cell_text(&group.name, &made, &self.defaults);
        let key = identity::cell_key(&text);
        let check = identity::cell_check(&text);
        if let Some(&(twin, twin_check)) = self.seen.get(&key) {
            let message = if (twin, twin_check) == (g, check) {
                let values: Vec<&str> =
                    text.split('\0').skip(2).filter(|v| !v.is_empty()).collect();
                let point = if values.is_empty() {
                    "every parameter at its default".to_string()
                } else {
                    values.join(", ")
                };
                format!("two of its cells are the same point ({point}); list each value once")
            } else {
                format!("one of its cells has the key of a cell of group `{}` (a hash collision); rename either group", self.raw.groups[twin].name)
            };
            return Err(self
                .loc
                .at(
                    group.span.clone(),
                    format!("group `{}`: {message}", group.name),
                )
                .group(&group.name));
        }
        self.seen.insert(key, (g, check));
        let params = Params::from_values(values);
        if let Err((key, message)) = params.validate() {
            let tuned = group.tune.as_ref().and_then(|(_, keys)| keys.get(key));
            let at = group
                .params
                .get(key)
                .or(tuned)
                .or_else(|| group.cross.get(key))
                .or_else(|| self.raw.base.get(key))
                .map(Spanned::span)
                .unwrap_or(0..0);
            return Err(self
                .loc
                .key_at(at, &Within::Group(&group.name), key, message));
        }
        Ok((key, params, tuned))
    }
}

/// A group before its cells are made: a grid's axes, a random group's
/// draws and the axes it crosses, or a tuned group's conditions and
/// configurations.
enum Shape {
    Grid(Vec<Axis>),
    Random(Vec<(usize, Draw)>, Vec<Axis>),
    Tuned(Vec<Axis>, Vec<Vec<(usize, Value)>>),
}

/// About what one cell takes in memory: its values and its typed parameters.
const CELL_BYTES: u64 = 2048;

/// One value of a parameter's kind, in its range.
fn single(spec: &Spec, v: &toml::Value) -> Result<Value, String> {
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
fn grid_values(spec: &Spec, v: &Spanned<toml::Value>) -> Result<Vec<Value>, String> {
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
fn range_fields(t: &toml::Table) -> Result<(f64, f64, u64, bool), String> {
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

/// A random group's parameter: a distribution or one fixed value.
enum Draw {
    Fixed(Value),
    Uniform(f64, f64),
    LogUniform(f64, f64),
    UniformInt(i64, i64),
}

impl Draw {
    fn draw(&self, rng: &mut ChaCha8Rng) -> Value {
        match *self {
            Draw::Fixed(ref v) => v.clone(),
            Draw::Uniform(lo, hi) => Value::Real(rng.random_range(lo..hi)),
            Draw::LogUniform(lo, hi) => {
                Value::Real(rng.random_range(lo.ln()..hi.ln()).exp().clamp(lo, hi))
            }
            Draw::UniformInt(lo, hi) => Value::Int(rng.random_range(lo..=hi)),
        }
    }
}

type DrawError = (std::ops::Range<usize>, String, String);

fn random_draws(entries: &Entries) -> Result<Vec<(usize, Draw)>, DrawError> {
    let mut draws = Vec::new();
    for (key, value) in entries {
        let (index, spec) = params::spec(key).expect("keys checked when parsed");
        let fail = |e: String| (value.span(), key.clone(), e);
        let draw = match value.get_ref() {
            toml::Value::Table(t) => distribution(spec, t).map_err(fail)?,
            other => Draw::Fixed(single(spec, other).map_err(fail)?),
        };
        draws.push((index, draw));
    }
    Ok(draws)
}

fn distribution(spec: &Spec, t: &toml::Table) -> Result<Draw, String> {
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
        .ok_or("a distribution needs `dist` = \"uniform\" or \"loguniform\"")?;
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
        (Kind::Real | Kind::Int, other) => Err(format!("dist = {other:?} is not allowed (allowed: \"uniform\", \"loguniform\" for real-valued parameters)")),
        _ => Err(format!("a list-valued parameter cannot be drawn; give one value ({})", spec.kind.describe())),
    }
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
}

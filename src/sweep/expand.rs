//! Groups → cells: parameter values read against the registry, grids
//! multiplied out, random groups drawn, each cell keyed by what it is
//! (`identity`). Keys are taken in sorted order, so a sweep's cells do not
//! depend on the order its keys are written in.

use super::file::{InputError, Raw, RawGroup};
use super::identity::{self, Made};
use super::locate::{Entries, Locator, Within};
use super::values::{grid_values, random_draws, single, span, Draw};
use super::{Cell, Group, Method, Role, Tuned, MAX_CELLS, MAX_TRIALS};
use crate::memory;
use crate::model::params::{self, Kind, Params, Value};
use rand::SeedableRng;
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
            records: group.records,
            keys: group
                .params
                .keys()
                .chain(group.tune.iter().flat_map(|(_, keys)| keys.keys()))
                .chain(group.pbt.iter().flat_map(|(_, keys)| keys.keys()))
                .chain(group.cross.keys())
                .cloned()
                .collect::<std::collections::BTreeSet<_>>()
                .into_iter()
                .collect(),
            tune: group
                .tune
                .as_ref()
                .map(|(tune, keys)| (tune.clone(), keys.keys().cloned().collect())),
            pbt: group.pbt.as_ref().map(|(pbt, _)| pbt.clone()),
            cross: group.cross.keys().cloned().collect(),
            tuned_spans: group
                .tune
                .iter()
                .flat_map(|(_, entries)| entries.iter())
                .filter_map(|(key, v)| Some((key.clone(), span(params::spec(key)?.1, v)?)))
                .collect(),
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
                let repeats = group
                    .tune
                    .as_ref()
                    .map_or(1, |(t, _)| u64::from(t.search_repeats));
                let count = conditions.saturating_mul(2 * repeats * configurations.len() as u64);
                (Shape::Tuned(axes, configurations), count)
            }
            Method::Pbt => {
                let (axes, conditions) = grid(&group.params, loc, &within)?;
                let members = members(raw.seed, group, loc)?;
                // Its members and one final cell.
                let count = conditions.saturating_mul(members.len() as u64 + 1);
                (Shape::Tuned(axes, members), count)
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
        let replicates = match (&group.tune, &group.pbt) {
            // Half its cells tune, half are finals.
            (Some((tune, _)), _) => {
                (u64::from(tune.replicates) + u64::from(tune.final_replicates)) / 2
            }
            // A trial a member, and the finals of one cell a condition.
            (_, Some((pbt, _))) => {
                let (n, finals) = (u64::from(pbt.population), u64::from(pbt.final_replicates));
                (n + finals).div_ceil(n + 1)
            }
            _ => u64::from(group.replicates),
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
        Shape::Tuned(axes, members) if group.method == Method::Pbt => {
            odometer(axes, base, &mut |condition| {
                for (m, member) in members.iter().enumerate() {
                    let mut values = condition.clone();
                    for (index, value) in member {
                        values[*index] = value.clone();
                    }
                    each(Point::Tuned(&condition, m as u32, Role::Member, 0), values)?;
                }
                // Its final trials replay its best member's schedule, which
                // the run learns: the cell holds the condition's values.
                each(
                    Point::Tuned(&condition, 0, Role::Final, 0),
                    condition.clone(),
                )
            })
        }
        Shape::Tuned(axes, configurations) => {
            let repeats = group.tune.as_ref().map_or(1, |(t, _)| t.search_repeats);
            odometer(axes, base, &mut |condition| {
                for repeat in 0..repeats {
                    for role in [Role::Tune, Role::Final] {
                        for (c, configuration) in configurations.iter().enumerate() {
                            let mut values = condition.clone();
                            for (index, value) in configuration {
                                values[*index] = value.clone();
                            }
                            each(Point::Tuned(&condition, c as u32, role, repeat), values)?;
                        }
                    }
                }
                Ok(())
            })
        }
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
    // A list-valued key's one value is a list; a list of lists is its axis.
    let of_lists = |v: &toml::Value| {
        v.as_array()
            .is_some_and(|a| a.iter().any(toml::Value::is_array))
    };
    let is_axis = |k: &str, v: &toml::Value| {
        (v.is_array() && (!is_list_kind(k) || of_lists(v))) || (v.is_table() && !is_draw(v))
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
        return Err(loc.key_at(v.span(), &within, key, "a list or range among distributions; draw every tuned key (a list as { dist = \"choice\", values = [...] }), or list every one (their grid gives the configurations)"));
    }
    draws_of(seed, group, entries, &within, n, loc)
}

/// A population's members' first values, the same in every condition:
/// each member's draws from the learned keys' distributions, from a
/// generator of its own (as a random group's samples).
fn members(
    seed: u64,
    group: &RawGroup,
    loc: &Locator,
) -> Result<Vec<Vec<(usize, Value)>>, InputError> {
    let (pbt, entries) = group.pbt.as_ref().expect("a population-trained group");
    let within = Within::Table(&group.name, "pbt");
    draws_of(seed, group, entries, &within, pbt.population, loc)
}

/// `n` draws of `entries`' distributions, each from a generator of its
/// own keyed by the group and its index (as a random group's samples).
fn draws_of(
    seed: u64,
    group: &RawGroup,
    entries: &Entries,
    within: &Within,
    n: u32,
    loc: &Locator,
) -> Result<Vec<Vec<(usize, Value)>>, InputError> {
    let draws =
        random_draws(entries).map_err(|(span, key, e)| loc.key_at(span, within, &key, e))?;
    Ok((0..n)
        .map(|k| {
            let mut rng = ChaCha8Rng::seed_from_u64(identity::sample_seed(seed, &group.name, k));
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
    /// A tuned group's configuration in a condition (its values), its role
    /// and its search's repeat.
    Tuned(&'a [Value], u32, Role, u32),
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
            Point::Tuned(condition, configuration, role, repeat) => (
                Made::Tuned {
                    condition,
                    configuration,
                    role,
                    repeat,
                },
                Some(Tuned {
                    condition: identity::condition_key(
                        &group.name,
                        condition,
                        &self.defaults,
                        repeat,
                    ),
                    configuration,
                    role,
                    repeat,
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
            let tuned = group
                .tune
                .as_ref()
                .and_then(|(_, keys)| keys.get(key))
                .or_else(|| group.pbt.as_ref().and_then(|(_, keys)| keys.get(key)));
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

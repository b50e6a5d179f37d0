//! The sweep file's TOML, read with the position of every value so that
//! each error can name the file, line, key and allowed range.

use super::locate::{shown, Entries, Locator};
use super::values::flag_or;
use super::{Method, MAX_BINS, MAX_NAME, MAX_STEPS};
use crate::model::params::{edit_distance, SPECS};
use serde::Deserialize;

pub use crate::error::InputError;
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSweep {
    name: Spanned<String>,
    seed: Spanned<i64>,
    steps: Spanned<i64>,
    bin_steps: Option<Spanned<i64>>,
    paired: Option<Spanned<toml::Value>>,
    record_feedback: Option<Spanned<toml::Value>>,
    fail_above: Option<Spanned<toml::Value>>,
    #[serde(default)]
    base: Entries,
    #[serde(default)]
    group: Vec<Spanned<Entries>>,
}

/// Each group's `[group.tune]` and `[group.cross]` tables, read again for
/// their values' places (inside a group's entries a table's values have none).
#[derive(Deserialize)]
struct SubTables {
    #[serde(default)]
    group: Vec<SubTable>,
}

#[derive(Deserialize)]
struct SubTable {
    tune: Option<Entries>,
    pbt: Option<Entries>,
    cross: Option<Entries>,
}

/// A sweep file's contents, checked except for parameter values.
pub(super) struct Raw {
    pub name: String,
    pub seed: u64,
    pub steps: u32,
    pub bin_steps: u32,
    /// The final error above which a trial that ran all its steps fails;
    /// `None`: the still arm's (model/failure.rs).
    pub fail_above: Option<f64>,
    pub base: Entries,
    pub groups: Vec<RawGroup>,
}

pub(super) struct RawGroup {
    pub name: String,
    /// Where the group's table stands, for messages about it as a whole.
    pub span: std::ops::Range<usize>,
    pub method: Method,
    pub replicates: u32,
    pub samples: u32,
    /// Whether the group says `control = true`.
    pub control: bool,
    /// Whether its replicate r draws the same noise as replicate r of every
    /// other paired cell (`paired`, the group's or else the sweep's).
    pub paired: bool,
    /// Whether its trials record their feedback (`record_feedback`, the
    /// group's or else the sweep's): output/feedback.rs.
    pub records: bool,
    pub params: Entries,
    /// A tuned group's search and its tuned keys (`[group.tune]`).
    pub tune: Option<(super::Tune, Entries)>,
    /// A population's training and its learned keys (`[group.pbt]`).
    pub pbt: Option<(super::Pbt, Entries)>,
    /// A random group's grid that every sample runs at (`[group.cross]`);
    /// empty where it crosses none.
    pub cross: Entries,
}

/// Keys a group has besides parameters.
const GROUP_KEYS: [&str; 10] = [
    "name",
    "method",
    "replicates",
    "samples",
    "control",
    "paired",
    "record_feedback",
    "tune",
    "pbt",
    "cross",
];
const DEFAULT_BIN_STEPS: i64 = 100;

pub(super) fn parse(text: &str, origin: &str) -> Result<Raw, InputError> {
    let loc = Locator { text, origin };
    let file: FileSweep = toml::from_str(text).map_err(|e| {
        let error = loc.parse_error(&e);
        match top_level_key(text) {
            Some(key) => error.key(key),
            None => error,
        }
    })?;

    let name = sweep_name(&loc, &file.name)?;
    let seed = *file.seed.get_ref();
    if seed < 0 {
        return Err(loc
            .at(
                file.seed.span(),
                format!(
                    "key `seed`: {seed} is out of range (allowed range [0, {}])",
                    i64::MAX
                ),
            )
            .key("seed"));
    }
    let steps = whole(&loc, &file.steps, "steps", 1, MAX_STEPS)?;
    let bin_steps = bin_steps(&loc, file.bin_steps.as_ref(), steps)?;
    for (key, value) in &file.base {
        if !is_param(key) {
            return Err(loc
                .at(
                    value.span(),
                    format!("unknown key `{key}` in [base]{}", suggest(key, false)),
                )
                .key(key));
        }
    }
    if file.group.is_empty() {
        return Err(InputError::in_origin(
            origin,
            "the sweep has no [[group]]; add at least one (an empty `[[group]]` runs the [base] parameters)",
        ));
    }
    let paired = flag_or(&loc, file.paired.as_ref(), "paired", None)?;
    let records = flag_or(&loc, file.record_feedback.as_ref(), "record_feedback", None)?;
    let fail_above = file
        .fail_above
        .as_ref()
        .map(|v| fail_above(&loc, v))
        .transpose()?;
    let groups = parse_groups(&loc, &file.group, [paired, records], (steps, bin_steps))?;
    Ok(Raw {
        name,
        seed: seed as u64,
        steps,
        bin_steps,
        fail_above,
        base: file.base,
        groups,
    })
}

/// Every `[[group]]`, with the sweep's flags `[paired, records]` as theirs
/// unless they say otherwise; names unique.
fn parse_groups(
    loc: &Locator,
    file_groups: &[Spanned<Entries>],
    flags: [bool; 2],
    steps: (u32, u32),
) -> Result<Vec<RawGroup>, InputError> {
    let tables = toml::from_str::<SubTables>(loc.text)
        .map(|t| t.group)
        .unwrap_or_default();
    let mut groups: Vec<RawGroup> = Vec::with_capacity(file_groups.len());
    for (index, g) in file_groups.iter().enumerate() {
        let mut group = parse_group(loc, index, g, flags)?;
        sub_tables(loc, &mut group, g, tables.get(index), steps)?;
        if groups.iter().any(|other| other.name == group.name) {
            let why = format!(
                "two groups are named `{}`; group names must be unique",
                group.name
            );
            return Err(loc.at(g.span(), why).group(&group.name));
        }
        groups.push(group);
    }
    Ok(groups)
}

/// The most `fail_above` may be, rad: no arm's error reaches it.
pub const MOST_FAIL_ABOVE: f64 = 10.0;

/// `fail_above`: a final error in (0, MOST_FAIL_ABOVE].
fn fail_above(loc: &Locator, v: &Spanned<toml::Value>) -> Result<f64, InputError> {
    let x = match v.get_ref() {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    x.filter(|x| *x > 0.0 && *x <= MOST_FAIL_ABOVE).ok_or_else(|| {
        loc.at(
            v.span(),
            format!(
                "key `fail_above`: {} is not allowed (allowed: a final error in (0, {MOST_FAIL_ABOVE}] rad; left out, a trial fails above the still arm's error, 0.382 at the default task)",
                shown(v.get_ref())
            ),
        )
        .key("fail_above")
    })
}

/// A `true` or `false`; `what` names the key in the message.
fn parse_group(
    loc: &Locator,
    index: usize,
    g: &Spanned<Entries>,
    [paired, records]: [bool; 2],
) -> Result<RawGroup, InputError> {
    let entries = g.get_ref();
    let name = match entries.get("name") {
        Some(v) => match v.get_ref() {
            toml::Value::String(s) if !s.is_empty() && s.chars().count() <= MAX_NAME && !s.chars().any(char::is_control) => s.clone(),
            _ => return Err(loc.at(v.span(), format!("key `name` of a group must be a non-empty string of at most {MAX_NAME} characters, without control characters")).key("name")),
        },
        None => format!("group{}", index + 1),
    };
    let method = match entries.get("method") {
        None => Method::Grid,
        Some(v) => match v.get_ref().as_str() {
            Some("grid") => Method::Grid,
            Some("random") => Method::Random,
            _ => {
                return Err(loc.at(
                    v.span(),
                    format!("group `{name}`, key `method`: {} is not allowed (allowed: \"grid\", \"random\")", shown(v.get_ref())),
                )
                .group(&name)
                .key("method"))
            }
        },
    };
    let replicates = count(loc, entries, &name, "replicates", 1)?;
    let flag = |key: &str, sweep: bool| flag_or(loc, entries.get(key), key, Some((&name, sweep)));
    let control = flag("control", false)?;
    let paired = flag("paired", paired)?;
    let records = flag("record_feedback", records)?;
    let samples = match (method, entries.get("samples")) {
        (Method::Random, None) => {
            return Err(loc.at(g.span(), format!("group `{name}` has method = \"random\" but no `samples` (how many points to draw)")).group(&name).key("samples"))
        }
        (Method::Grid, Some(v)) => {
            return Err(loc.at(v.span(), format!("group `{name}`: `samples` is for method = \"random\"; a grid's cells are its values")).group(&name).key("samples"))
        }
        (Method::Random, Some(_)) => count(loc, entries, &name, "samples", 1)?,
        (Method::Grid, None) => 1,
        (Method::Tune | Method::Pbt, _) => {
            unreachable!("a group is made a tuned or trained one after it is read")
        }
    };
    let params = group_params(loc, entries, &name)?;
    Ok(RawGroup {
        name,
        span: g.span(),
        method,
        replicates,
        samples,
        control,
        paired,
        records,
        params,
        tune: None,
        pbt: None,
        cross: Entries::new(),
    })
}

/// Reads group `g`'s `[group.tune]` and `[group.cross]` tables (`table`,
/// with their values' places) into `group`; a `tune` or `cross` key that is
/// not a table is refused.
fn sub_tables(
    loc: &Locator,
    group: &mut RawGroup,
    g: &Spanned<Entries>,
    table: Option<&SubTable>,
    (steps, bin_steps): (u32, u32),
) -> Result<(), InputError> {
    let name = group.name.clone();
    let not_a_table = |key: &str, v: &Spanned<toml::Value>, of: &str| {
        Err(loc.at(
            v.span(),
            format!("group `{}`, key `{key}`: must be a table of {of} ([group.{key}] after the group's keys)", name),
        )
        .group(&name)
        .key(key))
    };
    match (table.and_then(|t| t.tune.as_ref()), g.get_ref().get("tune")) {
        (Some(tune), _) => tuned(loc, group, g, tune, steps, bin_steps)?,
        (None, Some(v)) => return not_a_table("tune", v, "the search"),
        (None, None) => {}
    }
    match (table.and_then(|t| t.pbt.as_ref()), g.get_ref().get("pbt")) {
        (Some(pbt), _) => trained(loc, group, g, pbt, steps, bin_steps)?,
        (None, Some(v)) => return not_a_table("pbt", v, "the training"),
        (None, None) => {}
    }
    match (
        table.and_then(|t| t.cross.as_ref()),
        g.get_ref().get("cross"),
    ) {
        (Some(cross), _) => crossed(loc, group, g, cross),
        (None, Some(v)) => not_a_table("cross", v, "grid keys"),
        (None, None) => Ok(()),
    }
}

/// Refuses group `g`'s keys that `kind` of group does not take, each with why.
fn not_for<const N: usize>(
    loc: &Locator,
    g: &Spanned<Entries>,
    name: &str,
    kind: &str,
    keys: [(&str, &str); N],
) -> Result<(), InputError> {
    for (key, why) in keys {
        if let Some(v) = g.get_ref().get(key) {
            let message = format!("group `{name}`, key `{key}`: not for {kind}: {why}");
            return Err(loc.at(v.span(), message).group(name).key(key));
        }
    }
    Ok(())
}

/// Makes `group` a tuned one: its grid keys are its conditions, and its
/// trials are what `[group.tune]` says.
fn tuned(
    loc: &Locator,
    group: &mut RawGroup,
    g: &Spanned<Entries>,
    table: &Entries,
    steps: u32,
    bin_steps: u32,
) -> Result<(), InputError> {
    let name = group.name.clone();
    not_for(loc, g, &name, "a tuned group", [
        ("method", "its conditions are the grid of its keys, and [group.tune] says what is searched inside each"),
        ("replicates", "its trials are [group.tune]'s `replicates` (each configuration while tuning) and `final_replicates` (each condition's winner)"),
        ("samples", "[group.tune]'s `configurations` says how many are drawn"),
    ])?;
    let (tune, params) = super::tune::parse(loc, &name, table, steps, bin_steps)?;
    let keys = &super::tune::TUNE_KEYS;
    sub_table_keys(
        loc,
        group,
        ("tune", "search"),
        &params,
        keys,
        "as a condition",
    )?;
    if params.is_empty() {
        return Err(loc.at(
            g.span(),
            format!("group `{name}`'s [group.tune] tunes no key: give at least one parameter as a distribution or a list of values to search over"),
        )
        .group(&name));
    }
    group.method = Method::Tune;
    group.replicates = tune.replicates;
    group.tune = Some((tune, params));
    Ok(())
}

/// Makes `group` a population-trained one: its grid keys are its
/// conditions, in each of which `[group.pbt]`'s population trains.
fn trained(
    loc: &Locator,
    group: &mut RawGroup,
    g: &Spanned<Entries>,
    table: &Entries,
    steps: u32,
    bin_steps: u32,
) -> Result<(), InputError> {
    let name = group.name.clone();
    if group.method == Method::Tune {
        return Err(loc.at(g.span(), format!("group `{name}`: [group.pbt] beside [group.tune]; a group either searches by successive halving or trains a population, so make them two groups")).group(&name).key("pbt"));
    }
    if let (true, Some(v)) = (group.control, g.get_ref().get("control")) {
        return Err(loc.at(v.span(), format!("group `{name}`, key `control`: not for a population-trained group: its members share learned state through their copies, so they are not independent controls; make the control a group of its own")).group(&name).key("control"));
    }
    not_for(loc, g, &name, "a population-trained group", [
        ("method", "its conditions are the grid of its keys, and [group.pbt] says what trains inside each"),
        ("replicates", "its trials are [group.pbt]'s `population`, one trial a member"),
        ("samples", "[group.pbt]'s `population` says how many members are drawn"),
    ])?;
    let learned: Entries = table
        .iter()
        .filter(|(key, _)| !super::pbt::PBT_KEYS.contains(&key.as_str()))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    let keys = &super::pbt::PBT_KEYS;
    sub_table_keys(
        loc,
        group,
        ("pbt", "training"),
        &learned,
        keys,
        "as a condition",
    )?;
    let (pbt, learned) = super::pbt::parse(loc, (&name, g.span()), table, steps, bin_steps)?;
    group.method = Method::Pbt;
    group.replicates = 1;
    group.pbt = Some((pbt, learned));
    Ok(())
}

/// Makes random group `group` cross its samples with the grid of `table`:
/// every sample runs at every point of it.
fn crossed(
    loc: &Locator,
    group: &mut RawGroup,
    g: &Spanned<Entries>,
    table: &Entries,
) -> Result<(), InputError> {
    let name = &group.name;
    if group.method != Method::Random {
        let why = match group.method {
            Method::Tune => "a tuned group searches inside its conditions already",
            Method::Pbt => "a population-trained group trains inside its conditions already",
            _ => "a grid group's keys are its grid already",
        };
        return Err(loc.at(g.span(), format!("group `{name}`: [group.cross] crosses a random group's samples with a grid, and {why}; give the group method = \"random\" and `samples`")).group(name));
    }
    sub_table_keys(
        loc,
        group,
        ("cross", "grid"),
        table,
        &[],
        "in the group's draws",
    )?;
    if let Some((key, v)) = table.iter().find(|(_, v)| {
        v.get_ref()
            .as_table()
            .is_some_and(|t| t.contains_key("dist"))
    }) {
        return Err(loc.at(v.span(), format!("group `{name}`, [group.cross], key `{key}`: a distribution; the cross is a grid (a value, a list or a range), and the group's own keys are what is drawn")).group(name).key(key));
    }
    if table.is_empty() {
        return Err(loc.at(g.span(), format!("group `{name}`'s [group.cross] lists no key: give the grid keys every sample runs at, such as p_feedback = [0.0, 0.05]")).group(name));
    }
    group.cross = table.clone();
    Ok(())
}

/// Refuses a key of group `group`'s `[group.TABLE]` (which holds its
/// `noun`) that is a key of the group, not a parameter (suggesting one of
/// `own`, the table's own keys, or a parameter), or that the group sets too
/// (`what` says where).
fn sub_table_keys(
    loc: &Locator,
    group: &RawGroup,
    (table, noun): (&str, &str),
    entries: &Entries,
    own: &[&str],
    what: &str,
) -> Result<(), InputError> {
    let name = &group.name;
    for (key, value) in entries {
        if GROUP_KEYS.contains(&key.as_str()) {
            return Err(loc.at(
                value.span(),
                format!("group `{name}`, [group.{table}], key `{key}`: a key of the group, not of its {noun}; put it above [group.{table}]"),
            )
            .group(name)
            .key(key));
        }
        if !is_param(key) {
            let near = own
                .iter()
                .map(|k| (edit_distance(key, k), *k))
                .min()
                .filter(|(d, _)| *d <= 2);
            let hint = match near {
                Some((_, k)) => format!("; did you mean `{k}`?"),
                None => suggest(key, false),
            };
            return Err(loc
                .at(
                    value.span(),
                    format!("unknown key `{key}` in group `{name}`'s [group.{table}]{hint}"),
                )
                .group(name)
                .key(key));
        }
        if group.params.contains_key(key) {
            return Err(loc.at(
                value.span(),
                format!("group `{name}`, key `{key}`: set both {what} and in [group.{table}]; keep it in one"),
            )
            .group(name)
            .key(key));
        }
    }
    Ok(())
}

/// The sweep's `name`, which names its output directory.
fn sweep_name(loc: &Locator, name: &Spanned<String>) -> Result<String, InputError> {
    let file_name = name;
    let name = file_name.get_ref();
    if name.chars().count() > MAX_NAME {
        return Err(loc.at(
            file_name.span(),
            format!("key `name`: {} characters; at most {MAX_NAME} are allowed (it names the output directory)", name.chars().count()),
        )
        .key("name"));
    }
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
        || name.starts_with('.')
    {
        return Err(loc.at(
            file_name.span(),
            format!("key `name`: {name:?} must be non-empty and use only ASCII letters and digits, '-', '_' and '.' (it names the output directory)"),
        )
        .key("name"));
    }
    Ok(name.clone())
}

/// `bin_steps`, or its default: 100 steps, or more where 100 would make too
/// many bins.
fn bin_steps(loc: &Locator, given: Option<&Spanned<i64>>, steps: u32) -> Result<u32, InputError> {
    let fewest = u64::from(steps).div_ceil(MAX_BINS as u64) as i64;
    Ok(match given {
        Some(b) => whole(
            loc,
            b,
            "bin_steps",
            fewest.min(i64::from(steps)),
            i64::from(steps),
        )
        .map_err(|e| {
            e.map_message(|m| format!(
                "{m}: a bin is at most the run's steps, and a trial's curve has at most {MAX_BINS} bins (left out, bin_steps is {DEFAULT_BIN_STEPS} or the steps, whichever is fewer)"
            ))
        })?,
        None => DEFAULT_BIN_STEPS.max(fewest).min(i64::from(steps)) as u32,
    })
}

/// A group's count (`replicates`, `samples`): a whole number in [1, 2³²).
fn count(
    loc: &Locator,
    entries: &Entries,
    name: &str,
    key: &str,
    default: u32,
) -> Result<u32, InputError> {
    match entries.get(key) {
        None => Ok(default),
        Some(v) => match v.get_ref().as_integer() {
            Some(n) if (1..=i64::from(u32::MAX)).contains(&n) => Ok(n as u32),
            None => Err(loc.at(
                v.span(),
                format!("group `{name}`, key `{key}`: {} is not a whole number (allowed: a whole number in [1, {}], written without a decimal point)", shown(v.get_ref()), u32::MAX),
            )
            .group(name)
            .key(key)),
            Some(_) => Err(loc.at(
                v.span(),
                format!("group `{name}`, key `{key}`: {} is out of range (allowed: a whole number in [1, {}])", shown(v.get_ref()), u32::MAX),
            )
            .group(name)
            .key(key)),
        },
    }
}

/// A group's parameters: every key but the group's own, each a registry key.
fn group_params(loc: &Locator, entries: &Entries, name: &str) -> Result<Entries, InputError> {
    let mut params = Entries::new();
    for (key, value) in entries {
        if GROUP_KEYS.contains(&key.as_str()) {
            continue;
        }
        if !is_param(key) {
            return Err(loc
                .at(
                    value.span(),
                    format!(
                        "unknown key `{key}` in group `{name}`{}",
                        suggest(key, true)
                    ),
                )
                .group(name)
                .key(key));
        }
        params.insert(key.clone(), value.clone());
    }
    Ok(params)
}

fn whole(loc: &Locator, v: &Spanned<i64>, key: &str, lo: i64, hi: i64) -> Result<u32, InputError> {
    let n = *v.get_ref();
    if n < lo || n > hi {
        return Err(loc
            .at(
                v.span(),
                format!("key `{key}`: {n} is out of range (allowed range [{lo}, {hi}])"),
            )
            .key(key));
    }
    Ok(n as u32)
}

/// The top-level key a file that does not read as a sweep gets wrong: the
/// first it does not know, else the first it lacks; none where the file is
/// not TOML at all.
fn top_level_key(text: &str) -> Option<String> {
    let table: toml::Table = text.parse().ok()?;
    const KNOWN: [&str; 9] = [
        "name",
        "seed",
        "steps",
        "bin_steps",
        "paired",
        "record_feedback",
        "fail_above",
        "base",
        "group",
    ];
    table
        .keys()
        .find(|k| !KNOWN.contains(&k.as_str()))
        .cloned()
        .or_else(|| {
            ["name", "seed", "steps"]
                .into_iter()
                .find(|k| !table.contains_key(*k))
                .map(str::to_string)
        })
}

fn is_param(key: &str) -> bool {
    SPECS.iter().any(|s| s.name == key)
}

/// "; did you mean `p_feedback`?" for a key within two edits of a known one.
fn suggest(key: &str, in_group: bool) -> String {
    let known = SPECS
        .iter()
        .map(|s| s.name)
        .chain(GROUP_KEYS.iter().copied().filter(|_| in_group));
    let best = known.map(|k| (edit_distance(key, k), k)).min();
    match best {
        Some((d, k)) if d <= 2 => format!("; did you mean `{k}`?"),
        _ => "; `hfsweep params` lists the parameters".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distances() {
        assert_eq!(edit_distance("p_feedbak", "p_feedback"), 1);
        assert_eq!(edit_distance("smaer", "smear"), 2);
        assert_eq!(suggest("p_feedbak", false), "; did you mean `p_feedback`?");
    }

    #[test]
    fn locations_are_one_based() {
        let loc = Locator {
            text: "a\nbc = 1\n",
            origin: "f.toml",
        };
        let e = loc.at(7..8, "x");
        assert_eq!(e.to_string(), "f.toml:2:6: x");
        assert_eq!(
            (e.line, e.column, e.message.as_str()),
            (Some(2), Some(6), "x")
        );
    }
}

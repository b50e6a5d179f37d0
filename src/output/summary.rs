//! Per-cell summaries of a results directory: the paper's statistic, mean
//! and standard error of the final error, each cell against the control
//! group by Welch's t-test with Holm's correction across cells, and
//! marginal tables over chosen keys. The control group is the groups that
//! say `control = true`; where none does, the cells without feedback
//! (p_feedback = 0), if others have feedback; else there is none.

use super::stats::{self, mean_sem};
use super::{column, named, Dataset, TRIALS};
use crate::model::params::SPECS;
use crate::sweep::InputError;
use arrow_array::{Array, BooleanArray, Float64Array, StringArray, UInt32Array, UInt64Array};
use std::collections::{BTreeMap, HashMap};

/// One cell's row of the summary.
#[derive(Clone, Debug)]
pub struct CellSummary {
    /// The cell's key (the trials table's `cell`); for a level of a
    /// marginal table, 0.
    pub cell: u64,
    pub group: String,
    /// The values of the parameters that vary across the sweep, by name.
    pub params: BTreeMap<String, String>,
    /// Trials that finished (their final errors are summarised).
    pub n: usize,
    pub diverged: usize,
    pub mean: Option<f64>,
    pub sem: Option<f64>,
    /// Mean minus the control group's mean, Welch's two-sided p and Holm's
    /// adjustment of it across the cells compared (feedback cells only).
    pub vs_control: Option<f64>,
    pub p_welch: Option<f64>,
    pub p_holm: Option<f64>,
    /// The finished trials' final errors, in replicate order: a cell's
    /// figures do not depend on the order its parts were read in.
    pub errors: Vec<f64>,
    /// Every parameter's value, in registry order.
    pub values: Vec<String>,
    /// The ids of all the cell's trials, diverged ones included, in
    /// replicate order.
    pub trials: Vec<u64>,
    /// Whether the cell belongs to the control group.
    pub control: bool,
}

impl CellSummary {
    pub(super) fn empty(cell: u64, group: &str, values: Vec<String>) -> CellSummary {
        CellSummary {
            cell,
            group: group.to_string(),
            params: BTreeMap::new(),
            n: 0,
            diverged: 0,
            mean: None,
            sem: None,
            vs_control: None,
            p_welch: None,
            p_holm: None,
            errors: Vec::new(),
            values,
            trials: Vec::new(),
            control: false,
        }
    }

    /// n, mean and SEM from the errors gathered.
    pub(super) fn finish(&mut self) {
        self.n = self.errors.len();
        (self.mean, self.sem) = mean_sem(&self.errors);
    }
}

/// The cells of a results directory, in the order of its sweep file, and
/// the names of the parameters that vary between them, in registry order.
pub struct Summary {
    pub varying: Vec<String>,
    pub cells: Vec<CellSummary>,
    /// The control group's final errors, pooled (empty where there is none).
    pub control_errors: Vec<f64>,
    /// Which cells are the control group, for the reader.
    pub control_rule: String,
    /// What the reader should know about the data: trials missing, files
    /// ignored, backends mixed.
    pub notes: Vec<String>,
}

/// Reads the trials table of `data` and summarises it per cell.
pub fn summarize(data: &Dataset) -> anyhow::Result<Summary> {
    let Read {
        rows,
        distinct,
        backends,
    } = read_trials(&data.read(TRIALS)?)?;
    let varying: Vec<usize> = (0..SPECS.len())
        .filter(|&i| distinct[i].len() > 1)
        .collect();
    let place: std::collections::HashMap<u64, u32> =
        data.sweep.cells.iter().map(|c| (c.key, c.id)).collect();
    let mut cells: Vec<CellSummary> = rows
        .into_values()
        .map(|(mut c, mut members)| {
            members.sort_by_key(|&(replicate, _, _)| replicate);
            c.trials = members.iter().map(|&(_, id, _)| id).collect();
            c.errors = members.iter().filter_map(|&(_, _, e)| e).collect();
            c.diverged = members.len() - c.errors.len();
            c.params = varying
                .iter()
                .map(|&i| (SPECS[i].name.to_string(), c.values[i].clone()))
                .collect();
            c.finish();
            c
        })
        .collect();
    // (Every trial read is of the sweep: `Dataset::open` checked its id.)
    cells.sort_by_key(|c| place.get(&c.cell).copied().unwrap_or(u32::MAX));
    let control_rule = mark_controls(&mut cells, &data.sweep);
    let pooled = control_notes(&cells);
    let control_errors = cells
        .iter()
        .filter(|c| c.control)
        .flat_map(|c| c.errors.iter().copied())
        .collect();
    let mut summary = Summary {
        varying: varying.iter().map(|&i| SPECS[i].name.to_string()).collect(),
        cells,
        control_errors,
        control_rule,
        notes: data.warnings.iter().cloned().chain(pooled).collect(),
    };
    summary.notes.extend(backends_note(&data.dir, &backends));
    let control = summary.control();
    compare(&mut summary.cells, &control);
    Ok(summary)
}

/// Each trial's (replicate, id, final error), in the order read.
type Members = Vec<(u32, u64, Option<f64>)>;

/// The trials table, cell by cell.
struct Read {
    /// Per cell, its summary and its trials, not yet in replicate order.
    rows: BTreeMap<u64, (CellSummary, Members)>,
    /// Per parameter, the values the cells hold.
    distinct: Vec<std::collections::BTreeSet<String>>,
    /// How many trials each backend ran.
    backends: BTreeMap<String, usize>,
}

fn read_trials(batches: &[arrow_array::RecordBatch]) -> anyhow::Result<Read> {
    let mut backends: BTreeMap<String, usize> = BTreeMap::new();
    let mut rows: BTreeMap<u64, (CellSummary, Members)> = BTreeMap::new();
    let mut distinct: Vec<std::collections::BTreeSet<String>> =
        vec![Default::default(); SPECS.len()];
    for batch in batches {
        let cell: &UInt64Array = column(batch, TRIALS, "cell")?;
        let trial_id: &UInt64Array = column(batch, TRIALS, "trial_id")?;
        let replicate: &UInt32Array = column(batch, TRIALS, "replicate")?;
        let group = named(batch, TRIALS, "group")?;
        let final_error: &Float64Array = column(batch, TRIALS, "final_error")?;
        let diverged: &BooleanArray = column(batch, TRIALS, "diverged")?;
        let backend: &StringArray = column(batch, TRIALS, "backend")?;
        let params = SPECS
            .iter()
            .map(|s| named(batch, TRIALS, s.name))
            .collect::<anyhow::Result<Vec<_>>>()?;
        for r in 0..batch.num_rows() {
            // A cell's trials share its values: read them at its first.
            let (_, members) = match rows.entry(cell.value(r)) {
                std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
                std::collections::btree_map::Entry::Vacant(e) => {
                    let values: Vec<String> = SPECS
                        .iter()
                        .zip(&params)
                        .map(|(s, col)| super::schema::text_value(col.as_ref(), s.name, r))
                        .collect::<anyhow::Result<_>>()?;
                    for (set, v) in distinct.iter_mut().zip(&values) {
                        set.insert(v.clone());
                    }
                    let group = super::schema::text_value(group.as_ref(), "group", r)?;
                    e.insert((
                        CellSummary::empty(cell.value(r), &group, values),
                        Vec::new(),
                    ))
                }
            };
            *backends.entry(backend.value(r).to_string()).or_default() += 1;
            let finished = !(diverged.value(r) || final_error.is_null(r));
            let error = finished.then(|| final_error.value(r));
            members.push((replicate.value(r), trial_id.value(r), error));
        }
    }
    Ok(Read {
        rows,
        distinct,
        backends,
    })
}

/// A note, where the trials were run by several backends, of how many each ran.
fn backends_note(dir: &std::path::Path, backends: &BTreeMap<String, usize>) -> Option<String> {
    if backends.len() < 2 {
        return None;
    }
    let counts: Vec<String> = backends
        .iter()
        .map(|(b, n)| format!("{b}: {}", super::plural(*n, "trial")))
        .collect();
    Some(format!(
        "{}: mixes backends ({}); a trial repeats bit for bit on its own backend, and backends agree statistically, not bit for bit",
        dir.display(),
        counts.join(", ")
    ))
}

/// Marks the control group's cells, and says which they are: the groups
/// with `control = true`; else the cells with p_feedback = 0 where others
/// have feedback; else none.
fn mark_controls(cells: &mut [CellSummary], sweep: &crate::sweep::Sweep) -> String {
    let named: Vec<&str> = sweep
        .groups
        .iter()
        .filter(|g| g.control)
        .map(|g| g.name.as_str())
        .collect();
    if !named.is_empty() {
        for c in cells.iter_mut() {
            c.control = named.contains(&c.group.as_str());
        }
        return format!("the control group: {} (control = true)", named.join(", "));
    }
    let without: Vec<bool> = cells.iter().map(|c| without_feedback(&c.values)).collect();
    if without.iter().all(|&w| w) || !without.iter().any(|&w| w) {
        return "no control group: no group says control = true, and no cells are without feedback beside cells with it".into();
    }
    for (c, w) in cells.iter_mut().zip(without) {
        c.control = w;
    }
    "the control group: the cells without feedback (p_feedback = 0)".into()
}

/// What a reader should know of the control sample: cells of different
/// parameters pooled into it, or control cells that give feedback.
fn control_notes(cells: &[CellSummary]) -> Vec<String> {
    let control: Vec<&CellSummary> = cells.iter().filter(|c| c.control).collect();
    let mut notes = Vec::new();
    let differ: Vec<&str> = SPECS
        .iter()
        .enumerate()
        .filter(|&(i, _)| control.iter().any(|c| c.values[i] != control[0].values[i]))
        .map(|(_, s)| s.name)
        .collect();
    if !differ.is_empty() {
        notes.push(format!(
            "the control sample pools cells that differ in {}: every comparison is against their mixture",
            differ.join(", ")
        ));
    }
    let mut feeding: Vec<&str> = control
        .iter()
        .filter(|c| !without_feedback(&c.values))
        .map(|c| c.group.as_str())
        .collect();
    feeding.dedup();
    if !feeding.is_empty() {
        notes.push(format!(
            "the control group {} gives feedback (p_feedback above 0); it is the control all the same, as control = true says",
            feeding.join(", ")
        ));
    }
    notes
}

/// Fills each non-control cell's comparison with the control sample and
/// Holm-adjusts the p-values across them.
fn compare(cells: &mut [CellSummary], control: &[f64]) {
    let (Some(base), _) = mean_sem(control) else {
        return;
    };
    let mut tested = Vec::new();
    for (k, c) in cells.iter_mut().enumerate() {
        if c.control {
            continue;
        }
        c.vs_control = c.mean.map(|m| m - base);
        if let Some((_, _, p)) = stats::welch(&c.errors, control) {
            c.p_welch = Some(p);
            tested.push(k);
        }
    }
    let p: Vec<f64> = tested
        .iter()
        .map(|&k| cells[k].p_welch.expect("tested"))
        .collect();
    for (&k, adjusted) in tested.iter().zip(stats::holm(&p)) {
        cells[k].p_holm = Some(adjusted);
    }
}

/// A level's sort key: numbers in order, NaN (text) after them.
#[derive(Clone, Copy, Debug)]
struct OrderedKey(f64);

impl PartialEq for OrderedKey {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other).is_eq()
    }
}
impl Eq for OrderedKey {}
impl PartialOrd for OrderedKey {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for OrderedKey {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// How many quantile bins a key with more levels than that is pooled in,
/// unless `--bins` says otherwise.
pub const BINS: usize = 8;

/// Quantile bins of a numeric key's values: edges at the cells' quantiles,
/// each bin closed below and open above (the last closed), labelled in the
/// fewest digits that tell the edges apart.
pub(crate) struct Bins {
    edges: Vec<f64>,
    pub(crate) labels: Vec<String>,
}

impl Bins {
    /// `bins` bins of `values`, or `None` where the key has no more
    /// distinct values than that (its values are its levels).
    pub(crate) fn of(values: &[f64], bins: usize) -> Option<Bins> {
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let mut distinct = sorted.clone();
        distinct.dedup();
        if distinct.len() <= bins.max(1) {
            return None;
        }
        let n = sorted.len();
        let mut edges: Vec<f64> = (0..bins).map(|j| sorted[j * n / bins]).collect();
        edges.dedup();
        edges.push(sorted[n - 1]);
        let text = shortest(&edges);
        let labels = (0..edges.len() - 1)
            .map(|k| {
                let close = if k + 2 == edges.len() { "]" } else { ")" };
                format!("[{}, {}{close}", text[k], text[k + 1])
            })
            .collect();
        Some(Bins { edges, labels })
    }

    /// The bin of `x`.
    pub(crate) fn of_value(&self, x: f64) -> usize {
        let inner = &self.edges[1..self.edges.len() - 1];
        inner.iter().take_while(|&&e| x >= e).count()
    }
}

/// Numbers in the fewest significant digits (at least 2, and at least their
/// whole part's, at most 17) that keep the distinct ones apart: levels for
/// reading, not for computing.
pub fn shortest(values: &[f64]) -> Vec<String> {
    let round = |x: f64, digits: i32| -> f64 {
        if x == 0.0 || !x.is_finite() {
            return x;
        }
        let scale = 10f64.powi(digits - 1 - x.abs().log10().floor() as i32);
        (x * scale).round() / scale
    };
    let mut distinct = values.to_vec();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup();
    // Never fewer digits than a value's whole part has.
    let whole = distinct
        .iter()
        .filter(|x| x.is_finite() && **x != 0.0)
        .map(|x| x.abs().log10().floor() as i32 + 1)
        .max()
        .unwrap_or(0);
    let digits = (whole.clamp(2, 17)..=17)
        .find(|&d| {
            let mut r: Vec<f64> = distinct.iter().map(|&x| round(x, d)).collect();
            r.dedup();
            r.len() == distinct.len()
        })
        .unwrap_or(17);
    values
        .iter()
        .map(|&x| round(x, digits).to_string())
        .collect()
}

/// Two levels of a key in order: as numbers where both are, else as text.
pub(crate) fn level_order(a: &str, b: &str) -> std::cmp::Ordering {
    match (a.parse::<f64>(), b.parse::<f64>()) {
        (Ok(p), Ok(q)) => p.total_cmp(&q),
        _ => a.cmp(b),
    }
}

/// Whether a cell gives no feedback at all.
fn without_feedback(values: &[String]) -> bool {
    let i = SPECS
        .iter()
        .position(|s| s.name == "p_feedback")
        .expect("p_feedback is a parameter");
    values[i].parse::<f64>().is_ok_and(|p| p == 0.0)
}

/// The summary as an aligned text table, as CSV, or as JSON.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Table,
    Csv,
    Json,
}

impl Summary {
    /// The final errors of every control trial, pooled.
    pub fn control(&self) -> Vec<f64> {
        self.control_errors.clone()
    }

    /// The control group as one pooled cell.
    pub fn control_group(&self) -> CellSummary {
        let mut c = CellSummary::empty(0, "control", Vec::new());
        c.errors = self.control();
        c.finish();
        c
    }

    /// The registry index of parameter `key`, or an error naming the `flag`
    /// it was given with and the keys this sweep varies.
    pub fn parameter(&self, flag: &str, key: &str) -> Result<usize, InputError> {
        SPECS.iter().position(|s| s.name == key).ok_or_else(|| {
            InputError::new(format!(
                "{flag}: `{key}` is not a parameter; the parameters that vary in this sweep are: {}",
                self.varying.join(", ")
            ))
        })
    }

    /// The combinations of levels of parameters `keys` among the cells
    /// outside the control group, in order.
    pub fn levels(&self, keys: &[String]) -> Result<Vec<Vec<String>>, InputError> {
        let index = keys
            .iter()
            .map(|k| self.parameter("--by", k))
            .collect::<Result<Vec<_>, _>>()?;
        let outside = self.cells.iter().filter(|c| !c.control);
        let mut levels: Vec<Vec<String>> = outside
            .map(|c| index.iter().map(|&i| c.values[i].clone()).collect())
            .collect();
        levels.sort_by(|a, b| {
            a.iter()
                .zip(b)
                .map(|(x, y)| level_order(x, y))
                .find(|o| o.is_ne())
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        levels.dedup();
        Ok(levels)
    }

    /// The sweep's cells at one combination of levels (`keys[k]` at
    /// `level[k]`), as if they had been run alone: compared again with the
    /// control cells at those levels, where the control group varies a key,
    /// else with all of it (a control group does not vary a feedback choice).
    pub fn at(&self, keys: &[String], level: &[String]) -> Result<Summary, InputError> {
        let index = keys
            .iter()
            .map(|k| self.parameter("--by", k))
            .collect::<Result<Vec<_>, _>>()?;
        let matches = |c: &CellSummary, i: usize, l: &String| c.values[i] == *l;
        let control_varies: Vec<bool> = index
            .iter()
            .zip(level)
            .map(|(&i, l)| self.cells.iter().any(|c| c.control && matches(c, i, l)))
            .collect();
        let mut cells: Vec<CellSummary> = self
            .cells
            .iter()
            .filter(|c| {
                index
                    .iter()
                    .zip(level)
                    .zip(&control_varies)
                    .all(|((&i, l), &varies)| matches(c, i, l) || (c.control && !varies))
            })
            .cloned()
            .collect();
        for c in &mut cells {
            (c.vs_control, c.p_welch, c.p_holm) = (None, None, None);
        }
        let control_errors: Vec<f64> = cells
            .iter()
            .filter(|c| c.control)
            .flat_map(|c| c.errors.iter().copied())
            .collect();
        compare(&mut cells, &control_errors);
        Ok(Summary {
            varying: self.varying.clone(),
            cells,
            control_errors,
            control_rule: self.control_rule.clone(),
            notes: self.notes.clone(),
        })
    }

    /// The cells outside the control group pooled by the levels of `keys`
    /// (parameters, or `group`): the paper's marginal tables, each level
    /// against the control group. With `bins`, a numeric key with more
    /// values than that (a random group's, a dense range) is pooled in that
    /// many quantile bins of its cells' values instead.
    pub fn marginal(&self, keys: &[String], bins: Option<usize>) -> Result<Summary, InputError> {
        // `None` for the group, which the table shows in its own column.
        let index = keys
            .iter()
            .map(|key| match key.as_str() {
                "group" => Ok(None),
                _ => self.parameter("--by", key).map(Some),
            })
            .collect::<Result<Vec<_>, _>>()?;
        let keys: Vec<String> = keys.iter().filter(|k| *k != "group").cloned().collect();
        let pooled: Vec<&CellSummary> = self.cells.iter().filter(|c| !c.control).collect();
        let binned: Vec<Option<Bins>> = index
            .iter()
            .map(|i| {
                let values: Vec<f64> = pooled
                    .iter()
                    .map(|c| i.and_then(|i| c.values[i].parse().ok()))
                    .collect::<Option<_>>()?;
                Bins::of(&values, bins?)
            })
            .collect();
        // Each level: its sort keys (a bin's index, a value, or NaN to sort
        // by text) and its labels.
        let mut levels: BTreeMap<Vec<(OrderedKey, String)>, CellSummary> = BTreeMap::new();
        for c in pooled {
            let level: Vec<(OrderedKey, String)> = index
                .iter()
                .zip(&binned)
                .map(|(i, b)| match (i, b) {
                    (None, _) => (OrderedKey(f64::NAN), c.group.clone()),
                    (Some(i), Some(b)) => {
                        let k = b.of_value(c.values[*i].parse().expect("numeric: binned"));
                        (OrderedKey(k as f64), b.labels[k].clone())
                    }
                    (Some(i), None) => {
                        let v = &c.values[*i];
                        (OrderedKey(v.parse().unwrap_or(f64::NAN)), v.clone())
                    }
                })
                .collect();
            let entry = levels.entry(level.clone()).or_insert_with(|| {
                let mut l = CellSummary::empty(0, &c.group, c.values.clone());
                l.params = index
                    .iter()
                    .zip(level)
                    .filter_map(|(i, (_, v))| i.map(|i| (SPECS[i].name.to_string(), v)))
                    .collect();
                l
            });
            entry.errors.extend(&c.errors);
            entry.trials.extend(&c.trials);
            entry.diverged += c.diverged;
            if entry.group != c.group {
                entry.group = "(several)".into();
            }
        }
        // In the levels' order: by bin, by value, else by text.
        let mut cells: Vec<CellSummary> = levels
            .into_values()
            .map(|mut c| {
                c.finish();
                c
            })
            .collect();
        compare(&mut cells, &self.control());
        Ok(Summary {
            varying: keys.to_vec(),
            cells,
            control_errors: self.control_errors.clone(),
            control_rule: self.control_rule.clone(),
            notes: self.notes.clone(),
        })
    }

    /// The summary in `format`: the same columns, by the same names, in
    /// each; CSV and JSON at full precision (JSON's numbers as numbers),
    /// the table rounded for reading.
    pub fn render(&self, format: Format) -> String {
        let (header, rows) = self.fields();
        match format {
            Format::Json => {
                let objects: Vec<serde_json::Value> = rows
                    .iter()
                    .map(|row| {
                        let object: serde_json::Map<String, serde_json::Value> = header
                            .iter()
                            .zip(row)
                            .map(|(h, f)| (h.clone(), f.json()))
                            .collect();
                        serde_json::Value::Object(object)
                    })
                    .collect();
                serde_json::to_string_pretty(&objects).expect("summaries serialise") + "\n"
            }
            Format::Csv => std::iter::once(header.iter().map(|h| csv_field(h)).collect::<Vec<_>>())
                .chain(
                    rows.iter()
                        .map(|r| r.iter().map(|f| csv_field(&f.full())).collect()),
                )
                .map(|r| r.join(",") + "\n")
                .collect(),
            // The group's name left, numbers right.
            Format::Table => crate::table::aligned(&self.rows(), &[0], ""),
        }
    }

    /// The header, then one row per cell, rounded for reading (the table
    /// `render` prints, and the report's).
    pub fn rows(&self) -> Vec<Vec<String>> {
        let (header, rows) = self.fields();
        let mut rows: Vec<Vec<String>> = rows
            .iter()
            .map(|r| r.iter().map(Field::rounded).collect())
            .collect();
        // A numeric parameter's column in the fewest digits that keep its
        // values apart (a linspace's 0.1357142857142857 is 0.14 beside 0.2).
        let shown = self.shown();
        for (row, c) in rows.iter_mut().zip(&self.cells) {
            for (j, key) in self.varying.iter().enumerate() {
                row[1 + j] = shown[&(key.clone(), c.params[key].clone())].clone();
            }
        }
        std::iter::once(header).chain(rows).collect()
    }

    /// Each swept key's value in each cell as it is read, by (key, value):
    /// a numeric key's in the fewest digits that tell its values apart
    /// (`shortest`), any other as it is.
    pub fn shown(&self) -> HashMap<(String, String), String> {
        let mut shown = HashMap::new();
        for key in &self.varying {
            let raw: Vec<&String> = self
                .cells
                .iter()
                .filter_map(|c| c.params.get(key))
                .collect();
            let numbers: Option<Vec<f64>> = raw.iter().map(|v| v.parse().ok()).collect();
            let labels = match numbers {
                Some(numbers) => shortest(&numbers),
                None => raw.iter().map(|v| v.to_string()).collect(),
            };
            for (v, label) in raw.into_iter().zip(labels) {
                shown.insert((key.clone(), v.clone()), label);
            }
        }
        shown
    }

    /// The column names, and each cell's fields under them.
    fn fields(&self) -> (Vec<String>, Vec<Vec<Field>>) {
        let mut header = vec!["group".to_string()];
        header.extend(self.varying.iter().cloned());
        header.extend(["n", "diverged", "mean_final_error", "sem"].map(String::from));
        let compared = self.cells.iter().any(|c| c.p_welch.is_some());
        if compared {
            header.extend(["vs_control", "p_welch", "p_holm"].map(String::from));
        }
        let rows = self
            .cells
            .iter()
            .map(|c| {
                let mut row = vec![Field::Text(c.group.clone())];
                row.extend(
                    self.varying
                        .iter()
                        .map(|k| Field::Param(c.params[k].clone())),
                );
                row.extend([
                    Field::Count(c.n as u64),
                    Field::Count(c.diverged as u64),
                    Field::Number(c.mean),
                    Field::Number(c.sem),
                ]);
                if compared {
                    row.extend([
                        Field::Number(c.vs_control),
                        Field::P(c.p_welch),
                        Field::P(c.p_holm),
                    ]);
                }
                row
            })
            .collect();
        (header, rows)
    }
}

/// One field of a summary row, kept typed until it is rendered.
enum Field {
    Count(u64),
    Number(Option<f64>),
    /// A p-value: rounded to 4 decimals, or 3 digits when small.
    P(Option<f64>),
    Text(String),
    /// A parameter's value as written in the trials table.
    Param(String),
}

impl Field {
    fn rounded(&self) -> String {
        match self {
            Field::Number(Some(v)) => format!("{v:.4}"),
            Field::P(Some(v)) if *v >= 1e-3 => format!("{v:.4}"),
            Field::P(Some(v)) => format!("{v:.2e}"),
            other => other.full(),
        }
    }

    /// At full precision: Rust's shortest text that reads back the same f64.
    fn full(&self) -> String {
        match self {
            Field::Count(n) => n.to_string(),
            Field::Number(v) | Field::P(v) => v.map_or(String::new(), |v| v.to_string()),
            Field::Text(s) | Field::Param(s) => s.clone(),
        }
    }

    fn json(&self) -> serde_json::Value {
        use serde_json::Value;
        let number = |v: f64| serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number);
        match self {
            Field::Count(n) => Value::from(*n),
            Field::Number(v) | Field::P(v) => v.map_or(Value::Null, number),
            Field::Text(s) => Value::from(s.as_str()),
            // A number where the parameter is one, else its text (lists, choices).
            Field::Param(s) => match s.parse::<f64>() {
                Ok(v) if v.is_finite() => number(v),
                _ => Value::from(s.as_str()),
            },
        }
    }
}

pub(crate) fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_print_in_the_fewest_digits_that_tell_them_apart() {
        assert_eq!(
            shortest(&[0.1, 0.1357142857142857, 0.2]),
            ["0.1", "0.14", "0.2"]
        );
        assert_eq!(
            shortest(&[0.03, 0.05, 0.09, 0.0]),
            ["0.03", "0.05", "0.09", "0"]
        );
        assert_eq!(shortest(&[1.0012, 1.0019]), ["1.001", "1.002"]);
        assert_eq!(shortest(&[2017.0, 2017.0]), ["2017", "2017"]);
        assert_eq!(shortest(&[150.0, 200.0]), ["150", "200"]);
    }

    #[test]
    fn mean_and_standard_error() {
        let (m, s) = mean_sem(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m, Some(2.5));
        // Sample variance 5/3, SEM = sqrt(5/12).
        assert!((s.unwrap() - (5.0f64 / 12.0).sqrt()).abs() < 1e-12);
        assert_eq!(mean_sem(&[]), (None, None));
        assert_eq!(mean_sem(&[2.0]), (Some(2.0), None));
    }

    #[test]
    fn csv_quotes_lists() {
        assert_eq!(csv_field("[5, 8]"), "\"[5, 8]\"");
        assert_eq!(csv_field("0.5"), "0.5");
    }
}

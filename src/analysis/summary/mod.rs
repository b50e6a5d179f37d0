//! Per-cell summaries of a results directory: the paper's statistic, mean,
//! standard error, median and bootstrap interval of the final error, each
//! cell against the control group (`compare`), and marginal tables over
//! chosen keys (`levels`). The control group is the groups that say
//! `control = true`; where none does, the cells without feedback
//! (p_feedback = 0), if others have feedback; else there is none.

mod aggregate;
mod compare;
mod levels;
mod options;
mod render;
mod versus;

pub use aggregate::Aggregates;
pub(crate) use levels::{level_order, Bins};
pub use levels::{shortest, shown_values, BINS, MOST_BINS};
pub use options::{fail_above, named_once, Failures, Options, Test};
pub use render::Format;
pub use versus::{Versus, ALPHA};

use super::stats::{self, mean_sem};
use crate::model::params::SPECS;
use crate::output::{column, named, Dataset, TRIALS};
use crate::sweep::{Group, InputError};
use arrow_array::{Array, BooleanArray, Float64Array, StringArray, UInt32Array, UInt64Array};
use std::collections::BTreeMap;

/// One cell's row of the summary.
#[derive(Clone, Debug)]
pub struct CellSummary {
    /// The cell's key (the trials table's `cell`); for a level of a
    /// marginal table, 0.
    pub cell: u64,
    pub group: String,
    /// The values of the parameters that vary across the sweep, by name.
    pub params: BTreeMap<String, String>,
    /// Trials counted (finished ones; diverged and failed ones too, where
    /// `--failures` gives them a value).
    pub n: usize,
    pub diverged: usize,
    /// Trials that ran but failed (model/failure.rs), counted as diverged
    /// ones are.
    pub failed: usize,
    pub mean: Option<f64>,
    pub sem: Option<f64>,
    pub median: Option<f64>,
    /// A 95 % percentile bootstrap interval of the mean.
    pub ci: Option<(f64, f64)>,
    /// The cell's difference from the control group (of the means, or
    /// the mean paired difference), the test's name and two-sided p, and
    /// Holm's adjustment of p across the cells compared.
    pub vs_control: Option<f64>,
    pub test: Option<&'static str>,
    pub p: Option<f64>,
    pub p_holm: Option<f64>,
    /// The final errors counted, in replicate order: a cell's figures do
    /// not depend on the order its parts were read in.
    pub errors: Vec<f64>,
    /// Each counted error's trial seed: paired trials share one.
    pub seeds: Vec<u64>,
    /// Every parameter's value, in registry order.
    pub values: Vec<String>,
    /// The ids of all the cell's trials, diverged ones included, in
    /// replicate order.
    pub trials: Vec<u64>,
    /// The ids of those that diverged.
    pub diverged_trials: Vec<u64>,
    /// Whether the cell belongs to the control group.
    pub control: bool,
    /// A random group's cell's sample (a level of `--by sample`).
    pub sample: Option<u32>,
    /// A tuned group's final cell's search repeat, where its search repeats.
    pub repeat: Option<u32>,
}

impl CellSummary {
    pub(crate) fn empty(cell: u64, group: &str, values: Vec<String>) -> CellSummary {
        CellSummary {
            cell,
            group: group.to_string(),
            params: BTreeMap::new(),
            n: 0,
            diverged: 0,
            failed: 0,
            mean: None,
            sem: None,
            median: None,
            ci: None,
            vs_control: None,
            test: None,
            p: None,
            p_holm: None,
            errors: Vec::new(),
            seeds: Vec::new(),
            values,
            trials: Vec::new(),
            diverged_trials: Vec::new(),
            control: false,
            sample: None,
            repeat: None,
        }
    }

    /// The cell's trials `members`, in replicate order, and its figures: the
    /// errors `failures` counts (a failed trial's as a diverged one's), and
    /// the values of the `varying` parameters.
    fn gather(&mut self, mut members: Vec<Member>, varying: &[usize], failures: Failures) {
        members.sort_by_key(|m| m.replicate);
        self.trials = members.iter().map(|m| m.id).collect();
        for m in &members {
            if let Some(e) = failures.counts(m.error.filter(|_| !m.failed)) {
                self.errors.push(e);
                self.seeds.push(m.seed);
            }
        }
        self.diverged_trials = members
            .iter()
            .filter(|m| m.error.is_none())
            .map(|m| m.id)
            .collect();
        self.diverged = self.diverged_trials.len();
        self.failed = members.iter().filter(|m| m.failed).count();
        self.params = varying
            .iter()
            .map(|&i| (SPECS[i].name.to_string(), self.values[i].clone()))
            .collect();
        self.finish();
    }

    /// Adds `other`'s trials to this pooled cell (a level, a bin, a point
    /// of a figure); `finish` then gives its figures.
    pub(crate) fn pool(&mut self, other: &CellSummary) {
        self.errors.extend(&other.errors);
        self.seeds.extend(&other.seeds);
        self.trials.extend(&other.trials);
        self.diverged_trials.extend(&other.diverged_trials);
        self.diverged += other.diverged;
        self.failed += other.failed;
    }

    /// n (the trials counted), and mean, SEM, median and interval from
    /// the cell's independent values: its errors, or where paired cells
    /// were pooled, one mean per seed (their trials are not independent).
    /// The interval's generator is seeded by the cell's trials, so it is the
    /// same on every run and read order.
    pub(crate) fn finish(&mut self) {
        let units = self.finish_means();
        let seed = self.trials.iter().fold(self.cell, |a, t| a ^ t);
        self.ci = stats::bootstrap_mean(&units, seed);
    }

    /// `finish` but the interval, whose bootstrap a pooled level of
    /// thousands of trials pays for: for figures that show no interval.
    /// Returns the independent values it summarised.
    pub(crate) fn finish_means(&mut self) -> Vec<f64> {
        self.n = self.errors.len();
        let units = compare::units(&self.errors, &self.seeds);
        (self.mean, self.sem) = mean_sem(&units);
        self.median = stats::median(&units);
        units
    }
}

/// The cells of a results directory, in the order of its sweep file, and
/// the names of the parameters that vary between them, in registry order.
#[derive(Clone)]
pub struct Summary {
    pub varying: Vec<String>,
    pub cells: Vec<CellSummary>,
    /// The control group's final errors and their seeds, pooled (empty
    /// where there is none).
    pub control_errors: Vec<f64>,
    pub control_seeds: Vec<u64>,
    /// The control cells of each sample of a random group (by group and
    /// sample, then by the values of the crossed keys that shape learning
    /// without feedback: `Summary::learning`), pooled: where a crossed group
    /// runs its samples without feedback too, each of its cells is compared
    /// with its own sample's at its own such values.
    pub sample_controls: SampleControls,
    /// Which cells are the control group, for the reader.
    pub control_rule: String,
    /// What the reader should know about the data: trials missing, files
    /// ignored, backends mixed, trials diverged, comparisons paired.
    pub notes: Vec<String>,
    /// The sweep's groups: what each sets, whether it is random or paired.
    pub groups: Vec<Group>,
    /// The tuned conditions' searches, for the tuning figure.
    pub searches: Vec<super::search::Search>,
    pub options: Options,
}

/// Each sample's control cells, by (group, sample) and then by the values
/// of its crossed keys that shape learning: their errors and seeds.
pub type SampleControls = BTreeMap<(String, u32), BTreeMap<Vec<String>, (Vec<f64>, Vec<u64>)>>;

/// Reads the trials table of `data` and summarises it per cell.
pub fn summarize(data: &Dataset, options: Options) -> anyhow::Result<Summary> {
    let Read {
        rows,
        distinct,
        backends,
    } = read_trials(&data.read(TRIALS)?, options.fail_above)?;
    let varying: Vec<usize> = (0..SPECS.len())
        .filter(|&i| distinct[i].len() > 1)
        .collect();
    let repeats = data.sweep.optional_columns().contains(&"search_repeat");
    let place: std::collections::HashMap<u64, (u32, Option<u32>, Option<u32>)> = data
        .sweep
        .cells
        .iter()
        .map(|c| {
            let repeat = c.tuned.filter(|_| repeats).map(|t| t.repeat);
            (c.key, (c.id, c.sample, repeat))
        })
        .collect();
    let mut cells: Vec<CellSummary> = rows
        .into_values()
        .map(|(mut c, members)| {
            c.sample = place.get(&c.cell).and_then(|p| p.1);
            c.repeat = place.get(&c.cell).and_then(|p| p.2);
            c.gather(members, &varying, options.failures);
            c
        })
        .collect();
    // (Every trial read is of the sweep: `Dataset::open` checked its id.)
    cells.sort_by_key(|c| place.get(&c.cell).map_or(u32::MAX, |p| p.0));
    let tuning = tuning_note(data, &mut cells);
    let searches = super::search::searches(data);
    let failed: Vec<String> = searches
        .iter()
        .filter(|s| s.all_diverged)
        .map(|s| format!("`{}` at {}", s.group, s.condition))
        .collect();
    let failed = (!failed.is_empty()).then(|| {
        format!(
            "every configuration diverged in {}: each winner there is a diverged one, and its final trials say so",
            failed.join(", ")
        )
    });
    let control_rule = mark_controls(&mut cells, &data.sweep);
    let named = data.sweep.groups.iter().any(|g| g.control);
    let pooled = control_notes(&cells, named);
    let mut summary = Summary {
        varying: varying.iter().map(|&i| SPECS[i].name.to_string()).collect(),
        cells,
        control_errors: Vec::new(),
        control_seeds: Vec::new(),
        sample_controls: BTreeMap::new(),
        control_rule,
        notes: data
            .warnings
            .iter()
            .cloned()
            .chain(pooled)
            .chain(tuning)
            .chain(failed)
            .collect(),
        groups: data.sweep.groups.clone(),
        searches,
        options,
    };
    summary.pool_control();
    summary.notes.extend(backends_note(&data.dir, &backends));
    summary.notes.extend(summary.failures_note(&data.sweep));
    summary.compare();
    Ok(summary)
}

/// Leaves the tuning cells and population members out of `cells`: a
/// tuned condition's outcome is its winner's final trials, measured afresh
/// (its ladder is `--tuning`'s), and a population's its best schedule's
/// (its training is `--pbt`'s).
fn tuning_note(data: &Dataset, cells: &mut Vec<CellSummary>) -> Vec<String> {
    let left_out = |role: crate::sweep::Role| -> std::collections::HashSet<u64> {
        let of = data.sweep.cells.iter();
        of.filter(|c| c.tuned.is_some_and(|t| t.role == role))
            .map(|c| c.key)
            .collect()
    };
    let mut notes = Vec::new();
    for (role, why) in [
        (crate::sweep::Role::Tune, "tuning cells are left out: each tuned condition is its winner's final trials, run afresh (its search: summarize --tuning)"),
        (crate::sweep::Role::Member, "population members are left out: each population's condition is its best member's schedule replayed on final trials, run afresh, whose learned keys' columns hold their defaults, not the schedule they ran (the training and the schedule: summarize --pbt)"),
    ] {
        let out = left_out(role);
        let before = cells.len();
        cells.retain(|c| !out.contains(&c.cell));
        if cells.len() < before {
            notes.push(format!("{} {why}", before - cells.len()));
        }
    }
    notes
}

/// One trial as the summary reads it.
struct Member {
    replicate: u32,
    id: u64,
    seed: u64,
    /// Its final error; `None` where it diverged.
    error: Option<f64>,
    /// Whether it failed without diverging.
    failed: bool,
}

/// The trials table, cell by cell.
struct Read {
    /// Per cell, its summary and its trials, not yet in replicate order.
    rows: BTreeMap<u64, (CellSummary, Vec<Member>)>,
    /// Per parameter, the values the cells hold.
    distinct: Vec<std::collections::BTreeSet<String>>,
    /// How many trials each backend ran.
    backends: BTreeMap<String, usize>,
}

/// The trials table's `batches`, each trial failed as the table says or,
/// where `fail_above` is given, as it judges a trial that ran all its steps.
fn read_trials(
    batches: &[arrow_array::RecordBatch],
    fail_above: Option<f64>,
) -> anyhow::Result<Read> {
    let mut backends: BTreeMap<String, usize> = BTreeMap::new();
    let mut rows: BTreeMap<u64, (CellSummary, Vec<Member>)> = BTreeMap::new();
    let mut distinct: Vec<std::collections::BTreeSet<String>> =
        vec![Default::default(); SPECS.len()];
    for batch in batches {
        let cell: &UInt64Array = column(batch, TRIALS, "cell")?;
        let trial_id: &UInt64Array = column(batch, TRIALS, "trial_id")?;
        let seed: &UInt64Array = column(batch, TRIALS, "seed")?;
        let replicate: &UInt32Array = column(batch, TRIALS, "replicate")?;
        let group = named(batch, TRIALS, "group")?;
        let final_error: &Float64Array = column(batch, TRIALS, "final_error")?;
        let diverged: &BooleanArray = column(batch, TRIALS, "diverged")?;
        let failed: &BooleanArray = column(batch, TRIALS, "failed")?;
        let collapsed: &BooleanArray = column(batch, TRIALS, "collapsed")?;
        let judged_above: &Float64Array = column(batch, TRIALS, "fail_above")?;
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
                        .map(|(s, col)| crate::output::text_value(col.as_ref(), s.name, r))
                        .collect::<anyhow::Result<_>>()?;
                    for (set, v) in distinct.iter_mut().zip(&values) {
                        set.insert(v.clone());
                    }
                    let group = crate::output::text_value(group.as_ref(), "group", r)?;
                    e.insert((
                        CellSummary::empty(cell.value(r), &group, values),
                        Vec::new(),
                    ))
                }
            };
            *backends.entry(backend.value(r).to_string()).or_default() += 1;
            let finished = !(diverged.value(r) || final_error.is_null(r));
            let failed = match fail_above {
                None => failed.value(r),
                Some(x) => {
                    let whole = !judged_above.is_null(r);
                    finished && (collapsed.value(r) || (whole && final_error.value(r) > x))
                }
            };
            members.push(Member {
                replicate: replicate.value(r),
                id: trial_id.value(r),
                seed: seed.value(r),
                error: finished.then(|| final_error.value(r)),
                failed,
            });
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
        .map(|(b, n)| format!("{b}: {}", crate::output::plural(*n, "trial")))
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
/// parameters pooled into it, or control cells that give feedback; or, where
/// the control is a random group's cells without feedback (no group is
/// `named` the control), that each sample has its own.
fn control_notes(cells: &[CellSummary], named: bool) -> Vec<String> {
    let control: Vec<&CellSummary> = cells.iter().filter(|c| c.control).collect();
    let mut notes = Vec::new();
    if !named && !control.is_empty() && control.iter().all(|c| c.sample.is_some()) {
        notes.push("the control cells are a random group's samples without feedback: each of its cells is compared with its own sample's (at its own values of the crossed keys that shape learning without feedback, outside MODEL.md §5, and the rule), and the pooled control mixes the samples".into());
        return notes;
    }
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

/// Whether a cell gives no feedback at all.
fn without_feedback(values: &[String]) -> bool {
    let i = SPECS
        .iter()
        .position(|s| s.name == "p_feedback")
        .expect("p_feedback is a parameter");
    values[i].parse::<f64>().is_ok_and(|p| p == 0.0)
}

/// The cells table: `sweep`'s cells, each with its figures in `summary`
/// (null without one).
pub fn cells_table(
    sweep: &crate::sweep::Sweep,
    summary: Option<&Summary>,
) -> arrow_array::RecordBatch {
    let keys: Vec<u64> = sweep.cells.iter().map(|c| c.key).collect();
    crate::output::cells_batch(sweep, Summary::figures(summary, &keys))
}

impl Summary {
    /// The cells table's figures of the cells `keys`, in that order: n,
    /// diverged, failed, mean, SEM, the bootstrap interval and median of the final
    /// error, each null where `summary` has no trial of the cell (or none).
    pub fn figures(
        summary: Option<&Summary>,
        keys: &[u64],
    ) -> Vec<(arrow_schema::Field, arrow_array::ArrayRef)> {
        use arrow_schema::{DataType, Field};
        use std::sync::Arc;
        let of: std::collections::HashMap<u64, &CellSummary> = summary
            .map(|s| s.cells.iter().map(|c| (c.cell, c)).collect())
            .unwrap_or_default();
        let cells: Vec<Option<&&CellSummary>> = keys.iter().map(|k| of.get(k)).collect();
        let mut columns: Vec<(Field, arrow_array::ArrayRef)> = Vec::new();
        type Count = fn(&CellSummary) -> usize;
        let counts: [(&str, Count); 3] = [
            ("n", |c| c.n),
            ("diverged", |c| c.diverged),
            ("failed", |c| c.failed),
        ];
        for (name, count) in counts {
            let values = cells.iter().map(|c| c.map(|c| count(c) as u64));
            columns.push((
                Field::new(name, DataType::UInt64, true),
                Arc::new(UInt64Array::from_iter(values)),
            ));
        }
        type Figure = fn(&CellSummary) -> Option<f64>;
        let figures: [(&str, Figure); 5] = [
            ("mean_final_error", |c| c.mean),
            ("sem", |c| c.sem),
            ("ci_low", |c| c.ci.map(|i| i.0)),
            ("ci_high", |c| c.ci.map(|i| i.1)),
            ("median", |c| c.median),
        ];
        for (name, figure) in figures {
            let values = cells.iter().map(|c| c.and_then(|c| figure(c)));
            columns.push((
                Field::new(name, DataType::Float64, true),
                Arc::new(Float64Array::from_iter(values)),
            ));
        }
        columns
    }

    /// The control cells' errors and seeds, pooled into the summary's,
    /// and each sample's apart.
    fn pool_control(&mut self) {
        let control = self.cells.iter().filter(|c| c.control);
        (self.control_errors, self.control_seeds) = control
            .clone()
            .flat_map(|c| c.errors.iter().copied().zip(c.seeds.iter().copied()))
            .unzip();
        let mut controls = SampleControls::new();
        for c in control {
            if let Some(sample) = c.sample {
                let own = controls
                    .entry((c.group.clone(), sample))
                    .or_default()
                    .entry(self.learning(c))
                    .or_default();
                own.0.extend(&c.errors);
                own.1.extend(&c.seeds);
            }
        }
        self.sample_controls = controls;
    }

    /// Cell `c`'s values of its group's crossed keys that shape learning
    /// without feedback: those outside the trainer's (MODEL.md §5), and the
    /// rule. A sample's cells are compared with its control cells at these.
    pub(crate) fn learning(&self, c: &CellSummary) -> Vec<String> {
        let Some(g) = self.group(&c.group) else {
            return Vec::new();
        };
        SPECS
            .iter()
            .zip(&c.values)
            .filter(|(s, _)| s.section != 5 || s.name == "feedback_model")
            .filter(|(s, _)| g.cross.iter().any(|k| k == s.name))
            .map(|(_, v)| v.clone())
            .collect()
    }

    /// The final errors of every control trial, pooled.
    pub fn control(&self) -> Vec<f64> {
        self.control_errors.clone()
    }

    /// The control group as one pooled cell.
    pub fn control_group(&self) -> CellSummary {
        let mut c = CellSummary::empty(0, "control", Vec::new());
        c.errors = self.control();
        c.seeds = self.control_seeds.clone();
        let controls = self.cells.iter().filter(|c| c.control);
        c.diverged = controls.clone().map(|c| c.diverged).sum();
        c.failed = controls.map(|c| c.failed).sum();
        c.finish();
        c
    }

    /// The group named `name`, if the sweep has it.
    pub fn group(&self, name: &str) -> Option<&Group> {
        self.groups.iter().find(|g| g.name == name)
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
}

#[cfg(test)]
impl Summary {
    /// A summary of `cells` alone, for the tests: no groups, no control
    /// sample pooled, default options.
    pub(crate) fn of(cells: Vec<CellSummary>) -> Summary {
        Summary {
            varying: Vec::new(),
            cells,
            control_errors: Vec::new(),
            control_seeds: Vec::new(),
            sample_controls: BTreeMap::new(),
            control_rule: String::new(),
            notes: Vec::new(),
            groups: Vec::new(),
            searches: Vec::new(),
            options: Options::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_standard_error() {
        let (m, s) = mean_sem(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m, Some(2.5));
        // Sample variance 5/3, SEM = sqrt(5/12).
        assert!((s.unwrap() - (5.0f64 / 12.0).sqrt()).abs() < 1e-12);
        assert_eq!(mean_sem(&[]), (None, None));
        assert_eq!(mean_sem(&[2.0]), (Some(2.0), None));
        assert_eq!(mean_sem(&[2.0, f64::INFINITY]), (Some(f64::INFINITY), None));
    }

    #[test]
    fn failures_are_read_and_counted() {
        let parse = |s: &str| s.parse::<Failures>();
        assert_eq!(parse("exclude"), Ok(Failures::Exclude));
        assert_eq!(parse("worst"), Ok(Failures::Worst));
        assert_eq!(parse("as-error=0.382"), Ok(Failures::AsError(0.382)));
        for bad in [
            "as-error=",
            "as-error=-1",
            "as-error=inf",
            "as-error=1e308",
            "drop",
        ] {
            assert!(
                parse(bad).unwrap_err().contains("allowed: exclude, worst"),
                "{bad}"
            );
        }
        assert_eq!(Failures::Exclude.counts(None), None);
        assert_eq!(Failures::Worst.counts(None), Some(f64::INFINITY));
        assert_eq!(Failures::AsError(0.4).counts(None), Some(0.4));
        assert_eq!(Failures::Worst.counts(Some(0.1)), Some(0.1));
    }
}

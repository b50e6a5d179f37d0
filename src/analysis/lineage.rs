//! The population-trained groups' lineage (docs/PBT.md), from the
//! decisions and outcomes the manifests keep: each member's learned
//! settings from each decision on and whose learned state it took; the
//! best member's whole schedule, its ancestors' included, which the final
//! trials replay; the `lineage.parquet` table and `summarize --pbt`.

use super::search::Labels;
use crate::output::manifest::{Decision, Lineage, Stretch, Trained};
use crate::output::Dataset;
use crate::sweep::{Role, Sweep};
use crate::table::batch::Columns;
use arrow_array::RecordBatch;
use std::collections::{BTreeSet, HashMap};

/// One condition's trained population.
pub struct Population {
    pub group: String,
    /// The condition's key, as 16 hex digits, and its label.
    pub condition: String,
    pub label: String,
    /// The learned keys, in the group's order.
    pub keys: Vec<String>,
    /// Each member's trial, by member index.
    pub trials: Vec<u64>,
    /// Its final trials, and their cell's key.
    pub finals: Vec<u64>,
    pub final_cell: Option<u64>,
    pub lineage: Lineage,
    /// Its members' final errors and the best member.
    pub trained: Trained,
}

impl Population {
    /// The best member's whole schedule, which the final trials replay.
    pub fn best_schedule(&self, steps: u32) -> Vec<Stretch> {
        self.lineage.schedule(self.trained.best, steps)
    }
}

/// Every population whose decisions and outcome are written, in (group,
/// condition) order.
pub fn populations(data: &Dataset) -> Vec<Population> {
    let sweep = &data.sweep;
    let mut decided: HashMap<(String, String), Vec<&Decision>> = HashMap::new();
    for d in data.decisions() {
        let key = (d.group.clone(), d.condition.clone());
        decided.entry(key).or_default().push(d);
    }
    let trained: HashMap<(String, String), &Trained> = data
        .manifests
        .iter()
        .flat_map(|(_, m)| m.trained.iter())
        .map(|t| ((t.group.clone(), t.condition.clone()), t))
        .collect();
    let labels = Labels::new(sweep);
    let mut out = Vec::new();
    for (key, trials) in trials(sweep) {
        let cell = &sweep.cells[trials.members[0].1];
        let group = &sweep.groups[cell.group];
        let pbt = group
            .pbt
            .as_ref()
            .expect("a member's group trains populations");
        let condition = crate::output::manifest::Rung::condition_of(key);
        let id = (group.name.clone(), condition.clone());
        let mut ds = decided.remove(&id).unwrap_or_default();
        ds.sort_by_key(|d| d.steps);
        let Some(&outcome) = trained.get(&id) else {
            continue;
        };
        if ds.len() != pbt.decisions(sweep.steps).len() {
            continue;
        }
        let first = trials
            .members
            .iter()
            .map(|&(_, c)| pbt.learned_values(&sweep.cells[c].values))
            .collect();
        out.push(Population {
            group: group.name.clone(),
            label: labels.of(cell),
            condition,
            keys: pbt.learned.iter().map(|l| l.key.clone()).collect(),
            trials: trials.members.iter().map(|m| m.0).collect(),
            finals: trials.finals,
            final_cell: trials.final_cell,
            lineage: Lineage::of(&ds, first),
            trained: outcome.clone(),
        });
    }
    out
}

/// A population's trials: its members' (trial id, cell index) by member
/// index, its finals' ids and their cell's key.
struct Trials {
    members: Vec<(u64, usize)>,
    finals: Vec<u64>,
    final_cell: Option<u64>,
}

/// Each population's trials, by condition key, in (group, key) order.
fn trials(sweep: &Sweep) -> Vec<(u64, Trials)> {
    // By condition: its members as (index, trial id, cell index), the rest.
    type Gathered = (Vec<(u32, u64, usize)>, Trials);
    let mut by: HashMap<u64, Gathered> = HashMap::new();
    for t in &sweep.trials {
        let cell = &sweep.cells[t.cell as usize];
        let Some(tuned) = cell
            .tuned
            .filter(|_| sweep.groups[cell.group].pbt.is_some())
        else {
            continue;
        };
        let empty = || {
            (
                Vec::new(),
                Trials {
                    members: Vec::new(),
                    finals: Vec::new(),
                    final_cell: None,
                },
            )
        };
        let (members, trials) = by.entry(tuned.condition).or_insert_with(empty);
        match tuned.role {
            Role::Member => members.push((tuned.configuration, t.trial_id, t.cell as usize)),
            _ => {
                trials.finals.push(t.trial_id);
                trials.final_cell = Some(cell.key);
            }
        }
    }
    let mut out: Vec<(u64, Trials)> = by
        .into_iter()
        .map(|(k, (mut ms, mut trials))| {
            ms.sort_unstable();
            trials.members = ms.into_iter().map(|(_, id, c)| (id, c)).collect();
            (k, trials)
        })
        .collect();
    let group = |(_, t): &(u64, Trials)| sweep.cells[t.members[0].1].group;
    out.sort_by_key(|p| (group(p), p.0));
    out
}

/// One row of the lineage table: a member's settings from a step on, or
/// a final trial's over one stretch of the schedule it replays.
struct Row<'a> {
    p: &'a Population,
    role: &'static str,
    member: u32,
    trial: u64,
    step: u32,
    parent: u64,
    values: &'a [f64],
}

/// The `lineage.parquet` table: one row per member per decision (and at
/// step 0), and one per final trial per stretch of its schedule: `group`,
/// `condition`, `role` (`member` or `final`), `member` (a final's: the best
/// member), `trial_id`, `step` (from which the row's settings hold),
/// `parent` (the trial whose learned state it took, or its own; a final's:
/// the member whose stretch it replays) and each learned key's value (null
/// in a group that does not learn it).
pub fn table(populations: &[Population], steps: u32) -> RecordBatch {
    let keys: BTreeSet<&str> = populations
        .iter()
        .flat_map(|p| p.keys.iter().map(String::as_str))
        .collect();
    let mut rows: Vec<Row> = Vec::new();
    for p in populations {
        let (lineage, ids) = (&p.lineage, &p.trials);
        for m in 0..ids.len() {
            for k in 0..=lineage.steps.len() {
                let step = if k == 0 { 0 } else { lineage.steps[k - 1] };
                let parent = if k == 0 {
                    m as u32
                } else {
                    lineage.parents[m][k - 1]
                };
                let values = &lineage.values[m][k];
                rows.push(Row {
                    p,
                    role: "member",
                    member: m as u32,
                    trial: ids[m],
                    step,
                    parent: ids[parent as usize],
                    values,
                });
            }
        }
        let best = p.trained.best;
        let schedule: Vec<Stretch> = p.best_schedule(steps);
        for &f in &p.finals {
            for s in &schedule {
                let values = &lineage.values[s.holder as usize]
                    [lineage.steps.iter().filter(|&&d| d <= s.from).count()];
                rows.push(Row {
                    p,
                    role: "final",
                    member: best,
                    trial: f,
                    step: s.from,
                    parent: ids[s.holder as usize],
                    values,
                });
            }
        }
    }
    let mut c = Columns::default();
    c.text("group", rows.iter().map(|r| Some(&r.p.group)));
    c.text("condition", rows.iter().map(|r| Some(&r.p.condition)));
    c.text("role", rows.iter().map(|r| Some(r.role)));
    c.count("member", rows.iter().map(|r| Some(u64::from(r.member))));
    c.count("trial_id", rows.iter().map(|r| Some(r.trial)));
    c.count("step", rows.iter().map(|r| Some(u64::from(r.step))));
    c.count("parent", rows.iter().map(|r| Some(r.parent)));
    for key in keys {
        let at = |r: &Row| r.p.keys.iter().position(|k| k == key);
        c.number(key, rows.iter().map(|r| at(r).map(|i| r.values[i])));
    }
    c.batch(Default::default())
}

/// One interval of a population's best member's schedule.
struct Best<'a> {
    p: &'a Population,
    /// The interval's index and its stretch.
    k: usize,
    stretch: Stretch,
    /// The population's final errors, lowest first.
    errors: Vec<f64>,
}

/// `summarize --pbt`: per population, its best member's whole schedule, a
/// row per interval: `group`, `condition`, `member` (the best, by final
/// error), `from_step`, `to_step`, `held_by` (whose learned state it was
/// then), each learned key's value with the population's range then
/// (`<key>_min`, `<key>_max`), the best's `final_error`, the population's
/// (`population_min`, `_median`, `_max`), and its schedule replayed on
/// fresh trials (`finals_n`, `finals_mean`, from `summary`'s cells).
pub fn batch(
    populations: &[Population],
    data: &Dataset,
    summary: &super::summary::Summary,
) -> RecordBatch {
    let finals: HashMap<u64, &super::summary::CellSummary> =
        summary.cells.iter().map(|c| (c.cell, c)).collect();
    let rows: Vec<Best> = populations
        .iter()
        .flat_map(|p| {
            let mut errors: Vec<f64> = p.trained.errors.iter().flatten().copied().collect();
            errors.sort_by(f64::total_cmp);
            let schedule = p.best_schedule(data.sweep.steps).into_iter().enumerate();
            schedule.map(move |(k, stretch)| Best {
                p,
                k,
                stretch,
                errors: errors.clone(),
            })
        })
        .collect();
    let mut c = Columns::default();
    c.text("group", rows.iter().map(|r| Some(&r.p.group)));
    c.text("condition", rows.iter().map(|r| Some(&r.p.label)));
    c.count(
        "member",
        rows.iter().map(|r| Some(u64::from(r.p.trained.best))),
    );
    c.count(
        "from_step",
        rows.iter().map(|r| Some(u64::from(r.stretch.from))),
    );
    c.count(
        "to_step",
        rows.iter().map(|r| Some(u64::from(r.stretch.to))),
    );
    c.count(
        "held_by",
        rows.iter().map(|r| Some(u64::from(r.stretch.holder))),
    );
    learned_columns(&mut c, populations, &rows);
    let best = |r: &Best| {
        r.p.trained
            .errors
            .get(r.p.trained.best as usize)
            .copied()
            .flatten()
    };
    c.number("final_error", rows.iter().map(best));
    c.number(
        "population_min",
        rows.iter().map(|r| r.errors.first().copied()),
    );
    c.number(
        "population_median",
        rows.iter().map(|r| super::stats::median(&r.errors)),
    );
    c.number(
        "population_max",
        rows.iter().map(|r| r.errors.last().copied()),
    );
    let replayed = |r: &Best| r.p.final_cell.and_then(|k| finals.get(&k));
    c.count(
        "finals_n",
        rows.iter().map(|r| replayed(r).map(|f| f.n as u64)),
    );
    c.number(
        "finals_mean",
        rows.iter().map(|r| replayed(r).and_then(|f| f.mean)),
    );
    c.batch(Default::default())
}

/// Each learned key's column of the best schedules' `rows`, with the
/// population's range of it in each interval.
fn learned_columns(c: &mut Columns, populations: &[Population], rows: &[Best]) {
    let keys: BTreeSet<&str> = populations
        .iter()
        .flat_map(|p| p.keys.iter().map(String::as_str))
        .collect();
    for key in keys {
        let at = |r: &Best| r.p.keys.iter().position(|k| k == key);
        c.number(key, rows.iter().map(|r| at(r).map(|i| r.stretch.values[i])));
        let spread = |r: &Best, pick: fn(f64, f64) -> f64| {
            let i = at(r)?;
            r.p.lineage.values.iter().map(|v| v[r.k][i]).reduce(pick)
        };
        c.number(
            &format!("{key}_min"),
            rows.iter().map(|r| spread(r, f64::min)),
        );
        c.number(
            &format!("{key}_max"),
            rows.iter().map(|r| spread(r, f64::max)),
        );
    }
}

/// `batch` for reading: numbers to four significant figures.
pub fn text(batch: &RecordBatch) -> String {
    crate::table::batch::readable(batch, &[0, 1], |_, x| Some(significant(x)))
}

/// `x` to four significant figures (in exponent form below 10⁻³).
fn significant(x: f64) -> String {
    match x.abs() {
        0.0 => "0".into(),
        a if a < 1e-3 => format!("{x:.3e}"),
        a => {
            let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
            format!("{x:.decimals$}")
        }
    }
}

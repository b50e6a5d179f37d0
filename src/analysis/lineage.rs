//! The population-trained groups' lineage (docs/PBT.md), from the
//! decisions the manifests keep: each member's learned settings from each
//! decision on and whose learned state it took; each member's whole
//! schedule, its ancestors' included; the `lineage.parquet` table and
//! `summarize --pbt`.

use super::search::Labels;
use crate::output::manifest::Decision;
use crate::output::Dataset;
use crate::sweep::Sweep;
use crate::table::batch::Columns;
use arrow_array::RecordBatch;
use std::collections::{BTreeSet, HashMap};

/// One condition's population, as far as its decisions are written.
pub struct Population {
    pub group: String,
    /// The condition's key, as 16 hex digits, and its label.
    pub condition: String,
    pub label: String,
    /// The learned keys, in the group's order.
    pub keys: Vec<String>,
    /// Each member's trial, by member index.
    pub trials: Vec<u64>,
    /// The decisions' steps, in order.
    pub steps: Vec<u32>,
    /// Each member's settings from step 0 and from each decision on
    /// (`values[member][k]`, k = 0 before the first decision), and whose
    /// state it took at each decision (itself where it took none).
    pub values: Vec<Vec<Vec<f64>>>,
    pub parents: Vec<Vec<u32>>,
}

/// One stretch of a schedule: steps `from`..`to` run with `values`, by the
/// member whose state the schedule's member holds then.
#[derive(Clone, Debug, PartialEq)]
pub struct Stretch {
    pub from: u32,
    pub to: u32,
    pub holder: u32,
    pub values: Vec<f64>,
}

impl Population {
    /// Member `m`'s whole schedule: the settings its learned state ran
    /// with over each interval, back through every parent it took it from.
    pub fn schedule(&self, m: u32, steps: u32) -> Vec<Stretch> {
        let n = self.steps.len();
        let mut holder = m;
        let mut out = Vec::with_capacity(n + 1);
        for k in (0..=n).rev() {
            let from = if k == 0 { 0 } else { self.steps[k - 1] };
            let to = self.steps.get(k).copied().unwrap_or(steps);
            out.push(Stretch {
                from,
                to,
                holder,
                values: self.values[holder as usize][k].clone(),
            });
            if k > 0 {
                holder = self.parents[holder as usize][k - 1];
            }
        }
        out.reverse();
        out
    }
}

/// Every population whose decisions are all written, in (group, condition) order.
pub fn populations(data: &Dataset) -> Vec<Population> {
    let sweep = &data.sweep;
    let mut decided: HashMap<(String, String), Vec<&Decision>> = HashMap::new();
    for d in data.decisions() {
        let key = (d.group.clone(), d.condition.clone());
        decided.entry(key).or_default().push(d);
    }
    let labels = Labels::new(sweep);
    let mut out = Vec::new();
    for (key, members) in members(sweep) {
        let cell = &sweep.cells[members[0].1];
        let group = &sweep.groups[cell.group];
        let pbt = group
            .pbt
            .as_ref()
            .expect("a member's group trains populations");
        let condition = crate::output::manifest::Rung::condition_of(key);
        let mut ds = decided
            .remove(&(group.name.clone(), condition.clone()))
            .unwrap_or_default();
        ds.sort_by_key(|d| d.steps);
        if ds.len() != pbt.decisions(sweep.steps).len() {
            continue;
        }
        let first = |&(_, c): &(u64, usize)| -> Vec<f64> {
            let values = &sweep.cells[c].values;
            pbt.learned
                .iter()
                .map(|l| values[l.index].number().expect("a learned key is a number"))
                .collect()
        };
        let mut values: Vec<Vec<Vec<f64>>> = members.iter().map(|m| vec![first(m)]).collect();
        let mut parents: Vec<Vec<u32>> = vec![Vec::new(); members.len()];
        for d in &ds {
            let copied: HashMap<u32, &crate::output::manifest::Copied> =
                d.copies.iter().map(|c| (c.member, c)).collect();
            for m in 0..members.len() {
                let (parent, now) = match copied.get(&(m as u32)) {
                    Some(c) => (c.parent, c.values.clone()),
                    None => (m as u32, values[m].last().expect("step 0's").clone()),
                };
                values[m].push(now);
                parents[m].push(parent);
            }
        }
        out.push(Population {
            group: group.name.clone(),
            label: labels.of(cell),
            condition,
            keys: pbt.learned.iter().map(|l| l.key.clone()).collect(),
            trials: members.iter().map(|m| m.0).collect(),
            steps: ds.iter().map(|d| d.steps).collect(),
            values,
            parents,
        });
    }
    out
}

/// Each population's members, (trial id, cell index) by member index, by
/// condition key in (group, key) order.
fn members(sweep: &Sweep) -> Vec<(u64, Vec<(u64, usize)>)> {
    let mut by: HashMap<u64, Vec<(u32, u64, usize)>> = HashMap::new();
    for t in &sweep.trials {
        if let Some(m) = sweep.cells[t.cell as usize].member() {
            by.entry(m.condition)
                .or_default()
                .push((m.configuration, t.trial_id, t.cell as usize));
        }
    }
    let mut out: Vec<(u64, Vec<(u64, usize)>)> = by
        .into_iter()
        .map(|(k, mut ms)| {
            ms.sort_unstable();
            (k, ms.into_iter().map(|(_, id, c)| (id, c)).collect())
        })
        .collect();
    let group = |(_, ms): &(u64, Vec<(u64, usize)>)| sweep.cells[ms[0].1].group;
    out.sort_by_key(|p| (group(p), p.0));
    out
}

/// The `lineage.parquet` table: one row per member per decision (and at
/// step 0): `group`, `condition`, `member`, `trial_id`, `step`, `parent`
/// (the trial whose learned state it took, or its own) and each learned
/// key's value from that step on (null in a group that does not learn it).
pub fn table(populations: &[Population]) -> RecordBatch {
    let keys: BTreeSet<&str> = populations
        .iter()
        .flat_map(|p| p.keys.iter().map(String::as_str))
        .collect();
    struct Row<'a> {
        p: &'a Population,
        member: usize,
        k: usize,
    }
    let rows: Vec<Row> = populations
        .iter()
        .flat_map(|p| {
            (0..p.trials.len())
                .flat_map(move |member| (0..=p.steps.len()).map(move |k| Row { p, member, k }))
        })
        .collect();
    let mut c = Columns::default();
    c.text("group", rows.iter().map(|r| Some(&r.p.group)));
    c.text("condition", rows.iter().map(|r| Some(&r.p.condition)));
    c.count("member", rows.iter().map(|r| Some(r.member as u64)));
    c.count("trial_id", rows.iter().map(|r| Some(r.p.trials[r.member])));
    let step = |r: &Row| if r.k == 0 { 0 } else { r.p.steps[r.k - 1] };
    c.count("step", rows.iter().map(|r| Some(u64::from(step(r)))));
    let parent = |r: &Row| match r.k {
        0 => r.p.trials[r.member],
        k => r.p.trials[r.p.parents[r.member][k - 1] as usize],
    };
    c.count("parent", rows.iter().map(|r| Some(parent(r))));
    for key in keys {
        let at = |r: &Row| r.p.keys.iter().position(|k| k == key);
        c.number(
            key,
            rows.iter()
                .map(|r| at(r).map(|i| r.p.values[r.member][r.k][i])),
        );
    }
    c.batch(Default::default())
}

/// One interval of a population's best member's schedule.
struct Best<'a> {
    p: &'a Population,
    /// The best member, the interval's index and its stretch.
    best: u32,
    k: usize,
    stretch: Stretch,
    /// The population's final errors, lowest first.
    finals: Vec<f64>,
}

/// Each population's best member (by final error, from `summary`'s
/// cells), interval by interval.
fn best<'a>(
    populations: &'a [Population],
    data: &Dataset,
    summary: &super::summary::Summary,
) -> Vec<Best<'a>> {
    let sweep = &data.sweep;
    let by_id = sweep.by_id();
    let errors: HashMap<u64, f64> = summary
        .cells
        .iter()
        .filter_map(|c| Some((c.cell, c.mean?)))
        .collect();
    let error = |trial: u64| {
        let t = by_id.get(&trial)?;
        errors.get(&sweep.cells[t.cell as usize].key).copied()
    };
    let mut rows = Vec::new();
    for p in populations {
        let mut finals: Vec<(f64, u32)> = (0..p.trials.len() as u32)
            .filter_map(|m| Some((error(p.trials[m as usize])?, m)))
            .collect();
        finals.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let Some(&(_, best)) = finals.first() else {
            continue;
        };
        let finals: Vec<f64> = finals.iter().map(|f| f.0).collect();
        for (k, stretch) in p.schedule(best, sweep.steps).into_iter().enumerate() {
            let finals = finals.clone();
            rows.push(Best {
                p,
                best,
                k,
                stretch,
                finals,
            });
        }
    }
    rows
}

/// `summarize --pbt`: per population, its best member's whole schedule, a
/// row per interval: `group`, `condition`, `member` (the best, by final
/// error), `from_step`, `to_step`, `held_by` (whose learned state it was
/// then), each learned key's value with the population's range then
/// (`<key>_min`, `<key>_max`), the best's `final_error`, and the
/// population's final errors (`population_min`, `_median`, `_max`).
pub fn batch(
    populations: &[Population],
    data: &Dataset,
    summary: &super::summary::Summary,
) -> RecordBatch {
    let rows = best(populations, data, summary);
    let keys: BTreeSet<&str> = populations
        .iter()
        .flat_map(|p| p.keys.iter().map(String::as_str))
        .collect();
    let mut c = Columns::default();
    c.text("group", rows.iter().map(|r| Some(&r.p.group)));
    c.text("condition", rows.iter().map(|r| Some(&r.p.label)));
    c.count("member", rows.iter().map(|r| Some(u64::from(r.best))));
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
    for key in keys {
        let at = |r: &Best| r.p.keys.iter().position(|k| k == key);
        c.number(key, rows.iter().map(|r| at(r).map(|i| r.stretch.values[i])));
        let spread = |r: &Best, pick: fn(f64, f64) -> f64| {
            let i = at(r)?;
            r.p.values.iter().map(|v| v[r.k][i]).reduce(pick)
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
    c.number(
        "final_error",
        rows.iter().map(|r| r.finals.first().copied()),
    );
    c.number(
        "population_min",
        rows.iter().map(|r| r.finals.first().copied()),
    );
    c.number(
        "population_median",
        rows.iter().map(|r| super::stats::median(&r.finals)),
    );
    c.number(
        "population_max",
        rows.iter().map(|r| r.finals.last().copied()),
    );
    c.batch(Default::default())
}

/// `batch` for reading: numbers to four significant figures.
pub fn text(batch: &RecordBatch) -> String {
    use arrow_array::cast::AsArray;
    let schema = batch.schema();
    let mut all = vec![schema
        .fields()
        .iter()
        .map(|f| f.name().clone())
        .collect::<Vec<_>>()];
    all.extend((0..batch.num_rows()).map(|row| {
        (0..batch.num_columns())
            .map(|c| {
                let (field, array) = (schema.field(c), batch.column(c));
                match array.as_primitive_opt::<arrow_array::types::Float64Type>() {
                    Some(x) if arrow_array::Array::is_valid(x, row) => significant(x.value(row)),
                    _ => crate::table::batch::text(field, array, row).unwrap_or_default(),
                }
            })
            .collect()
    }));
    crate::table::aligned(&all, &[0, 1], "")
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

//! `summarize --importance` inside each tuned condition's search: how much
//! of the variance of its first rung's objective (the rung every
//! configuration reaches) each tuned key explains, over the configurations,
//! each with its tuning replicates of every repeat. Read from the curves,
//! as the search read them.

use super::importance::{Group, Importance, Share};
use super::search::Labels;
use super::summary::CellSummary;
use crate::model::params::SPECS;
use crate::model::record::final_from;
use crate::output::{column, Dataset, CURVES};
use crate::sweep::{Role, Sweep};
use arrow_array::{RecordBatch, UInt32Array, UInt64Array};
use std::collections::{BTreeMap, HashMap};

/// Each tuning trial by id: its cell, its search's first rung, and the
/// curve column its objective is read from.
type Tuning = HashMap<u64, (usize, u32, &'static str)>;

/// A search's group and condition, and its configurations by index.
type Search = ((usize, String), BTreeMap<u32, CellSummary>);

/// The tuned keys' shares within each condition's search, each share's
/// `condition` saying which; a note per tuned group says what they are of.
pub fn within_searches(data: &Dataset, bins: usize) -> anyhow::Result<Importance> {
    let sweep = &data.sweep;
    let mut out = Importance {
        shares: Vec::new(),
        notes: Vec::new(),
    };
    let tuning = tuning_trials(sweep);
    if tuning.is_empty() {
        return Ok(out);
    }
    let objectives = first_rung(data, &tuning)?;
    let mut noted: Vec<usize> = Vec::new();
    for ((g, condition), configurations) in searches(sweep, &tuning, &objectives) {
        let group = &sweep.groups[g];
        let (tune, tuned) = group.tune.as_ref().expect("a tuned group");
        let cells: Vec<CellSummary> = configurations.into_values().collect();
        let keys: Vec<usize> = (0..SPECS.len())
            .filter(|&i| tuned.iter().any(|k| k == SPECS[i].name))
            .filter(|&i| cells.iter().any(|c| c.values[i] != cells[0].values[i]))
            .collect();
        let shares = Group {
            name: group.name.clone(),
            keys,
            cells: cells.iter().collect(),
        }
        .shares(bins);
        if !noted.contains(&g) {
            noted.push(g);
            out.notes.push(format!(
                "`{}` within each condition's search: the tuned keys' shares of the variance of {} at its first rung ({} steps), where every configuration is measured, over its {} configurations",
                group.name,
                tune.objective.name(),
                tune.ladder[0],
                cells.len()
            ));
        }
        let at = |mut s: Share| {
            s.condition = Some(condition.clone());
            s
        };
        out.shares.extend(shares.into_iter().map(at));
    }
    Ok(out)
}

/// The sweep's tuning trials, each with where its objective is read.
fn tuning_trials(sweep: &Sweep) -> Tuning {
    let mut tuning = Tuning::new();
    for t in &sweep.trials {
        let cell = &sweep.cells[t.cell as usize];
        if let (Some(tuned), Some((tune, _))) = (cell.tuned, &sweep.groups[cell.group].tune) {
            if tuned.role == Role::Tune {
                let read = (t.cell as usize, tune.ladder[0], tune.objective.column());
                tuning.insert(t.trial_id, read);
            }
        }
    }
    tuning
}

/// Each tuning trial's objective over the second half of its first rung,
/// as the search's `half_mean` weighs it: where the trial ran to the rung
/// (one that diverged before it has none).
fn first_rung(data: &Dataset, tuning: &Tuning) -> anyhow::Result<HashMap<u64, f64>> {
    // By trial: the weighted sum, the steps summed, the last bin's end.
    let mut sums: HashMap<u64, (f64, f64, u32)> = HashMap::new();
    for b in data.read(CURVES)? {
        let ids: &UInt64Array = column(&b, CURVES, "trial_id")?;
        let ends: &UInt32Array = column(&b, CURVES, "step_end")?;
        for r in 0..b.num_rows() {
            let Some(&(_, at, name)) = tuning.get(&ids.value(r)) else {
                continue;
            };
            let (sum, weight, last) = sums.entry(ids.value(r)).or_insert((0.0, 0.0, 0));
            let end = ends.value(r);
            if end > final_from(at) && end <= at {
                let w = f64::from(end - *last);
                *sum += number(&b, name, r)? * w;
                *weight += w;
            }
            *last = end;
        }
    }
    Ok(sums
        .into_iter()
        .filter(|(id, (_, weight, _))| {
            *weight >= f64::from(tuning[id].1 - final_from(tuning[id].1))
        })
        .map(|(id, (sum, weight, _))| (id, sum / weight))
        .collect())
}

/// Each search's configurations with their replicates' objectives, by
/// group and condition in the sweep's order (a condition's repeats pooled:
/// their configurations are the same).
fn searches(sweep: &Sweep, tuning: &Tuning, objectives: &HashMap<u64, f64>) -> Vec<Search> {
    let labels = Labels::new(sweep);
    let mut searches: Vec<Search> = Vec::new();
    for t in &sweep.trials {
        let (Some(&(c, _, _)), Some(&objective)) =
            (tuning.get(&t.trial_id), objectives.get(&t.trial_id))
        else {
            continue;
        };
        let cell = &sweep.cells[c];
        let at = (cell.group, labels.of(cell));
        let i = match searches.iter().position(|(k, _)| *k == at) {
            Some(i) => i,
            None => {
                searches.push((at, BTreeMap::new()));
                searches.len() - 1
            }
        };
        let configuration = cell.tuned.expect("a tuning cell").configuration;
        let summary = searches[i].1.entry(configuration).or_insert_with(|| {
            let values = cell.values.iter().map(|v| v.to_string()).collect();
            CellSummary::empty(cell.key, &sweep.groups[cell.group].name, values)
        });
        summary.errors.push(objective);
    }
    searches
}

/// Row `r` of curve column `name`, whatever its accumulation's type.
fn number(b: &RecordBatch, name: &str, r: usize) -> anyhow::Result<f64> {
    use arrow_array::cast::AsArray;
    use arrow_array::types::{Float32Type, Int32Type, UInt32Type};
    let col = b
        .column_by_name(name)
        .ok_or_else(|| anyhow::anyhow!("the curves table has no column `{name}`"))?;
    let x = col
        .as_primitive_opt::<Float32Type>()
        .map(|a| f64::from(a.value(r)))
        .or_else(|| {
            col.as_primitive_opt::<UInt32Type>()
                .map(|a| f64::from(a.value(r)))
        })
        .or_else(|| {
            col.as_primitive_opt::<Int32Type>()
                .map(|a| f64::from(a.value(r)))
        });
    x.ok_or_else(|| anyhow::anyhow!("the curves table's `{name}` is not a number"))
}

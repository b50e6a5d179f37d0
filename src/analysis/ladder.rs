//! The tuned groups' searches as a table (`summarize --tuning`): each
//! configuration of each condition, its tuned values, its objective at each
//! rung it was ranked at, and where it stopped, from the manifests' ladders.

use super::search::Labels;
use crate::model::params::SPECS;
use crate::output::Dataset;
use crate::sweep::Role;
use crate::table::batch::{self, Columns};
use arrow_array::RecordBatch;
use std::collections::{BTreeSet, HashMap};

/// A configuration of a condition: its group, the condition's key (hex)
/// and the configuration's index.
type Key<'a> = (&'a str, &'a str, u32);

/// One configuration's row.
struct Row {
    group: String,
    condition: String,
    /// Which of the condition's searches.
    repeat: u32,
    configuration: u32,
    /// Each tuned key's value, where the group tunes it.
    values: Vec<Option<String>>,
    /// The objective at each rung it was ranked at (NaN: a replicate
    /// diverged).
    objectives: Vec<Option<f64>>,
    /// Where it stopped, or that it won.
    outcome: String,
    /// A winner's tuned values at the edge of their range.
    edges: Vec<String>,
}

impl Row {
    /// The `outcome` column: where it stopped or that it won, and a
    /// winner's values at the edge of their range (a search that may have
    /// stopped short of a better value, to widen).
    fn outcome(&self) -> String {
        match self.edges.is_empty() {
            true => self.outcome.clone(),
            false => format!(
                "{}; at the edge of its range: {}",
                self.outcome,
                self.edges.join(", ")
            ),
        }
    }
}

/// The ladder's columns: `group`, `condition`, `search_repeat` (where a
/// search repeats), `configuration`, each tuned key, `at_S` for each rung of S steps (the objective there; NaN, written
/// `diverged`, where a replicate diverged), and `outcome`.
pub fn batch(data: &Dataset) -> RecordBatch {
    let (keys, rungs, rows) = rows(data);
    let mut c = Columns::default();
    c.text("group", rows.iter().map(|r| Some(&r.group)));
    c.text("condition", rows.iter().map(|r| Some(&r.condition)));
    if data.sweep.optional_columns().contains(&"search_repeat") {
        c.count(
            "search_repeat",
            rows.iter().map(|r| Some(u64::from(r.repeat))),
        );
    }
    c.count(
        "configuration",
        rows.iter().map(|r| Some(u64::from(r.configuration))),
    );
    for (i, key) in keys.iter().enumerate() {
        let values: Vec<Option<&String>> = rows.iter().map(|r| r.values[i].as_ref()).collect();
        c.param(key, &values);
    }
    for (i, steps) in rungs.iter().enumerate() {
        c.number_or(
            &format!("at_{steps}"),
            "diverged",
            rows.iter().map(|r| r.objectives[i]),
        );
    }
    c.text("outcome", rows.iter().map(|r| Some(r.outcome())));
    c.batch(Default::default())
}

/// The winners the ladder finds at the edge of their range, each as
/// "`group` at condition: key = value of its range".
pub fn winners_at_an_edge(data: &Dataset) -> Vec<String> {
    let (_, _, rows) = rows(data);
    let at = rows.iter().filter(|r| !r.edges.is_empty());
    at.map(|r| match r.condition.is_empty() {
        true => format!("`{}`: {}", r.group, r.edges.join(", ")),
        false => format!("`{}` at {}: {}", r.group, r.condition, r.edges.join(", ")),
    })
    .collect()
}

/// "N winners lie at the edge of the tuned range", where any does.
pub fn edge_note(edges: &[String]) -> Option<String> {
    let lie = match edges.len() {
        0 => return None,
        1 => "1 winner lies".to_string(),
        n => format!("{n} winners lie"),
    };
    Some(format!("{lie} at the edge of the tuned range"))
}

/// Where a search repeats, one line per condition: which configuration
/// each repeat chose and how often each won, and the spread of the winners'
/// fresh means across repeats beside the interval within one (`summary`'s
/// final cells: the noise of choosing beside the noise of measuring).
pub fn repeats(data: &Dataset, summary: &crate::analysis::summary::Summary) -> Vec<String> {
    let sweep = &data.sweep;
    let labels = Labels::new(sweep);
    let cells: HashMap<u64, &crate::sweep::Cell> = sweep.cells.iter().map(|c| (c.key, c)).collect();
    // By group and condition: each repeat's winner, its mean and interval.
    let mut searches: Vec<(
        (String, String),
        Vec<(u32, u32, Option<f64>, Option<(f64, f64)>)>,
    )> = Vec::new();
    for s in &summary.cells {
        let Some(cell) = cells.get(&s.cell) else {
            continue;
        };
        let Some(t) = cell.tuned.filter(|t| t.role == Role::Final) else {
            continue;
        };
        let repeats = sweep.groups[cell.group]
            .tune
            .as_ref()
            .map_or(1, |(t, _)| t.search_repeats);
        if repeats < 2 || s.trials.is_empty() {
            continue;
        }
        let at = (s.group.clone(), labels.of(cell));
        let won = (t.repeat, t.configuration, s.mean, s.ci);
        match searches.iter_mut().find(|(k, _)| *k == at) {
            Some((_, v)) => v.push(won),
            None => searches.push((at, vec![won])),
        }
    }
    searches
        .into_iter()
        .map(|((group, condition), mut won)| {
            won.sort_by_key(|w| w.0);
            let chosen: Vec<String> = won.iter().map(|w| w.1.to_string()).collect();
            let mut counts: Vec<(u32, usize)> = Vec::new();
            for w in &won {
                match counts.iter_mut().find(|c| c.0 == w.1) {
                    Some(c) => c.1 += 1,
                    None => counts.push((w.1, 1)),
                }
            }
            counts.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
            let wins: Vec<String> = counts
                .iter()
                .map(|(k, n)| format!("{k} won {n} of {}", won.len()))
                .collect();
            let means: Vec<f64> = won.iter().filter_map(|w| w.2).collect();
            let (mean, sd) = crate::analysis::stats::mean_sem(&means);
            let sd = sd.map(|se| se * (means.len() as f64).sqrt());
            let halves: Vec<f64> = won.iter().filter_map(|w| w.3.map(|(lo, hi)| (hi - lo) / 2.0)).collect();
            let within = (!halves.is_empty()).then(|| halves.iter().sum::<f64>() / halves.len() as f64);
            let at = match condition.is_empty() {
                true => format!("`{group}`"),
                false => format!("`{group}` at {condition}"),
            };
            let spread = match (mean, sd, within) {
                (Some(m), Some(sd), Some(w)) => format!(
                    "; the winners' fresh means {m:.4} ± {sd:.4} (sd across searches) beside ± {w:.4} (the mean 95 % half-interval within one)"
                ),
                _ => String::new(),
            };
            format!(
                "{at}: {} searches chose configurations {} ({}){spread}",
                won.len(),
                chosen.join(", "),
                wins.join(", ")
            )
        })
        .collect()
}

/// The ladder's `batch` as an aligned table, objectives to four places.
pub fn text(batch: &RecordBatch) -> String {
    let outcome = batch.num_columns() - 1;
    let objective =
        |name: &str, x: f64| (name.starts_with("at_") && !x.is_nan()).then(|| format!("{x:.4}"));
    batch::readable(batch, &[0, 1, outcome], objective)
}

/// The tuned values of `cell` that lie at the edge of their range in
/// `group` (the outer 5 % of a distribution, an end of a grid).
fn edges(group: &crate::sweep::Group, cell: &crate::sweep::Cell) -> Vec<String> {
    group
        .tuned_spans
        .iter()
        .filter_map(|(key, span)| {
            let i = SPECS.iter().position(|s| s.name == key)?;
            span.edge(&cell.values[i]).map(|e| format!("{key} = {e}"))
        })
        .collect()
}

/// Each configuration's objective at each rung it was ranked at, and where
/// it stopped or that it won (true), from the manifests' ladders.
type Decisions<'a> = (
    HashMap<Key<'a>, Vec<(u32, Option<f64>)>>,
    HashMap<Key<'a>, (String, bool)>,
);

fn decisions(data: &Dataset) -> Decisions<'_> {
    let mut at: HashMap<Key, Vec<(u32, Option<f64>)>> = HashMap::new();
    let mut end: HashMap<Key, (String, bool)> = HashMap::new();
    for r in data.ladder() {
        let replicates = data
            .sweep
            .groups
            .iter()
            .find(|g| g.name == r.group)
            .and_then(|g| g.tune.as_ref())
            .map_or(0, |(t, _)| t.replicates);
        let failed: HashMap<u32, usize> = r.failed.iter().copied().collect();
        for (i, (k, objective)) in r.ranked.iter().enumerate() {
            let key = (r.group.as_str(), r.condition.as_str(), *k);
            at.entry(key).or_default().push((r.steps, *objective));
            // A configuration whose replicate failed or diverged ranks last.
            let diverged = match (failed.get(k), objective) {
                (Some(n), _) => format!("{n} of {replicates} failed or diverged; "),
                (None, None) => "diverged; ".to_string(),
                (None, Some(_)) => String::new(),
            };
            if r.steps == data.sweep.steps && i == 0 {
                end.insert(key, (format!("{diverged}winner"), true));
            } else if i >= r.kept || r.steps == data.sweep.steps {
                end.insert(key, (format!("{diverged}stopped at {}", r.steps), false));
            }
        }
    }
    (at, end)
}

/// Each condition's winner where its ladder is gone (`repair` keeps none)
/// but the winner's finals are written: the condition was decided by it.
fn winners_written(data: &Dataset) -> HashMap<u64, u32> {
    let sweep = &data.sweep;
    let written: std::collections::HashSet<u64> = data
        .parts()
        .flat_map(|p| p.trial_ids.iter().copied())
        .collect();
    let mut winners: HashMap<u64, u32> = HashMap::new();
    for t in sweep
        .trials
        .iter()
        .filter(|t| written.contains(&t.trial_id))
    {
        if let Some(f) = sweep.cells[t.cell as usize]
            .tuned
            .filter(|f| f.role == Role::Final)
        {
            winners.insert(f.condition, f.configuration);
        }
    }
    winners
}

/// The tuned keys, the rungs' steps, and the rows.
fn rows(data: &Dataset) -> (Vec<String>, Vec<u32>, Vec<Row>) {
    let sweep = &data.sweep;
    let tuned_keys: BTreeSet<&str> = sweep
        .groups
        .iter()
        .filter_map(|g| g.tune.as_ref())
        .flat_map(|(_, keys)| keys.iter().map(String::as_str))
        .collect();
    let rungs: BTreeSet<u32> = data.ladder().map(|r| r.steps).collect();
    let (at, end) = decisions(data);
    let labels = Labels::new(sweep);
    let winners = winners_written(data);
    let lost =
        "its ladder was lost to a repair; `run --resume` searches again, to the same decisions";
    let mut rows = Vec::new();
    for cell in &sweep.cells {
        let Some(t) = cell.tuned.filter(|t| t.role == Role::Tune) else {
            continue;
        };
        let group = &sweep.groups[cell.group];
        let (_, keys) = group.tune.as_ref().expect("a tuned cell's group tunes");
        let value = |k: &str| {
            let i = SPECS.iter().position(|s| s.name == k).expect("a parameter");
            cell.values[i].to_string()
        };
        let hex = crate::output::manifest::Rung::condition_of(t.condition);
        let key = (group.name.as_str(), hex.as_str(), t.configuration);
        let ranked = at.get(&key);
        let (outcome, winner) =
            end.get(&key)
                .cloned()
                .unwrap_or_else(|| match winners.get(&t.condition) {
                    Some(&w) if w == t.configuration => (format!("winner ({lost})"), true),
                    Some(_) => (format!("stopped ({lost})"), false),
                    None => ("not yet decided".into(), false),
                });
        let objectives = rungs.iter().map(|s| {
            let objective = ranked.and_then(|r| r.iter().find(|(at, _)| at == s));
            objective.map(|(_, x)| x.unwrap_or(f64::NAN))
        });
        rows.push(Row {
            group: group.name.clone(),
            condition: labels.of(cell),
            repeat: t.repeat,
            configuration: t.configuration,
            values: tuned_keys
                .iter()
                .map(|k| keys.iter().any(|x| x == k).then(|| value(k)))
                .collect(),
            objectives: objectives.collect(),
            edges: match winner {
                true => edges(group, cell),
                false => Vec::new(),
            },
            outcome,
        });
    }
    let keys = tuned_keys.into_iter().map(String::from).collect();
    (keys, rungs.into_iter().collect(), rows)
}

#[cfg(test)]
mod tests {
    use crate::model::params::Value;
    use crate::sweep::{Span, Sweep};

    #[test]
    fn a_value_at_the_edge_of_its_range_is_named() {
        let sweep = Sweep::parse(
            "name = 't'\nseed = 1\nsteps = 1000\nbin_steps = 50\n[[group]]\nname = 'g'\n\
             [group.tune]\nconfigurations = 4\nrungs = [500]\n\
             alpha_mu = { dist = 'loguniform', low = 0.001, high = 1.0 }\n\
             feedback_scale = { dist = 'uniform', low = 0.3, high = 3.0 }\n",
            "t.toml",
        )
        .unwrap();
        let spans = &sweep.groups[0].tuned_spans;
        let span = |k: &str| &spans.iter().find(|(key, _)| key == k).unwrap().1;
        // 0.0012 is 2.6 % of the way from 0.001 to 1 on a log scale.
        assert_eq!(
            span("alpha_mu").edge(&Value::Real(0.0012)).as_deref(),
            Some("0.0012 of [0.001, 1]")
        );
        assert_eq!(span("alpha_mu").edge(&Value::Real(0.03)), None);
        assert!(span("feedback_scale").edge(&Value::Real(2.98)).is_some());
        assert_eq!(span("feedback_scale").edge(&Value::Real(1.5)), None);
        let grid = Span::Values([0.01, 0.03, 0.1, 0.3].map(Value::Real).to_vec());
        assert_eq!(
            grid.edge(&Value::Real(0.3)).as_deref(),
            Some("0.3, an end of its grid")
        );
        assert_eq!(grid.edge(&Value::Real(0.1)), None);
        let two = Span::Values([0.1, 0.3].map(Value::Real).to_vec());
        assert_eq!(
            two.edge(&Value::Real(0.3)),
            None,
            "two values have no inside"
        );
        let pairs = Span::Values(vec![
            Value::IntList(vec![0, 0]),
            Value::IntList(vec![0, 10]),
        ]);
        assert_eq!(pairs.edge(&Value::IntList(vec![0, 10])), None);
    }
}

//! Each tuned condition's search in figures, read from the manifests'
//! ladders: what the tuning figure draws and the summary carries.

use crate::model::params::SPECS;
use crate::output::manifest::Rung;
use crate::output::Dataset;
use crate::sweep::Role;
use std::collections::HashMap;

/// One tuned condition's search in figures, for the tuning figure: the
/// best objective at each rung against the trial-steps spent by then.
#[derive(Clone, Debug, PartialEq)]
pub struct Search {
    pub group: String,
    /// The condition, as `key=value` of its keys.
    pub condition: String,
    /// The same keys and values, apart.
    pub keys: Vec<(String, String)>,
    /// What it was ranked by.
    pub objective: &'static str,
    /// (trial-steps spent up to the rung, the best objective there), in
    /// rung order; a rung whose best diverged is left out.
    pub rungs: Vec<(u64, f64)>,
    /// The key of the winner's final cell, once the last rung is decided.
    pub winner: Option<u64>,
    /// Whether every configuration diverged by the last rung: the winner
    /// is then a diverged one.
    pub all_diverged: bool,
}

/// Every tuned condition that has decided a rung, in the sweep's order.
pub fn searches(data: &Dataset) -> Vec<Search> {
    let sweep = &data.sweep;
    let labels = Labels::new(sweep);
    // Each condition's rungs, and each final cell by (condition,
    // configuration), read once.
    let mut ladders: HashMap<(&str, &str), Vec<&Rung>> = HashMap::new();
    for r in data.ladder() {
        ladders.entry((&r.group, &r.condition)).or_default().push(r);
    }
    let finals: HashMap<(u64, u32), u64> = sweep
        .cells
        .iter()
        .filter_map(|c| c.tuned.map(|t| (t, c.key)))
        .filter(|(t, _)| t.role == Role::Final)
        .map(|(t, key)| ((t.condition, t.configuration), key))
        .collect();
    let mut out: Vec<Search> = Vec::new();
    for cell in &sweep.cells {
        let Some(t) = cell
            .tuned
            .filter(|t| t.role == Role::Tune && t.configuration == 0)
        else {
            continue;
        };
        let group = &sweep.groups[cell.group];
        let (tune, _) = group.tune.as_ref().expect("a tuned cell's group tunes");
        let hex = Rung::condition_of(t.condition);
        let Some(mut rungs) = ladders.get(&(group.name.as_str(), hex.as_str())).cloned() else {
            continue;
        };
        rungs.sort_by_key(|r| r.steps);
        let (mut spent, mut from) = (0u64, 0u64);
        let mut points = Vec::new();
        for r in &rungs {
            spent +=
                r.ranked.len() as u64 * u64::from(tune.replicates) * (u64::from(r.steps) - from);
            from = u64::from(r.steps);
            if let Some(best) = r.ranked.first().and_then(|x| x.1) {
                points.push((spent, best));
            }
        }
        let last = rungs.last().expect("one rung at least");
        let winner = (last.steps == sweep.steps)
            .then(|| finals.get(&(t.condition, last.ranked[0].0)).copied());
        // A repeated search names which of the condition's searches it is.
        let (condition, mut keys) = (labels.of(cell), labels.parts(cell));
        let condition = match tune.search_repeats {
            1 => condition,
            _ => {
                keys.push(("search".into(), (t.repeat + 1).to_string()));
                format!("{condition} (search {})", t.repeat + 1)
            }
        };
        out.push(Search {
            group: group.name.clone(),
            condition,
            keys,
            objective: tune.objective.name(),
            rungs: points,
            winner: winner.flatten(),
            all_diverged: last.steps == sweep.steps && last.ranked[0].1.is_none(),
        });
    }
    out
}

/// Each tuned or population-trained group's condition keys to show: those
/// its conditions vary (all of them where none varies), by registry index.
pub(crate) struct Labels(HashMap<usize, Vec<(usize, String)>>);

impl Labels {
    pub(crate) fn new(sweep: &crate::sweep::Sweep) -> Labels {
        let mut shown = HashMap::new();
        for (g, group) in sweep.groups.iter().enumerate() {
            let tuned: Vec<String> = match (&group.tune, &group.pbt) {
                (Some((_, tuned)), _) => tuned.clone(),
                (_, Some(pbt)) => pbt.learned.iter().map(|l| l.key.clone()).collect(),
                _ => continue,
            };
            let keys: Vec<(usize, String)> = group
                .keys
                .iter()
                .filter(|k| !tuned.contains(k))
                .map(|k| {
                    (
                        SPECS.iter().position(|s| s.name == k).expect("a parameter"),
                        k.clone(),
                    )
                })
                .collect();
            let cells: Vec<&crate::sweep::Cell> =
                sweep.cells.iter().filter(|c| c.group == g).collect();
            let varying: Vec<(usize, String)> = keys
                .iter()
                .filter(|(i, _)| cells.iter().any(|c| c.values[*i] != cells[0].values[*i]))
                .cloned()
                .collect();
            shown.insert(g, if varying.is_empty() { keys } else { varying });
        }
        Labels(shown)
    }

    /// A tuned cell's condition, as `key=value` of the keys shown.
    pub(crate) fn of(&self, cell: &crate::sweep::Cell) -> String {
        let parts = self
            .parts(cell)
            .into_iter()
            .map(|(k, v)| format!("{k}={v}"));
        parts.collect::<Vec<_>>().join(" ")
    }

    /// The keys shown of a tuned cell's condition, each with its value.
    pub(crate) fn parts(&self, cell: &crate::sweep::Cell) -> Vec<(String, String)> {
        let keys = self.0.get(&cell.group).into_iter().flatten();
        keys.map(|(i, k)| (k.clone(), cell.values[*i].to_string()))
            .collect()
    }
}

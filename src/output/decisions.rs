//! What a search decides, kept in the manifest beside the parts it
//! decided for: a tuned condition's rungs (docs/TUNING.md) and a trained
//! population's decisions (docs/PBT.md).

use serde::{Deserialize, Serialize};

/// One condition's decision at one rung of its ladder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rung {
    pub group: String,
    /// The condition's key, as 16 hex digits.
    pub condition: String,
    /// The steps every configuration ranked had run.
    pub steps: u32,
    /// The configurations still running, best first, each with its
    /// objective (its replicates' aggregate; `null` where one diverged):
    /// those whose failed replicates exceed `max_failed` rank last.
    pub ranked: Vec<(u32, Option<f64>)>,
    /// How many of `ranked` go on: at the last rung, 1, the winner.
    pub kept: usize,
    /// The configurations with a replicate that failed or diverged by this
    /// rung, and how many did.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub failed: Vec<(u32, usize)>,
}

/// One population's decision at one step: how its live members ranked,
/// and which of them took another's learned state and what settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    pub group: String,
    /// The condition's key, as 16 hex digits (as a rung's).
    pub condition: String,
    /// The steps every member had run.
    pub steps: u32,
    /// The live members, best first, each with its objective over the last
    /// interval (`null` where it could not be read).
    pub ranked: Vec<(u32, Option<f64>)>,
    /// The members that took a parent's learned state, each with the
    /// learned keys' values (in the group's order) it goes on with.
    pub copies: Vec<Copied>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Copied {
    pub member: u32,
    pub parent: u32,
    pub values: Vec<f64>,
}

/// A population's outcome, saved with its members: each member's final
/// error (`null` where it diverged) and the best of them, whose schedule
/// its final trials replay.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trained {
    pub group: String,
    pub condition: String,
    pub best: u32,
    pub errors: Vec<Option<f64>>,
}

/// A population's lineage: each member's settings from step 0 and from
/// each decision on, and whose learned state it took at each decision.
#[derive(Clone, Debug, PartialEq)]
pub struct Lineage {
    /// The decisions' steps, in order.
    pub steps: Vec<u32>,
    /// `values[member][k]`: its settings over interval k (k = 0 before the
    /// first decision).
    pub values: Vec<Vec<Vec<f64>>>,
    /// `parents[member][k]`: whose state it took at decision k (itself
    /// where it took none).
    pub parents: Vec<Vec<u32>>,
}

/// One stretch of a schedule: steps `from`..`to` run with `values`, by the
/// member whose learned state the schedule's member holds then.
#[derive(Clone, Debug, PartialEq)]
pub struct Stretch {
    pub from: u32,
    pub to: u32,
    pub holder: u32,
    pub values: Vec<f64>,
}

impl Lineage {
    /// The lineage of a population whose members start from `first`, made
    /// by `decisions` in step order.
    pub fn of(decisions: &[&Decision], first: Vec<Vec<f64>>) -> Lineage {
        let n = first.len();
        let mut values: Vec<Vec<Vec<f64>>> = first.into_iter().map(|v| vec![v]).collect();
        let mut parents: Vec<Vec<u32>> = vec![Vec::new(); n];
        for d in decisions {
            for m in 0..n {
                let copied = d.copies.iter().find(|c| c.member == m as u32);
                let (parent, now) = match copied {
                    Some(c) => (c.parent, c.values.clone()),
                    None => (m as u32, values[m].last().expect("step 0's").clone()),
                };
                values[m].push(now);
                parents[m].push(parent);
            }
        }
        Lineage {
            steps: decisions.iter().map(|d| d.steps).collect(),
            values,
            parents,
        }
    }

    /// Member `m`'s whole schedule over a run of `steps`: the settings its
    /// learned state ran with over each interval, back through every parent
    /// it took it from.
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

impl Rung {
    /// How a rung names condition `key`: 16 hex digits.
    pub fn condition_of(key: u64) -> String {
        format!("{key:016x}")
    }
}

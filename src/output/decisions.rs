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

impl Rung {
    /// How a rung names condition `key`: 16 hex digits.
    pub fn condition_of(key: u64) -> String {
        format!("{key:016x}")
    }
}

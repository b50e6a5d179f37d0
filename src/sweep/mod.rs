//! Sweep files → validated trials, each with a stable id and seed (MODEL.md §7).

mod expand;
mod file;

pub use file::InputError;

use crate::model::params::{Params, Value};
use crate::model::rng::trial_seed;
use crate::model::tiles::Layout;
use crate::model::Model;
use std::path::Path;

/// The longest run a sweep may ask for: step indices stay exact in f32.
pub const MAX_STEPS: i64 = 1 << 24;
/// The most trials a sweep may hold (a cluster's sweep is far smaller);
/// the memory its expansion takes is checked too.
pub const MAX_TRIALS: u64 = 1 << 32;
/// The most cells a sweep may hold: each keeps its parameters in memory.
pub const MAX_CELLS: u64 = 1 << 24;
/// The most learning-curve bins per trial: a batch holds its curves in memory.
pub const MAX_BINS: i64 = 1 << 16;
/// The longest sweep or group name.
pub const MAX_NAME: usize = 200;

/// How a group makes its cells.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// The Cartesian product of the listed values.
    Grid,
    /// `samples` points drawn from the given distributions.
    Random,
}

#[derive(Clone, Debug)]
pub struct Group {
    pub name: String,
    pub method: Method,
    pub replicates: u32,
    /// The keys this group sets, sorted.
    pub keys: Vec<String>,
}

/// One point of parameter space: every parameter's value, in registry order.
#[derive(Clone, Debug)]
pub struct Cell {
    pub id: u32,
    pub group: usize,
    pub values: Vec<Value>,
    pub params: Params,
}

impl Cell {
    pub fn layout(&self) -> Layout {
        Layout::new(&self.params.tile_resolutions, self.params.tilings)
    }
}

/// One trial: a cell, a replicate, and the seed its randomness is keyed by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Trial {
    pub trial_id: u64,
    pub cell: u32,
    pub replicate: u32,
    pub seed: u64,
}

/// A validated, expanded sweep.
#[derive(Clone, Debug)]
pub struct Sweep {
    pub name: String,
    pub seed: u64,
    pub steps: u32,
    pub bin_steps: u32,
    /// The sweep file's text, kept with the results.
    pub source: String,
    /// Where the text came from (the file's path), for messages.
    pub origin: String,
    pub groups: Vec<Group>,
    pub cells: Vec<Cell>,
    pub trials: Vec<Trial>,
}

impl Sweep {
    /// Reads, validates and expands a sweep file.
    pub fn load(path: &Path) -> Result<Sweep, InputError> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            InputError::new(format!(
                "{}: cannot read the sweep file: {e}",
                path.display()
            ))
        })?;
        Sweep::parse(&text, &path.display().to_string())
    }

    /// Validates and expands sweep text; `origin` names it in messages.
    pub fn parse(text: &str, origin: &str) -> Result<Sweep, InputError> {
        let raw = file::parse(text, origin)?;
        let (groups, cells) = expand::cells(&raw, text, origin)?;
        let total = cells
            .iter()
            .map(|c| groups[c.group].replicates as usize)
            .sum();
        let mut trials = Vec::with_capacity(total);
        for cell in &cells {
            for replicate in 0..groups[cell.group].replicates {
                let trial_id = trials.len() as u64;
                trials.push(Trial {
                    trial_id,
                    cell: cell.id,
                    replicate,
                    seed: trial_seed(raw.seed, trial_id),
                });
            }
        }
        Ok(Sweep {
            name: raw.name,
            seed: raw.seed,
            steps: raw.steps,
            bin_steps: raw.bin_steps,
            source: text.to_string(),
            origin: origin.to_string(),
            groups,
            cells,
            trials,
        })
    }

    /// The model of one of the sweep's trials; this records its calibration run.
    #[inline(always)]
    pub fn model(&self, trial: &Trial) -> Model {
        Model::new(&self.cells[trial.cell as usize].params, trial.seed)
    }

    /// Total trial-steps of the sweep.
    pub fn trial_steps(&self) -> u64 {
        self.trials.len() as u64 * u64::from(self.steps)
    }

    /// Curve bins per trial.
    pub fn bins(&self) -> u32 {
        self.steps.div_ceil(self.bin_steps)
    }
}

//! The CPU reference: the dense method (`dense.rs`, MODEL.md §4 literally),
//! one trial per core at a time. It is the oracle the other backends are
//! checked against.

use super::dense::State;
use super::trial::{self, run_all};
use super::{Backend, TrialOutcome};
use crate::sweep::{Sweep, Trial};

/// The reference backend: trials in parallel across all cores, each dense.
pub struct CpuRef;

impl Backend for CpuRef {
    fn name(&self) -> String {
        "cpu-ref".into()
    }

    fn bytes_per_trial(&self, sweep: &Sweep) -> u64 {
        let features = sweep
            .cells
            .iter()
            .map(|c| c.layout().features)
            .max()
            .unwrap_or(0) as u64;
        // Six weight and trace vectors and the dense x, in f32.
        7 * 4 * features
    }

    fn batch_size(&self, _sweep: &Sweep) -> usize {
        trial::batch_size()
    }

    fn run(
        &self,
        sweep: &Sweep,
        trials: &[Trial],
        progress: &(dyn Fn(u64) + Sync),
    ) -> anyhow::Result<Vec<TrialOutcome>> {
        run_all(sweep, trials, progress, &State::new)
    }
}

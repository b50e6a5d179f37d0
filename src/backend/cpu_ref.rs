//! The CPU reference: the dense method (`dense.rs`, MODEL.md §4 literally),
//! one trial per core at a time. It is the oracle the other backends are
//! checked against.

use super::dense::State;
use super::trial::{self, run_all, Staged};
use super::{Backend, Resident, TrialOutcome};
use crate::model::rules::AnyRule;
use crate::sweep::{Sweep, Trial};

/// The reference backend: trials in parallel across all cores, each dense.
pub struct CpuRef;

impl Backend for CpuRef {
    fn name(&self) -> String {
        "cpu-ref".into()
    }

    fn bytes_per_trial(&self, sweep: &Sweep) -> u64 {
        // Six weight and trace vectors and the dense x, in f32, and the
        // rule's own state.
        sweep
            .cells
            .iter()
            .map(|c| {
                let features = c.layout().features;
                let own = AnyRule::new(&c.params, 1.0).own_len(features);
                (7 * features + own) as u64 * 4
            })
            .max()
            .unwrap_or(0)
    }

    fn batch_size(&self, _sweep: &Sweep) -> usize {
        trial::batch_size()
    }

    fn start<'a>(
        &'a self,
        sweep: &Sweep,
        trials: &[Trial],
    ) -> anyhow::Result<Box<dyn Resident + 'a>> {
        Ok(Box::new(Staged::new(sweep, trials, &State::new)?))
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

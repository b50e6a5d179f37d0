//! The fast CPU backend: the lazy method (`lazy.rs`), one trial per core at
//! a time, in a build for AVX2 where the CPU has it.

use super::lazy::{follow_of, ring_len, Lazy};
use super::trial::{self, run_all, Staged};
use super::{Backend, Resident, TrialOutcome};
use crate::model::rules::AnyRule;
use crate::sweep::{Sweep, Trial};

/// The fast CPU backend: lazy updates, trials in parallel across all cores.
pub struct Cpu {
    pub cutoff: f64,
}

impl Backend for Cpu {
    fn name(&self) -> String {
        "cpu".into()
    }

    fn bytes_per_trial(&self, sweep: &Sweep) -> u64 {
        sweep
            .cells
            .iter()
            .map(|c| {
                let k = follow_of(&c.params, self.cutoff, sweep.steps);
                Lazy::bytes(&c.layout(), ring_len(k), &AnyRule::new(&c.params, 1.0))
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
        let (cutoff, steps) = (self.cutoff, sweep.steps);
        Ok(Box::new(Staged::new(sweep, trials, &|m| {
            Lazy::new(m, cutoff, steps)
        })?))
    }

    fn run(
        &self,
        sweep: &Sweep,
        trials: &[Trial],
        progress: &(dyn Fn(u64) + Sync),
    ) -> anyhow::Result<Vec<TrialOutcome>> {
        run_all(sweep, trials, progress, &|m| {
            Lazy::new(m, self.cutoff, sweep.steps)
        })
    }
}

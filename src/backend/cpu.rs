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

    fn trace_cutoff(&self) -> Option<f64> {
        Some(self.cutoff)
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
        self.staged(sweep, trials, std::convert::identity)
    }

    fn run(
        &self,
        sweep: &Sweep,
        trials: &[Trial],
        progress: &(dyn Fn(u64) + Sync),
    ) -> anyhow::Result<Vec<TrialOutcome>> {
        self.run_as(sweep, trials, progress, std::convert::identity)
    }
}

impl Cpu {
    /// `start` with each trial's state made by `wrap` from its `Lazy`.
    fn staged<'a, S: trial::Stepper + Send + 'a>(
        &self,
        sweep: &Sweep,
        trials: &[Trial],
        wrap: fn(Lazy) -> S,
    ) -> anyhow::Result<Box<dyn Resident + 'a>> {
        let (cutoff, steps) = (self.cutoff, sweep.steps);
        Ok(Box::new(Staged::new(sweep, trials, &|m| {
            wrap(Lazy::new(m, cutoff, steps))
        })?))
    }

    /// `run` likewise.
    fn run_as<S: trial::Stepper>(
        &self,
        sweep: &Sweep,
        trials: &[Trial],
        progress: &(dyn Fn(u64) + Sync),
        wrap: fn(Lazy) -> S,
    ) -> anyhow::Result<Vec<TrialOutcome>> {
        run_all(sweep, trials, progress, &|m| {
            wrap(Lazy::new(m, self.cutoff, sweep.steps))
        })
    }
}

/// A trial of the fast CPU backend stepped with its multiply-adds fused, as
/// a GPU driver may fuse them (`model::fused`; `hfsweep check --fused`).
#[cfg(feature = "fused")]
pub struct Fused<S>(pub S);

#[cfg(feature = "fused")]
impl<S: std::borrow::BorrowMut<Lazy>> trial::Stepper for Fused<S> {
    fn step(&mut self, model: &crate::model::Model, t: u32) -> Option<super::StepReport> {
        crate::model::fused::within(|| trial::Stepper::step(self.0.borrow_mut(), model, t))
    }

    fn weights_finite(&mut self, model: &crate::model::Model) -> bool {
        crate::model::fused::within(|| trial::Stepper::weights_finite(self.0.borrow_mut(), model))
    }
}

/// The fast CPU backend with every trial `Fused`.
#[cfg(feature = "fused")]
pub struct FusedCpu(pub Cpu);

#[cfg(feature = "fused")]
impl Backend for FusedCpu {
    fn name(&self) -> String {
        "cpu (multiply-adds fused)".into()
    }

    fn trace_cutoff(&self) -> Option<f64> {
        self.0.trace_cutoff()
    }

    fn bytes_per_trial(&self, sweep: &Sweep) -> u64 {
        self.0.bytes_per_trial(sweep)
    }

    fn batch_size(&self, sweep: &Sweep) -> usize {
        self.0.batch_size(sweep)
    }

    fn start<'a>(
        &'a self,
        sweep: &Sweep,
        trials: &[Trial],
    ) -> anyhow::Result<Box<dyn Resident + 'a>> {
        self.0.staged(sweep, trials, Fused)
    }

    fn run(
        &self,
        sweep: &Sweep,
        trials: &[Trial],
        progress: &(dyn Fn(u64) + Sync),
    ) -> anyhow::Result<Vec<TrialOutcome>> {
        self.0.run_as(sweep, trials, progress, Fused)
    }
}

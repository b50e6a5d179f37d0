//! Backends step trials of a sweep and return what each trial reports (MODEL.md §6).

pub mod cpu_ref;
mod ftz;
mod record;

pub use record::{Bin, Recorder, TrialOutcome};

use crate::sweep::{Sweep, Trial};

/// A way of running trials. Backends know nothing of files: they take trials
/// and give back outcomes in the same order.
pub trait Backend: Sync {
    /// What the `backend` column and the run's messages call this backend.
    fn name(&self) -> String;

    /// Bytes of state one trial of `sweep` needs while it runs.
    fn bytes_per_trial(&self, sweep: &Sweep) -> u64;

    /// How many trials to run between two writes of results.
    fn batch_size(&self, sweep: &Sweep) -> usize;

    /// Runs `trials` to the end; `progress` is called with counts of steps done.
    fn run(
        &self,
        sweep: &Sweep,
        trials: &[Trial],
        progress: &(dyn Fn(u64) + Sync),
    ) -> anyhow::Result<Vec<TrialOutcome>>;
}

/// The `--backend` choices.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Choice {
    /// The best GPU adapter, else the fast CPU backend.
    Auto,
    /// A GPU through wgpu.
    Gpu,
    /// The fast CPU backend.
    Cpu,
    /// The dense CPU reference (the oracle; slow).
    CpuRef,
}

/// The backend for a choice, with a line for standard error saying what was picked and why.
pub fn select(choice: Choice) -> Result<(Box<dyn Backend>, String), crate::sweep::InputError> {
    match choice {
        Choice::Gpu => Err(crate::sweep::InputError::new(
            "--backend gpu: this version of hfsweep has no GPU backend yet; use --backend cpu (or auto)",
        )),
        Choice::Auto => Ok((Box::new(cpu_ref::CpuRef), "backend: cpu (no GPU backend in this version; the fast CPU backend is the reference for now)".into())),
        Choice::Cpu => Ok((Box::new(cpu_ref::CpuRef), "backend: cpu (the fast CPU backend is the reference for now)".into())),
        Choice::CpuRef => Ok((Box::new(cpu_ref::CpuRef), "backend: cpu-ref".into())),
    }
}

//! Backends step trials of a sweep and return what each trial reports (MODEL.md §6).

pub mod cpu_ref;
mod ftz;
pub mod gpu;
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

/// Where and how to run on a GPU.
#[derive(Clone, Debug, Default)]
pub struct GpuOptions {
    /// Part of the adapter's name to choose it by.
    pub adapter: Option<String>,
    /// The most bytes a batch may allocate on the GPU.
    pub memory: Option<u64>,
}

/// The backend for a choice, with a line for standard error saying what was
/// picked and why. `auto` takes a hardware GPU when there is one and the CPU
/// otherwise: a software adapter is slower than the CPU backend.
pub fn select(choice: Choice, gpu: &GpuOptions) -> anyhow::Result<(Box<dyn Backend>, String)> {
    let open = || gpu::Gpu::new(gpu.adapter.as_deref(), gpu.memory);
    match choice {
        Choice::Gpu => {
            let g = open()?;
            let line = format!("backend: {}", g.adapter_name());
            Ok((Box::new(g), line))
        }
        Choice::Auto => {
            let hardware = gpu::adapters().iter().any(|a| a.hardware);
            if hardware || gpu.adapter.is_some() {
                if let Ok(g) = open() {
                    let line = format!(
                        "backend: {} (auto: a GPU adapter was found)",
                        g.adapter_name()
                    );
                    return Ok((Box::new(g), line));
                }
            }
            Ok((Box::new(cpu_ref::CpuRef), "backend: cpu (auto: no hardware GPU adapter; the fast CPU backend is the reference for now)".into()))
        }
        Choice::Cpu => Ok((
            Box::new(cpu_ref::CpuRef),
            "backend: cpu (the fast CPU backend is the reference for now)".into(),
        )),
        Choice::CpuRef => Ok((Box::new(cpu_ref::CpuRef), "backend: cpu-ref".into())),
    }
}

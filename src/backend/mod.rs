//! Backends step trials of a sweep and return what each trial reports (MODEL.md §6).

pub mod cpu;
pub mod cpu_ref;
pub mod dense;
mod ftz;
pub mod gpu;
pub mod isa;
pub mod lazy;
pub mod trial;

pub use crate::model::record::{
    final_from, Accumulate, Bin, Recorder, StepReport, TrialOutcome, COLUMNS,
};

use crate::sweep::{Sweep, Trial};

/// A backend's failure during a run, with what its user can do about the
/// run's results; a caller that writes no results (`plan`) shows `what` alone.
#[derive(Debug, thiserror::Error)]
#[error("{what}; {advice}")]
pub struct Failed {
    pub what: String,
    pub advice: &'static str,
}
use std::ops::ControlFlow;

/// What a run does with each batch's outcomes, in order, as the batch ends:
/// `Break` stops the run before the next batch.
pub type Sink<'a> = dyn FnMut(&[Trial], Vec<TrialOutcome>) -> anyhow::Result<ControlFlow<()>> + 'a;

/// Where a run's time went, summed over its batches, for `bench`: the
/// backend's phases, and `write`, which the run adds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Phases {
    /// Batches run.
    pub batches: u32,
    /// Building the trials' models (each a calibration run and a PCA).
    pub calibrate: f64,
    /// Creating and filling the device's buffers.
    pub upload: f64,
    /// Encoding and submitting the device's work (where a software adapter
    /// may do the work itself).
    pub submit: f64,
    /// The host blocked on the device.
    pub wait: f64,
    /// Reading outcomes back.
    pub read_back: f64,
    /// Writing Parquet parts and the manifest.
    pub write: f64,
    /// The device without work before the first batch: its models and
    /// upload, which nothing can overlap.
    pub start: f64,
    /// The device without work between two batches: the host's stall,
    /// whatever it was doing.
    pub stall: f64,
    /// Time the device spent in the kernels, from timestamp queries where
    /// the adapter has them.
    pub device: Option<f64>,
    /// Time the device had work queued, as the host saw it.
    pub busy: f64,
}

/// A batch of trials resident in a backend, stepped in stages: advanced to
/// a step, its curves so far read, some trials stopped, the rest continued.
/// Every stage gives the outcomes an uninterrupted run gives (the contract
/// suite checks it on every backend).
pub trait Resident {
    /// Runs every trial still running up to step `to` (at most the sweep's steps).
    fn advance(&mut self, to: u32, progress: &(dyn Fn(u64) + Sync)) -> anyhow::Result<()>;
    /// Each trial's outcome so far: its bins (the last one partial if the
    /// step is inside a bin), no final error unless it diverged.
    fn so_far(&self) -> anyhow::Result<Vec<TrialOutcome>>;
    /// Stops `trials` (indices into the batch): they step no more, and end
    /// with what they ran, not diverged and with no final error.
    fn stop(&mut self, trials: &[usize]) -> anyhow::Result<()>;
    /// Each trial's outcome: as a whole run gives it for a trial that ran
    /// every step, as `so_far` for one stopped.
    fn finish(self: Box<Self>) -> anyhow::Result<Vec<TrialOutcome>>;

    /// Population-based training's exploit, between two steps: each trial
    /// `to` takes trial `from`'s learned state (`Stepper::take_learned`),
    /// or keeps its own, and goes on under `params`. A trial that diverged
    /// or stopped is left as it is, and is no trial's `from`.
    fn exploit(&mut self, copies: &[Exploit]) -> anyhow::Result<()>;
}

/// One member's exploit at a decision (`Resident::exploit`): it takes
/// `from`'s learned state (none: it keeps its own) and goes on under `params`.
#[derive(Clone, Debug)]
pub struct Exploit {
    pub to: usize,
    pub from: Option<usize>,
    pub params: crate::model::params::Params,
}

impl Exploit {
    /// The trial whose settings `to`'s learned state was made under, once
    /// the exploit is done: its parent's, or its own; an error where the
    /// parent is `to` itself or not running (`live`).
    pub fn made_under(&self, live: impl Fn(usize) -> bool) -> anyhow::Result<usize> {
        match self.from {
            Some(from) => {
                anyhow::ensure!(
                    from != self.to && live(from),
                    "an exploit of trial {} from {from} of a batch, not running",
                    self.to
                );
                Ok(from)
            }
            None => Ok(self.to),
        }
    }
}

/// A way of running trials. Backends know nothing of files: they take trials
/// and give back outcomes in the same order.
pub trait Backend: Sync {
    /// What the `backend` column and the run's messages call this backend.
    fn name(&self) -> String;

    /// The name, and for a GPU whether its adapter is hardware or software,
    /// for messages and tables.
    fn label(&self) -> String {
        self.name()
    }

    /// The lazy method's trace cutoff, where this backend's results depend
    /// on it (each part records it, and a resume keeps it); none for the
    /// dense reference.
    fn trace_cutoff(&self) -> Option<f64> {
        None
    }

    /// Bytes of state one trial of `sweep` needs while it runs.
    fn bytes_per_trial(&self, sweep: &Sweep) -> u64;

    /// How many trials to run between two writes of results.
    fn batch_size(&self, sweep: &Sweep) -> usize;

    /// Whether a batch's trial states live in this machine's memory, as on
    /// the CPU, rather than on a device whose limits `check_fits` checks.
    fn states_in_host_memory(&self) -> bool {
        true
    }

    /// The most bytes of trial states the device may hold at once, for a
    /// backend whose states are not in host memory.
    fn device_budget(&self) -> Option<u64> {
        None
    }

    /// Why `sweep` cannot run here even one trial at a time, if it cannot.
    fn check_fits(&self, _sweep: &Sweep) -> Result<(), String> {
        Ok(())
    }

    /// `trials` at their start, resident for staged runs (one batch: at most
    /// `batch_size` trials, all of one tile layout on the GPU).
    fn start<'a>(
        &'a self,
        sweep: &Sweep,
        trials: &[Trial],
    ) -> anyhow::Result<Box<dyn Resident + 'a>>;

    /// Runs `trials` to the end; `progress` is called with counts of steps done.
    fn run(
        &self,
        sweep: &Sweep,
        trials: &[Trial],
        progress: &(dyn Fn(u64) + Sync),
    ) -> anyhow::Result<Vec<TrialOutcome>>;

    /// Runs `trials` `batch` at a time, handing each batch's outcomes to
    /// `sink` in order. A backend that can prepare a batch while another
    /// runs does so where `overlap` allows.
    fn run_batches(
        &self,
        sweep: &Sweep,
        trials: &[Trial],
        batch: usize,
        _overlap: bool,
        progress: &(dyn Fn(u64) + Sync),
        sink: &mut Sink,
    ) -> anyhow::Result<()> {
        for chunk in trials.chunks(batch.max(1)) {
            if sink(chunk, self.run(sweep, chunk, progress)?)?.is_break() {
                break;
            }
        }
        Ok(())
    }

    /// Where the runs since the last call spent their time, for backends
    /// that measure it.
    fn take_phases(&self) -> Option<Phases> {
        None
    }
}

/// A backend's outcomes for `trials`, run in its own batch sizes.
pub fn run_in_batches(
    backend: &dyn Backend,
    sweep: &Sweep,
    trials: &[Trial],
) -> anyhow::Result<Vec<TrialOutcome>> {
    let mut out = Vec::with_capacity(trials.len());
    for batch in trials.chunks(backend.batch_size(sweep).max(1)) {
        out.extend(backend.run(sweep, batch, &|_| ())?);
    }
    Ok(out)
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

/// How to run: the GPU to use and the fast CPU backend's truncation.
#[derive(Clone, Debug)]
pub struct Options {
    /// Part of the adapter's name to choose it by.
    pub adapter: Option<String>,
    /// The most bytes a batch may allocate on the GPU.
    pub memory: Option<u64>,
    /// The fast CPU backend's trace cutoff (see `cpu`).
    pub cutoff: f64,
    /// Invocations per GPU workgroup.
    pub workgroup: u32,
}

impl Options {
    /// Whether these options would have `auto` take a GPU: a hardware
    /// adapter is found, or one is named by --adapter (a software adapter is
    /// slower than the CPU, so it runs only when asked for).
    pub fn hardware_gpu(&self) -> bool {
        self.adapter.is_some() || gpu::adapters().iter().any(|a| a.hardware)
    }

    /// The GPU these options choose, with their trace cutoff for its lazy
    /// kernel and their workgroup size.
    pub fn open_gpu(&self) -> anyhow::Result<gpu::Gpu> {
        gpu::Gpu::new(self.adapter.as_deref(), self.memory)?
            .with_cutoff(self.cutoff)
            .with_workgroup(self.workgroup)
    }
}

impl Default for Options {
    fn default() -> Options {
        Options {
            adapter: None,
            memory: None,
            cutoff: lazy::DEFAULT_CUTOFF,
            workgroup: gpu::WORKGROUP,
        }
    }
}

/// The backend for a choice, with a line for standard error saying what was
/// picked and why. `auto` takes a hardware GPU when there is one and the fast
/// CPU backend otherwise: a software adapter is slower than the CPU.
pub fn select(choice: Choice, options: &Options) -> anyhow::Result<(Box<dyn Backend>, String)> {
    let open = || options.open_gpu();
    // The CPU backends' path, refused here, before any work, if
    // HFSWEEP_CPU_ISA names one this CPU cannot run.
    let isa = || {
        isa::Isa::chosen()
            .map(isa::Isa::name)
            .map_err(anyhow::Error::msg)
    };
    let cpu = || {
        Box::new(cpu::Cpu {
            cutoff: options.cutoff,
        })
    };
    match choice {
        Choice::Gpu => {
            let g = open()?;
            let line = format!("backend: {}", g.label());
            Ok((Box::new(g), line))
        }
        Choice::Auto => {
            // A scheduler's binding decides, unless --adapter chooses: its
            // GPU, or the CPU where it binds none; a GPU it names but wgpu
            // lacks is an error.
            let bound = match options.adapter {
                Some(_) => Vec::new(),
                None => gpu::bound()?,
            };
            match bound.first() {
                Some(b) if b.first.is_none() => {
                    let why = format!("{}={} binds no GPU", b.variable, b.value);
                    return Ok((cpu(), format!("backend: cpu, {} (auto: {why})", isa()?)));
                }
                Some(_) => {
                    let g = open()?;
                    let line = format!(
                        "backend: {} (auto: a scheduler bound this task to a GPU)",
                        g.label()
                    );
                    return Ok((Box::new(g), line));
                }
                None => {}
            }
            if options.hardware_gpu() {
                if let Ok(g) = open() {
                    let line = format!("backend: {} (auto: a GPU adapter was found)", g.label());
                    return Ok((Box::new(g), line));
                }
            }
            let line = format!("backend: cpu, {} (auto: no hardware GPU adapter)", isa()?);
            Ok((cpu(), line))
        }
        Choice::Cpu => Ok((cpu(), format!("backend: cpu, {}", isa()?))),
        Choice::CpuRef => Ok((
            Box::new(cpu_ref::CpuRef),
            format!("backend: cpu-ref, {}", isa()?),
        )),
    }
}

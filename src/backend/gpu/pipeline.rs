//! The GPU as a backend, and a run's batches through it one after another,
//! with the host's work beside the device's: while one batch runs, another
//! thread builds the next batch's models (each trial's calibration run and
//! PCA), and the run's writer writes the last; the device waits only for an
//! upload and a read-back between batches.

use super::buffers::one_layout;
use super::{Batch, Gpu};
use crate::backend::{Backend, Phases, Resident, Sink, TrialOutcome};
use crate::model::Model;
use crate::sweep::{Sweep, Trial};
use rayon::prelude::*;
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// One of the device's batches: trials of one part that share a tile layout
/// and a rule, as indices into the part, and their K.
struct Unit {
    part: usize,
    follow: u32,
    members: Vec<usize>,
}

/// A batch resident on the device, stepped in stages.
struct Staged<'a> {
    gpu: &'a Gpu,
    batch: Batch,
    /// Its trials' models, as population-based training changes them.
    models: Vec<Model>,
    t: u32,
    steps: u32,
    bin_steps: u32,
}

impl Staged<'_> {
    fn outcomes(&self) -> anyhow::Result<Vec<TrialOutcome>> {
        let back = self.gpu.read_back(&self.batch)?;
        Ok(back.outcomes(&self.models, self.steps, self.bin_steps))
    }
}

impl Resident for Staged<'_> {
    fn advance(&mut self, to: u32, progress: &(dyn Fn(u64) + Sync)) -> anyhow::Result<()> {
        let to = to.min(self.steps);
        if to > self.t {
            self.gpu.advance(&mut self.batch, to, progress)?;
            self.t = to;
        }
        Ok(())
    }

    fn so_far(&self) -> anyhow::Result<Vec<TrialOutcome>> {
        self.outcomes()
    }

    fn stop(&mut self, trials: &[usize]) -> anyhow::Result<()> {
        self.gpu.halt(&self.batch, trials)
    }

    fn finish(self: Box<Self>) -> anyhow::Result<Vec<TrialOutcome>> {
        self.outcomes()
    }

    fn exploit(&mut self, copies: &[crate::backend::Exploit]) -> anyhow::Result<()> {
        self.gpu
            .exploit(&self.batch, &mut self.models, self.t, copies)
    }
}

/// Cancels the model builder when the run's loop ends, however it ends:
/// the builder drops the batch it is building, and the dropped receiver
/// stops it from starting another.
struct Cancel<'a>(&'a AtomicBool);

impl Drop for Cancel<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// Runs trials in parts of `batch` trials, handing each part's outcomes to
/// the run in order.
impl Backend for Gpu {
    fn name(&self) -> String {
        self.adapter_name()
    }

    fn trace_cutoff(&self) -> Option<f64> {
        Some(self.cutoff())
    }

    fn label(&self) -> String {
        let kind = if self.is_software() {
            "software adapter"
        } else {
            "hardware adapter"
        };
        let bound = self
            .bound
            .as_ref()
            .map_or(String::new(), |b| format!(", {b}"));
        format!(
            "{} ({kind}, workgroup {}{bound})",
            self.adapter_name(),
            self.kernels.workgroup
        )
    }

    fn bytes_per_trial(&self, sweep: &Sweep) -> u64 {
        self.groups(sweep, &sweep.trials)
            .iter()
            .map(|g| g.bytes_per_trial(sweep.bins()))
            .max()
            .unwrap_or(0)
    }

    fn states_in_host_memory(&self) -> bool {
        false
    }

    fn device_budget(&self) -> Option<u64> {
        Some(self.memory_budget)
    }

    fn check_fits(&self, sweep: &Sweep) -> Result<(), String> {
        for group in self.groups(sweep, &sweep.trials) {
            let (layout, per_trial) = (&group.layout, group.bytes_per_trial(sweep.bins()));
            let records =
                std::mem::size_of::<crate::backend::lazy::Record>() as u64 * layout.features as u64;
            let binding = self.binding_limit();
            if records > binding {
                return Err(format!(
                    "one trial's {} features need a {} buffer, more than {} allows in one binding ({}); use fewer tile_resolutions or tilings, or --backend cpu",
                    layout.features,
                    crate::memory::bytes(records),
                    self.info.name,
                    crate::memory::bytes(binding)
                ));
            }
            if per_trial > self.memory_budget {
                return Err(format!(
                    "one trial needs {} on the GPU but the budget is {}; raise --gpu-memory or use --backend cpu",
                    crate::memory::bytes(per_trial),
                    crate::memory::bytes(self.memory_budget)
                ));
            }
        }
        Ok(())
    }

    fn batch_size(&self, sweep: &Sweep) -> usize {
        self.groups(sweep, &sweep.trials)
            .iter()
            .map(|g| self.max_lazy_batch(g, sweep.bins()))
            .min()
            .unwrap_or(1)
    }

    fn start<'a>(
        &'a self,
        sweep: &Sweep,
        trials: &[Trial],
    ) -> anyhow::Result<Box<dyn Resident + 'a>> {
        let models: Vec<Model> = trials.par_iter().map(|t| sweep.model(t)).collect();
        let follow = self.follow(sweep, one_layout(&models)?);
        let batch = self.upload_lazy(&models, sweep.steps, sweep.bin_steps, follow)?;
        Ok(Box::new(Staged {
            gpu: self,
            batch,
            models,
            t: 0,
            steps: sweep.steps,
            bin_steps: sweep.bin_steps,
        }))
    }

    fn run(
        &self,
        sweep: &Sweep,
        trials: &[Trial],
        progress: &(dyn Fn(u64) + Sync),
    ) -> anyhow::Result<Vec<TrialOutcome>> {
        let mut out = Vec::new();
        self.run_batches(sweep, trials, trials.len(), true, progress, &mut |_, o| {
            out = o;
            Ok(ControlFlow::Continue(()))
        })?;
        Ok(out)
    }

    /// Each part's trials are grouped by tile layout (it sets the buffers'
    /// shapes) into the device's batches; with `overlap`, each batch's models
    /// are built while the one before runs.
    fn run_batches(
        &self,
        sweep: &Sweep,
        trials: &[Trial],
        batch: usize,
        overlap: bool,
        progress: &(dyn Fn(u64) + Sync),
        sink: &mut Sink,
    ) -> anyhow::Result<()> {
        let parts: Vec<&[Trial]> = trials.chunks(batch.max(1)).collect();
        let units = self.units(sweep, &parts);
        // Set when the run ends early, so that the batch being built is dropped.
        let cancelled = AtomicBool::new(false);
        let models = |unit: &Unit| -> Option<(Vec<Model>, f64)> {
            let began = Instant::now();
            let part = parts[unit.part];
            let models = unit
                .members
                .par_iter()
                .map(|&i| (!cancelled.load(Ordering::Relaxed)).then(|| sweep.model(&part[i])))
                .collect::<Option<Vec<Model>>>()?;
            Some((models, began.elapsed().as_secs_f64()))
        };
        std::thread::scope(|s| {
            let _cancel = Cancel(&cancelled);
            // One batch's models ahead: the thread blocks until this one takes them.
            let (tx, ahead) = std::sync::mpsc::sync_channel(0);
            if overlap {
                let (units, models) = (&units, &models);
                s.spawn(move || {
                    for unit in units {
                        let Some(built) = models(unit) else { break };
                        if tx.send(built).is_err() {
                            break;
                        }
                    }
                });
            }
            let mut outcomes: Vec<Option<TrialOutcome>> = Vec::new();
            // Since when the device has had nothing to do.
            let mut idle = Instant::now();
            for (k, unit) in units.iter().enumerate() {
                let part = parts[unit.part];
                outcomes.resize(part.len(), None);
                let (models, calibrate) = if overlap {
                    ahead.recv().expect("the model builder sends every batch")
                } else {
                    models(unit).expect("not cancelled")
                };
                self.add_phases(|p| p.calibrate += calibrate);
                let done =
                    self.run_unit(sweep, &models, unit.follow, k == 0, progress, &mut idle)?;
                for (&i, o) in unit.members.iter().zip(done) {
                    outcomes[i] = Some(o);
                }
                let part_done = units.get(k + 1).is_none_or(|next| next.part != unit.part);
                if part_done {
                    let done = outcomes
                        .drain(..)
                        .map(|o| o.expect("every trial of the part ran"))
                        .collect();
                    if sink(part, done)?.is_break() {
                        break;
                    }
                }
            }
            Ok(())
        })
    }

    fn take_phases(&self) -> Option<Phases> {
        Some(std::mem::take(
            &mut *self.phases.lock().expect("not poisoned"),
        ))
    }
}

impl Gpu {
    /// The device's batches: each part's trials grouped by tile layout and
    /// rule, each group cut to what the device holds at once.
    fn units(&self, sweep: &Sweep, parts: &[&[Trial]]) -> Vec<Unit> {
        let mut units = Vec::new();
        for (part, trials) in parts.iter().enumerate() {
            for group in self.groups(sweep, trials) {
                for chunk in group
                    .members
                    .chunks(self.max_lazy_batch(&group, sweep.bins()))
                {
                    units.push(Unit {
                        part,
                        follow: group.follow,
                        members: chunk.to_vec(),
                    });
                }
            }
        }
        units
    }

    /// One batch uploaded, run to the end and read back. `idle` says since
    /// when the device has had nothing to do (the start's wait, or a stall,
    /// until this batch is uploaded), and is set to when it next has nothing.
    fn run_unit(
        &self,
        sweep: &Sweep,
        models: &[Model],
        follow: u32,
        first: bool,
        progress: &(dyn Fn(u64) + Sync),
        idle: &mut Instant,
    ) -> anyhow::Result<Vec<TrialOutcome>> {
        let began = Instant::now();
        let mut batch = self.upload_lazy(models, sweep.steps, sweep.bin_steps, follow)?;
        let upload = began.elapsed().as_secs_f64();
        let waited = idle.elapsed().as_secs_f64();
        self.add_phases(|p| *if first { &mut p.start } else { &mut p.stall } += waited);
        self.advance(&mut batch, sweep.steps, progress)?;
        *idle = Instant::now();
        let back = self.read_back(&batch)?;
        let done = back.outcomes(models, sweep.steps, sweep.bin_steps);
        let read_back = idle.elapsed().as_secs_f64();
        self.add_phases(|p| {
            p.upload += upload;
            p.read_back += read_back;
            p.batches += 1;
        });
        Ok(done)
    }
}

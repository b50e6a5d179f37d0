//! What comes back from a batch: its state, its curve sums and each
//! trial's outcome.

use super::layout::TrialState;
use super::{Batch, Gpu};
use crate::backend::{Bin, TrialOutcome, COLUMNS};
use crate::model::record::final_from;
use crate::model::record::BIN_FIELDS;
use crate::model::Model;
use anyhow::Context as _;

/// What a batch reads back: each trial's state, curve sums and, where the
/// batch records its feedback, path.
pub struct Readback {
    pub states: Vec<TrialState>,
    pub bins: Vec<f32>,
    pub paths: Vec<f32>,
}

impl Readback {
    /// Each trial's outcome (`outcome`), in batch order, with its path
    /// where its model records its feedback.
    pub fn outcomes(&self, models: &[Model], steps: u32, bin_steps: u32) -> Vec<TrialOutcome> {
        let trials = self.states.len().max(1);
        let (per_trial, per_path) = (self.bins.len() / trials, self.paths.len() / trials);
        self.states
            .iter()
            .zip(models)
            .enumerate()
            .map(|(k, (state, model))| {
                let sums = &self.bins[k * per_trial..][..per_trial];
                let mut o = outcome(state, sums, steps, bin_steps);
                if model.records && per_path > 0 {
                    let path = &self.paths[k * per_path..][..2 * o.steps_run as usize];
                    o.path = Some(path.chunks(2).map(|p| [p[0], p[1]]).collect());
                }
                o
            })
            .collect()
    }
}

impl Gpu {
    /// Reads a buffer back through one staging buffer.
    pub(super) fn read<T: bytemuck::Pod>(&self, buffer: &wgpu::Buffer) -> anyhow::Result<Vec<T>> {
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: buffer.size(),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = self.device.create_command_encoder(&Default::default());
        encoder.copy_buffer_to_buffer(buffer, 0, &staging, 0, buffer.size());
        self.queue.submit([encoder.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .context("waiting for the GPU")?;
        rx.recv()
            .context("the GPU dropped a readback")?
            .context("mapping a readback buffer")?;
        let data = bytemuck::cast_slice(
            &staging
                .get_mapped_range(..)
                .context("reading a mapped buffer")?,
        )
        .to_vec();
        staging.unmap();
        Ok(data)
    }

    /// The batch's scalar state and curve sums.
    pub fn read_back(&self, batch: &Batch) -> anyhow::Result<Readback> {
        let c = &batch.config;
        let (at, len) = (
            (c.rule_stride + c.past_stride) as usize,
            BIN_FIELDS * c.bins as usize,
        );
        let floats = self.read_floats(batch)?;
        let region = |at: usize, len: usize| -> Vec<f32> {
            floats
                .chunks(c.float_stride as usize)
                .flat_map(|f| &f[at..][..len])
                .copied()
                .collect()
        };
        Ok(Readback {
            states: self.read(&batch.state)?,
            bins: region(at, len),
            paths: region(at + len, c.path_stride as usize),
        })
    }

    /// The batch's `floats`, `config.float_stride` a trial, its trials' only.
    pub(super) fn read_floats(&self, batch: &Batch) -> anyhow::Result<Vec<f32>> {
        let mut all: Vec<f32> = self.read(&batch.floats)?;
        all.truncate(batch.config.trials as usize * batch.config.float_stride as usize);
        Ok(all)
    }

    /// Stops `trials` of the batch that still run (`Resident::stop`): the
    /// kernels step a trial only while its `stopped` is 0.
    pub fn halt(&self, batch: &Batch, trials: &[usize]) -> anyhow::Result<()> {
        let states: Vec<TrialState> = self.read(&batch.state)?;
        let size = std::mem::size_of::<TrialState>() as u64;
        let at = std::mem::offset_of!(TrialState, stopped) as u64;
        for &i in trials.iter().filter(|&&i| states[i].stopped == 0) {
            let offset = i as u64 * size + at;
            self.queue
                .write_buffer(&batch.state, offset, bytemuck::bytes_of(&HALTED));
        }
        self.queue.submit([]);
        Ok(())
    }

    /// The batch's dense vectors, trial by trial in the order of `layout::vectors`.
    pub fn read_vectors(&self, batch: &Batch) -> anyhow::Result<Vec<f32>> {
        self.read(&batch.vecs)
    }

    /// Each trial's own state for its rule (`len` floats of its stride).
    pub fn read_own(
        &self,
        batch: &Batch,
        len: impl Fn(usize) -> usize,
    ) -> anyhow::Result<Vec<Vec<f32>>> {
        Ok(self
            .read_floats(batch)?
            .chunks(batch.config.float_stride as usize)
            .enumerate()
            .map(|(k, f)| f[..len(k)].to_vec())
            .collect())
    }
}

/// `TrialState::stopped` of a trial the host stopped (`Resident::stop`);
/// 1 is a trial that diverged.
pub const HALTED: u32 = 2;

/// A trial's outcome from its read-back state and curve sums (MODEL.md §6):
/// a final error only for a trial that ran every step.
pub fn outcome(state: &TrialState, sums: &[f32], steps: u32, bin_steps: u32) -> TrialOutcome {
    let diverged = state.stopped == 1 || state.weights_bad != 0;
    let bins = sums
        .chunks(BIN_FIELDS)
        .enumerate()
        .filter(|(_, s)| s[COLUMNS.len()] > 0.0)
        .map(|(b, s)| {
            let steps = s[COLUMNS.len()];
            let sums: Vec<f64> = s[..COLUMNS.len()].iter().map(|&x| f64::from(x)).collect();
            Bin::from_sums(b as u32 * bin_steps + steps as u32, &sums, f64::from(steps))
        })
        .collect();
    let final_steps = steps - final_from(steps);
    TrialOutcome {
        final_error: (!diverged && state.steps_run == steps)
            .then(|| f64::from(state.final_sum) / f64::from(final_steps)),
        diverged,
        steps_run: state.steps_run,
        bins,
        path: None,
    }
}

//! A batch's buffers: the trials' state laid out as the shaders read it,
//! uploaded, and bound in windows that each fit one binding.

use super::bindings;
use super::dispatch::{self, Pace, Timing};
use super::layout::{self, Config, TrialParams, TrialState, MAX_RESOLUTIONS};
use super::{Batch, Gpu, Kernel};
use crate::backend::dense::State;
use crate::model::feedback::HISTORY;
use crate::model::record::final_from;
use crate::model::record::BIN_FIELDS;
use crate::model::tiles::Layout;
use crate::model::Model;
use anyhow::bail;
use wgpu::util::DeviceExt;

/// Every other buffer's: bound as storage, written at upload, read back.
pub(super) const STORAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE
    .union(wgpu::BufferUsages::COPY_SRC)
    .union(wgpu::BufferUsages::COPY_DST);
/// The config's: a uniform, which each dispatch's copy replaces.
pub(super) const UNIFORM: wgpu::BufferUsages =
    wgpu::BufferUsages::UNIFORM.union(wgpu::BufferUsages::COPY_DST);

/// Trials' state at step `t`, ready to upload.
pub struct Initial {
    pub t: u32,
    pub scalars: Vec<TrialState>,
    /// Per trial, the active features of s_t, twice (s_t and room for s_{t+1}).
    pub active: Vec<u32>,
    /// The dense vectors, trial by trial in the order of `layout::vectors`.
    pub vectors: Vec<f32>,
    /// The rules' own states, trial by trial (`own_states`).
    pub own: Strided,
    /// The trainers' past angles, trial by trial (`past_states`).
    pub past: Strided,
}

/// Per-trial floats laid end to end, `stride` a trial: the rules' own
/// states and the trainers' past angles, which `floats_of` lays side by
/// side in each trial's share of `floats`.
pub struct Strided {
    pub values: Vec<f32>,
    pub stride: usize,
}

impl Initial {
    /// CPU reference states, all after `t` steps.
    pub fn from_states(models: &[Model], states: &[State], t: u32) -> Initial {
        let own = own_states(states.iter().map(|s| &s.own[..]));
        let past = past_states(models, states.iter().map(|s| s.trainer.past));
        Initial {
            t,
            scalars: states
                .iter()
                .map(|s| TrialState::new(s.theta, s.human, &s.trainer, s.smoothed, t))
                .collect(),
            active: states
                .iter()
                .flat_map(|s| s.active.iter().chain(&s.active).copied())
                .collect(),
            vectors: states
                .iter()
                .flat_map(|s| layout::vectors(s).into_iter().flatten().copied())
                .collect(),
            own,
            past,
        }
    }
}

/// Trials' past angles, `HISTORY` floats each where a trial of the batch
/// judges in hindsight (TRAINERS.md §E), else one unused float each; and
/// that stride. Trials that do not judge in hindsight never touch theirs.
pub(super) fn past_states(models: &[Model], past: impl Iterator<Item = [f32; HISTORY]>) -> Strided {
    if models.iter().all(|m| m.trainer.horizon == 1) {
        let values = vec![0.0; models.len()];
        return Strided { values, stride: 1 };
    }
    let values = past.flatten().collect();
    Strided {
        values,
        stride: HISTORY,
    }
}

/// Trials' own states (their rules'), each padded to the longest (at least
/// one float, so that every trial's share of the buffer is whole), and that stride.
pub(super) fn own_states<'a>(own: impl Iterator<Item = &'a [f32]> + Clone) -> Strided {
    let stride = own.clone().map(<[f32]>::len).max().unwrap_or(0).max(1);
    let flat = own
        .flat_map(|o| {
            o.iter()
                .copied()
                .chain(std::iter::repeat_n(0.0, stride - o.len()))
        })
        .collect();
    Strided {
        values: flat,
        stride,
    }
}

/// The `floats` of `trials` trials (layout.wgsl): each one's rule's own
/// state, its trainer's past angles and `bins` zeroed floats.
pub(super) fn floats_of(own: &Strided, past: &Strided, bins: usize, trials: usize) -> Vec<f32> {
    (0..trials)
        .flat_map(|k| {
            own.values[k * own.stride..][..own.stride]
                .iter()
                .chain(&past.values[k * past.stride..][..past.stride])
                .copied()
                .chain(std::iter::repeat_n(0.0, bins))
        })
        .collect()
}

/// What a batch's buffers start from: the trials' scalars, active features,
/// rules' own states and trainers' past angles, the kernel's vectors or
/// records, and the lazy kernel's own.
pub(super) struct Parts<'a> {
    pub scalars: &'a [TrialState],
    pub active: &'a [u32],
    pub own: &'a Strided,
    pub past: &'a Strided,
    pub vecs: wgpu::Buffer,
    pub lazy: Option<LazyParts>,
}

/// The lazy kernel's ring, its powers' tables and each trial's first entry
/// of them (`TrialParams::powers`).
pub(super) struct LazyParts {
    pub ring: wgpu::Buffer,
    pub powers: wgpu::Buffer,
    pub tables: Vec<u32>,
}

impl<'a> Parts<'a> {
    pub(super) fn new(
        scalars: &'a [TrialState],
        active: &'a [u32],
        own: &'a Strided,
        past: &'a Strided,
        vecs: wgpu::Buffer,
    ) -> Parts<'a> {
        Parts {
            scalars,
            active,
            own,
            past,
            vecs,
            lazy: None,
        }
    }
}

impl Gpu {
    /// Uploads trials: their models and their state at step `initial.t`.
    pub fn upload(
        &self,
        models: &[Model],
        initial: Initial,
        steps: u32,
        bin_steps: u32,
    ) -> anyhow::Result<Batch> {
        let layout = one_layout(models)?;
        let mut config = Config::for_batch(layout, models.len(), steps, bin_steps);
        let Initial {
            t,
            scalars,
            active,
            vectors,
            own,
            past,
        } = initial;
        config.t_begin = t;
        config.t_end = t;
        let vecs = self.storage("vecs", bytemuck::cast_slice(&vectors));
        let parts = Parts::new(&scalars, &active, &own, &past, vecs);
        Ok(self.assemble(Kernel::Dense, models, config, parts))
    }

    pub(super) fn storage(&self, label: &str, contents: &[u8]) -> wgpu::Buffer {
        self.buffer(label, contents, STORAGE)
    }

    pub(super) fn uniform(&self, label: &str, contents: &[u8]) -> wgpu::Buffer {
        self.buffer(label, contents, UNIFORM)
    }

    pub(super) fn buffer(
        &self,
        label: &str,
        contents: &[u8],
        usage: wgpu::BufferUsages,
    ) -> wgpu::Buffer {
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage,
            })
    }

    pub(super) fn zeroed(&self, label: &str, size: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: size.max(4),
            usage: STORAGE,
            mapped_at_creation: false,
        })
    }

    /// A bind group of `buffers` at bindings 0, 1, 2, … of `layout`.
    pub(super) fn bind_group(
        &self,
        layout: &wgpu::BindGroupLayout,
        buffers: &[&wgpu::Buffer],
    ) -> wgpu::BindGroup {
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout,
            entries: &buffers
                .iter()
                .enumerate()
                .map(|(i, b)| wgpu::BindGroupEntry {
                    binding: i as u32,
                    resource: b.as_entire_binding(),
                })
                .collect::<Vec<_>>(),
        })
    }

    /// The buffers both kernels share, and the bind group over them and the
    /// kernel's own (`vecs`, and the lazy kernel's ring and powers).
    pub(super) fn assemble(
        &self,
        kernel: Kernel,
        models: &[Model],
        mut config: Config,
        parts: Parts,
    ) -> Batch {
        let Parts {
            scalars,
            active,
            own,
            past,
            vecs,
            lazy,
        } = parts;
        let bins = config.set_strides(own.stride, past.stride, models.iter().any(|m| m.records));
        let tables: Vec<u32> = match &lazy {
            Some(lazy) => lazy.tables.clone(),
            None => vec![0; models.len()],
        };
        let params: Vec<TrialParams> = (models.iter().zip(&tables))
            .map(|(m, &powers)| TrialParams {
                powers,
                ..TrialParams::new(m)
            })
            .collect();
        let floats = floats_of(own, past, bins, models.len());
        let params = self.storage("params", bytemuck::cast_slice(&params));
        let state = self.storage("state", bytemuck::cast_slice(scalars));
        let active = self.storage("active", bytemuck::cast_slice(active));
        let config_buffer = self.uniform("config", bytemuck::bytes_of(&config));
        let floats = self.storage("floats", bytemuck::cast_slice(&floats));
        let progress = self.zeroed("progress", 8);
        let bindings = kernel.entries().bindings;
        let entries = bindings::in_order(bindings, |name| match name {
            "config" => Some(&config_buffer),
            "params" => Some(&params),
            "state" => Some(&state),
            // The dense kernel's vectors, or the lazy kernel's records.
            "vecs" | "records" => Some(&vecs),
            "active_set" => Some(&active),
            "floats" => Some(&floats),
            "ring" => lazy.as_ref().map(|l| &l.ring),
            "powers" => lazy.as_ref().map(|l| &l.powers),
            "progress" => Some(&progress),
            _ => None,
        });
        let layout = self.pipeline_of(kernel).get_bind_group_layout(0);
        let windows = self.windows(kernel, &layout, &entries, models.len());
        let configs_size =
            std::mem::size_of::<Config>() as u64 * u64::from(dispatch::MOST_PER_SUBMISSION + 1);
        let configs = (0..dispatch::IN_FLIGHT)
            .map(|_| self.zeroed("configs", configs_size))
            .collect();
        Batch {
            kernel,
            config,
            pace: Pace::new(
                models,
                self.is_software(),
                dispatch::loops_per_step(kernel, &config, models, self.kernels.workgroup),
            ),
            configs,
            timing: self
                .timestamps
                .then(|| Timing::new(&self.device, &self.queue)),
            state,
            params,
            tables,
            vecs,
            ring: lazy.map(|l| l.ring),
            floats,
            active,
            config_buffer,
            progress,
            dispatched: 0,
            windows,
        }
    }

    /// Trials per window of a batch whose largest per-trial buffer takes
    /// `largest` bytes: as many as one binding holds, in whole steps of
    /// trials whose offsets are aligned for every per-trial buffer (each a
    /// whole number of 4-byte words); 0 when not even one step fits.
    pub(super) fn window(&self, largest: u64) -> u64 {
        let step = (u64::from(self.limits.min_storage_buffer_offset_alignment) / 4).max(1);
        self.binding_limit() / largest.max(1) / step * step
    }

    /// Bind groups over `trials` trials in windows that each fit one
    /// binding, with the workgroups `kernel` dispatches for each: the
    /// buffers `entries`, in its bindings' order, each per-trial one bound
    /// from its window's first trial and the rest (the config, the dispatch
    /// record, the lazy kernel's powers) whole. The kernels index trials
    /// from the window's start, so they need not know of windows.
    pub(super) fn windows(
        &self,
        kernel: Kernel,
        layout: &wgpu::BindGroupLayout,
        entries: &[&wgpu::Buffer],
        trials: usize,
    ) -> Vec<(u32, wgpu::BindGroup)> {
        let bound: Vec<Bound> = (kernel.entries().bindings.iter().zip(entries))
            .enumerate()
            .map(|(i, (b, &buffer))| Bound {
                binding: i as u32,
                buffer,
                per_trial: b.per_trial,
            })
            .collect();
        self.spans(&bound, trials as u64)
            .into_iter()
            .map(|(first, count)| {
                (
                    (count as u32).div_ceil(self.trials_per_workgroup(kernel)),
                    self.window_group(layout, &bound, trials as u64, first, count),
                )
            })
            .collect()
    }

    /// The windows (first trial, trials) of `n` trials over the buffers
    /// `bound`: all of them where every per-trial buffer fits one binding,
    /// else as many as the largest's binding holds.
    pub(super) fn spans(&self, bound: &[Bound], n: u64) -> Vec<(u64, u64)> {
        let largest = (bound.iter().filter(|b| b.per_trial))
            .map(|b| b.buffer.size() / n)
            .max()
            .unwrap_or(1);
        let window = if n * largest <= self.binding_limit() {
            n
        } else {
            self.window(largest)
        }
        .max(1);
        (0..n)
            .step_by(window as usize)
            .map(|first| (first, window.min(n - first)))
            .collect()
    }

    /// A bind group of `bound` for the window of `count` trials from
    /// `first` of `n`: each per-trial buffer from the window's first trial,
    /// the rest whole.
    pub(super) fn window_group(
        &self,
        layout: &wgpu::BindGroupLayout,
        bound: &[Bound],
        n: u64,
        first: u64,
        count: u64,
    ) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = bound
            .iter()
            .map(|b| {
                let resource = if b.per_trial {
                    let per = b.buffer.size() / n;
                    wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: b.buffer,
                        offset: first * per,
                        size: wgpu::BufferSize::new(count * per),
                    })
                } else {
                    b.buffer.as_entire_binding()
                };
                wgpu::BindGroupEntry {
                    binding: b.binding,
                    resource,
                }
            })
            .collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout,
            entries: &entries,
        })
    }
}

/// A buffer at a binding of a window's bind group.
#[derive(Clone, Copy)]
pub(super) struct Bound<'a> {
    pub binding: u32,
    pub buffer: &'a wgpu::Buffer,
    /// Bound from the window's first trial (else whole).
    pub per_trial: bool,
}

/// The tile layout every trial of a batch shares.
pub(super) fn one_layout(models: &[Model]) -> anyhow::Result<&Layout> {
    let layout = &models[0].layout;
    if models.iter().any(|m| m.layout != *layout) {
        bail!("a GPU batch needs one tile layout for all its trials");
    }
    if layout.resolutions.len() > MAX_RESOLUTIONS {
        bail!("the GPU backend takes at most {MAX_RESOLUTIONS} tile resolutions");
    }
    Ok(layout)
}

impl Config {
    /// Sets the strides of each trial's share of `floats` for a rule's own
    /// state of `own` floats, past angles of `past` and, where a trial
    /// `records` its feedback, a path of two floats a step; returns the
    /// floats of its bins and path, which follow them.
    fn set_strides(&mut self, own: usize, past: usize, records: bool) -> usize {
        let bins = BIN_FIELDS * self.bins as usize;
        let path = if records {
            2 * (self.bins * self.bin_steps) as usize
        } else {
            0
        };
        self.rule_stride = own as u32;
        self.past_stride = past as u32;
        self.path_stride = path as u32;
        self.float_stride = (own + past + bins + path) as u32;
        bins + path
    }

    /// A batch's configuration before its first dispatch.
    pub(super) fn for_batch(layout: &Layout, trials: usize, steps: u32, bin_steps: u32) -> Config {
        let bins = steps.div_ceil(bin_steps);
        Config::zeroed_with(layout, trials, bin_steps, final_from(steps), bins)
    }

    pub(super) fn zeroed_with(
        layout: &Layout,
        trials: usize,
        bin_steps: u32,
        final_from: u32,
        bins: u32,
    ) -> Config {
        let mut c: Config = bytemuck::Zeroable::zeroed();
        c.trials = trials as u32;
        c.features = layout.features as u32;
        c.active_count = layout.active as u32;
        c.tilings = layout.tilings;
        c.resolutions = layout.resolutions.len() as u32;
        c.bin_steps = bin_steps;
        c.final_from = final_from;
        c.bins = bins;
        for (r, (&n, &b)) in layout.resolutions.iter().zip(&layout.bases).enumerate() {
            c.resolution[r] = n;
            c.base[r] = b;
        }
        c
    }
}

//! The GPU backend: every trial of a batch stepped in lockstep by the WGSL
//! shaders in `shaders/`, through wgpu. Trial state stays on the GPU for the
//! whole batch; curves are accumulated there and read back once per batch.

mod context;
mod dispatch;
pub mod layout;
mod lazy;
mod pipeline;
pub mod probe;

pub use context::{adapters, quiet_loader, AdapterSummary};

use super::dense::State;
use super::{Bin, Phases, TrialOutcome, COLUMNS};
use crate::model::feedback::HISTORY;
use crate::model::record::final_from;
use crate::model::record::BIN_FIELDS;
use crate::model::rules::AnyRule;
use crate::model::tiles::Layout;
use crate::model::Model;
use crate::sweep::{Sweep, Trial};
use anyhow::{bail, Context as _};
use dispatch::{Pace, Timing};
use layout::{Config, TrialParams, TrialState, MAX_RESOLUTIONS};
use std::sync::{Arc, Mutex};
use wgpu::util::DeviceExt;

/// Invocations per workgroup (the lazy kernel's trials a workgroup, the
/// dense kernel's invocations a trial), unless `Gpu::with_workgroup` says
/// otherwise.
pub const WORKGROUP: u32 = 64;
const STORAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE
    .union(wgpu::BufferUsages::COPY_SRC)
    .union(wgpu::BufferUsages::COPY_DST);
/// The config's: a uniform, which each dispatch's copy replaces.
const UNIFORM: wgpu::BufferUsages = wgpu::BufferUsages::UNIFORM.union(wgpu::BufferUsages::COPY_DST);
/// The most workgroups one dispatch dimension may have.
const MAX_DISPATCH: usize = 65_535;

/// The buffers' structs and one file per stage, in MODEL.md's order.
const STAGES: &str = concat!(
    include_str!("../../../shaders/layout.wgsl"),
    include_str!("../../../shaders/rng.wgsl"),
    include_str!("../../../shaders/task.wgsl"),
    include_str!("../../../shaders/emg.wgsl"),
    include_str!("../../../shaders/tiles.wgsl"),
    include_str!("../../../shaders/feedback.wgsl"),
    include_str!("../../../shaders/agent.wgsl"),
    include_str!("../../../shaders/learn.wgsl"),
    include_str!("../../../shaders/rules.wgsl"),
);

/// After the rules: the stages that call them.
const LATER_STAGES: &str = include_str!("../../../shaders/transition.wgsl");

/// A shader module: the constants and structs generated from their Rust
/// twins (the outcomes table, the model, the shared structs and the rules'
/// table), the stages with each rule's file, then the file of its entry points.
pub fn module(entries: &str) -> String {
    format!(
        "{}{}{}const PENDING: u32 = {}u;\nconst HISTORY: u32 = {}u;\nconst CHANNELS: u32 = {}u;\n{}{}{STAGES}{}{LATER_STAGES}{entries}",
        crate::model::record::wgsl_constants(),
        layout::wgsl_constants(),
        crate::model::rng::wgsl_constants(),
        crate::model::feedback::PENDING,
        crate::model::feedback::HISTORY,
        crate::model::emg::CHANNELS,
        shared_structs(),
        crate::model::rules::wgsl(),
        crate::model::rules::WGSL_FILES.concat(),
    )
}

/// The WGSL declarations of every struct the buffers share.
fn shared_structs() -> String {
    use crate::backend::lazy::Record;
    use crate::backend::twin::Twin;
    [
        Config::wgsl(),
        TrialParams::wgsl(),
        TrialState::wgsl(),
        Record::wgsl(),
    ]
    .concat()
}

/// The dense kernel, MODEL.md §4 literally: the one-step check's mirror of the
/// reference; a workgroup a trial.
pub const DENSE_ENTRIES: &str = concat!(
    include_str!("../../../shaders/lanes.wgsl"),
    include_str!("../../../shaders/step.wgsl")
);
/// The lazy kernel that runs sweeps (`backend/lazy.rs`'s method); an
/// invocation a trial.
pub const LAZY_ENTRIES: &str = include_str!("../../../shaders/lazy.wgsl");

/// Which kernel a batch is stepped by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    Dense,
    Lazy,
}

pub struct Gpu {
    device: wgpu::Device,
    queue: wgpu::Queue,
    dense: wgpu::ComputePipeline,
    lazy: wgpu::ComputePipeline,
    /// The kernels' override constants.
    kernels: Kernels,
    /// The lazy kernel's truncation (see `lazy.rs`).
    cutoff: f64,
    /// The first error wgpu reported outside an error scope (an allocation
    /// that failed, a lost device): the run stops with it at the next check.
    fault: Arc<Mutex<Option<String>>>,
    info: wgpu::AdapterInfo,
    limits: wgpu::Limits,
    /// The most bytes of buffers one batch may allocate.
    memory_budget: u64,
    /// Whether the device times its passes (timestamp queries).
    timestamps: bool,
    /// Where the runs since `take_phases` spent their time.
    phases: Mutex<Phases>,
}

/// A batch of trials resident on the GPU.
pub struct Batch {
    kernel: Kernel,
    config: Config,
    pace: Pace,
    state: wgpu::Buffer,
    /// The dense kernel's vectors, or the lazy kernel's records.
    vecs: wgpu::Buffer,
    /// The lazy kernel's ring.
    ring: Option<wgpu::Buffer>,
    /// Per trial, its rule's own state, its past angles and its bins
    /// (`config.float_stride` floats; layout.wgsl's `own_at`).
    floats: wgpu::Buffer,
    active: wgpu::Buffer,
    config_buffer: wgpu::Buffer,
    /// Per submission in flight, the configs its dispatches copy into
    /// `config_buffer` one after another.
    configs: Vec<wgpu::Buffer>,
    /// The passes' timestamps, where the adapter has them.
    timing: Option<Timing>,
    /// What the dispatches record: trials found cut short, workgroups done;
    /// and how many workgroups were dispatched.
    progress: wgpu::Buffer,
    dispatched: u32,
    /// Per window of trials, its workgroups and its bind group.
    windows: Vec<(u32, wgpu::BindGroup)>,
}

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
/// states and the trainers' past angles, each a buffer of its own.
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
fn floats_of(own: &Strided, past: &Strided, bins: usize, trials: usize) -> Vec<f32> {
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
struct Parts<'a> {
    scalars: &'a [TrialState],
    active: &'a [u32],
    own: &'a Strided,
    past: &'a Strided,
    vecs: wgpu::Buffer,
    lazy: Option<LazyParts>,
}

/// The lazy kernel's ring, its powers' tables and each trial's first entry
/// of them (`TrialParams::powers`).
struct LazyParts {
    ring: wgpu::Buffer,
    powers: wgpu::Buffer,
    tables: Vec<u32>,
}

impl<'a> Parts<'a> {
    fn new(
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

/// What a batch reads back.
pub struct Readback {
    pub states: Vec<TrialState>,
    pub bins: Vec<f32>,
}

impl Readback {
    /// Each trial's outcome (`outcome`), in batch order.
    pub fn outcomes(&self, steps: u32, bin_steps: u32) -> Vec<TrialOutcome> {
        let per_trial = self.bins.len() / self.states.len().max(1);
        self.states
            .iter()
            .zip(self.bins.chunks(per_trial.max(1)))
            .map(|(state, sums)| outcome(state, sums, steps, bin_steps))
            .collect()
    }
}

impl Gpu {
    /// Opens the best adapter (or the first whose name contains `adapter`),
    /// with its own limits rather than wgpu's defaults.
    pub fn new(adapter: Option<&str>, memory_budget: Option<u64>) -> anyhow::Result<Gpu> {
        Gpu::open(adapter, memory_budget, wgpu::Adapter::limits)
    }

    /// `new` with WebGPU's default limits, as a browser grants them (8
    /// storage buffers a stage, bindings of 128 MiB), instead of the
    /// adapter's own: the kernels are written to run within them.
    pub fn with_webgpu_limits(
        adapter: Option<&str>,
        memory_budget: Option<u64>,
    ) -> anyhow::Result<Gpu> {
        Gpu::open(adapter, memory_budget, |_| wgpu::Limits::default())
    }

    fn open(
        adapter: Option<&str>,
        memory_budget: Option<u64>,
        limits: impl FnOnce(&wgpu::Adapter) -> wgpu::Limits,
    ) -> anyhow::Result<Gpu> {
        let adapter = context::pick(adapter)?;
        let info = adapter.get_info();
        let limits = limits(&adapter);
        let timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("hfsweep"),
            required_limits: limits.clone(),
            required_features: adapter.features() & wgpu::Features::TIMESTAMP_QUERY,
            ..Default::default()
        }))
        .with_context(|| format!("opening {} for compute", info.name))?;
        let fault = Arc::new(Mutex::new(None::<String>));
        let slot = fault.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            slot.lock()
                .expect("not poisoned")
                .get_or_insert(e.to_string());
        }));
        let slot = fault.clone();
        device.set_device_lost_callback(move |reason, message| {
            slot.lock()
                .expect("not poisoned")
                .get_or_insert(format!("the device was lost ({reason:?}): {message}"));
        });
        let kernels = Kernels::default();
        let dense = pipeline(&device, &info, DENSE_ENTRIES, "step_trials", kernels)?;
        let lazy = pipeline(&device, &info, LAZY_ENTRIES, "step_lazy", kernels)?;
        // Half the largest buffer the adapter allows, unless told otherwise.
        let memory_budget = memory_budget.unwrap_or(limits.max_buffer_size / 2).max(1);
        Ok(Gpu {
            device,
            queue,
            dense,
            lazy,
            kernels,
            cutoff: crate::backend::lazy::DEFAULT_CUTOFF,
            fault,
            info,
            limits,
            memory_budget,
            timestamps,
            phases: Mutex::default(),
        })
    }

    /// Fails with the first error the device reported, if any: the parts
    /// already written stay whole, and `--resume` continues (on another
    /// backend if need be).
    fn check_fault(&self) -> anyhow::Result<()> {
        match self.fault.lock().expect("not poisoned").clone() {
            None => Ok(()),
            Some(e) => Err(crate::backend::Failed {
                what: format!("{} failed: {e}", self.info.name),
                advice: "the results written so far are whole: continue with --resume (with a smaller --gpu-memory, or --backend cpu)",
            }
            .into()),
        }
    }

    /// The lazy kernel's truncation.
    pub fn cutoff(&self) -> f64 {
        self.cutoff
    }

    /// The same GPU with another truncation for the lazy kernel.
    pub fn with_cutoff(self, cutoff: f64) -> Gpu {
        Gpu { cutoff, ..self }
    }

    /// The same GPU with `n` invocations per workgroup: both kernels built
    /// again with that `WORKGROUP`. Results do not depend on it (a lazy
    /// trial is one invocation's; a dense invocation's share of a step's
    /// features is independent of the rest).
    pub fn with_workgroup(self, n: u32) -> anyhow::Result<Gpu> {
        let most = self
            .limits
            .max_compute_invocations_per_workgroup
            .min(self.limits.max_compute_workgroup_size_x);
        if n == 0 || n > most {
            bail!(
                "--workgroup {n}: {} allows 1 to {most} invocations per workgroup",
                self.info.name
            );
        }
        let kernels = Kernels {
            workgroup: n,
            ..self.kernels
        };
        self.with_kernels(kernels)
    }

    /// The same GPU whose kernels stop the first trial of each window at
    /// `step` within its dispatch, as an adapter that cuts dispatches short
    /// would: for the test that such a run fails, and says so.
    pub fn with_cut_short(self, step: u32) -> anyhow::Result<Gpu> {
        let kernels = Kernels {
            cut_short: step,
            ..self.kernels
        };
        self.with_kernels(kernels)
    }

    fn with_kernels(self, kernels: Kernels) -> anyhow::Result<Gpu> {
        if kernels == self.kernels {
            return Ok(self);
        }
        let dense = pipeline(
            &self.device,
            &self.info,
            DENSE_ENTRIES,
            "step_trials",
            kernels,
        )?;
        let lazy = pipeline(&self.device, &self.info, LAZY_ENTRIES, "step_lazy", kernels)?;
        Ok(Gpu {
            dense,
            lazy,
            kernels,
            ..self
        })
    }

    /// Adds to where the runs since `take_phases` spent their time.
    fn add_phases(&self, add: impl FnOnce(&mut Phases)) {
        add(&mut self.phases.lock().expect("not poisoned"));
    }

    /// The pipeline of a batch's kernel.
    fn pipeline_of(&self, kernel: Kernel) -> &wgpu::ComputePipeline {
        match kernel {
            Kernel::Dense => &self.dense,
            Kernel::Lazy => &self.lazy,
        }
    }

    /// Invocations per workgroup.
    pub fn workgroup(&self) -> u32 {
        self.kernels.workgroup
    }

    /// The same GPU binding at most `bytes` per buffer, as an adapter with
    /// that lower limit would: its batches are then bound in windows.
    pub fn with_binding_limit(mut self, bytes: u64) -> Gpu {
        self.limits.max_storage_buffer_binding_size =
            self.limits.max_storage_buffer_binding_size.min(bytes);
        self
    }

    /// Whether the adapter is a software rasteriser (such as lavapipe) rather than a GPU.
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// The adapter's name and type, as the `backend` column shows it.
    pub fn adapter_name(&self) -> String {
        format!("gpu:{}", self.info.name)
    }

    /// The largest buffer one binding may hold.
    fn binding_limit(&self) -> u64 {
        self.limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size)
    }

    /// Trials one workgroup of `kernel` steps: the lazy kernel's invocations
    /// each step one, the dense kernel's workgroup steps one together.
    fn trials_per_workgroup(&self, kernel: Kernel) -> u32 {
        match kernel {
            Kernel::Dense => 1,
            Kernel::Lazy => self.kernels.workgroup,
        }
    }

    /// Trials per lazy batch when a trial's largest buffer takes `largest`
    /// bytes and all of them `per_trial`: all of them within the memory
    /// budget, every buffer within the adapter's largest, and within one
    /// binding unless a window of aligned trials fits one (`windows`).
    fn fit(&self, largest: u64, per_trial: u64) -> usize {
        let largest = largest.max(1);
        let by_buffer = if self.window(largest) > 0 {
            self.limits.max_buffer_size / largest
        } else {
            self.binding_limit() / largest
        };
        let by_budget = self.memory_budget / per_trial.max(1);
        let most = MAX_DISPATCH * self.trials_per_workgroup(Kernel::Lazy) as usize;
        (by_buffer.min(by_budget) as usize).clamp(1, most)
    }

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

    fn storage(&self, label: &str, contents: &[u8]) -> wgpu::Buffer {
        self.buffer(label, contents, STORAGE)
    }

    fn uniform(&self, label: &str, contents: &[u8]) -> wgpu::Buffer {
        self.buffer(label, contents, UNIFORM)
    }

    fn buffer(&self, label: &str, contents: &[u8], usage: wgpu::BufferUsages) -> wgpu::Buffer {
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage,
            })
    }

    fn zeroed(&self, label: &str, size: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: size.max(4),
            usage: STORAGE,
            mapped_at_creation: false,
        })
    }

    /// A bind group of `buffers` at bindings 0, 1, 2, … of `layout`.
    fn bind_group(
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
    fn assemble(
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
        config.rule_stride = own.stride as u32;
        config.past_stride = past.stride as u32;
        let bins = BIN_FIELDS * config.bins as usize;
        config.float_stride = (own.stride + past.stride + bins) as u32;
        let mut params: Vec<TrialParams> = models.iter().map(TrialParams::new).collect();
        if let Some(lazy) = &lazy {
            for (p, &first) in params.iter_mut().zip(&lazy.tables) {
                p.powers = first;
            }
        }
        let floats = floats_of(own, past, bins, models.len());
        let params = self.storage("params", bytemuck::cast_slice(&params));
        let state = self.storage("state", bytemuck::cast_slice(scalars));
        let active = self.storage("active", bytemuck::cast_slice(active));
        let config_buffer = self.uniform("config", bytemuck::bytes_of(&config));
        let floats = self.storage("floats", bytemuck::cast_slice(&floats));
        let progress = self.zeroed("progress", 8);
        let mut entries = vec![&config_buffer, &params, &state, &vecs, &active, &floats];
        // Bound whole after the per-trial buffers: the powers, then the
        // dispatch record.
        let mut whole = 1;
        if let Some(lazy) = &lazy {
            entries.extend([&lazy.ring, &lazy.powers]);
            whole += 1;
        }
        entries.push(&progress);
        let layout = self.pipeline_of(kernel).get_bind_group_layout(0);
        let windows = self.windows(kernel, &layout, &entries, whole, models.len());
        let config_size = std::mem::size_of::<Config>() as u64;
        let configs = (0..dispatch::IN_FLIGHT)
            .map(|_| {
                self.zeroed(
                    "configs",
                    config_size * u64::from(dispatch::MOST_PER_SUBMISSION + 1),
                )
            })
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
    fn window(&self, largest: u64) -> u64 {
        let step = (u64::from(self.limits.min_storage_buffer_offset_alignment) / 4).max(1);
        self.binding_limit() / largest.max(1) / step * step
    }

    /// Bind groups over `trials` trials in windows that each fit one
    /// binding, with the workgroups `kernel` dispatches for each: the first
    /// entry (the config) and the last `shared` (the dispatch record, and
    /// the lazy kernel's powers) bound whole, every other buffer from its
    /// window's first trial. The kernels index trials from the window's
    /// start, so they need not know of windows.
    fn windows(
        &self,
        kernel: Kernel,
        layout: &wgpu::BindGroupLayout,
        entries: &[&wgpu::Buffer],
        shared: usize,
        trials: usize,
    ) -> Vec<(u32, wgpu::BindGroup)> {
        let n = trials as u64;
        let per_trial = 1..entries.len() - shared;
        let whole = |i: usize| !per_trial.contains(&i);
        let largest = entries[per_trial.clone()]
            .iter()
            .map(|b| b.size() / n)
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
            .map(|first| {
                let count = window.min(n - first);
                let bindings: Vec<wgpu::BindGroupEntry> = entries
                    .iter()
                    .enumerate()
                    .map(|(i, b)| {
                        let resource = if whole(i) {
                            b.as_entire_binding()
                        } else {
                            let per = b.size() / n;
                            wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                                buffer: b,
                                offset: first * per,
                                size: wgpu::BufferSize::new(count * per),
                            })
                        };
                        wgpu::BindGroupEntry {
                            binding: i as u32,
                            resource,
                        }
                    })
                    .collect();
                let group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: None,
                    layout,
                    entries: &bindings,
                });
                (
                    (count as u32).div_ceil(self.trials_per_workgroup(kernel)),
                    group,
                )
            })
            .collect()
    }

    /// Reads a buffer back through one staging buffer.
    fn read<T: bytemuck::Pod>(&self, buffer: &wgpu::Buffer) -> anyhow::Result<Vec<T>> {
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
        Ok(Readback {
            states: self.read(&batch.state)?,
            bins: self
                .read_floats(batch)?
                .chunks(c.float_stride as usize)
                .flat_map(|f| &f[at..][..len])
                .copied()
                .collect(),
        })
    }

    /// The batch's `floats`, `config.float_stride` a trial, its trials' only.
    fn read_floats(&self, batch: &Batch) -> anyhow::Result<Vec<f32>> {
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

/// The kernels' override constants (layout.wgsl).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Kernels {
    workgroup: u32,
    cut_short: u32,
}

impl Default for Kernels {
    fn default() -> Kernels {
        Kernels {
            workgroup: WORKGROUP,
            cut_short: u32::MAX,
        }
    }
}

/// A compute pipeline for `entry` of the module of `entries` with the
/// constants `kernels`; shader and pipeline errors come back as errors, not
/// panics.
fn pipeline(
    device: &wgpu::Device,
    info: &wgpu::AdapterInfo,
    entries: &str,
    entry: &str,
    kernels: Kernels,
) -> anyhow::Result<wgpu::ComputePipeline> {
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(entry),
        source: wgpu::ShaderSource::Wgsl(module(entries).into()),
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(entry),
        layout: None,
        module: &module,
        entry_point: Some(entry),
        compilation_options: wgpu::PipelineCompilationOptions {
            constants: &[
                ("WORKGROUP", f64::from(kernels.workgroup)),
                ("CUT_SHORT", f64::from(kernels.cut_short)),
            ],
            ..Default::default()
        },
        cache: None,
    });
    if let Some(e) = pollster::block_on(scope.pop()) {
        bail!("{} cannot build the {entry} shader: {e}", info.name);
    }
    Ok(pipeline)
}

/// The tile layout every trial of a batch shares.
fn one_layout(models: &[Model]) -> anyhow::Result<&Layout> {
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
    /// A batch's configuration before its first dispatch.
    fn for_batch(layout: &Layout, trials: usize, steps: u32, bin_steps: u32) -> Config {
        let bins = steps.div_ceil(bin_steps);
        Config::zeroed_with(layout, trials, bin_steps, final_from(steps), bins)
    }

    fn zeroed_with(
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
    }
}

/// Trials that one lazy batch holds together: one tile layout (it sets the
/// buffers' shapes) and one rule (it sets each trial's own state, `own`
/// floats), followed for K = `follow` steps, `past` floats of past angles
/// each (`past_states`); as indices into a run's trials.
pub(super) struct Group {
    pub layout: Layout,
    pub follow: u32,
    pub own: usize,
    pub past: usize,
    pub members: Vec<usize>,
}

impl Group {
    /// Bytes one of its trials occupies across a lazy batch's buffers.
    pub fn bytes_per_trial(&self, bins: u32) -> u64 {
        Gpu::lazy_bytes_per_trial(&self.layout, bins, self.follow, self.own, self.past)
    }
}

impl Gpu {
    /// A sweep's trials grouped by tile layout and rule, each group with its
    /// K, in the order of `trials`.
    fn groups(&self, sweep: &Sweep, trials: &[Trial]) -> Vec<Group> {
        // Each cell's group, found once per cell rather than per trial.
        let mut groups: Vec<(u32, Group)> = Vec::new();
        let group_of: Vec<usize> = sweep
            .cells
            .iter()
            .map(|c| {
                let layout = c.layout();
                let rule = AnyRule::new(&c.params, 1.0);
                let past = if c.params.trainer_horizon > 1 {
                    HISTORY
                } else {
                    1
                };
                let at = groups
                    .iter()
                    .position(|(r, g)| *r == rule.number() && g.layout == layout)
                    .unwrap_or_else(|| {
                        let group = Group {
                            follow: self.follow(sweep, &layout),
                            own: rule.own_len(layout.features),
                            past,
                            layout,
                            members: Vec::new(),
                        };
                        groups.push((rule.number(), group));
                        groups.len() - 1
                    });
                groups[at].1.past = groups[at].1.past.max(past);
                at
            })
            .collect();
        for (i, t) in trials.iter().enumerate() {
            groups[group_of[t.cell as usize]].1.members.push(i);
        }
        groups
            .into_iter()
            .map(|(_, g)| g)
            .filter(|g| !g.members.is_empty())
            .collect()
    }

    /// K for the trials of a tile layout: the longest any cell of the sweep
    /// with that layout needs, so that no trial is truncated sooner than on
    /// the CPU and a trial's result does not depend on its batch.
    pub fn follow(&self, sweep: &Sweep, layout: &Layout) -> u32 {
        sweep
            .cells
            .iter()
            .filter(|c| c.layout() == *layout)
            .map(|c| crate::backend::lazy::follow_of(&c.params, self.cutoff, sweep.steps))
            .max()
            .unwrap_or(1)
    }
}

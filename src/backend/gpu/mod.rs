//! The GPU backend: every trial of a batch stepped in lockstep by the WGSL
//! shaders in `shaders/`, through wgpu. Trial state stays on the GPU for the
//! whole batch; curves are accumulated there and read back once per batch.

pub mod bindings;
mod buffers;
mod context;
mod dispatch;
mod exploit;
pub mod layout;
mod lazy;
mod pipeline;
pub mod probe;
mod readback;
pub mod scheduler;
mod sectors;
mod shader;

pub use buffers::{Initial, Strided};
pub use context::{adapters, bound, quiet_loader, AdapterSummary};
pub use readback::{outcome, Readback, HALTED};
pub use sectors::Sectors;
pub use shader::{module, Entries, DENSE_ENTRIES, EXPLOIT_ENTRIES, LAZY_ENTRIES};

use super::Phases;
use crate::model::feedback::HISTORY;
use crate::model::rules::AnyRule;
use crate::model::tiles::Layout;
use crate::sweep::{Sweep, Trial};
use anyhow::{bail, Context as _};
use dispatch::{Pace, Timing};
use layout::{Config, TrialParams};
use shader::{pipeline, Kernels};
use std::sync::{Arc, Mutex};

/// Invocations per workgroup (the lazy kernel's trials a workgroup, the
/// dense kernel's invocations a trial), unless `Gpu::with_workgroup` says
/// otherwise.
pub const WORKGROUP: u32 = 64;
/// The most workgroups one dispatch dimension may have.
const MAX_DISPATCH: usize = 65_535;

/// Which kernel a batch is stepped by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    Dense,
    Lazy,
}

impl Kernel {
    /// Its bindings and entry points.
    pub fn entries(self) -> &'static shader::Entries {
        match self {
            Kernel::Dense => &DENSE_ENTRIES,
            Kernel::Lazy => &LAZY_ENTRIES,
        }
    }
}

pub struct Gpu {
    device: wgpu::Device,
    queue: wgpu::Queue,
    dense: wgpu::ComputePipeline,
    lazy: wgpu::ComputePipeline,
    /// Population-based training's retune (`exploit.rs`), built when first
    /// needed.
    retune: std::sync::OnceLock<wgpu::ComputePipeline>,
    /// The kernels' override constants.
    kernels: Kernels,
    /// The lazy kernel's truncation (see `lazy.rs`).
    cutoff: f64,
    /// The first error wgpu reported outside an error scope (an allocation
    /// that failed, a lost device): the run stops with it at the next check.
    fault: Arc<Mutex<Option<String>>>,
    info: wgpu::AdapterInfo,
    /// What chose the adapter, where a scheduler's binding did.
    bound: Option<String>,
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
    params: wgpu::Buffer,
    /// Each trial's first entry of the lazy kernel's powers (its params'
    /// `powers`; 0 for the dense kernel).
    tables: Vec<u32>,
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
        let (adapter, bound) = context::pick(adapter)?;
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
        let dense = pipeline(&device, &info, &DENSE_ENTRIES, "step_trials", kernels)?;
        let lazy = pipeline(&device, &info, &LAZY_ENTRIES, "step_lazy", kernels)?;
        // Half the largest buffer the adapter allows, unless told otherwise.
        let memory_budget = memory_budget.unwrap_or(limits.max_buffer_size / 2).max(1);
        Ok(Gpu {
            device,
            queue,
            dense,
            lazy,
            retune: Default::default(),
            kernels,
            cutoff: crate::backend::lazy::DEFAULT_CUTOFF,
            fault,
            info,
            bound,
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
            &DENSE_ENTRIES,
            "step_trials",
            kernels,
        )?;
        let lazy = pipeline(
            &self.device,
            &self.info,
            &LAZY_ENTRIES,
            "step_lazy",
            kernels,
        )?;
        Ok(Gpu {
            dense,
            lazy,
            retune: Default::default(),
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
    /// Floats of each trial's path, where one of the group records its
    /// feedback (`Config::path_stride`).
    pub path: usize,
    pub members: Vec<usize>,
}

impl Group {
    /// Bytes one of its trials occupies across a lazy batch's buffers.
    pub fn bytes_per_trial(&self, bins: u32) -> u64 {
        let floats = [self.own, self.past, self.path];
        Gpu::lazy_bytes_per_trial(&self.layout, bins, self.follow, floats)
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
                let path = match sweep.groups[c.group].records {
                    true => 2 * (sweep.bins() * sweep.bin_steps) as usize,
                    false => 0,
                };
                let at = groups
                    .iter()
                    .position(|(r, g)| *r == rule.number() && g.layout == layout)
                    .unwrap_or_else(|| {
                        let group = Group {
                            follow: self.follow(sweep, &layout),
                            own: rule.own_len(layout.features),
                            past,
                            path,
                            layout,
                            members: Vec::new(),
                        };
                        groups.push((rule.number(), group));
                        groups.len() - 1
                    });
                groups[at].1.past = groups[at].1.past.max(past);
                groups[at].1.path = groups[at].1.path.max(path);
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

//! The shader modules: the generated twins, the stages in MODEL.md's order
//! and a kernel's entry points, built into pipelines with the kernels'
//! override constants.

use super::bindings::{self, Binding};
use super::layout::{self, Config, Retune, TrialParams, TrialState};
use super::WORKGROUP;
use anyhow::bail;

/// The buffers' structs and one file per stage, in MODEL.md's order.
pub(super) const STAGES: &str = concat!(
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
pub(super) const LATER_STAGES: &str = include_str!("../../../shaders/transition.wgsl");

/// A kernel's entry points: its bindings, and the file (or files) of its
/// entry points, which read them.
#[derive(Clone, Copy, Debug)]
pub struct Entries {
    pub bindings: &'static [Binding],
    pub source: &'static str,
}

/// A shader module: the constants and structs generated from their Rust
/// twins (the outcomes table, the model, the shared structs and the rules'
/// table), the stages with each rule's file, then the kernel's bindings and
/// the file of its entry points.
pub fn module(entries: &Entries) -> String {
    format!(
        "{}{}{}const PENDING: u32 = {}u;\nconst HISTORY: u32 = {}u;\nconst CHANNELS: u32 = {}u;\n{}{}{STAGES}{}{LATER_STAGES}{}{}",
        crate::model::record::wgsl_constants(),
        layout::wgsl_constants(),
        crate::model::rng::wgsl_constants(),
        crate::model::feedback::PENDING,
        crate::model::feedback::HISTORY,
        crate::model::emg::CHANNELS,
        shared_structs(),
        crate::model::rules::wgsl(),
        crate::model::rules::WGSL_FILES.concat(),
        bindings::wgsl(entries.bindings),
        entries.source,
    )
}

/// The WGSL declarations of every struct the buffers share.
pub(super) fn shared_structs() -> String {
    use crate::backend::lazy::Record;
    use crate::model::{agent::AgentConstants, emg, feedback::Trainer, task::Task};
    use crate::twin::Twin;
    [
        Config::wgsl(),
        Task::wgsl(),
        emg::Emg::wgsl(),
        emg::Calibration::wgsl(),
        AgentConstants::wgsl(),
        Trainer::wgsl(),
        TrialParams::wgsl(),
        TrialState::wgsl(),
        Record::wgsl(),
        Retune::wgsl(),
    ]
    .concat()
}

/// The dense kernel, MODEL.md §4 literally: the one-step check's mirror of the
/// reference; a workgroup a trial.
pub const DENSE_ENTRIES: Entries = Entries {
    bindings: bindings::DENSE,
    source: concat!(
        include_str!("../../../shaders/lanes.wgsl"),
        include_str!("../../../shaders/step.wgsl")
    ),
};
/// The lazy kernel that runs sweeps (`backend/lazy.rs`'s method); an
/// invocation a trial.
pub const LAZY_ENTRIES: Entries = Entries {
    bindings: bindings::LAZY,
    source: include_str!("../../../shaders/lazy.wgsl"),
};

/// The lazy kernel's module with population-based training's retune, which
/// calls its functions (`Gpu::exploit`).
pub const EXPLOIT_ENTRIES: Entries = Entries {
    bindings: bindings::EXPLOIT,
    source: concat!(
        include_str!("../../../shaders/lazy.wgsl"),
        include_str!("../../../shaders/exploit.wgsl")
    ),
};

/// The kernels' override constants (layout.wgsl).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Kernels {
    pub workgroup: u32,
    pub cut_short: u32,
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
pub(super) fn pipeline(
    device: &wgpu::Device,
    info: &wgpu::AdapterInfo,
    entries: &Entries,
    entry: &str,
    kernels: Kernels,
) -> anyhow::Result<wgpu::ComputePipeline> {
    let constants = [
        ("WORKGROUP", f64::from(kernels.workgroup)),
        ("CUT_SHORT", f64::from(kernels.cut_short)),
    ];
    built(device, info, &module(entries), entry, &constants)
}

/// A compute pipeline for `entry` of a module of its own (`source`), with
/// no override constants.
pub(super) fn plain_pipeline(
    device: &wgpu::Device,
    info: &wgpu::AdapterInfo,
    source: &str,
    entry: &str,
) -> anyhow::Result<wgpu::ComputePipeline> {
    built(device, info, source, entry, &[])
}

fn built(
    device: &wgpu::Device,
    info: &wgpu::AdapterInfo,
    source: &str,
    entry: &str,
    constants: &[(&str, f64)],
) -> anyhow::Result<wgpu::ComputePipeline> {
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(entry),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(entry),
        layout: None,
        module: &module,
        entry_point: Some(entry),
        compilation_options: wgpu::PipelineCompilationOptions {
            constants,
            ..Default::default()
        },
        cache: None,
    });
    if let Some(e) = pollster::block_on(scope.pop()) {
        bail!("{} cannot build the {entry} shader: {e}", info.name);
    }
    Ok(pipeline)
}

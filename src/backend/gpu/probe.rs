//! The shader's stages one at a time (`shaders/probe.wgsl`), so that tests can
//! set each beside its CPU mirror in `src/model/`.

use super::layout::TrialParams;
use super::{Config, Gpu};
use crate::model::Model;
use anyhow::bail;

/// The stages and the probe's entry points.
pub const PROBE_ENTRIES: super::shader::Entries = super::shader::Entries {
    bindings: super::bindings::PROBE,
    source: concat!(
        include_str!("../../../shaders/lanes.wgsl"),
        include_str!("../../../shaders/probe.wgsl")
    ),
};

pub struct Probe<'a> {
    gpu: &'a Gpu,
    module: wgpu::ShaderModule,
    layout: wgpu::BindGroupLayout,
}

/// How many cases a probe runs, and whether each takes one invocation or,
/// as the dense kernel gives each trial, a workgroup.
#[derive(Clone, Copy, Debug)]
pub enum Cases {
    PerInvocation(usize),
    PerWorkgroup(usize),
}

/// What one probe dispatch gives back.
pub struct Probed {
    pub output: Vec<u32>,
    /// Per case, the m features `probe_tiles` wrote.
    pub active: Vec<u32>,
    /// Per case, its own state for its rule as `probe_after` left it.
    pub own: Vec<f32>,
}

impl<'a> Probe<'a> {
    pub fn new(gpu: &'a Gpu) -> anyhow::Result<Probe<'a>> {
        let scope = gpu.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = gpu
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("hfsweep probe"),
                source: wgpu::ShaderSource::Wgsl(super::module(&PROBE_ENTRIES).into()),
            });
        if let Some(e) = pollster::block_on(scope.pop()) {
            bail!("the probe shader does not compile: {e}");
        }
        let layout = gpu
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("probe"),
                entries: &super::bindings::layout_entries(PROBE_ENTRIES.bindings),
            });
        Ok(Probe {
            gpu,
            module,
            layout,
        })
    }

    /// Runs `entry` on `cases` cases, each reading its words of `input` and
    /// writing `out_per_case` words. `models` give the trials' parameters
    /// (the first one's tile layout is the probe's).
    pub fn run(
        &self,
        entry: &str,
        models: &[Model],
        input: &[u32],
        cases: Cases,
        out_per_case: usize,
    ) -> anyhow::Result<Probed> {
        self.run_with_own(entry, models, input, cases, out_per_case, (&[0.0], 1))
    }

    /// [`Probe::run`] with the cases' own states for their rules, `stride`
    /// floats each, in `floats`.
    pub fn run_with_own(
        &self,
        entry: &str,
        models: &[Model],
        input: &[u32],
        cases: Cases,
        out_per_case: usize,
        (own, stride): (&[f32], usize),
    ) -> anyhow::Result<Probed> {
        let (cases, groups) = match cases {
            Cases::PerInvocation(n) => (n, n.div_ceil(64) as u32),
            Cases::PerWorkgroup(n) => (n, n as u32),
        };
        let device = &self.gpu.device;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("probe"),
            bind_group_layouts: &[Some(&self.layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(entry),
            layout: Some(&pipeline_layout),
            module: &self.module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            cache: None,
        });
        let layout = &models[0].layout;
        let mut config = Config::zeroed_with(layout, cases, 1, 0, 1);
        // Each case's floats are its rule's own state alone.
        config.rule_stride = stride as u32;
        config.float_stride = stride as u32;
        let params: Vec<TrialParams> = models.iter().map(TrialParams::new).collect();
        let gpu = self.gpu;
        let config = gpu.uniform("config", bytemuck::bytes_of(&config));
        let params = gpu.storage("params", bytemuck::cast_slice(&params));
        let active = gpu.zeroed("active_set", 4 * (cases * layout.active) as u64);
        let input = gpu.storage("input", bytemuck::cast_slice(input));
        let output = gpu.zeroed("output", 4 * (cases * out_per_case) as u64);
        let floats = gpu.storage("floats", bytemuck::cast_slice(own));
        let buffers = super::bindings::in_order(PROBE_ENTRIES.bindings, |name| match name {
            "config" => Some(&config),
            "params" => Some(&params),
            "active_set" => Some(&active),
            "input" => Some(&input),
            "output" => Some(&output),
            "floats" => Some(&floats),
            _ => None,
        });
        let bind_group = gpu.bind_group(&self.layout, &buffers);
        let mut encoder = device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &bind_group, &[]);
            pass.dispatch_workgroups(groups, 1, 1);
        }
        self.gpu.queue.submit([encoder.finish()]);
        if let Some(e) = pollster::block_on(scope.pop()) {
            bail!("probe {entry}: {e}");
        }
        let mut output = self.gpu.read(&output)?;
        let mut active = self.gpu.read(&active)?;
        let own = self.gpu.read(&floats)?;
        output.truncate(cases * out_per_case);
        active.truncate(cases * layout.active);
        Ok(Probed {
            output,
            active,
            own,
        })
    }
}

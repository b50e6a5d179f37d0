//! Each kernel's bindings, declared once: the WGSL `@binding` lines of its
//! module are generated from this table, and its bind groups (and the
//! probe's layout) are built from it in the same order, so a buffer cannot
//! land at another binding than the shader reads it from.

/// How a kernel reads a binding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    Uniform,
    Read,
    ReadWrite,
}

/// One binding of group 0.
#[derive(Clone, Copy, Debug)]
pub struct Binding {
    pub name: &'static str,
    /// Its WGSL type.
    pub ty: &'static str,
    pub access: Access,
    /// Bound from a window's first trial on (per-trial buffers), or whole.
    pub per_trial: bool,
    /// What it holds, as the generated WGSL's comment.
    pub doc: &'static str,
}

const fn binding(
    name: &'static str,
    ty: &'static str,
    access: Access,
    per_trial: bool,
    doc: &'static str,
) -> Binding {
    Binding {
        name,
        ty,
        access,
        per_trial,
        doc,
    }
}

use Access::{Read, ReadWrite, Uniform};

const CONFIG: Binding = binding("config", "Config", Uniform, false, "");
const PARAMS: Binding = binding("params", "array<TrialParams>", Read, true, "");
const STATE: Binding = binding("state", "array<TrialState>", ReadWrite, true, "");
const FLOATS: Binding = binding(
    "floats",
    "array<f32>",
    ReadWrite,
    true,
    "Per trial, its floats (layout.wgsl): its rule's own state, its trainer's past angles and its bins.",
);
const PROGRESS: Binding = binding(
    "progress",
    "array<atomic<u32>, 2>",
    ReadWrite,
    false,
    "The batch's dispatch record, bound whole: [0] trials found behind where the last dispatch should have left them (cut short), [1] workgroups done.",
);

/// The dense kernel's (`step.wgsl`).
pub const DENSE: &[Binding] = &[
    CONFIG,
    PARAMS,
    STATE,
    binding(
        "vecs",
        "array<f32>",
        ReadWrite,
        true,
        "Per trial, VECTORS vectors of `features`: w_μ, w_σ, v, e_μ, e_σ, e_v, x (the constants W_MU, … say which is where).",
    ),
    binding(
        "active_set",
        "array<u32>",
        ReadWrite,
        true,
        "Per trial, the active features of s_t, then those of s_{t+1}.",
    ),
    FLOATS,
    PROGRESS,
];

const RECORDS: Binding = binding(
    "records",
    "array<Record>",
    ReadWrite,
    true,
    "Per trial, one record per feature.",
);
const LAZY_ACTIVE: Binding = binding(
    "active_set",
    "array<u32>",
    ReadWrite,
    true,
    "Per trial, the active features of s_{t+1} as V(s_{t+1})'s pass walked them (s_t's after a step, which the host reads back; a trial stopped by a δ that is not finite keeps those of the s_{t+1} it did not reach); the passes over s_t walk its tiles again rather than read them.",
);
const RING: Binding = binding(
    "ring",
    "array<vec4<f32>>",
    ReadWrite,
    true,
    "Per trial, `lazy::ring_entries`: per ring slot τ & (slots − 1) the sums since τ (A_c, A_λ, A_h, 0), then the slots' s_τ, two an entry.",
);
const POWERS: Binding = binding(
    "powers",
    "array<vec4<f32>>",
    Read,
    false,
    "Per set of decays, (c^j, λ_w^j, λ_r^j, 0) for j in 0..=K, λ_r a rule's decay; a trial's start at its params' `powers`. Bound whole: a batch's trials mostly share one set.",
);

/// The lazy kernel's bindings, then any `extra`.
macro_rules! lazy {
    ($($extra:expr),*) => {
        &[CONFIG, PARAMS, STATE, RECORDS, LAZY_ACTIVE, FLOATS, RING, POWERS, PROGRESS, $($extra),*]
    };
}

/// The lazy kernel's (`lazy.wgsl`).
pub const LAZY: &[Binding] = lazy!();

/// The lazy kernel's module with population-based training's retune
/// (`exploit.wgsl`): the lazy kernel's bindings, whose functions it calls,
/// and the retunes. Its entry point binds only those it uses (`RETUNE`).
pub const EXPLOIT: &[Binding] = lazy!(binding(
    "retunes",
    "array<Retune>",
    Read,
    false,
    "The exploit's retunes, one per replaced trial of the window (layout::Retune).",
));

/// The bindings of `EXPLOIT` that its entry point `retune_lazy` uses: its
/// pipeline's layout, which wgpu derives from what the entry point uses,
/// has these and no others.
pub const RETUNE: [&str; 5] = ["config", "records", "floats", "ring", "retunes"];

/// The sector bandwidth bench's (`sectors.wgsl`).
pub const SECTORS: &[Binding] = &[
    binding("sweep", "SectorSweep", Uniform, false, ""),
    binding(
        "data",
        "array<vec4<u32>>",
        ReadWrite,
        false,
        "The sectors, two vectors each.",
    ),
    binding(
        "sums",
        "array<u32>",
        ReadWrite,
        false,
        "What each invocation read, summed, so that no read is dropped.",
    ),
];

/// The probe's (`probe.wgsl`): one case an invocation or a workgroup.
pub const PROBE: &[Binding] = &[
    CONFIG,
    PARAMS,
    binding("active_set", "array<u32>", ReadWrite, true, ""),
    binding("input", "array<u32>", Read, true, ""),
    binding("output", "array<u32>", ReadWrite, true, ""),
    binding(
        "floats",
        "array<f32>",
        ReadWrite,
        true,
        "Per case, its floats (layout.wgsl): the rule's own state, for probe_after (no probe touches the past angles or bins the shared stages name, and the cases have none).",
    ),
];

/// The bindings' WGSL declarations, `@group(0) @binding(i)` in order.
pub fn wgsl(bindings: &[Binding]) -> String {
    let mut s = String::new();
    for (i, b) in bindings.iter().enumerate() {
        if !b.doc.is_empty() {
            s += &format!("// {}\n", b.doc);
        }
        let space = match b.access {
            Uniform => "uniform",
            Read => "storage, read",
            ReadWrite => "storage, read_write",
        };
        s += &format!(
            "@group(0) @binding({i}) var<{space}> {}: {};\n",
            b.name, b.ty
        );
    }
    s
}

/// The bind group layout's entries the bindings declare (the kernels'
/// pipelines derive theirs from the generated WGSL).
pub fn layout_entries(bindings: &[Binding]) -> Vec<wgpu::BindGroupLayoutEntry> {
    bindings
        .iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupLayoutEntry {
            binding: i as u32,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: match b.access {
                    Uniform => wgpu::BufferBindingType::Uniform,
                    Read => wgpu::BufferBindingType::Storage { read_only: true },
                    ReadWrite => wgpu::BufferBindingType::Storage { read_only: false },
                },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        })
        .collect()
}

/// The buffers in the bindings' order, each found by its binding's name.
pub fn in_order<'a>(
    bindings: &[Binding],
    buffer: impl Fn(&str) -> Option<&'a wgpu::Buffer>,
) -> Vec<&'a wgpu::Buffer> {
    bindings
        .iter()
        .map(|b| buffer(b.name).unwrap_or_else(|| panic!("no buffer for the binding `{}`", b.name)))
        .collect()
}

//! The Rust↔WGSL contract: every struct the buffers share is declared once
//! in Rust and generated into the shaders (src/twin.rs); here naga
//! reflects each kernel's module and checks every field's name and offset
//! and each struct's size against the Rust `#[repr(C)]` twin, and each
//! kernel's bindings against its table (src/backend/gpu/bindings.rs).

use hfsweep::backend::gpu::bindings::Access;
use hfsweep::backend::gpu::layout::{Config, Retune, TrialParams, TrialState};
use hfsweep::backend::gpu::probe::PROBE_ENTRIES;
use hfsweep::backend::gpu::{module, DENSE_ENTRIES, EXPLOIT_ENTRIES, LAZY_ENTRIES};
use hfsweep::backend::lazy::Record;
use hfsweep::model::agent::AgentConstants;
use hfsweep::model::emg::{Calibration, Emg};
use hfsweep::model::feedback::Trainer;
use hfsweep::model::task::Task;
use hfsweep::twin::Twin;

/// A struct's name, its fields' names and offsets, and its size.
type Shape = (String, Vec<(String, u32)>, u32);

/// Each struct of a WGSL module.
fn reflect(source: &str) -> Vec<Shape> {
    let module = naga::front::wgsl::parse_str(source)
        .unwrap_or_else(|e| panic!("{}", e.emit_to_string(source)));
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    module
        .types
        .iter()
        .filter_map(|(handle, ty)| match &ty.inner {
            naga::TypeInner::Struct { members, .. } => Some((
                ty.name.clone()?,
                members
                    .iter()
                    .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                    .collect(),
                layouter[handle].size,
            )),
            _ => None,
        })
        .collect()
}

/// The Rust side of `T`: its fields' names and offsets, and its size.
fn rust<T: Twin>() -> Shape {
    let fields = T::fields()
        .into_iter()
        .map(|(name, offset, _)| (name.to_string(), offset as u32))
        .collect();
    (T::NAME.to_string(), fields, std::mem::size_of::<T>() as u32)
}

#[test]
fn every_shared_struct_has_the_same_layout_in_rust_and_wgsl() {
    let twins = [
        rust::<Config>(),
        rust::<Task>(),
        rust::<Emg>(),
        rust::<Calibration>(),
        rust::<AgentConstants>(),
        rust::<Trainer>(),
        rust::<TrialParams>(),
        rust::<TrialState>(),
        rust::<Record>(),
        rust::<Retune>(),
    ];
    for (kernel, entries) in [
        ("dense", &DENSE_ENTRIES),
        ("lazy", &LAZY_ENTRIES),
        ("exploit", &EXPLOIT_ENTRIES),
    ] {
        let wgsl = reflect(&module(entries));
        for (name, fields, size) in &twins {
            let Some((_, members, wgsl_size)) = wgsl.iter().find(|(n, ..)| n == name) else {
                panic!("the {kernel} kernel's module has no struct {name}");
            };
            assert_eq!(members, fields, "{name}'s fields in the {kernel} kernel");
            assert_eq!(wgsl_size, size, "{name}'s size in the {kernel} kernel");
        }
    }
}

#[test]
fn a_field_whose_wgsl_type_aligns_otherwise_is_caught() {
    // vec2<f32> aligns to 8: after one f32 it lands at 8, not at 4 as in Rust.
    let wgsl = reflect("struct S { a: f32, b: vec2<f32>, }");
    let (_, members, size) = &wgsl[0];
    assert_eq!(members, &[("a".to_string(), 0), ("b".to_string(), 8)]);
    assert_eq!(*size, 16);
}

/// WebGPU's default limit of storage buffers a shader stage may bind: a
/// kernel within it runs under any adapter's limits, a browser's too.
const WEBGPU_STORAGE_BUFFERS: usize = 8;

/// Each entry point of a module and the bindings it uses (wgpu derives a
/// pipeline's layout from them): (entry, [(name, space)]).
fn used(source: &str) -> Vec<(String, Vec<(String, naga::AddressSpace)>)> {
    let module = naga::front::wgsl::parse_str(source).unwrap();
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .unwrap();
    module
        .entry_points
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let function = info.get_entry_point(i);
            let globals = (module.global_variables.iter())
                .filter(|(h, v)| v.binding.is_some() && !function[*h].is_empty())
                .map(|(_, v)| (v.name.clone().unwrap_or_default(), v.space))
                .collect();
            (e.name.clone(), globals)
        })
        .collect()
}

#[test]
fn each_kernel_binds_at_most_webgpus_default_of_storage_buffers() {
    for (kernel, entries) in [
        ("dense", &DENSE_ENTRIES),
        ("lazy", &LAZY_ENTRIES),
        ("exploit", &EXPLOIT_ENTRIES),
    ] {
        for (entry, globals) in used(&module(entries)) {
            let storage = (globals.iter())
                .filter(|(_, space)| matches!(space, naga::AddressSpace::Storage { .. }))
                .count();
            let uniform = (globals.iter())
                .filter(|(_, space)| *space == naga::AddressSpace::Uniform)
                .count();
            assert!(
                storage <= WEBGPU_STORAGE_BUFFERS,
                "the {kernel} kernel's {entry} binds {storage} storage buffers, more than WebGPU's default of {WEBGPU_STORAGE_BUFFERS}"
            );
            assert_eq!(
                uniform, 1,
                "the {kernel} kernel's {entry}: its config is its one uniform"
            );
        }
    }
}

#[test]
fn the_retune_binds_what_its_bind_group_is_built_from() {
    let entries = used(&module(&EXPLOIT_ENTRIES));
    let (_, globals) = entries.iter().find(|(e, _)| e == "retune_lazy").unwrap();
    let mut names: Vec<&str> = globals.iter().map(|(n, _)| n.as_str()).collect();
    names.sort_unstable();
    let mut declared = hfsweep::backend::gpu::bindings::RETUNE.to_vec();
    declared.sort_unstable();
    assert_eq!(names, declared);
}

#[test]
fn each_kernel_binds_what_its_table_declares_where_it_declares_it() {
    for (kernel, entries) in [
        ("dense", &DENSE_ENTRIES),
        ("lazy", &LAZY_ENTRIES),
        ("exploit", &EXPLOIT_ENTRIES),
        ("probe", &PROBE_ENTRIES),
    ] {
        let source = module(entries);
        let module = naga::front::wgsl::parse_str(&source).unwrap();
        let mut bound: Vec<(u32, String, Access)> = module
            .global_variables
            .iter()
            .filter_map(|(_, v)| {
                let b = v.binding.as_ref()?;
                assert_eq!(b.group, 0, "the {kernel} kernel binds only group 0");
                let access = match v.space {
                    naga::AddressSpace::Uniform => Access::Uniform,
                    naga::AddressSpace::Storage { access }
                        if access.contains(naga::StorageAccess::STORE) =>
                    {
                        Access::ReadWrite
                    }
                    _ => Access::Read,
                };
                Some((b.binding, v.name.clone().unwrap_or_default(), access))
            })
            .collect();
        bound.sort_by_key(|b| b.0);
        let declared: Vec<(u32, String, Access)> = entries
            .bindings
            .iter()
            .enumerate()
            .map(|(i, b)| (i as u32, b.name.to_string(), b.access))
            .collect();
        assert_eq!(bound, declared, "the {kernel} kernel's bindings");
    }
}

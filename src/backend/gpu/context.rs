//! Finding and choosing a wgpu adapter. Kept apart from the work so that a
//! test or a user can hand in any adapter by name.

use anyhow::bail;

/// An adapter as `hfsweep devices` lists it.
pub struct AdapterSummary {
    pub name: String,
    pub kind: String,
    pub backend: String,
    pub driver: String,
    /// A hardware GPU (discrete, integrated or virtual), not a software rasteriser.
    pub hardware: bool,
    pub max_storage_buffer_binding_size: u64,
    pub max_buffer_size: u64,
    pub max_compute_workgroups_per_dimension: u32,
}

/// Mesa's Vulkan drivers print "XDG_RUNTIME_DIR is invalid or not set" to
/// the terminal wherever it is (a Slurm job, ssh without a session, a
/// container, a notebook's kernel), though the engine shows nothing on a
/// display. A private directory of the user's keeps that noise away;
/// adapter errors still show. Call it before any thread reads the
/// environment: the binary at its start, the Python package on import.
pub fn quiet_loader() {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let set = std::env::var_os("XDG_RUNTIME_DIR");
        if set.is_some_and(|d| std::path::Path::new(&d).is_dir()) {
            return;
        }
        // SAFETY: getuid has no preconditions.
        let uid = unsafe { libc::getuid() };
        let dir = std::env::temp_dir().join(format!("hfsweep-runtime-{uid}"));
        let private = std::fs::create_dir_all(&dir).is_ok()
            && std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).is_ok();
        if private {
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
}

fn instance() -> wgpu::Instance {
    // WGPU_BACKEND and friends may override the defaults, as in wgpu's examples.
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = wgpu::Backends::PRIMARY;
    wgpu::Instance::new(desc.with_env())
}

/// Discrete before integrated before virtual before software.
fn rank(kind: wgpu::DeviceType) -> u8 {
    match kind {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    }
}

fn all() -> Vec<wgpu::Adapter> {
    let mut adapters = pollster::block_on(instance().enumerate_adapters(wgpu::Backends::PRIMARY));
    adapters.sort_by_key(|a| rank(a.get_info().device_type));
    adapters
}

/// Every adapter wgpu finds, best first.
pub fn adapters() -> Vec<AdapterSummary> {
    all()
        .iter()
        .map(|a| {
            let (info, limits) = (a.get_info(), a.limits());
            AdapterSummary {
                name: info.name,
                kind: format!("{:?}", info.device_type),
                backend: format!("{:?}", info.backend),
                hardware: rank(info.device_type) < rank(wgpu::DeviceType::Cpu),
                driver: format!("{} {}", info.driver, info.driver_info)
                    .trim()
                    .to_string(),
                max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
                max_buffer_size: limits.max_buffer_size,
                max_compute_workgroups_per_dimension: limits.max_compute_workgroups_per_dimension,
            }
        })
        .collect()
}

/// The best adapter, or the best whose name contains `name` (case-insensitive).
pub fn pick(name: Option<&str>) -> anyhow::Result<wgpu::Adapter> {
    let adapters = all();
    if adapters.is_empty() {
        bail!("no GPU adapter found (on Linux without a GPU, Mesa's lavapipe provides one: apt-get install mesa-vulkan-drivers)");
    }
    let Some(name) = name else {
        return Ok(adapters.into_iter().next().expect("not empty"));
    };
    let wanted = name.to_lowercase();
    let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
    match adapters
        .into_iter()
        .find(|a| a.get_info().name.to_lowercase().contains(&wanted))
    {
        Some(a) => Ok(a),
        None => Err(crate::sweep::InputError::new(format!(
            "--adapter {name:?}: no adapter's name contains it; found: {} (see `hfsweep devices`)",
            names.join(", ")
        ))
        .into()),
    }
}

//! Finding and choosing a wgpu adapter. Kept apart from the work so that a
//! test or a user can hand in any adapter by index, UUID or name, and a
//! cluster's scheduler by its binding (`scheduler`).

use super::scheduler::{self, Identity};
use crate::sweep::InputError;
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
    /// `domain:bus:device.function`, empty where the driver does not say.
    pub pci_bus_id: String,
    /// Vulkan's deviceUUID, where the adapter is Vulkan's.
    pub uuid: Option<String>,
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

/// An adapter's identity, for matching a scheduler's binding.
fn identity(a: &wgpu::Adapter) -> Identity {
    let info = a.get_info();
    Identity {
        hardware: rank(info.device_type) < rank(wgpu::DeviceType::Cpu),
        discrete: info.device_type == wgpu::DeviceType::DiscreteGpu,
        name: info.name,
        vendor: info.vendor,
        pci_bus_id: info.device_pci_bus_id,
        uuid: vulkan_uuid(a),
    }
}

/// A Vulkan adapter's deviceUUID (VkPhysicalDeviceIDProperties), which
/// NVIDIA's driver gives as the GPU's CUDA UUID; `None` on other backends
/// or before Vulkan 1.1.
fn vulkan_uuid(a: &wgpu::Adapter) -> Option<String> {
    use wgpu::hal::api::Vulkan;
    // SAFETY: the raw handles are only read, while `a` holds them.
    let hal = unsafe { a.as_hal::<Vulkan>() }?;
    let instance = hal.shared_instance();
    if instance.instance_api_version() < ash::vk::API_VERSION_1_1 {
        return None;
    }
    let mut id = ash::vk::PhysicalDeviceIDProperties::default();
    let mut properties = ash::vk::PhysicalDeviceProperties2::default().push_next(&mut id);
    // SAFETY: a valid physical device of this instance, which is 1.1.
    unsafe {
        instance
            .raw_instance()
            .get_physical_device_properties2(hal.raw_physical_device(), &mut properties)
    };
    Some(scheduler::uuid_text(id.device_uuid))
}

/// Every adapter wgpu finds, best first.
pub fn adapters() -> Vec<AdapterSummary> {
    all()
        .iter()
        .map(|a| {
            let (info, limits, id) = (a.get_info(), a.limits(), identity(a));
            AdapterSummary {
                pci_bus_id: id.pci_bus_id,
                uuid: id.uuid,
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

/// The scheduler's bindings of this task to a GPU, read from the
/// environment (`scheduler::bindings`): none, or those set, in order.
pub fn bound() -> Result<Vec<scheduler::Binding>, InputError> {
    scheduler::bindings(|k| std::env::var(k).ok()).map_err(InputError::new)
}

/// The adapter `--adapter` names (an index in `hfsweep devices`' list, a
/// UUID or part of a name), else the one the scheduler bound this task to,
/// else the best; with what chose it, for the run's `backend:` line.
pub fn pick(asked: Option<&str>) -> anyhow::Result<(wgpu::Adapter, Option<String>)> {
    let adapters = all();
    if adapters.is_empty() {
        bail!("no GPU adapter found (on Linux without a GPU, Mesa's lavapipe provides one: apt-get install mesa-vulkan-drivers)");
    }
    let ids: Vec<Identity> = adapters.iter().map(identity).collect();
    let (at, why) = match asked {
        Some(wanted) => (
            scheduler::asked(wanted, &ids).map_err(InputError::new)?,
            None,
        ),
        None => match scheduler::deciding(&bound()?, &ids) {
            Some(b) => {
                let at = scheduler::chosen(b, &ids).map_err(InputError::new)?;
                (at, Some(format!("bound by {}={}", b.variable, b.value)))
            }
            None => (0, None),
        },
    };
    let adapter = adapters.into_iter().nth(at).expect("an index into them");
    Ok((adapter, why))
}

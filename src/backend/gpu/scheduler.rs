//! The GPU a cluster's scheduler bound this task to. Slurm (`--gres=gpu:1`)
//! and its peers say it in `CUDA_VISIBLE_DEVICES`, `ROCR_VISIBLE_DEVICES`
//! or `SLURM_STEP_GPUS`, as indices or UUIDs; Vulkan ignores them, so
//! without cgroup isolation every task of a node would take the same "best"
//! adapter. Here the binding is matched to an adapter by its UUID (Vulkan's
//! deviceUUID, which NVIDIA's driver gives as CUDA's) or, for an index, by
//! its place in PCI bus order among that vendor's hardware adapters (CUDA's
//! order with `CUDA_DEVICE_ORDER=PCI_BUS_ID`, and its default's on a node of
//! one model of GPU).

/// What `hfsweep devices` and the matching know of an adapter.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Identity {
    pub name: String,
    /// PCI vendor id (0x10de NVIDIA, 0x1002 AMD).
    pub vendor: u32,
    pub hardware: bool,
    /// A discrete GPU (not an integrated one beside it).
    pub discrete: bool,
    /// `domain:bus:device.function`, empty where the driver does not say.
    pub pci_bus_id: String,
    /// Vulkan's deviceUUID as 8-4-4-4-12 hex digits, where the adapter
    /// is Vulkan's.
    pub uuid: Option<String>,
}

const NVIDIA: u32 = 0x10de;
const AMD: u32 = 0x1002;

/// The variables a scheduler binds GPUs by, in the order they are read,
/// each with the vendor whose GPUs it names (`None`: any).
const VARIABLES: [(&str, Option<u32>); 3] = [
    ("CUDA_VISIBLE_DEVICES", Some(NVIDIA)),
    ("ROCR_VISIBLE_DEVICES", Some(AMD)),
    ("SLURM_STEP_GPUS", None),
];

/// One GPU named by a variable.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Named {
    Index(usize),
    /// A UUID or its leading digits, lower case, without `GPU-`.
    Uuid(String),
}

/// A binding the environment gives: the variable, its value, and the GPU
/// this task takes (the first it names: one GPU a task).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Binding {
    pub variable: &'static str,
    pub value: String,
    vendor: Option<u32>,
    /// `None`: the variable binds no GPU at all (empty, or `-1`).
    pub first: Option<Named>,
}

/// Every variable set in `env` that binds GPUs, in the order read; an
/// error names a value that is neither indices nor UUIDs, or a MIG
/// instance (Vulkan cannot open one).
pub fn bindings(env: impl Fn(&str) -> Option<String>) -> Result<Vec<Binding>, String> {
    let mut out = Vec::new();
    for (variable, vendor) in VARIABLES {
        let Some(value) = env(variable) else { continue };
        let first = value.split(',').next().unwrap_or("").trim();
        let first = match first {
            "" | "-1" | "none" | "NoDevFiles" => None,
            s if s.starts_with("MIG-") => {
                return Err(format!("{variable}={value}: {s} is a MIG instance, which Vulkan cannot open; give this task a whole GPU, or run it with --backend cpu"));
            }
            s => Some(named(s).ok_or_else(|| {
                format!("{variable}={value}: {s:?} is neither a GPU index nor a UUID (GPU-…)")
            })?),
        };
        out.push(Binding {
            variable,
            value,
            vendor,
            first,
        });
    }
    Ok(out)
}

/// The binding that decides among `adapters`: the first whose vendor has a
/// hardware adapter here (Slurm sets CUDA_VISIBLE_DEVICES on an AMD node
/// too), else the first.
pub fn deciding<'a>(bindings: &'a [Binding], adapters: &[Identity]) -> Option<&'a Binding> {
    let has = |b: &&Binding| {
        b.vendor
            .is_none_or(|v| adapters.iter().any(|a| a.hardware && a.vendor == v))
    };
    bindings.iter().find(has).or(bindings.first())
}

fn named(s: &str) -> Option<Named> {
    if let Ok(i) = s.parse::<usize>() {
        return Some(Named::Index(i));
    }
    let hex = s.strip_prefix("GPU-").unwrap_or(s).to_ascii_lowercase();
    let digits = hex.chars().filter(char::is_ascii_hexdigit).count();
    let only = hex.chars().all(|c| c.is_ascii_hexdigit() || c == '-');
    (only && digits >= 4).then_some(Named::Uuid(hex))
}

/// Which of `adapters` `binding` names, as an index into them, or why none.
pub fn chosen(binding: &Binding, adapters: &[Identity]) -> Result<usize, String> {
    let said = format!("{}={}", binding.variable, binding.value);
    let Some(first) = &binding.first else {
        return Err(format!(
            "{said} binds this task to no GPU; run it with --backend cpu (or unset {})",
            binding.variable
        ));
    };
    let listed = || {
        let each: Vec<String> = adapters.iter().map(shown).collect();
        match each.is_empty() {
            true => "no adapter".to_string(),
            false => each.join("; "),
        }
    };
    match first {
        Named::Uuid(u) => adapters
            .iter()
            .position(|a| a.uuid.as_ref().is_some_and(|id| id.starts_with(u.as_str())))
            .ok_or_else(|| {
                // ROCm's UUIDs are not the Vulkan driver's.
                let amd = match binding.vendor {
                    Some(AMD) => "; ROCm's GPU UUIDs are not Vulkan's: bind AMD GPUs by index",
                    _ => "",
                };
                format!("{said} binds this task to GPU-{u}, which is not among the adapters found: {} (see `hfsweep devices`){amd}", listed())
            }),
        Named::Index(i) => {
            let candidates = |discrete: bool| -> Vec<usize> {
                (0..adapters.len())
                    .filter(|&k| adapters[k].hardware && (!discrete || adapters[k].discrete))
                    .filter(|&k| binding.vendor.is_none_or(|v| adapters[k].vendor == v))
                    .collect()
            };
            // SLURM_STEP_GPUS names any vendor's: its GPUs, not an
            // integrated one beside them, where there are discrete ones.
            let mut order = candidates(binding.vendor.is_none() && !candidates(true).is_empty());
            if order.len() > 1 {
                if let Some(&k) = order.iter().find(|&&k| adapters[k].pci_bus_id.is_empty()) {
                    return Err(format!("{said} names a GPU by its place in PCI bus order, but the driver gives {} no bus id; bind this task by UUID, or choose with --adapter INDEX|UUID (see `hfsweep devices`)", adapters[k].name));
                }
            }
            order.sort_by(|&a, &b| adapters[a].pci_bus_id.cmp(&adapters[b].pci_bus_id));
            order.get(*i).copied().ok_or_else(|| {
                // A container without NVIDIA's graphics capability has
                // no Vulkan driver for its GPUs.
                let hint = match order.is_empty() {
                    true => "; in a container, NVIDIA's Vulkan driver appears only where NVIDIA_DRIVER_CAPABILITIES includes `graphics`",
                    false => "",
                };
                format!("{said} binds this task to GPU {i} of this node, but only {} {} found in PCI bus order: {} (see `hfsweep devices`){hint}", order.len(), match binding.vendor {
                    Some(NVIDIA) => "NVIDIA hardware adapters are",
                    Some(AMD) => "AMD hardware adapters are",
                    _ => "hardware adapters are",
                }, listed())
            })
        }
    }
}

/// An adapter as the messages name it: its name, bus id and UUID.
pub fn shown(a: &Identity) -> String {
    let mut s = a.name.clone();
    if !a.pci_bus_id.is_empty() {
        s += &format!(", bus {}", a.pci_bus_id);
    }
    if let Some(u) = &a.uuid {
        s += &format!(", GPU-{u}");
    }
    s
}

/// Which of `adapters` `--adapter` names: its index in `hfsweep devices`'
/// list, a UUID (or its leading digits), or part of its name.
pub fn asked(wanted: &str, adapters: &[Identity]) -> Result<usize, String> {
    let lower = wanted.to_lowercase();
    let by_name = || (adapters.iter()).position(|a| a.name.to_lowercase().contains(&lower));
    if let Ok(i) = wanted.parse::<usize>() {
        // (A number beyond the list may be a model's, as `4090`.)
        return (i < adapters.len()).then_some(i).or_else(by_name).ok_or_else(|| {
            format!("--adapter {i}: taken as an index, but `hfsweep devices` lists {} adapters, 0 to {}, and none has {i} in its name", adapters.len(), adapters.len().saturating_sub(1))
        });
    }
    let by_uuid = match named(wanted) {
        Some(Named::Uuid(u)) => (adapters.iter())
            .position(|a| a.uuid.as_ref().is_some_and(|id| id.starts_with(u.as_str()))),
        _ => None,
    };
    by_uuid.or_else(by_name).ok_or_else(|| {
        let each: Vec<String> = adapters.iter().map(shown).collect();
        format!("--adapter {wanted:?}: no adapter has that index, UUID or name; found: {} (see `hfsweep devices`)", each.join("; "))
    })
}

/// Vulkan's 16-byte deviceUUID as 8-4-4-4-12 lower-case hex digits.
pub fn uuid_text(bytes: [u8; 16]) -> String {
    let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    format!(
        "{}-{}-{}-{}-{}",
        &hex[..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..]
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gpu(name: &str, vendor: u32, bus: &str, uuid: &str) -> Identity {
        Identity {
            name: name.into(),
            vendor,
            hardware: true,
            discrete: true,
            pci_bus_id: bus.into(),
            uuid: Some(uuid.into()),
        }
    }

    /// Four NVIDIA GPUs listed out of bus order, and a software adapter.
    fn node() -> Vec<Identity> {
        let mut lavapipe = gpu(
            "llvmpipe",
            0x10005,
            "",
            "6d657361-3232-2e33-2e36-000000000000",
        );
        (lavapipe.hardware, lavapipe.discrete) = (false, false);
        vec![
            gpu(
                "H100 c",
                NVIDIA,
                "0000:c1:00.0",
                "cccccccc-0000-0000-0000-000000000003",
            ),
            gpu(
                "H100 a",
                NVIDIA,
                "0000:41:00.0",
                "aaaaaaaa-0000-0000-0000-000000000001",
            ),
            lavapipe,
            gpu(
                "H100 d",
                NVIDIA,
                "0000:e1:00.0",
                "dddddddd-0000-0000-0000-000000000004",
            ),
            gpu(
                "H100 b",
                NVIDIA,
                "0000:81:00.0",
                "bbbbbbbb-0000-0000-0000-000000000002",
            ),
        ]
    }

    fn env<'a>(pairs: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| {
            pairs
                .iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    }

    fn pick(pairs: &[(&str, &str)]) -> Result<String, String> {
        pick_on(pairs, &node())
    }

    fn pick_on(pairs: &[(&str, &str)], on: &[Identity]) -> Result<String, String> {
        let all = bindings(env(pairs))?;
        let b = deciding(&all, on).expect("a binding");
        chosen(b, on).map(|i| on[i].name.clone())
    }

    #[test]
    fn an_index_is_a_place_in_pci_bus_order() {
        for (value, name) in [
            ("0", "H100 a"),
            ("1", "H100 b"),
            ("2", "H100 c"),
            ("3,0", "H100 d"),
        ] {
            assert_eq!(
                pick(&[("CUDA_VISIBLE_DEVICES", value)]).unwrap(),
                name,
                "{value}"
            );
        }
        assert_eq!(pick(&[("SLURM_STEP_GPUS", "1")]).unwrap(), "H100 b");
        let e = pick(&[("CUDA_VISIBLE_DEVICES", "4")]).unwrap_err();
        assert!(e.contains("CUDA_VISIBLE_DEVICES=4 binds this task to GPU 4 of this node, but only 4 NVIDIA hardware adapters are found"), "{e}");
        // No AMD GPU here.
        let e = pick(&[("ROCR_VISIBLE_DEVICES", "0")]).unwrap_err();
        assert!(e.contains("only 0 AMD hardware adapters"), "{e}");
    }

    #[test]
    fn a_uuid_or_its_leading_digits_names_one_gpu() {
        let pairs = [(
            "CUDA_VISIBLE_DEVICES",
            "GPU-dddddddd-0000-0000-0000-000000000004",
        )];
        assert_eq!(pick(&pairs).unwrap(), "H100 d");
        assert_eq!(
            pick(&[("CUDA_VISIBLE_DEVICES", "GPU-BBBBBBBB")]).unwrap(),
            "H100 b"
        );
        let e = pick(&[("CUDA_VISIBLE_DEVICES", "GPU-0123abcd")]).unwrap_err();
        assert!(
            e.contains(
                "GPU-0123abcd, which is not among the adapters found: H100 c, bus 0000:c1:00.0"
            ),
            "{e}"
        );
    }

    #[test]
    fn cuda_comes_first_and_an_empty_binding_binds_none() {
        let both = [("SLURM_STEP_GPUS", "0"), ("CUDA_VISIBLE_DEVICES", "2")];
        assert_eq!(pick(&both).unwrap(), "H100 c");
        for none in ["", "-1"] {
            let e = pick(&[("CUDA_VISIBLE_DEVICES", none)]).unwrap_err();
            assert!(
                e.contains("binds this task to no GPU; run it with --backend cpu"),
                "{e}"
            );
        }
        assert!(bindings(env(&[])).unwrap().is_empty());
        let e = bindings(env(&[("CUDA_VISIBLE_DEVICES", "gpu0")])).unwrap_err();
        assert!(
            e.contains("\"gpu0\" is neither a GPU index nor a UUID"),
            "{e}"
        );
        let e = bindings(env(&[("CUDA_VISIBLE_DEVICES", "MIG-GPU-aaaa/1/0")])).unwrap_err();
        assert!(
            e.contains("is a MIG instance, which Vulkan cannot open"),
            "{e}"
        );
    }

    #[test]
    fn an_amd_node_reads_rocr_past_a_cuda_binding() {
        let amd: Vec<Identity> = node()
            .into_iter()
            .map(|a| Identity {
                vendor: if a.hardware { AMD } else { a.vendor },
                ..a
            })
            .collect();
        let both = [("CUDA_VISIBLE_DEVICES", "0"), ("ROCR_VISIBLE_DEVICES", "3")];
        assert_eq!(pick_on(&both, &amd).unwrap(), "H100 d");
        let e = pick_on(&[("ROCR_VISIBLE_DEVICES", "GPU-0123abcd")], &amd).unwrap_err();
        assert!(e.contains("ROCm's GPU UUIDs are not Vulkan's"), "{e}");
    }

    #[test]
    fn an_index_needs_every_bus_id_and_skips_an_integrated_gpu() {
        let mut n = node();
        n.push(Identity {
            name: "Intel UHD".into(),
            vendor: 0x8086,
            hardware: true,
            discrete: false,
            pci_bus_id: "0000:00:02.0".into(),
            uuid: None,
        });
        assert_eq!(pick_on(&[("SLURM_STEP_GPUS", "0")], &n).unwrap(), "H100 a");
        n[0].pci_bus_id.clear();
        let e = pick_on(&[("CUDA_VISIBLE_DEVICES", "1")], &n).unwrap_err();
        assert!(
            e.contains("the driver gives H100 c no bus id; bind this task by UUID"),
            "{e}"
        );
    }

    #[test]
    fn adapter_takes_an_index_a_uuid_or_a_name() {
        let n = node();
        assert_eq!(asked("3", &n), Ok(3));
        assert_eq!(asked("GPU-aaaaaaaa", &n), Ok(1));
        assert_eq!(asked("bbbbbbbb-0000", &n), Ok(4));
        assert_eq!(asked("llvm", &n), Ok(2));
        assert!(asked("9", &n)
            .unwrap_err()
            .contains("taken as an index, but `hfsweep devices` lists 5 adapters, 0 to 4"));
        let mut named = n.clone();
        named[3].name = "RTX 4090".into();
        assert_eq!(asked("4090", &named), Ok(3));
        assert!(asked("radeon", &n)
            .unwrap_err()
            .contains("no adapter has that index, UUID or name"));
    }

    #[test]
    fn a_uuid_is_written_as_vulkan_and_cuda_write_it() {
        let bytes = [0x8a, 0x1b, 0, 0xff, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12];
        assert_eq!(uuid_text(bytes), "8a1b00ff-0102-0304-0506-0708090a0b0c");
    }
}

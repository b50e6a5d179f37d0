//! How much more memory this process may take: the least of what the machine
//! has available, what its cgroup (a container, a Slurm job) still allows,
//! and what its address-space limit (`ulimit -v`) leaves. Read from /proc and
//! /sys on Linux; elsewhere nothing is known and no check refuses.

/// Memory this process may still take, and the limit that sets it.
#[derive(Clone, Copy, Debug)]
pub struct Available {
    pub bytes: u64,
    pub limit: &'static str,
}

/// The tightest of the limits that can be read here.
pub fn available() -> Option<Available> {
    [
        machine().map(|b| (b, "the machine's available memory")),
        cgroup().map(|b| (b, "its cgroup's memory limit")),
        address_space().map(|b| (b, "its address-space limit (ulimit -v)")),
    ]
    .into_iter()
    .flatten()
    .min_by_key(|&(b, _)| b)
    .map(|(bytes, limit)| Available { bytes, limit })
}

/// The value of a `Key:  N kB` line of a /proc file, in bytes.
fn proc_kib(path: &str, key: &str) -> Option<u64> {
    let text = std::fs::read_to_string(path).ok()?;
    let line = text.lines().find(|l| l.starts_with(key))?;
    let kib: u64 = line[key.len()..].split_whitespace().next()?.parse().ok()?;
    Some(kib * 1024)
}

fn machine() -> Option<u64> {
    proc_kib("/proc/meminfo", "MemAvailable:")
}

/// cgroup v2 (`memory.max` − `memory.current`) or v1 (`limit_in_bytes` −
/// `usage_in_bytes`) of this process's cgroup, where a limit is set.
fn cgroup() -> Option<u64> {
    let read = |p: String| -> Option<u64> { std::fs::read_to_string(p).ok()?.trim().parse().ok() };
    let own = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    for line in own.lines() {
        let mut fields = line.splitn(3, ':');
        let (_, controllers, path) = (fields.next()?, fields.next()?, fields.next()?);
        if controllers.is_empty() {
            let dir = format!("/sys/fs/cgroup{path}");
            if let (Some(max), Some(current)) = (
                read(format!("{dir}/memory.max")),
                read(format!("{dir}/memory.current")),
            ) {
                return Some(max.saturating_sub(current));
            }
        } else if controllers.split(',').any(|c| c == "memory") {
            let dir = format!("/sys/fs/cgroup/memory{path}");
            if let (Some(max), Some(used)) = (
                read(format!("{dir}/memory.limit_in_bytes")),
                read(format!("{dir}/memory.usage_in_bytes")),
            ) {
                // v1 reports "no limit" as a huge number near 2^63.
                if max < 1 << 60 {
                    return Some(max.saturating_sub(used));
                }
            }
        }
    }
    None
}

/// RLIMIT_AS less the address space already mapped.
fn address_space() -> Option<u64> {
    let limits = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = limits
        .lines()
        .find(|l| l.starts_with("Max address space"))?;
    let soft: u64 = line["Max address space".len()..]
        .split_whitespace()
        .next()?
        .parse()
        .ok()?; // "unlimited" does not parse: no limit
    let mapped = proc_kib("/proc/self/status", "VmSize:").unwrap_or(0);
    Some(soft.saturating_sub(mapped))
}

/// Bytes in the largest binary unit that keeps the number at least 1.
pub fn bytes(n: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut x = n as f64;
    let mut unit = 0;
    while x >= 1024.0 && unit + 1 < UNITS.len() {
        x /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{n} B")
    } else {
        format!("{x:.1} {}", UNITS[unit])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_read_as_binary_units() {
        assert_eq!(bytes(512), "512 B");
        assert_eq!(bytes(3 << 29), "1.5 GiB");
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn linux_always_has_a_figure() {
        let a = available().expect("MemAvailable is always there on Linux");
        assert!(a.bytes > 0, "{a:?}");
    }
}

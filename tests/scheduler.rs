//! A cluster scheduler's GPU binding through the binary (the matching on
//! faked nodes of several GPUs is backend/gpu/scheduler.rs's unit tests):
//! a bound GPU that is not found stops the run before any work, an empty
//! binding sends `auto` to the CPU, and a UUID the binding or `--adapter`
//! names takes that adapter.

mod common;

use common::{command, scratch};

fn run(out: &std::path::Path, env: &[(&str, &str)], extra: &[&str]) -> std::process::Output {
    let mut args = vec!["run", "sweeps/smoke.toml", "--out", out.to_str().unwrap()];
    args.extend(extra);
    let mut c = command(&args);
    for v in [
        "CUDA_VISIBLE_DEVICES",
        "ROCR_VISIBLE_DEVICES",
        "SLURM_STEP_GPUS",
    ] {
        c.env_remove(v);
    }
    c.envs(env.iter().copied()).output().unwrap()
}

#[test]
fn a_bound_gpu_not_found_stops_the_run_before_any_work() {
    let dir = scratch("scheduler-missing");
    for (variable, value, says) in [
        ("CUDA_VISIBLE_DEVICES", "7", "CUDA_VISIBLE_DEVICES=7 binds this task to GPU 7 of this node, but only 0 NVIDIA hardware adapters are found"),
        ("CUDA_VISIBLE_DEVICES", "GPU-0123abcd-aaaa", "CUDA_VISIBLE_DEVICES=GPU-0123abcd-aaaa binds this task to GPU-0123abcd-aaaa, which is not among the adapters found"),
        ("SLURM_STEP_GPUS", "gpu1", "SLURM_STEP_GPUS=gpu1: \"gpu1\" is neither a GPU index nor a UUID"),
    ] {
        for backend in ["auto", "gpu"] {
            let o = run(&dir, &[(variable, value)], &["--backend", backend]);
            let err = String::from_utf8_lossy(&o.stderr);
            if backend == "gpu" && err.contains("no GPU adapter found") {
                continue;
            }
            assert!(!o.status.success() && err.contains(says), "{backend}: {err}");
            assert!(!dir.exists(), "nothing is written");
        }
    }
}

#[test]
fn an_empty_binding_sends_auto_to_the_cpu() {
    let dir = scratch("scheduler-none");
    let o = run(&dir, &[("CUDA_VISIBLE_DEVICES", "")], &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("backend: cpu") && err.contains("(auto: CUDA_VISIBLE_DEVICES= binds no GPU)"),
        "{err}"
    );
}

#[test]
fn a_uuid_the_binding_or_adapter_names_takes_that_adapter() {
    if common::gpu(None).is_none() {
        return;
    }
    let devices = String::from_utf8(command(&["devices"]).output().unwrap().stdout).unwrap();
    let uuid = devices
        .split_whitespace()
        .find(|w| w.starts_with("GPU-"))
        .expect("a Vulkan adapter's UUID")
        .to_string();
    let first = devices.lines().find(|l| l.starts_with("0: ")).unwrap();
    let name = first[3..].split(" (").next().unwrap();
    let bound = run(
        &scratch("scheduler-uuid"),
        &[("SLURM_STEP_GPUS", &uuid)],
        &["--backend", "gpu"],
    );
    let err = String::from_utf8_lossy(&bound.stderr);
    assert!(bound.status.success(), "{err}");
    assert!(
        err.contains(name) && err.contains(&format!("bound by SLURM_STEP_GPUS={uuid}")),
        "{err}"
    );
    // --adapter by UUID prefix overrides a binding that names no such GPU.
    let prefix = &uuid[..12];
    let env = [("CUDA_VISIBLE_DEVICES", "5")];
    let asked = run(
        &scratch("scheduler-adapter"),
        &env,
        &["--backend", "gpu", "--adapter", prefix],
    );
    let err = String::from_utf8_lossy(&asked.stderr);
    assert!(
        asked.status.success() && err.contains(name) && !err.contains("bound by"),
        "{err}"
    );
    let o = run(
        &scratch("scheduler-index"),
        &[],
        &["--backend", "gpu", "--adapter", "99"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains("--adapter 99: taken as an index, but `hfsweep devices` lists"),
        "{err}"
    );
}

#[test]
fn a_binding_it_cannot_read_is_said_by_devices_and_overridden_by_adapter() {
    let mig = [("CUDA_VISIBLE_DEVICES", "MIG-GPU-aaaa/1/0")];
    let mut c = command(&["devices"]);
    let o = c.envs(mig).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && text.contains("is a MIG instance, which Vulkan cannot open"),
        "{text}"
    );
    let o = run(&scratch("scheduler-mig"), &mig, &[]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("MIG instance"));
    if common::gpu(None).is_none() {
        return;
    }
    let o = run(&scratch("scheduler-mig-adapter"), &mig, &["--adapter", "0"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && err.contains("backend: gpu"), "{err}");
}

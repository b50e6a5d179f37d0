//! What the test files share; each uses a part of it.
#![allow(dead_code)]

pub mod browser;

use hfsweep::backend::gpu::Gpu;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

/// A fresh directory under the target directory, removed first if it exists.
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The binary with `args`, its output captured.
pub fn command(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hfsweep"));
    c.args(args).stdout(Stdio::piped()).stderr(Stdio::piped());
    c
}

/// Starts `hfsweep run SWEEP` on the fast CPU backend into `out`, in
/// batches of 2 unless `extra` says otherwise.
pub fn run_into(sweep: &str, out: &Path, extra: &[&str]) -> Child {
    let mut args = vec!["run", sweep, "--backend", "cpu", "--out"];
    args.push(out.to_str().unwrap());
    args.extend(extra);
    if !extra.contains(&"--batch") {
        args.extend(["--batch", "2"]);
    }
    command(&args).spawn().unwrap()
}

/// Runs the binary and insists that it succeeds.
pub fn hfsweep(args: &[&str]) -> Output {
    let o = Command::new(env!("CARGO_BIN_EXE_hfsweep"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// Sweep `text`, written as `dir/NAME.toml`, run on the fast CPU backend
/// into `dir/NAME`.
pub fn run_text(dir: &Path, name: &str, text: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, text).unwrap();
    let out = dir.join(name);
    let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());
    hfsweep(&["run", f, "--backend", "cpu", "--out", o]);
    out
}

/// A sweep's results on the fast CPU backend, in a directory of the test's own.
pub fn results(sweep: &str, name: &str) -> PathBuf {
    let out = scratch(name);
    hfsweep(&[
        "run",
        sweep,
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    out
}

/// The first adapter wgpu finds, with an optional memory budget. With no
/// adapter the caller skips loudly, unless HFSWEEP_REQUIRE_GPU=1 (CI), where
/// a missing adapter fails the test.
pub fn gpu(memory: Option<u64>) -> Option<Gpu> {
    match Gpu::new(None, memory) {
        Ok(g) => Some(g),
        Err(e) if std::env::var("HFSWEEP_REQUIRE_GPU").is_ok_and(|v| v == "1") => {
            panic!("HFSWEEP_REQUIRE_GPU=1 but no GPU: {e:#}")
        }
        Err(e) => {
            eprintln!(
                "SKIPPED: no GPU adapter ({e:#}); install mesa-vulkan-drivers to run the GPU tests"
            );
            None
        }
    }
}

/// Runs `hfsweep run SWEEP --resume` into `out` (as `run_into`) again and
/// again, each try SIGKILLed after a random wait below `most` (10 ms more
/// after each kill, so that a loaded machine, where a resume takes longer to
/// reach its first batch, finishes too) unless it finished first, and `after(kills, rng)` between a kill and the next try,
/// until a try finishes (which must succeed); the number of kills. At
/// most 400 tries.
pub fn killed_until_done(
    sweep: &str,
    out: &Path,
    rng: &mut rand_chacha::ChaCha8Rng,
    most: std::time::Duration,
    after: &mut dyn FnMut(usize, &mut rand_chacha::ChaCha8Rng),
) -> usize {
    use rand::Rng;
    let mut kills = 0;
    loop {
        let mut child = run_into(sweep, out, &["--resume"]);
        let started = std::time::Instant::now();
        let wait = rng.random_range(10..most.as_millis() as u64 + 10 * kills as u64);
        while started.elapsed().as_millis() < u128::from(wait)
            && child.try_wait().unwrap().is_none()
        {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        if let Some(status) = child.try_wait().unwrap() {
            let o = child.wait_with_output().unwrap();
            assert!(status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            return kills;
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        kills += 1;
        after(kills, rng);
        assert!(kills < 400, "the run never finished");
    }
}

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

/// `hfsweep run SWEEP` on the fast CPU backend into `out`, in batches of 2
/// unless `extra` says otherwise.
pub fn run_command(sweep: &str, out: &Path, extra: &[&str]) -> Command {
    let mut args = vec!["run", sweep, "--backend", "cpu", "--out"];
    args.push(out.to_str().unwrap());
    args.extend(extra);
    if !extra.contains(&"--batch") {
        args.extend(["--batch", "2"]);
    }
    command(&args)
}

/// Starts `run_command(sweep, out, extra)`.
pub fn run_into(sweep: &str, out: &Path, extra: &[&str]) -> Child {
    run_command(sweep, out, extra).spawn().unwrap()
}

/// Polls `ready` until it holds; `what` names it if it never does. The
/// bound only ends a test that would otherwise hang: nothing here waits a
/// fixed time for a run to get somewhere, so a fast machine or a busy one
/// sees the same states.
pub fn wait_until(what: &str, mut ready: impl FnMut() -> bool) {
    let started = std::time::Instant::now();
    while !ready() {
        assert!(
            started.elapsed() < std::time::Duration::from_secs(300),
            "{what}: not after 300 s"
        );
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
}

/// Waits `ms` milliseconds between starting two processes, so that they
/// meet at varied moments: nothing after it may depend on where either is.
pub fn stagger(ms: u64) {
    std::thread::sleep(std::time::Duration::from_millis(ms));
}

/// Where a run held by [`hold`] says it is held: beside `out`.
pub fn held_file(out: &Path) -> PathBuf {
    out.with_extension("held")
}

/// Makes `c`, a run into `out`, stop and wait at `point` (src/hold.rs).
pub fn hold(c: &mut Command, out: &Path, point: &str) {
    let _ = std::fs::remove_file(held_file(out));
    c.env("HFSWEEP_HOLD", point)
        .env("HFSWEEP_HELD", held_file(out));
}

/// Waits until `child`, a run into `out` started with [`hold`], is held
/// (true) or has exited without reaching its point (false).
pub fn wait_held(child: &mut Child, out: &Path) -> bool {
    let held = held_file(out);
    let mut exited = false;
    wait_until("the run neither held nor exited", || {
        exited = child.try_wait().unwrap().is_some();
        exited || held.exists()
    });
    held.exists()
}

/// Starts `c`, a run into `out`, held at `point`; returns once it is held.
pub fn start_held(mut c: Command, out: &Path, point: &str) -> Child {
    hold(&mut c, out, point);
    let mut child = c.spawn().unwrap();
    assert!(
        wait_held(&mut child, out),
        "the run ended before it reached {point}"
    );
    child
}

/// Lets a held run go on.
pub fn release(out: &Path) {
    std::fs::remove_file(held_file(out)).unwrap();
}

/// A child's standard error, read as it comes, so that a test can wait for
/// what it says.
pub struct Stderr {
    bytes: std::sync::Arc<std::sync::Mutex<Vec<u8>>>,
    reader: std::thread::JoinHandle<()>,
}

impl Stderr {
    /// Takes `child`'s piped stderr.
    pub fn of(child: &mut Child) -> Stderr {
        use std::io::Read;
        let bytes = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let mut pipe = child.stderr.take().expect("stderr is piped");
        let into = bytes.clone();
        let reader = std::thread::spawn(move || {
            let mut buffer = [0u8; 4096];
            while let Ok(n @ 1..) = pipe.read(&mut buffer) {
                into.lock().unwrap().extend_from_slice(&buffer[..n]);
            }
        });
        Stderr { bytes, reader }
    }

    /// Waits until the child has said `words`.
    pub fn wait_for(&self, words: &str) {
        wait_until(&format!("no {words:?} on stderr"), || {
            String::from_utf8_lossy(&self.bytes.lock().unwrap()).contains(words)
        });
    }

    /// All the child said, once it has closed its stderr (exited).
    pub fn all(self) -> String {
        self.reader.join().unwrap();
        String::from_utf8_lossy(&self.bytes.lock().unwrap()).into_owned()
    }
}

/// Every file under `dir` with its bytes, to see that a command changed
/// nothing; lock files apart, which every writer signs.
pub fn listing(dir: &Path) -> std::collections::BTreeMap<PathBuf, Vec<u8>> {
    let mut files = std::collections::BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let path = e.unwrap().path();
            if path.is_dir() {
                todo.push(path);
            } else if path.extension().is_none_or(|e| e != "lock") {
                // Unreadable files (a test's) count by their name alone.
                files.insert(path.clone(), std::fs::read(&path).unwrap_or_default());
            }
        }
    }
    files
}

/// The paths whose contents differ between two listings.
pub fn changed(
    before: &std::collections::BTreeMap<PathBuf, Vec<u8>>,
    after: &std::collections::BTreeMap<PathBuf, Vec<u8>>,
) -> Vec<PathBuf> {
    let paths: std::collections::BTreeSet<&PathBuf> = before.keys().chain(after.keys()).collect();
    paths
        .into_iter()
        .filter(|p| before.get(*p) != after.get(*p))
        .cloned()
        .collect()
}

/// The binary with `args`, as a user who is not root where the test runs
/// as root (so that a file's permissions bind it); `dir`, which it writes,
/// is made theirs first.
pub fn unprivileged(dir: &Path, args: &[&str]) -> Output {
    use std::os::unix::process::CommandExt;
    let mut c = command(args);
    if unsafe { libc::geteuid() } == 0 {
        const NOBODY: u32 = 65534;
        let status = Command::new("chown")
            .args(["-R", &format!("{NOBODY}:{NOBODY}")])
            .arg(dir)
            .status()
            .unwrap();
        assert!(status.success());
        c.uid(NOBODY).gid(NOBODY);
    }
    c.output().unwrap()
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
    run_cpu(file.to_str().unwrap(), &out);
    out
}

/// `hfsweep run SWEEP` on the fast CPU backend into `out`.
pub fn run_cpu(sweep: &str, out: &Path) {
    hfsweep(&[
        "run",
        sweep,
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
}

/// A sweep's results on the fast CPU backend, in a directory of the test's own.
pub fn results(sweep: &str, name: &str) -> PathBuf {
    let out = scratch(name);
    run_cpu(sweep, &out);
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
/// again until a try finishes (which must succeed), and `after(kills, rng)`
/// between each SIGKILL and the next try; the number of kills. The first six
/// tries, and every other one after them, are held (src/hold.rs) at a
/// random step of writing one of their first three batches and killed
/// there, which interrupts the run whatever the machine's speed; the others
/// are killed after a random wait below `most` (10 ms more after each
/// kill), which can land anywhere, inside a write too, or finish the run.
/// At most 400 tries.
pub fn killed_until_done(
    sweep: &str,
    out: &Path,
    rng: &mut rand_chacha::ChaCha8Rng,
    most: std::time::Duration,
    after: &mut dyn FnMut(usize, &mut rand_chacha::ChaCha8Rng),
) -> usize {
    use rand::Rng;
    const PHASES: [&str; 4] = ["trials", "curves", "manifest", "written"];
    let mut kills = 0;
    for tries in 0..400 {
        let mut c = run_command(sweep, out, &["--resume"]);
        let held = tries < 6 || tries % 2 == 0;
        if held {
            let point = format!(
                "{}:{}",
                rng.random_range(1..=3),
                PHASES[rng.random_range(0..PHASES.len())]
            );
            hold(&mut c, out, &point);
        }
        let mut child = c.spawn().unwrap();
        if held {
            wait_held(&mut child, out);
        } else {
            let started = std::time::Instant::now();
            let wait = rng.random_range(10..most.as_millis() as u64 + 10 * kills as u64);
            while started.elapsed().as_millis() < u128::from(wait)
                && child.try_wait().unwrap().is_none()
            {
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
        }
        if let Some(status) = child.try_wait().unwrap() {
            let o = child.wait_with_output().unwrap();
            assert!(status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            return kills;
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        let _ = std::fs::remove_file(held_file(out));
        kills += 1;
        after(kills, rng);
    }
    panic!("the run never finished in 400 tries")
}

/// Deletes one listed part of `out`'s trials table, if it has one: what a
/// lost part does to a resume (its trials, or its search or population,
/// run again to the same results).
pub fn lose_a_part(out: &Path, rng: &mut impl rand::Rng) {
    let Ok(text) = std::fs::read_to_string(out.join("manifest.json")) else {
        return;
    };
    let m: serde_json::Value = serde_json::from_str(&text).unwrap();
    let parts = m["parts"].as_array().unwrap();
    if !parts.is_empty() {
        let file = parts[rng.random_range(0..parts.len())]["file"]
            .as_str()
            .unwrap();
        let _ = std::fs::remove_file(out.join(hfsweep::output::TRIALS).join(file));
    }
}

/// Runs `sweep` into `out`, killed and resumed (`killed_until_done`) with
/// a listed part lost after every `lose_every`-th kill; the kills, at
/// least three (else the test interrupted nothing).
pub fn killed_and_resumed(
    sweep: &str,
    out: &Path,
    seed: u64,
    most: std::time::Duration,
    lose_every: usize,
) -> usize {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let kills = killed_until_done(sweep, out, &mut rng, most, &mut |kills, rng| {
        if kills % lose_every == 0 {
            lose_a_part(out, rng);
        }
    });
    assert!(
        kills >= 3,
        "only {kills} kills: the test did not interrupt the run"
    );
    eprintln!("{kills} kills");
    kills
}

/// Every manifest of the results directory `out` (one per shard), parsed.
pub fn manifests(out: &Path) -> Vec<serde_json::Value> {
    let mut all = Vec::new();
    for entry in std::fs::read_dir(out).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name.starts_with("manifest") && name.ends_with(".json") {
            all.push(serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap());
        }
    }
    all
}

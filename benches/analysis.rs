//! Wall time and peak resident memory of `hfsweep summarize`, `plot` and
//! `report` on one results directory, and the report's first render in
//! headless Chromium (the page's own `data-render-ms`). The targets, for the
//! 33 024-trial dense sweep on a 2-core machine: each command under 5 s and
//! 500 MB, the render under 3 s.
//!
//! `cargo bench --bench analysis` measures HFSWEEP_ANALYSIS_DIR (default
//! `results/dense`: run `hfsweep run sweeps/dense.toml` first), each command
//! three times, and prints the medians. `-- --test` (CI) measures once on
//! the smoke sweep, which it runs itself: it shows the benchmark works and
//! asserts nothing about speed.

#[path = "../tests/common/browser.rs"]
mod browser;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

const HFSWEEP: &str = env!("CARGO_BIN_EXE_hfsweep");

/// Runs `program args`, waits for it alone, and returns its wall seconds and
/// peak resident set in MiB.
#[expect(
    clippy::zombie_processes,
    reason = "wait4 reaps the child, with its resource use"
)]
fn measure(program: &str, args: &[&str]) -> (f64, f64) {
    let began = Instant::now();
    let child = Command::new(program)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{program}: {e}"));
    let (mut status, mut usage) = (0, unsafe { std::mem::zeroed::<libc::rusage>() });
    // SAFETY: waits for our own child, filling the two out-parameters.
    let pid = unsafe { libc::wait4(child.id() as i32, &mut status, 0, &mut usage) };
    let seconds = began.elapsed().as_secs_f64();
    assert!(
        pid > 0 && libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "{program} {args:?} failed"
    );
    // ru_maxrss is in KiB on Linux.
    (seconds, usage.ru_maxrss as f64 / 1024.0)
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

/// The page's first render in ms, as its script reports it.
fn render_ms(chromium: &str, page: &Path, profile: &Path) -> Option<f64> {
    let dom = browser::dom(chromium, page, "", profile);
    let at = dom.find("data-render-ms=\"")? + "data-render-ms=\"".len();
    dom[at..].split('"').next()?.parse().ok()
}

fn main() {
    let quick = std::env::args().any(|a| a == "--test");
    let scratch = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("bench-analysis");
    let dir = if quick {
        let dir = scratch.join("smoke");
        let _ = std::fs::remove_dir_all(&dir);
        let out = dir.to_str().unwrap();
        measure(
            HFSWEEP,
            &["run", "sweeps/smoke.toml", "--backend", "cpu", "--out", out],
        );
        dir
    } else {
        PathBuf::from(std::env::var("HFSWEEP_ANALYSIS_DIR").unwrap_or("results/dense".into()))
    };
    assert!(
        dir.join("sweep.toml").exists(),
        "{}: no results; run `hfsweep run sweeps/dense.toml` first, or set HFSWEEP_ANALYSIS_DIR",
        dir.display()
    );
    let d = dir.to_str().unwrap();
    let figures = scratch.join("figures");
    let page = scratch.join("report.html");
    let commands: [(&str, Vec<&str>); 3] = [
        ("summarize", vec!["summarize", d]),
        ("plot", vec!["plot", d, "--out", figures.to_str().unwrap()]),
        ("report", vec!["report", d, "--out", page.to_str().unwrap()]),
    ];
    let runs = if quick { 1 } else { 3 };
    println!(
        "analysis of {} ({} runs each; medians)",
        dir.display(),
        runs
    );
    for (name, args) in &commands {
        let m: Vec<(f64, f64)> = (0..runs).map(|_| measure(HFSWEEP, args)).collect();
        println!(
            "{name:>10}: {:6.2} s, {:6.0} MiB peak resident",
            median(m.iter().map(|x| x.0).collect()),
            median(m.iter().map(|x| x.1).collect())
        );
    }
    let size = std::fs::metadata(&page).map_or(0, |m| m.len());
    println!("      page: {:.1} MB", size as f64 / 1e6);
    match browser::chromium() {
        Some(c) => {
            let profile = scratch.join("chromium-profile");
            let ms: Vec<f64> = (0..runs)
                .filter_map(|_| render_ms(c, &page, &profile))
                .collect();
            match ms.is_empty() {
                true => println!("    render: the page did not report a render"),
                false => println!(
                    "    render: {:6.0} ms to the explorer's first render (headless Chromium)",
                    median(ms)
                ),
            }
        }
        None => println!("    render: no Chromium to measure it"),
    }
}

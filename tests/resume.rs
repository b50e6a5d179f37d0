//! Never lose a result: runs killed at random moments and resumed, shards
//! merged, and interrupted runs, each compared with one uninterrupted run.

mod common;

use hfsweep::merge::merge;
use hfsweep::output::{read_table, CURVES, TRIALS};
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::Duration;

const SWEEP: &str = "tests/resume.toml";

use common::{command as hfsweep, scratch as dir};

fn run_into(out: &Path, extra: &[&str]) -> Child {
    common::run_into(SWEEP, out, extra)
}

/// Both tables of a results directory, compacted in trial order.
fn tables(results: &[&Path]) -> Vec<arrow_array::RecordBatch> {
    let name = results[0]
        .file_name()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    let merged = dir(&format!("{name}-merged"));
    let dirs: Vec<PathBuf> = results.iter().map(|p| p.to_path_buf()).collect();
    merge(&dirs, &merged, false, None).unwrap();
    [TRIALS, CURVES]
        .iter()
        .flat_map(|t| read_table(&merged, t).unwrap())
        .collect()
}

/// The uninterrupted run, into a directory of its own per test.
fn reference(test: &str) -> Vec<arrow_array::RecordBatch> {
    let out = dir(&format!("{test}-reference"));
    let o = run_into(&out, &[]).wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    tables(&[&out])
}

/// Between a kill and the resume, deletes, truncates or corrupts one listed
/// part, as a disk or a careless hand might. Returns whether it did.
fn tamper(out: &Path, rng: &mut impl Rng) -> bool {
    let Ok(text) = std::fs::read_to_string(out.join("manifest.json")) else {
        return false;
    };
    let manifest: serde_json::Value = serde_json::from_str(&text).unwrap();
    let parts = manifest["parts"].as_array().unwrap();
    if parts.is_empty() {
        return false;
    }
    let file = parts[rng.random_range(0..parts.len())]["file"]
        .as_str()
        .unwrap();
    let table = [TRIALS, CURVES][rng.random_range(0..2)];
    let path = out.join(table).join(file);
    // A part deleted before the last kill may still be listed.
    let Ok(mut bytes) = std::fs::read(&path) else {
        return false;
    };
    match rng.random_range(0..3) {
        0 => std::fs::remove_file(&path).unwrap(),
        1 => std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap(),
        _ => {
            let at = rng.random_range(0..bytes.len());
            bytes[at] ^= 0x55;
            std::fs::write(&path, &bytes).unwrap();
        }
    }
    true
}

/// How many trials `out`'s manifest lists.
fn listed_trials(out: &Path) -> usize {
    let text = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    let manifest: serde_json::Value = serde_json::from_str(&text).unwrap();
    manifest["parts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["trial_ids"].as_array().unwrap().len())
        .sum()
}

#[test]
fn runs_killed_at_random_moments_resume_to_the_same_results() {
    let expected = reference("killed");
    let out = dir("resume-killed");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    // Every other kill tampers with a part. (A resume adopts the whole
    // parts a kill left unlisted, so a run finishes in fewer tries than
    // when it wrote them again.)
    let mut tampers = 0;
    let kills = common::killed_until_done(
        SWEEP,
        &out,
        &mut rng,
        Duration::from_millis(200),
        &mut |kills, rng| {
            if kills % 2 == 1 {
                tampers += tamper(&out, rng) as usize;
            }
        },
    );
    assert!(
        kills >= 3,
        "only {kills} kills: the test did not interrupt the run"
    );
    eprintln!("{kills} kills, {tampers} parts tampered with");
    assert!(tampers >= 2, "only {tampers} parts tampered with");
    assert_eq!(tables(&[&out]), expected, "after {kills} kills");
    // Nothing but whole parts remain: no temporary files.
    for table in [TRIALS, CURVES] {
        for e in std::fs::read_dir(out.join(table)).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(
                name.ends_with(".parquet") && !name.starts_with('.'),
                "{name}"
            );
        }
    }
}

#[test]
fn sigint_writes_the_batch_in_flight_and_resume_finishes() {
    let expected = reference("sigint");
    let out = dir("resume-sigint");
    // Held as it is about to write its second batch, while the backend
    // runs its third (or, if the signal comes before it asks whether to go
    // on, has stopped): the signal releases it, and what ran is written.
    let child = common::start_held(common::run_command(SWEEP, &out, &[]), &out, "2:trials");
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("--resume"), "{stderr}");
    let written: usize = listed_trials(&out);
    assert!(
        (4..=6).contains(&written),
        "{written} trials written: {stderr}"
    );
    let o = run_into(&out, &["--resume"]).wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(tables(&[&out]), expected);
}

#[test]
fn three_shards_make_the_whole_sweep() {
    let expected = reference("shards");
    let shards: Vec<PathBuf> = (1..=3).map(|k| dir(&format!("shard-{k}"))).collect();
    for (k, out) in shards.iter().enumerate() {
        let shard = format!("{}/3", k + 1);
        let o = run_into(out, &["--shard", &shard])
            .wait_with_output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let refs: Vec<&Path> = shards.iter().map(|p| p.as_path()).collect();
    assert_eq!(tables(&refs), expected);
    // A Slurm array task picks its shard from the environment.
    let out = dir("shard-slurm");
    let o = hfsweep(&[
        "run",
        SWEEP,
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ])
    .env("SLURM_ARRAY_TASK_ID", "5")
    .env("SLURM_ARRAY_TASK_MIN", "4")
    .env("SLURM_ARRAY_TASK_MAX", "6")
    .env("SLURM_ARRAY_TASK_STEP", "1")
    .env("SLURM_ARRAY_TASK_COUNT", "3")
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("manifest-s02of03.json").exists());
}

#[test]
fn a_non_empty_directory_or_another_sweep_is_refused() {
    let out = dir("resume-refused");
    assert!(run_into(&out, &[]).wait().unwrap().success());
    let o = run_into(&out, &[]).wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
    let o = hfsweep(&[
        "run",
        "sweeps/smoke.toml",
        "--backend",
        "cpu",
        "--resume",
        "--out",
        out.to_str().unwrap(),
    ])
    .output()
    .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("another sweep"));
}

#[test]
fn a_run_resumes_on_another_backend() {
    if common::gpu(None).is_none() {
        return;
    }
    let out = dir("resume-other-backend");
    // Stop the CPU run after some of its parts, as a failing device would.
    let mut child = common::start_held(common::run_command(SWEEP, &out, &[]), &out, "2:written");
    child.kill().unwrap();
    child.wait().unwrap();
    let o = hfsweep(&[
        "run",
        SWEEP,
        "--backend",
        "gpu",
        "--resume",
        "--out",
        out.to_str().unwrap(),
    ])
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let manifest = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    assert!(
        manifest.contains("\"cpu\"") && manifest.contains("gpu:"),
        "{manifest}"
    );
    let trials: usize = read_table(&out, TRIALS)
        .unwrap()
        .iter()
        .map(|b| b.num_rows())
        .sum();
    assert_eq!(trials, 40);
}

#[test]
fn a_run_at_another_trace_cutoff_never_mixes_with_the_parts_written() {
    let out = dir("resume-cutoff");
    let mut child = common::start_held(common::run_command(SWEEP, &out, &[]), &out, "2:written");
    child.kill().unwrap();
    child.wait().unwrap();
    let before = common::listing(&out);
    let o = run_into(&out, &["--resume", "--trace-cutoff", "1e-3"])
        .wait_with_output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("--trace-cutoff 1e-7") && e.contains("this run's is 1e-3"),
        "{e}"
    );
    let changed = common::changed(&before, &common::listing(&out));
    assert!(changed.is_empty(), "a refused run changed {changed:?}");
    // At the parts' own cutoff it finishes, and every part records it.
    let o = run_into(&out, &["--resume"]).wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    for part in manifest["parts"].as_array().unwrap() {
        assert_eq!(part["trace_cutoff"], 1e-7, "{part}");
    }
    // Shards run at two cutoffs are not merged into one directory.
    let (a, b) = (dir("cutoff-shard-1"), dir("cutoff-shard-2"));
    let o = run_into(&a, &["--shard", "1/2"])
        .wait_with_output()
        .unwrap();
    assert!(o.status.success());
    let o = run_into(&b, &["--shard", "2/2", "--trace-cutoff", "1e-3"])
        .wait_with_output()
        .unwrap();
    assert!(o.status.success());
    let merged = dir("cutoff-merged");
    let o = hfsweep(&[
        "merge",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ])
    .output()
    .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("2 trace cutoffs"), "{e}");
}

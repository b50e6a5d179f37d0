//! A results directory shared by several writers and readers, a run whose
//! own streams fail, and bookkeeping lost: shards that cannot disagree,
//! streams that cannot kill a run, manifests that can be rebuilt.

mod common;

use common::{command, scratch};
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

/// A sweep whose shards run long enough (on the fast CPU backend, a trial a
/// batch) for others to start beside them.
const SLOW: &str = "name = 'shared'\nseed = 5\nsteps = 4000\n\
    [[group]]\nname = 'fb'\nreplicates = 40\np_feedback = [0.2, 0.5]\n";

/// A random group: the same trial ids and sweep id whatever the distribution.
const RANDOM: &str = "name = 'rand'\nseed = 2\nsteps = 200\n\
    [[group]]\nname = 'r'\nmethod = 'random'\nsamples = 6\nreplicates = 2\n\
    p_feedback = { dist = 'uniform', low = 0.0, high = 0.1 }\n";

fn write(dir: &Path, name: &str, text: &str) -> String {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

fn output(args: &[&str]) -> Output {
    command(args).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Insists that a command exited with `code`, saying `words` on stderr.
fn says(o: &Output, code: i32, words: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "{err}");
    assert!(err.contains(words), "no {words:?} in: {err}");
}

/// `hfsweep run` on the fast CPU backend, a trial a batch.
fn run_command(sweep: &str, out: &Path, extra: &[&str]) -> Command {
    let mut args = vec!["run", sweep, "--backend", "cpu", "--batch", "1", "--out"];
    args.push(out.to_str().unwrap());
    args.extend(extra);
    command(&args)
}

/// Starts `run_command(sweep, out, extra)`.
fn run(sweep: &str, out: &Path, extra: &[&str]) -> Child {
    run_command(sweep, out, extra).spawn().unwrap()
}

fn stop(mut child: Child) {
    let _ = child.kill();
    let _ = child.wait();
}

#[test]
fn a_sweep_changed_while_another_shard_runs_is_refused() {
    let dir = scratch("shared-edit");
    let first = write(&dir, "a.toml", SLOW);
    let edited = write(&dir, "b.toml", &SLOW.replace("[0.2, 0.5]", "[0.2, 0.7]"));
    let shrunk = write(
        &dir,
        "c.toml",
        &SLOW.replace("replicates = 40", "replicates = 4"),
    );
    let out = dir.join("out");
    let running = common::start_held(
        run_command(&first, &out, &["--shard", "1/2"]),
        &out,
        "1:written",
    );
    for (sweep, what) in [(&edited, "0.7"), (&shrunk, "40 → 4")] {
        let o = run(sweep, &out, &["--shard", "2/2", "--resume"])
            .wait_with_output()
            .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains("is being run") && err.contains("pid ") && err.contains(what),
            "{err}"
        );
    }
    // The same sweep with a comment and another layout is that sweep.
    let restyled = format!(
        "# the same sweep\n{}",
        SLOW.replace("seed = 5", "seed   =   5  # kept")
    );
    let restyled = write(&dir, "d.toml", &restyled);
    let o = run(&restyled, &out, &["--shard", "2/2", "--resume"])
        .wait_with_output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    stop(running);
    let kept = std::fs::read_to_string(out.join("sweep.toml")).unwrap();
    assert_eq!(
        kept, SLOW,
        "a writer beside a running shard changed the directory's sweep"
    );
}

#[test]
fn readers_refuse_a_cell_whose_rows_ran_with_other_values() {
    let dir = scratch("shared-cells");
    let sweep = write(&dir, "r.toml", RANDOM);
    let out = dir.join("out");
    let o = run(&sweep, &out, &[]).wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    // Another distribution draws other values for the same trial ids.
    std::fs::write(
        out.join("sweep.toml"),
        RANDOM.replace("high = 0.1", "high = 0.9"),
    )
    .unwrap();
    for command in ["summarize", "claims"] {
        let o = output(&[command, out.to_str().unwrap()]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{command}: {err}");
        assert!(
            err.contains("of cell") && err.contains("p_feedback = "),
            "{command}: {err}"
        );
    }
}

/// Eight shards of one directory started together, round after round, with
/// now a sweep edit, a growth or a shrink raced in among them; then `report` and
/// `plot` twice each at once. Every command either succeeds or is refused
/// with a reason, every trial is written exactly once, and every cell's rows
/// agree (the readers check both). HFSWEEP_STRESS_ROUNDS sets the rounds.
#[test]
fn shards_started_together_never_fail_or_disagree() {
    let rounds: usize = std::env::var("HFSWEEP_STRESS_ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(12);
    let dir = scratch("shared-stress");
    let base = "name = 'stress'\nseed = 9\nsteps = 60\nbin_steps = 20\n\
        [[group]]\nname = 'g'\nreplicates = 6\np_feedback = [0.1, 0.4]\n";
    let sweeps = [
        write(&dir, "base.toml", base),
        write(&dir, "edit.toml", &base.replace("[0.1, 0.4]", "[0.1, 0.6]")),
        write(
            &dir,
            "grow.toml",
            &base.replace("replicates = 6", "replicates = 9"),
        ),
        write(
            &dir,
            "shrink.toml",
            &base.replace("replicates = 6", "replicates = 3"),
        ),
    ];
    let (mut refused, mut ran) = (0, 0);
    for round in 0..rounds {
        let out = dir.join(format!("round-{round}"));
        let children: Vec<(usize, Child)> = (1..=8)
            .map(|k| {
                // Now and then shard 3 runs an edit, shard 6 a grown sweep,
                // shard 5 a shrunk one.
                let which = match (k, round % 4) {
                    (3, 1) => 1,
                    (6, 2) => 2,
                    (5, 3) => 3,
                    _ => 0,
                };
                let shard = format!("{k}/8");
                let mut c = vec!["run", sweeps[which].as_str(), "--backend", "cpu", "--out"];
                c.push(out.to_str().unwrap());
                c.extend(["--shard", shard.as_str(), "--resume", "--batch", "2"]);
                (which, command(&c).stdin(Stdio::null()).spawn().unwrap())
            })
            .collect();
        for (which, child) in children {
            let o = child.wait_with_output().unwrap();
            let err = stderr(&o);
            match o.status.code() {
                Some(0) => ran += 1,
                Some(2)
                    if which > 0
                        || err.contains("is being run")
                        || err.contains("was run with another sweep") =>
                {
                    refused += 1
                }
                _ => panic!("round {round}: {:?}: {err}", o.status),
            }
        }
        // Whatever ran, the directory reads: each trial once, each cell agreeing.
        let o = output(&["summarize", out.to_str().unwrap(), "--format", "json"]);
        assert!(o.status.success(), "round {round}: {}", stderr(&o));
        let again: Vec<Child> = (0..2)
            .flat_map(|_| {
                [
                    vec!["report", out.to_str().unwrap()],
                    vec!["plot", out.to_str().unwrap()],
                ]
            })
            .map(|args| command(&args).spawn().unwrap())
            .collect();
        for child in again {
            let o = child.wait_with_output().unwrap();
            assert!(o.status.success(), "round {round}: {}", stderr(&o));
        }
    }
    eprintln!("{rounds} rounds: {ran} shard runs succeeded, {refused} refused");
    assert!(ran > 0 && refused > 0, "{ran} ran, {refused} refused");
}

#[test]
fn a_run_whose_stderr_pipe_closes_still_writes_the_batch_in_flight() {
    let dir = scratch("shared-pipe");
    let sweep = write(
        &dir,
        "s.toml",
        &SLOW.replace("replicates = 40", "replicates = 2"),
    );
    let out = dir.join("out");
    // Four batches of a trial; the reader of stderr goes away at once, as
    // `tee` does on Ctrl-C. The signal comes while the first batch is being
    // written and the second run.
    let mut child = common::start_held(
        {
            let mut c = run_command(&sweep, &out, &[]);
            c.stderr(Stdio::piped());
            c
        },
        &out,
        "1:trials",
    );
    drop(child.stderr.take());
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{status:?}");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    let written: usize = manifest["parts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["trial_ids"].as_array().unwrap().len())
        .sum();
    assert!(written >= 2, "the batch in flight was lost: {manifest}");
}

#[test]
fn no_command_panics_on_a_full_stream() {
    let dir = scratch("shared-full");
    let sweep = write(&dir, "s.toml", RANDOM);
    let out = dir.join("out");
    let full = || {
        std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap()
    };
    // A run whose stderr is a full disk runs to its end.
    let o = command(&[
        "run",
        &sweep,
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ])
    .stderr(full())
    .output()
    .unwrap();
    assert_eq!(o.status.code(), Some(0));
    let d = out.to_str().unwrap();
    let commands: Vec<Vec<&str>> = vec![
        vec!["summarize", d],
        vec!["summarize", d, "--importance"],
        vec!["claims", d],
        vec!["params"],
        vec!["plan", &sweep],
        vec!["devices"],
        vec!["plot", d],
        vec!["report", d],
        vec!["summarize", "/nonexistent"],
    ];
    for args in commands {
        for stdout in [true, false] {
            let mut c = command(&args);
            if stdout {
                c.stdout(full());
            } else {
                c.stderr(full());
            }
            let o = c.output().unwrap();
            let code = o.status.code();
            let which = if stdout { "stdout" } else { "stderr" };
            assert!(
                matches!(code, Some(0..=2)),
                "{args:?} with a full {which}: {code:?} {}",
                stderr(&o)
            );
        }
    }
    // A result that could not be written is an error that says so.
    let o = command(&["summarize", d]).stdout(full()).output().unwrap();
    says(&o, 1, "cannot write to standard output");
}

#[test]
fn a_writer_waiting_for_the_lock_says_whom_for_and_can_give_up() {
    let dir = scratch("shared-lock");
    let sweep = write(&dir, "s.toml", RANDOM);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let held = hfsweep::output::lock::Lock::wait(&out.join(".hfsweep.lock"), None, None).unwrap();
    let o = run(&sweep, &out, &["--lock-timeout", "0.5"])
        .wait_with_output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let pid = format!("pid {}", std::process::id());
    assert!(err.contains("gave up after") && err.contains(&pid), "{err}");
    // Without a limit it waits, says so, and runs once the lock is free.
    let mut child = command(&[
        "run",
        &sweep,
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ])
    .spawn()
    .unwrap();
    let said = common::Stderr::of(&mut child);
    said.wait_for("waiting for the lock");
    drop(held);
    let status = child.wait().unwrap();
    let err = said.all();
    assert!(status.success(), "{err}");
    assert!(
        err.contains("waiting for the lock") && err.contains(&pid),
        "{err}"
    );
}

/// `hfsweep run` of `text` into `dir/out`, a trial a batch, to its end.
fn complete(dir: &Path, text: &str, extra: &[&str]) -> (PathBuf, Output) {
    let sweep = write(dir, "s.toml", text);
    let out = dir.join("out");
    let o = run(&sweep, &out, extra).wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    (out, o)
}

fn summary(out: &Path) -> String {
    let o = output(&["summarize", out.to_str().unwrap(), "--format", "csv"]);
    assert!(o.status.success(), "{}", stderr(&o));
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn a_lost_manifest_is_rebuilt_from_its_parts_by_resume_and_by_repair() {
    let dir = scratch("shared-lost");
    let (out, _) = complete(&dir, RANDOM, &[]);
    let before = summary(&out);
    let sweep = dir.join("s.toml");
    let sweep = sweep.to_str().unwrap();
    // Deleted: --resume adopts every part and runs nothing again.
    std::fs::remove_file(out.join("manifest.json")).unwrap();
    let o = run(sweep, &out, &["--resume"]).wait_with_output().unwrap();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("adopted") && err.contains("0 new parts"),
        "{err}"
    );
    assert_eq!(summary(&out), before);
    // Truncated: readers say to repair, and repair does.
    let text = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    std::fs::write(out.join("manifest.json"), &text[..text.len() / 2]).unwrap();
    let o = output(&["summarize", out.to_str().unwrap()]);
    says(&o, 2, "hfsweep repair");
    let o = output(&["repair", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout)
            .contains("damaged; 12 parts adopted, 0 dropped, 12 of 12 trials listed"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert_eq!(summary(&out), before);
}

#[test]
fn a_file_hfsweep_did_not_write_is_never_deleted() {
    let dir = scratch("shared-foreign");
    let (out, _) = complete(&dir, RANDOM, &[]);
    let sweep = dir.join("s.toml");
    let sweep = sweep.to_str().unwrap();
    let foreign = out.join("trials").join("part-00099.parquet");
    std::fs::write(&foreign, "the user's own file").unwrap();
    let o = run(sweep, &out, &["--resume"]).wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("left in place"), "{}", stderr(&o));
    let o = run(sweep, &out, &["--force"]).wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(&foreign).unwrap(),
        "the user's own file"
    );
    // Runs write around it.
    let o = output(&["summarize", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn readers_refuse_a_listed_part_of_another_sweep_and_a_changed_manifest() {
    let dir = scratch("shared-other-part");
    let (out, _) = complete(&dir, RANDOM, &[]);
    let (other, _) = complete(
        &dir.join("other"),
        &RANDOM.replace("seed = 2", "seed = 3"),
        &[],
    );
    // Another sweep's part in place of one of ours, the manifest's sums made
    // to match it (and its own checksum dropped, as an older manifest's).
    let path = out.join("manifest.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let theirs: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(other.join("manifest.json")).unwrap())
            .unwrap();
    let file = m["parts"][0]["file"].as_str().unwrap().to_string();
    for table in ["trials", "curves"] {
        std::fs::copy(other.join(table).join(&file), out.join(table).join(&file)).unwrap();
    }
    for key in ["trial_ids", "trials_sum", "curves_sum"] {
        m["parts"][0][key] = theirs["parts"][0][key].clone();
    }
    let changed = m.to_string();
    std::fs::write(&path, &changed).unwrap();
    let o = output(&["summarize", out.to_str().unwrap()]);
    says(&o, 2, "checksum");
    m.as_object_mut().unwrap().remove("checksum");
    std::fs::write(&path, m.to_string()).unwrap();
    let o = output(&["summarize", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains("not a part of the directory's sweep") || err.contains("not in the sweep"),
        "{err}"
    );
}

#[test]
fn a_stepped_slurm_array_runs_its_own_shard() {
    let dir = scratch("shared-slurm");
    let sweep = write(&dir, "s.toml", RANDOM);
    let out = dir.join("out");
    let vars = [
        ("ID", "14"),
        ("MIN", "0"),
        ("MAX", "14"),
        ("STEP", "2"),
        ("COUNT", "8"),
    ];
    let mut c = command(&[
        "run",
        &sweep,
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    for (v, x) in vars {
        c.env(format!("SLURM_ARRAY_TASK_{v}"), x);
    }
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("(shard 8/8)"), "{}", stderr(&o));
    let mut c = command(&[
        "run",
        &sweep,
        "--backend",
        "cpu",
        "--out",
        dir.join("b").to_str().unwrap(),
    ]);
    c.env("SLURM_ARRAY_TASK_ID", "3");
    let o = c.output().unwrap();
    says(&o, 2, "SLURM_ARRAY_TASK_MIN is not set");
}

#[test]
fn sigterm_at_the_start_stops_the_run_cleanly() {
    let dir = scratch("shared-term");
    let sweep = write(&dir, "s.toml", SLOW);
    let out = dir.join("out");
    let child = common::start_held(run_command(&sweep, &out, &[]), &out, "start");
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
}

#[test]
fn plan_stands_where_an_estimate_fails() {
    let dir = scratch("shared-plan");
    let sweep = write(
        &dir,
        "big.toml",
        "name = 'big'\nseed = 1\nsteps = 100\n[[group]]\nname = 'g'\nsamples_per_step = 1000\n",
    );
    let o = output(&["plan", &sweep]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("time, estimated"), "{text}");
    assert!(
        !text.contains("--resume"),
        "plan writes no results to resume: {text}"
    );
}

#[test]
fn a_key_named_twice_is_refused() {
    let dir = scratch("shared-by-twice");
    let (out, _) = complete(&dir, RANDOM, &[]);
    for args in [["summarize", "--by"], ["claims", "--by"]] {
        let o = output(&[
            args[0],
            out.to_str().unwrap(),
            args[1],
            "p_feedback,p_feedback",
        ]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(
            stderr(&o).contains("names `p_feedback` twice"),
            "{}",
            stderr(&o)
        );
    }
}

#[test]
fn a_claim_that_fails_in_a_new_directory_leaves_nothing_behind() {
    // A file-size limit of 0 fails the first write, as a full disk would.
    let dir = scratch("shared-full-disk");
    let sweep = write(&dir, "s.toml", RANDOM);
    let out = dir.join("out");
    let script = format!(
        "trap '' XFSZ; ulimit -f 0; exec {} run {sweep} --backend cpu --out {}",
        env!("CARGO_BIN_EXE_hfsweep"),
        out.display()
    );
    let o = std::process::Command::new("bash")
        .args(["-c", &script])
        .output()
        .unwrap();
    says(&o, 2, "File too large");
    assert!(!out.exists(), "the failed claim left its directory");
}

#[test]
fn readers_never_see_a_merge_force_half_done() {
    let dir = scratch("shared-merge-force");
    let (input, _) = complete(&dir, &SLOW.replace("steps = 4000", "steps = 200"), &[]);
    let merged = dir.join("merged");
    let (i, m) = (input.to_str().unwrap(), merged.to_str().unwrap());
    let o = output(&["merge", i, "--out", m]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut reads = 0;
    for _ in 0..8 {
        let mut merging = command(&["merge", i, "--out", m, "--force"])
            .spawn()
            .unwrap();
        while merging.try_wait().unwrap().is_none() {
            let o = output(&["summarize", m, "--format", "csv"]);
            assert!(
                o.status.success(),
                "a reader during merge --force: {}",
                stderr(&o)
            );
            reads += 1;
        }
        assert!(merging.wait().unwrap().success());
    }
    assert!(reads > 0);
}

#[test]
fn a_mixed_or_feeding_control_group_is_named() {
    let dir = scratch("shared-controls");
    let text = "name = 'ctl'\nseed = 1\nsteps = 100\n\
        [[group]]\nname = 'fb'\np_feedback = [0.5]\nreplicates = 2\n\
        [[group]]\nname = 'c1'\ncontrol = true\np_feedback = [0.0]\nreplicates = 2\n\
        [[group]]\nname = 'c2'\ncontrol = true\np_feedback = [0.2]\nsmear = [0.5]\nreplicates = 2\n";
    let (out, _) = complete(&dir, text, &[]);
    let o = output(&["summarize", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("pools cells that differ in p_feedback, smear"),
        "{err}"
    );
    assert!(err.contains("the control group c2 gives feedback"), "{err}");
}

#[test]
fn a_killed_merge_says_to_merge_again_with_force() {
    let dir = scratch("shared-killed-merge");
    let (input, _) = complete(&dir, RANDOM, &[]);
    // What a merge killed before its manifest leaves: the sweep, no manifest.
    let merged = dir.join("merged");
    std::fs::create_dir_all(merged.join(".merging")).unwrap();
    std::fs::copy(input.join("sweep.toml"), merged.join("sweep.toml")).unwrap();
    let o = output(&["summarize", merged.to_str().unwrap()]);
    says(&o, 2, "again, with --force");
    let (i, m) = (input.to_str().unwrap(), merged.to_str().unwrap());
    let o = output(&["merge", i, "--out", m, "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn params_give_the_ranges_the_model_computes_in() {
    let o = output(&["params"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("| `amplitude` | §1 | 0.6 | [0, 3.4028235e38] |"),
        "{text}"
    );
}

/// The part files of `out`'s trials table.
fn parts(out: &Path) -> usize {
    std::fs::read_dir(out.join("trials")).unwrap().count()
}

#[test]
fn a_lost_manifest_never_lets_an_edited_sweep_discard_the_parts() {
    let dir = scratch("shared-lost-edit");
    let (out, _) = complete(&dir, RANDOM, &[]);
    let before = parts(&out);
    std::fs::remove_file(out.join("manifest.json")).unwrap();
    let edited = write(
        &dir,
        "edited.toml",
        &RANDOM.replace("high = 0.1", "high = 0.9"),
    );
    let o = run(&edited, &out, &["--resume"])
        .wait_with_output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(parts(&out), before, "{}", stderr(&o));
    // Repair against an edited sweep.toml keeps them too, named.
    std::fs::copy(&edited, out.join("sweep.toml")).unwrap();
    let o = output(&["repair", out.to_str().unwrap()]);
    assert!(stderr(&o).contains("left in place"), "{}", stderr(&o));
    assert_eq!(parts(&out), before);
}

#[test]
fn force_removes_only_parts_of_its_own_sweeps() {
    let dir = scratch("shared-force-other");
    let (out, _) = complete(&dir, RANDOM, &[]);
    let (other, _) = complete(
        &dir.join("other"),
        &RANDOM.replace("steps = 200", "steps = 100"),
        &[],
    );
    let theirs = out.join("trials").join("part-00099.parquet");
    std::fs::copy(other.join("trials").join("part-00000.parquet"), &theirs).unwrap();
    let sweep = dir.join("s.toml");
    let o = run(sweep.to_str().unwrap(), &out, &["--force"])
        .wait_with_output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(theirs.exists(), "--force removed another sweep's part");
}

#[test]
fn repair_drops_damaged_listed_parts_and_ignores_strays() {
    let dir = scratch("shared-repair-listed");
    let (out, _) = complete(&dir, RANDOM, &[]);
    std::fs::remove_file(out.join("curves").join("part-00001.parquet")).unwrap();
    // A stray of another shard count, and a file that only looks like a manifest.
    std::fs::write(
        out.join("trials").join("part-s01of03-00000.parquet"),
        "junk",
    )
    .unwrap();
    std::fs::write(out.join("manifest-old.json"), "{}").unwrap();
    let o = output(&["repair", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(
        said.contains("checked; 0 parts adopted, 1 dropped, 11 of 12 trials listed"),
        "{said}"
    );
    assert!(!out.join("manifest-s01of03.json").exists(), "{said}");
    let o = output(&["summarize", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(dir.join("s.toml").to_str().unwrap(), &out, &["--resume"])
        .wait_with_output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_damaged_format_number_is_damage_not_a_version() {
    let dir = scratch("shared-format");
    let (out, _) = complete(&dir, RANDOM, &[]);
    let path = out.join("manifest.json");
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replace("\"format\":3", "\"format\":4")).unwrap();
    let o = output(&["summarize", out.to_str().unwrap()]);
    says(&o, 2, "checksum");
}

#[test]
fn a_lock_names_no_one_once_its_writer_is_done_and_a_signal_stops_the_wait() {
    let dir = scratch("shared-lock-signal");
    let (out, _) = complete(&dir, RANDOM, &[]);
    for lock in [".hfsweep.lock", ".manifest.json.lock"] {
        assert_eq!(
            std::fs::read_to_string(out.join(lock)).unwrap(),
            "",
            "{lock}"
        );
    }
    // A legacy temporary file is scratch, and a resume clears it.
    let legacy = out.join("trials").join(".part-00003.parquet.tmp");
    std::fs::write(&legacy, "half").unwrap();
    let fresh = dir.join("fresh");
    std::fs::create_dir_all(&fresh).unwrap();
    let held = hfsweep::output::lock::Lock::wait(&fresh.join(".hfsweep.lock"), None, None).unwrap();
    let mut child = run(dir.join("s.toml").to_str().unwrap(), &fresh, &[]);
    let said = common::Stderr::of(&mut child);
    said.wait_for("waiting for the lock");
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{}", said.all());
    assert!(
        !fresh.join("sweep.toml").exists(),
        "an interrupted wait wrote the sweep"
    );
    drop(held);
    let o = run(dir.join("s.toml").to_str().unwrap(), &out, &["--resume"])
        .wait_with_output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!legacy.exists());
}

#[test]
fn repair_refuses_parts_of_several_shard_counts_without_a_manifest() {
    let dir = scratch("shared-repair-counts");
    let (out, _) = complete(&dir, RANDOM, &[]);
    let sharded = dir.join("sharded");
    let o = run(
        dir.join("s.toml").to_str().unwrap(),
        &sharded,
        &["--shard", "1/2"],
    )
    .wait_with_output()
    .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    for table in ["trials", "curves"] {
        let file = "part-s01of02-00000.parquet";
        std::fs::copy(sharded.join(table).join(file), out.join(table).join(file)).unwrap();
    }
    std::fs::remove_file(out.join("manifest.json")).unwrap();
    let o = output(&["repair", out.to_str().unwrap()]);
    says(&o, 2, "unsharded and 2 shards");
    assert!(!out.join("manifest-s01of02.json").exists());
}

#[test]
fn another_shards_lost_manifest_blocks_a_shrink() {
    let dir = scratch("shared-lost-other");
    let sweep = write(&dir, "s.toml", RANDOM);
    let out = dir.join("out");
    for k in ["1/2", "2/2"] {
        let o = run(&sweep, &out, &["--shard", k, "--resume"])
            .wait_with_output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
    }
    std::fs::remove_file(out.join("manifest-s02of02.json")).unwrap();
    let shrunk = write(
        &dir,
        "shrunk.toml",
        &RANDOM.replace("replicates = 2", "replicates = 1"),
    );
    let o = run(&shrunk, &out, &["--shard", "1/2", "--resume"])
        .wait_with_output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("sweep.toml")).unwrap(),
        RANDOM
    );
}

#[test]
fn a_part_that_cannot_be_read_now_is_kept_and_the_resume_stops() {
    let dir = scratch("shared-unreadable");
    let (out, _) = complete(&dir, RANDOM, &[]);
    let sweep = dir.join("s.toml");
    let sweep = sweep.to_str().unwrap();
    let file = |table: &str, k: usize| out.join(table).join(format!("part-{k:05}.parquet"));
    // A file this user may not read, listed (part 1) or not (part 2, its
    // manifest entry dropped as a kill before listing would leave it),
    // stops the run and repair with nothing changed: nothing can be said
    // of it.
    let mut manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    manifest["parts"].as_array_mut().unwrap().remove(2);
    manifest.as_object_mut().unwrap().remove("checksum");
    std::fs::write(out.join("manifest.json"), manifest.to_string()).unwrap();
    // A damaged listed part beside it is not dropped either.
    let damaged = std::fs::read(file("trials", 0)).unwrap();
    std::fs::write(file("trials", 0), &damaged[..damaged.len() / 2]).unwrap();
    for unreadable in [file("curves", 1), file("curves", 2)] {
        let before = common::listing(&out);
        std::fs::set_permissions(&unreadable, std::fs::Permissions::from_mode(0o000)).unwrap();
        for args in [
            vec!["run", sweep, "--backend", "cpu", "--resume", "--out"],
            vec!["repair"],
        ] {
            let mut args = args.clone();
            args.push(out.to_str().unwrap());
            let o = common::unprivileged(&out, &args);
            says(&o, 1, "nothing was changed");
            says(&o, 1, "permission to read it");
            std::fs::set_permissions(&unreadable, std::fs::Permissions::from_mode(0o000)).unwrap();
            let changed = common::changed(&before, &common::listing(&out));
            assert!(changed.is_empty(), "{args:?} changed {changed:?}");
        }
        std::fs::set_permissions(&unreadable, std::fs::Permissions::from_mode(0o644)).unwrap();
    }
    // Readable again, the unlisted part is adopted whole.
    let o = run(sweep, &out, &["--resume"]).wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("adopted"), "{}", stderr(&o));
    assert!(file("trials", 2).exists() && file("curves", 2).exists());
    // A directory in a listed file's place is left there, named, and its
    // part's trials run again.
    let curves = file("curves", 1);
    std::fs::remove_file(&curves).unwrap();
    std::fs::create_dir(&curves).unwrap();
    let o = run(sweep, &out, &["--resume"]).wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("a directory is in its place") && e.contains("run again"),
        "{e}"
    );
    assert!(curves.is_dir());
    assert!(output(&["summarize", out.to_str().unwrap()])
        .status
        .success());
}

/// A FIFO named like a part is named and left; no command opens it.
#[test]
fn a_fifo_named_like_a_part_is_named_and_never_opened() {
    let dir = scratch("shared-fifo");
    let (out, _) = complete(&dir, RANDOM, &[]);
    let sweep = dir.join("s.toml");
    for name in ["part-00099.parquet", "part-00001.parquet"] {
        let fifo = out.join("curves").join(name);
        let _ = std::fs::remove_file(&fifo);
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
        // Unlisted (99) it is left; listed (1) its trials run again. Each
        // command returns: one that opened the FIFO would block for ever.
        for args in [
            vec!["repair", out.to_str().unwrap()],
            vec![
                "run",
                sweep.to_str().unwrap(),
                "--backend",
                "cpu",
                "--resume",
                "--out",
                out.to_str().unwrap(),
            ],
        ] {
            let o = output(&args);
            assert!(o.status.success(), "{args:?}: {}", stderr(&o));
            assert!(
                stderr(&o).contains("a FIFO is in its place")
                    || stderr(&o).contains("is not a file"),
                "{args:?}: {}",
                stderr(&o)
            );
        }
        assert!(std::fs::symlink_metadata(&fifo)
            .unwrap()
            .file_type()
            .is_fifo());
        std::fs::remove_file(&fifo).unwrap();
    }
}

#[test]
fn a_dead_writers_signature_names_no_one() {
    let dir = scratch("shared-dead-signer");
    let (out, _) = complete(&dir, RANDOM, &[]);
    let host = std::env::var("HOSTNAME")
        .ok()
        .or_else(|| std::fs::read_to_string("/proc/sys/kernel/hostname").ok())
        .unwrap();
    let lock = out.join(".hfsweep.lock");
    std::fs::write(
        &lock,
        format!("pid 999999 on {} (since unix time 1)\n", host.trim()),
    )
    .unwrap();
    let reading = hfsweep::output::lock::Lock::read(&out).unwrap();
    let sweep = dir.join("s.toml");
    let o = run(
        sweep.to_str().unwrap(),
        &out,
        &["--resume", "--lock-timeout", "0.3"],
    )
    .wait_with_output()
    .unwrap();
    drop(reading);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!stderr(&o).contains("pid 999999"), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("a reader of the directory"),
        "{}",
        stderr(&o)
    );
}

//! Results that can't be lost or double-counted: the output directory's
//! locks, the manifest as the truth on resume and for every reader, `--force`
//! and `merge` that touch only what is theirs, and limits and I/O errors
//! refused up front. Each test reproduces a way results were once lost or
//! counted twice.

mod common;

use hfsweep::output::{Dataset, CURVES, TRIALS};
use rand::{Rng, SeedableRng};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};

/// 40 trials in batches of 2: runs long enough to overlap and be killed.
const SWEEP: &str = "tests/resume.toml";

use common::scratch as dir;

fn output(args: &[&str]) -> Output {
    common::command(args).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn run_into(out: &Path, extra: &[&str]) -> Child {
    common::run_into(SWEEP, out, extra)
}

fn finish(child: Child) -> Output {
    child.wait_with_output().unwrap()
}

/// Runs to the end and insists on success.
fn complete(out: &Path, extra: &[&str]) {
    let o = finish(run_into(out, extra));
    assert!(o.status.success(), "{}", stderr(&o));
}

/// The trial ids a directory's readers see, each once (`Dataset` refuses twins).
fn trial_ids(out: &Path) -> BTreeSet<u64> {
    let data = Dataset::open(out).unwrap_or_else(|e| panic!("{}: {e:#}", out.display()));
    let mut ids = BTreeSet::new();
    for batch in data.read(TRIALS).unwrap() {
        let col: &arrow_array::UInt64Array =
            hfsweep::output::column(&batch, TRIALS, "trial_id").unwrap();
        for &id in col.values() {
            assert!(ids.insert(id), "trial {id} twice in {}", out.display());
        }
    }
    ids
}

/// Another sweep (the test sweep with another seed), in a file beside `out`.
fn other_sweep(out: &Path) -> PathBuf {
    let file = out.with_extension("toml");
    let text = std::fs::read_to_string(SWEEP).unwrap();
    std::fs::write(&file, text.replace("seed = 21", "seed = 22")).unwrap();
    file
}

fn all_trials() -> BTreeSet<u64> {
    let sweep = hfsweep::sweep::Sweep::load(Path::new(SWEEP)).unwrap();
    assert_eq!(sweep.trials.len(), 40);
    sweep.trials.iter().map(|t| t.trial_id).collect()
}

/// Listed part files of a directory's unsharded manifest.
fn listed(out: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    let m: serde_json::Value = serde_json::from_str(&text).unwrap();
    m["parts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["file"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn a_second_writer_is_refused_naming_the_first() {
    let out = dir("lock-second-writer");
    let first = common::start_held(
        common::run_command(SWEEP, &out, &["--resume"]),
        &out,
        "1:written",
    );
    let o = finish(run_into(&out, &["--resume", "--batch", "10"]));
    let first_pid = first.id();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains(&format!("pid {first_pid}")), "{e}");
    common::release(&out);
    let o = finish(first);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(trial_ids(&out), all_trials());

    // A shard of another count refuses to share the directory.
    let o = finish(run_into(&out, &["--resume", "--shard", "1/3"]));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("overlap"), "{}", stderr(&o));
}

#[test]
fn four_writers_at_random_offsets_leave_every_trial_once() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    for round in 0..20 {
        let out = dir(&format!("lock-four-{round}"));
        let writers: [&[&str]; 4] = [
            &["--resume"],
            &["--resume", "--batch", "3"],
            &["--resume", "--shard", "1/2"],
            &["--resume", "--shard", "2/2"],
        ];
        let mut order: Vec<usize> = (0..4).collect();
        order.sort_by_key(|_| rng.random::<u32>());
        let mut children = Vec::new();
        for &w in &order {
            common::stagger(rng.random_range(0..150));
            children.push((w, run_into(&out, writers[w])));
        }
        for (w, child) in children {
            let o = finish(child);
            assert!(
                o.status.success() || o.status.code() == Some(2),
                "round {round}, writer {w}: {:?} {}",
                o.status,
                stderr(&o)
            );
        }
        assert_eq!(trial_ids(&out), all_trials(), "round {round}");
        let data = Dataset::open(&out).unwrap();
        assert!(data.warnings.is_empty(), "{:?}", data.warnings);
    }
}

#[test]
fn merge_refuses_an_out_that_is_or_contains_an_input() {
    let x = dir("merge-into-itself");
    complete(&x, &[]);
    for out in [x.clone(), x.parent().unwrap().to_path_buf()] {
        let o = output(&[
            "merge",
            x.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--force",
        ]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(
            stderr(&o).contains("is, contains or lies inside the input"),
            "{}",
            stderr(&o)
        );
    }
    // Nor a directory inside an input.
    let inside = x.join("sub");
    let o = output(&[
        "merge",
        x.to_str().unwrap(),
        "--out",
        inside.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!inside.exists(), "a refused merge created its --out");
    assert_eq!(trial_ids(&x), all_trials());
}

#[test]
fn force_removes_only_what_its_shard_wrote() {
    let out = dir("force-shared");
    complete(&out, &["--resume", "--shard", "1/2"]);
    complete(&out, &["--resume", "--shard", "2/2"]);
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    std::fs::write(out.join("trials/mine.parquet"), "mine").unwrap();
    let other: Vec<PathBuf> = std::fs::read_dir(out.join("trials"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().contains("s02of02"))
        .collect();
    assert!(!other.is_empty());
    complete(&out, &["--force", "--shard", "1/2"]);
    for p in other
        .iter()
        .chain([&out.join("notes.txt"), &out.join("trials/mine.parquet")])
    {
        assert!(p.exists(), "{} was removed", p.display());
    }
    assert!(out.join("manifest-s02of02.json").exists());
    assert_eq!(trial_ids(&out), all_trials());
    // The readers name the file no manifest lists.
    let o = output(&["summarize", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("trials/mine.parquet"), "{}", stderr(&o));
}

/// One uninterrupted run's tables, for comparing a repaired directory with.
fn reference() -> Vec<arrow_array::RecordBatch> {
    let out = dir("tamper-reference");
    complete(&out, &[]);
    tables(&out)
}

fn tables(out: &Path) -> Vec<arrow_array::RecordBatch> {
    let merged = dir(&format!(
        "{}-merged",
        out.file_name().unwrap().to_string_lossy()
    ));
    hfsweep::merge::merge(&[out.to_path_buf()], &merged, false, None).unwrap();
    [TRIALS, CURVES]
        .iter()
        .flat_map(|t| hfsweep::output::read_table(&merged, t).unwrap())
        .collect()
}

/// A directory after a run, tampered with by `tamper`, then resumed.
fn tampered(name: &str, tamper: impl Fn(&Path)) -> (PathBuf, Output) {
    let out = dir(name);
    complete(&out, &[]);
    tamper(&out);
    let o = finish(run_into(&out, &["--resume"]));
    (out, o)
}

#[test]
fn resume_repairs_parts_that_are_missing_truncated_or_unlisted() {
    let expected = reference();
    type Tamper<'a> = (&'a str, &'a dyn Fn(&Path));
    let repairs: [Tamper; 4] = [
        ("tamper-deleted", &|out: &Path| {
            std::fs::remove_file(out.join("trials").join(&listed(out)[3])).unwrap();
        }),
        ("tamper-truncated", &|out: &Path| {
            let p = out.join("curves").join(&listed(out)[5]);
            let len = std::fs::metadata(&p).unwrap().len();
            std::fs::OpenOptions::new()
                .write(true)
                .open(&p)
                .unwrap()
                .set_len(len / 2)
                .unwrap();
        }),
        ("tamper-corrupted", &|out: &Path| {
            let p = out.join("trials").join(&listed(out)[0]);
            let mut bytes = std::fs::read(&p).unwrap();
            bytes[100] ^= 0xff;
            std::fs::write(&p, bytes).unwrap();
        }),
        ("tamper-first-entry", &|out: &Path| {
            let path = out.join("manifest.json");
            let mut m: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
            m["parts"].as_array_mut().unwrap().remove(0);
            m.as_object_mut().unwrap().remove("checksum");
            std::fs::write(&path, m.to_string()).unwrap();
        }),
    ];
    for (name, tamper) in repairs {
        let (out, o) = tampered(name, tamper);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        // A part dropped from the manifest is whole, so it is adopted.
        let said = if name == "tamper-first-entry" {
            "adopted"
        } else {
            "run again"
        };
        assert!(
            stderr(&o).contains(said),
            "{name}: the repair is not reported: {}",
            stderr(&o)
        );
        assert_eq!(tables(&out), expected, "{name}");
    }
}

/// A part cut short as it was written, and no manifest to list it: repair
/// removes both its files, as it says, so every reader's glob still reads.
#[test]
fn repair_removes_both_files_of_an_unlisted_part_cut_short() {
    let expected = reference();
    for table in [TRIALS, CURVES] {
        let out = dir(&format!("repair-cut-short-{table}"));
        complete(&out, &[]);
        let part = listed(&out)[3].clone();
        let cut = out.join(table).join(&part);
        std::fs::OpenOptions::new()
            .write(true)
            .open(&cut)
            .unwrap()
            .set_len(500)
            .unwrap();
        std::fs::remove_file(out.join("manifest.json")).unwrap();
        let o = output(&["repair", out.to_str().unwrap()]);
        assert!(o.status.success(), "{table}: {}", stderr(&o));
        assert!(stderr(&o).contains("removed"), "{table}: {}", stderr(&o));
        for t in [TRIALS, CURVES] {
            assert!(
                !out.join(t).join(&part).exists(),
                "{table}: {t}/{part} left"
            );
        }
        complete(&out, &["--resume"]);
        assert_eq!(tables(&out), expected, "{table}");
        for t in [TRIALS, CURVES] {
            let files = std::fs::read_dir(out.join(t)).unwrap().count();
            assert_eq!(files, listed(&out).len(), "{table}: a stray file in {t}/");
        }
    }
}

#[test]
fn resume_refuses_manifests_that_are_not_of_this_sweep() {
    let (_, o) = tampered("tamper-foreign-ids", |out| {
        let path = out.join("manifest.json");
        let mut m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        m["parts"][0]["trial_ids"]
            .as_array_mut()
            .unwrap()
            .push(205.into());
        m.as_object_mut().unwrap().remove("checksum");
        std::fs::write(&path, m.to_string()).unwrap();
    });
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("lists trial 205"), "{}", stderr(&o));

    // sweep.toml edited to match an edited sweep file: the manifest and
    // parts are of the old sweep, so resuming would mix two sweeps.
    let out = dir("tamper-edited-sweep");
    complete(&out, &[]);
    let file = other_sweep(&out);
    std::fs::copy(&file, out.join("sweep.toml")).unwrap();
    let o = output(&[
        "run",
        file.to_str().unwrap(),
        "--backend",
        "cpu",
        "--resume",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("another sweep"), "{}", stderr(&o));
    // Its readers refuse it too.
    let o = output(&["summarize", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn readers_count_only_listed_parts_and_refuse_mixed_shard_counts() {
    let out = dir("readers-stray");
    complete(&out, &[]);
    let before = output(&["summarize", out.to_str().unwrap(), "--format", "csv"]);
    let first = &listed(&out)[0];
    std::fs::copy(
        out.join("trials").join(first),
        out.join("trials/part-00000 (copy).parquet"),
    )
    .unwrap();
    let after = output(&["summarize", out.to_str().unwrap(), "--format", "csv"]);
    assert!(after.status.success(), "{}", stderr(&after));
    assert_eq!(
        before.stdout, after.stdout,
        "a stray copy changed the summary"
    );
    assert!(
        stderr(&after).contains("ignored 1 file") && stderr(&after).contains("(copy)"),
        "{}",
        stderr(&after)
    );

    // Shards of two counts in one directory (copied there by hand).
    let two = dir("readers-two");
    complete(&two, &["--shard", "1/2"]);
    let three = dir("readers-three");
    complete(&three, &["--shard", "1/3"]);
    for sub in ["trials", "curves"] {
        for e in std::fs::read_dir(three.join(sub)).unwrap() {
            let e = e.unwrap();
            std::fs::copy(e.path(), two.join(sub).join(e.file_name())).unwrap();
        }
    }
    std::fs::copy(
        three.join("manifest-s01of03.json"),
        two.join("manifest-s01of03.json"),
    )
    .unwrap();
    let merged = dir("readers-two-merged");
    for args in [
        vec!["summarize", two.to_str().unwrap()],
        vec![
            "merge",
            two.to_str().unwrap(),
            "--out",
            merged.to_str().unwrap(),
        ],
    ] {
        let o = output(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("split the sweep differently"),
            "{}",
            stderr(&o)
        );
    }

    // A merge killed before its manifest: nothing there looks complete.
    let partial = dir("readers-killed-merge");
    let o = output(&[
        "merge",
        out.to_str().unwrap(),
        "--out",
        partial.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::remove_file(partial.join("manifest.json")).unwrap();
    let o = output(&["summarize", partial.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no manifest"), "{}", stderr(&o));
}

#[test]
fn readers_say_how_many_trials_are_missing_and_which_backends_mixed() {
    let out = dir("readers-missing");
    complete(&out, &["--resume", "--shard", "1/2"]);
    let first = all_trials().iter().filter(|t| *t % 2 == 0).count();
    let o = output(&["summarize", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!("holds {first} of the sweep's 40 trials")),
        "{}",
        stderr(&o)
    );
    let o = output(&[
        "run",
        SWEEP,
        "--backend",
        "cpu-ref",
        "--resume",
        "--shard",
        "2/2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = output(&["summarize", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(!e.contains("of the sweep's"), "{e}");
    assert!(
        e.contains(&format!(
            "mixes backends (cpu: {first} trials, cpu-ref: {} trials)",
            40 - first
        )),
        "{e}"
    );
}

#[test]
fn parts_carry_the_sweeps_checksum_not_its_text() {
    let out = dir("sweep-text-once");
    let sweep = out.with_extension("toml");
    let comment: String = (0..20_000)
        .map(|i| format!("# line {i} of a long comment\n"))
        .collect();
    std::fs::write(
        &sweep,
        format!("{comment}name = \"long\"\nseed = 1\nsteps = 100\n[[group]]\nreplicates = 4\n"),
    )
    .unwrap();
    assert!(comment.len() > 500_000);
    let o = output(&[
        "run",
        sweep.to_str().unwrap(),
        "--backend",
        "cpu",
        "--batch",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for table in [TRIALS, CURVES] {
        for e in std::fs::read_dir(out.join(table)).unwrap() {
            let path = e.unwrap().path();
            let len = std::fs::metadata(&path).unwrap().len();
            assert!(len < 50_000, "{}: {len} bytes", path.display());
            let file = std::fs::File::open(&path).unwrap();
            let reader = parquet::file::serialized_reader::SerializedFileReader::new(file).unwrap();
            use parquet::file::reader::FileReader;
            let kv = reader
                .metadata()
                .file_metadata()
                .key_value_metadata()
                .unwrap();
            let keys: Vec<&str> = kv.iter().map(|e| e.key.as_str()).collect();
            assert!(keys.contains(&"hfsweep.sweep_xxh3"), "{keys:?}");
            assert!(!keys.contains(&"hfsweep.sweep"), "{keys:?}");
        }
    }
}

#[test]
fn bad_output_paths_are_refused_up_front_and_create_nothing() {
    let base = dir("bad-out");
    std::fs::create_dir_all(&base).unwrap();
    std::fs::write(base.join("a-file"), "x").unwrap();
    let long = base.join("new").join("x".repeat(300));
    let cases = [
        (base.join("a-file"), "not a directory"),
        (base.join("a-file").join("under"), "Not a directory"),
        (long, "cannot create the output directory"),
        (
            PathBuf::from("/proc/hfsweep-out"),
            "cannot create the output directory",
        ),
    ];
    for (out, says) in cases {
        let o = output(&[
            "run",
            "sweeps/smoke.toml",
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{}: {e}", out.display());
        assert!(e.contains(says), "{}: {e}", out.display());
        assert!(
            e.contains(&*out.to_string_lossy()),
            "the path is not named: {e}"
        );
    }
    assert!(
        !base.join("new").exists(),
        "a refused run created a directory"
    );
}

#[test]
fn huge_sweeps_are_refused_before_any_allocation() {
    let sweep = dir("huge").with_extension("toml");
    std::fs::write(
        &sweep,
        "name = 'huge'\nseed = 1\nsteps = 100\n[[group]]\nreplicates = 1000000000\n",
    )
    .unwrap();
    let out = dir("huge-out");
    let s = sweep.to_str().unwrap();
    for args in [
        vec!["plan", s],
        vec!["run", s, "--backend", "cpu", "--out", out.to_str().unwrap()],
    ] {
        let command = args[0];
        let o = output(&args);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{command}: {e}");
        assert!(e.contains("to expand"), "{command}: {e}");
    }
    assert!(!out.exists());
    // Under an address-space limit the same check uses the limit.
    std::fs::write(
        &sweep,
        "name = 'huge'\nseed = 1\nsteps = 100\n[[group]]\nreplicates = 40000000\n",
    )
    .unwrap();
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 600000 && exec {} plan {}",
            env!("CARGO_BIN_EXE_hfsweep"),
            sweep.display()
        ))
        .output()
        .unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("address-space limit"), "{e}");
}

/// Copies a directory tree (a results directory and its hidden files).
fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

/// The second listed part's file of `table`.
fn part(out: &Path, table: &str) -> PathBuf {
    out.join(table).join(&listed(out)[1])
}

fn edit_manifest(out: &Path, edit: impl Fn(&mut serde_json::Value)) {
    let path = out.join("manifest.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    edit(&mut m);
    // As a manifest from before manifests carried their own checksum, so
    // that the checks behind it are reached.
    m.as_object_mut().unwrap().remove("checksum");
    std::fs::write(&path, m.to_string()).unwrap();
}

#[test]
fn no_damaged_directory_makes_any_command_panic() {
    let good = dir("damaged-good");
    complete(&good, &["--batch", "10"]);
    type Damage = (&'static str, fn(&Path));
    let damages: Vec<Damage> = vec![
        ("no-manifest", |d| {
            std::fs::remove_file(d.join("manifest.json")).unwrap()
        }),
        ("manifest-empty", |d| {
            std::fs::write(d.join("manifest.json"), "").unwrap()
        }),
        ("manifest-garbage", |d| {
            std::fs::write(d.join("manifest.json"), "{\"parts\": 7}").unwrap()
        }),
        ("manifest-null", |d| {
            std::fs::write(d.join("manifest.json"), "null").unwrap()
        }),
        ("manifest-dir", |d| {
            std::fs::remove_file(d.join("manifest.json")).unwrap();
            std::fs::create_dir(d.join("manifest.json")).unwrap();
        }),
        ("manifest-huge-id", |d| {
            edit_manifest(d, |m| m["parts"][0]["trial_ids"][0] = u64::MAX.into())
        }),
        ("manifest-twice", |d| {
            edit_manifest(d, |m| {
                let p = m["parts"][0].clone();
                m["parts"].as_array_mut().unwrap().push(p);
            })
        }),
        ("manifest-missing-file", |d| {
            edit_manifest(d, |m| m["parts"][0]["file"] = "part-77777.parquet".into())
        }),
        ("manifest-renamed", |d| {
            std::fs::rename(d.join("manifest.json"), d.join("manifest-s01of02.json")).unwrap()
        }),
        ("no-sweep", |d| {
            std::fs::remove_file(d.join("sweep.toml")).unwrap()
        }),
        ("sweep-garbage", |d| {
            std::fs::write(d.join("sweep.toml"), "name = [").unwrap()
        }),
        ("sweep-other", |d| {
            std::fs::copy("sweeps/smoke.toml", d.join("sweep.toml"))
                .map(|_| ())
                .unwrap()
        }),
        ("no-trials", |d| {
            std::fs::remove_dir_all(d.join("trials")).unwrap()
        }),
        ("trials-a-file", |d| {
            std::fs::remove_dir_all(d.join("trials")).unwrap();
            std::fs::write(d.join("trials"), "x").unwrap();
        }),
        ("no-curves", |d| {
            std::fs::remove_dir_all(d.join("curves")).unwrap()
        }),
        ("part-empty", |d| {
            std::fs::write(part(d, TRIALS), "").unwrap()
        }),
        ("part-garbage", |d| {
            std::fs::write(part(d, CURVES), "PAR1 not really PAR1").unwrap()
        }),
        ("part-swapped", |d| {
            std::fs::copy(part(d, CURVES), part(d, TRIALS))
                .map(|_| ())
                .unwrap()
        }),
        ("part-a-dir", |d| {
            std::fs::remove_file(part(d, TRIALS)).unwrap();
            std::fs::create_dir(part(d, TRIALS)).unwrap();
        }),
        ("stray-fewer-columns", |d| {
            std::fs::copy(part(d, CURVES), d.join("trials/part-09999.parquet")).unwrap();
        }),
        ("lock-a-dir", |d| {
            std::fs::remove_file(d.join(".manifest.json.lock")).unwrap();
            std::fs::create_dir(d.join(".manifest.json.lock")).unwrap();
        }),
        ("empty", |d| {
            std::fs::remove_dir_all(d).unwrap();
            std::fs::create_dir(d).unwrap();
        }),
    ];
    let scratch = dir("damaged-scratch");
    for (name, damage) in damages {
        let d = dir(&format!("damaged-{name}"));
        copy_tree(&good, &d);
        damage(&d);
        let ds = d.to_str().unwrap();
        let commands: Vec<Vec<String>> = vec![
            vec!["summarize".into(), ds.into()],
            vec![
                "summarize".into(),
                ds.into(),
                "--format".into(),
                "json".into(),
                "--by".into(),
                "p_feedback".into(),
            ],
            vec![
                "plot".into(),
                ds.into(),
                "--out".into(),
                scratch.join("fig").to_string_lossy().into(),
            ],
            vec![
                "report".into(),
                ds.into(),
                "--out".into(),
                scratch.join("r.html").to_string_lossy().into(),
            ],
            vec![
                "merge".into(),
                ds.into(),
                "--out".into(),
                scratch.join("m").to_string_lossy().into(),
                "--force".into(),
            ],
            vec![
                "run".into(),
                SWEEP.into(),
                "--backend".into(),
                "cpu".into(),
                "--resume".into(),
                "--out".into(),
                ds.into(),
            ],
            vec![
                "run".into(),
                SWEEP.into(),
                "--backend".into(),
                "cpu".into(),
                "--force".into(),
                "--out".into(),
                ds.into(),
            ],
        ];
        for args in commands {
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            let o = output(&args);
            let e = stderr(&o);
            assert!(
                matches!(o.status.code(), Some(0..=2)) && !e.contains("panicked"),
                "{name}: {args:?} ended with {:?}: {e}",
                o.status
            );
            if !o.status.success() {
                assert!(e.starts_with("error: "), "{name}: {args:?}: {e}");
            }
        }
    }
}

#[test]
fn a_refused_writer_changes_nothing() {
    let out = dir("refused-force");
    let first = common::start_held(
        common::run_command(SWEEP, &out, &["--resume"]),
        &out,
        "1:written",
    );
    let other = other_sweep(&out);
    let o = output(&[
        "run",
        other.to_str().unwrap(),
        "--backend",
        "cpu",
        "--force",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    common::release(&out);
    let o = finish(first);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("sweep.toml")).unwrap(),
        std::fs::read_to_string(SWEEP).unwrap()
    );
    assert_eq!(trial_ids(&out), all_trials());

    // --force of one shard never replaces the sweep another shard's manifest is of.
    let shared = dir("refused-force-shard");
    complete(&shared, &["--shard", "2/2", "--batch", "40"]);
    let o = output(&[
        "run",
        other.to_str().unwrap(),
        "--backend",
        "cpu",
        "--force",
        "--shard",
        "1/2",
        "--out",
        shared.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("another sweep"), "{}", stderr(&o));
}

#[test]
fn a_run_killed_before_its_first_write_resumes() {
    let out = dir("killed-at-start");
    std::fs::create_dir_all(out.join("trials")).unwrap();
    for scratch in [
        ".hfsweep.lock",
        ".sweep.toml.812-0.tmp",
        ".manifest.json.lock",
    ] {
        std::fs::write(out.join(scratch), "").unwrap();
    }
    complete(&out, &["--resume"]);
    assert_eq!(trial_ids(&out), all_trials());
}

#[test]
fn manifests_are_checked_against_the_parts_they_list() {
    // A listed id the part does not hold, or a part it holds unlisted.
    let out = dir("ids-dropped");
    complete(&out, &[]);
    edit_manifest(&out, |m| {
        let first = m["parts"][0]["trial_ids"][0].clone();
        m["parts"][0]["trial_ids"] = serde_json::json!([first])
    });
    let o = output(&["summarize", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("does not hold the trials"),
        "{}",
        stderr(&o)
    );
    complete(&out, &["--resume"]);
    assert_eq!(trial_ids(&out), all_trials());

    // One file listed under two entries.
    let out = dir("ids-twice");
    complete(&out, &[]);
    edit_manifest(&out, |m| {
        let first = m["parts"][0]["file"].clone();
        m["parts"][1]["file"] = first;
    });
    let o = output(&["summarize", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("twice"), "{}", stderr(&o));
    // A resume rebuilds such a manifest from the parts, and loses none.
    let o = output(&[
        "run",
        SWEEP,
        "--backend",
        "cpu",
        "--resume",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("twice; rebuilt from the parts that verify"),
        "{}",
        stderr(&o)
    );
    assert_eq!(trial_ids(&out), all_trials());

    // A part named outside the directory is never touched.
    let out = dir("ids-escape");
    complete(&out, &[]);
    let victim = out.with_extension("victim");
    std::fs::write(&victim, "precious").unwrap();
    edit_manifest(&out, |m| {
        m["parts"][0]["file"] = "../../ids-escape.victim".into()
    });
    for extra in [&["--resume"][..], &["--force"][..]] {
        let o = finish(run_into(&out, extra));
        assert!(
            victim.exists(),
            "{extra:?} deleted a file outside the directory"
        );
        if extra == ["--resume"] {
            // Rebuilt from the parts, the file outside untouched.
            assert!(o.status.success(), "{}", stderr(&o));
            assert!(
                stderr(&o).contains("not a name its shard writes; rebuilt"),
                "{}",
                stderr(&o)
            );
        }
    }
}

#[test]
fn merge_refuses_paths_through_missing_directories_and_running_shards() {
    let a = dir("merge-dotdot-a");
    complete(&a, &[]);
    let b = dir("merge-dotdot-b");
    complete(&b, &["--shard", "1/2"]);
    for out in [b.join("missing/.."), a.join("sub/..")] {
        let o = output(&["merge", a.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{}: {}",
            out.display(),
            stderr(&o)
        );
        assert!(stderr(&o).contains("does not exist"), "{}", stderr(&o));
    }
    assert!(!b.join("missing").exists() && !a.join("sub").exists());
    assert_eq!(trial_ids(&a), all_trials());

    // A shard still writing (its lock held, here by this test), its sibling's
    // manifest damaged: merge --force must not replace the directory.
    let lock = b.join(".manifest-s02of02.json.lock");
    let _held = hfsweep::output::lock::Lock::take(&lock, "shard 2/2").unwrap();
    std::fs::write(b.join("manifest-s02of02.json"), "{}").unwrap();
    std::fs::write(b.join("manifest-s01of02.json"), "garbage").unwrap();
    let o = output(&[
        "merge",
        a.to_str().unwrap(),
        "--out",
        b.to_str().unwrap(),
        "--force",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("being written by"), "{}", stderr(&o));
    assert!(b.join("manifest-s01of02.json").exists());
}

#[test]
fn an_output_path_too_long_for_its_parts_is_refused_up_front() {
    // Short enough for the directory, its manifest and its locks (PATH_MAX
    // is 4 096 with the final NUL), too long for `trials/.part-00000.parquet.tmp`.
    let mut out = dir("long-path");
    while out.as_os_str().len() < 4064 - 201 {
        out.push("d".repeat(200));
    }
    let last = 4070 - out.as_os_str().len() - 1;
    out.push("d".repeat(last));
    assert_eq!(out.as_os_str().len(), 4070);
    let o = output(&[
        "run",
        SWEEP,
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("too long a path"), "{}", stderr(&o));
    assert!(!out.exists(), "a refused run created its directory");
    let o = output(&[
        "run",
        SWEEP,
        "--backend",
        "cpu",
        "--shard",
        "1/2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let base = dir("long-path-base");
    complete(&base, &[]);
    let o = output(&[
        "merge",
        base.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!out.exists(), "a refused merge created its directory");
}

#[test]
fn force_keeps_the_sweep_of_a_running_shard_whose_manifest_is_gone() {
    let out = dir("force-running-no-manifest");
    complete(&out, &["--shard", "2/2", "--batch", "40"]);
    std::fs::remove_file(out.join("manifest-s02of02.json")).unwrap();
    let _running =
        hfsweep::output::lock::Lock::take(&out.join(".manifest-s02of02.json.lock"), "shard 2/2")
            .unwrap();
    let other = other_sweep(&out);
    let o = output(&[
        "run",
        other.to_str().unwrap(),
        "--backend",
        "cpu",
        "--force",
        "--shard",
        "1/2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("sweep.toml")).unwrap(),
        std::fs::read_to_string(SWEEP).unwrap()
    );
}

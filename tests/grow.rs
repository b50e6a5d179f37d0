//! Sweeps that grow: a finished sweep extended by replicates, grid values,
//! random samples and a group runs only the new trials, keeps every row it
//! had, and ends as a fresh run of the grown sweep would; an edit that would
//! change trials already run is refused with what differs.

mod common;

use arrow_array::{RecordBatch, UInt64Array};
use common::{command, scratch};
use hfsweep::output::{read_table, CURVES, TRIALS};
use std::collections::HashMap;
use std::path::Path;

const BASE: &str = r#"name = "grow"
seed = 7
steps = 300
[[group]]
name = "fb"
replicates = 2
p_feedback = [0.05]
smear = [0.2, 0.5]
[[group]]
name = "rnd"
method = "random"
samples = 2
p_feedback = 0.05
smear = { dist = "uniform", low = 0.1, high = 0.9 }
"#;

/// Runs `text` (written to a file beside `out`) into `out`; returns the
/// exit code and standard error.
fn run(out: &Path, text: &str, extra: &[&str]) -> (Option<i32>, String) {
    let file = out.with_extension("toml");
    std::fs::write(&file, text).unwrap();
    let mut args = vec![
        "run",
        file.to_str().unwrap(),
        "--backend",
        "cpu",
        "--batch",
        "3",
    ];
    args.extend(["--out", out.to_str().unwrap()]);
    args.extend(extra);
    let o = command(&args).output().unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Every row of both tables, one `RecordBatch` row each, by trial id (a
/// trial's curve rows in order).
fn rows(out: &Path) -> HashMap<u64, Vec<RecordBatch>> {
    let mut rows: HashMap<u64, Vec<RecordBatch>> = HashMap::new();
    for table in [TRIALS, CURVES] {
        for batch in read_table(out, table).unwrap() {
            let ids: &UInt64Array = batch
                .column_by_name("trial_id")
                .unwrap()
                .as_any()
                .downcast_ref()
                .unwrap();
            for r in 0..batch.num_rows() {
                rows.entry(ids.value(r))
                    .or_default()
                    .push(batch.slice(r, 1));
            }
        }
    }
    rows
}

#[test]
fn a_finished_sweep_grows_by_replicates_values_samples_and_groups() {
    let out = scratch("grow");
    let (code, err) = run(&out, BASE, &[]);
    assert_eq!(code, Some(0), "{err}");
    let mut before = rows(&out);
    assert_eq!(before.len(), 2 * 2 + 2);

    // Comments, key order and formatting are not changes.
    let reordered = format!(
        "# the same sweep\n{}",
        BASE.replace("seed = 7\nsteps = 300", "steps = 300\nseed = 7")
    );
    let (code, err) = run(&out, &reordered, &["--resume"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("6 of 6 trials written, 6 written before"),
        "{err}"
    );
    assert!(err.contains("0 new parts"), "{err}");
    assert_eq!(rows(&out), before);

    let mut text = BASE.to_string();
    for (from, to, new) in [
        ("replicates = 2", "replicates = 3", 2),
        ("smear = [0.2, 0.5]", "smear = [0.2, 0.5, 0.9]", 3),
        ("samples = 2", "samples = 3", 1),
        ("name = \"grow\"", "name = \"grow\"", 0),
    ] {
        text = text.replace(from, to);
        if new == 0 {
            // A new group.
            text.push_str("[[group]]\nname = \"control\"\nreplicates = 2\np_feedback = [0.0]\n");
        }
        let new = if new == 0 { 2 } else { new };
        let (code, err) = run(&out, &text, &["--resume"]);
        assert_eq!(code, Some(0), "{to}: {err}");
        let total = before.len() + new;
        assert!(
            err.contains(&format!(
                "{total} of {total} trials written, {} written before",
                before.len()
            )),
            "{to}: {err}"
        );
        let after = rows(&out);
        assert_eq!(after.len(), total, "{to}");
        for (id, row) in &before {
            assert_eq!(&after[id], row, "{to}: trial {id} changed");
        }
        before = after;
    }

    // The grown directory holds what a fresh run of the grown sweep writes.
    let fresh = scratch("grow-fresh");
    let (code, err) = run(&fresh, &text, &[]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(rows(&fresh), before);
    // Summaries list the cells in the order of the grown file.
    let o = command(&["summarize", out.to_str().unwrap(), "--format", "csv"])
        .output()
        .unwrap();
    let csv = String::from_utf8_lossy(&o.stdout);
    let groups: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap())
        .collect();
    assert_eq!(
        groups,
        ["fb", "fb", "fb", "rnd", "rnd", "rnd", "control"],
        "{csv}"
    );
}

#[test]
fn a_change_to_trials_already_run_is_refused_with_what_differs() {
    let out = scratch("grow-refused");
    let (code, err) = run(&out, BASE, &[]);
    assert_eq!(code, Some(0), "{err}");
    let cases = [
        (BASE.replace("steps = 300", "steps = 400"), "steps: 300 → 400", "change 6 of the 6 trials"),
        (BASE.replace("seed = 7", "seed = 8"), "seed: 7 → 8", "change 6 of the 6 trials"),
        (
            BASE.replace("[[group]]\nname = \"fb\"", "[base]\ngamma = 0.8\n[[group]]\nname = \"fb\""),
            "[base] gamma: (added) 0.8",
            "drop 4",
        ),
        (
            BASE.replace("low = 0.1", "low = 0.2"),
            "group \"rnd\", smear: { dist = \"uniform\", high = 0.9, low = 0.1 } → { dist = \"uniform\", high = 0.9, low = 0.2 }",
            "change 2 of the 6 trials",
        ),
        (BASE.replace("replicates = 2", "replicates = 1"), "group \"fb\", replicates: 2 → 1", "drop 2"),
        // Pairing changes the seeds, not the cells.
        (BASE.replace("steps = 300", "steps = 300\npaired = true"), "paired: (added) true", "change 6 of the 6 trials"),
        (
            BASE.replace("name = \"fb\"", "name = \"fb\"\npaired = true"),
            "group \"fb\", paired: (added) true",
            "change 4 of the 6 trials",
        ),
    ];
    for (text, diff, effect) in cases {
        let (code, err) = run(&out, &text, &["--resume"]);
        assert_eq!(code, Some(2), "{diff}: {err}");
        assert!(err.contains(diff), "{diff}: {err}");
        assert!(err.contains(effect), "{effect}: {err}");
    }
    // Nothing was changed by the refusals.
    let (code, err) = run(&out, BASE, &["--resume"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("6 written before"), "{err}");
}

#[test]
fn a_sweep_grown_by_mistake_and_stopped_takes_back_its_old_file() {
    use hfsweep::run::{claim, RunOptions};
    use hfsweep::sweep::Sweep;
    let out = scratch("grow-mistake");
    let (code, err) = run(&out, BASE, &[]);
    assert_eq!(code, Some(0), "{err}");
    let resume = RunOptions {
        resume: true,
        ..RunOptions::default()
    };
    // A typo's growth is claimed (its sweep.toml written), then stopped
    // before any of its trials is.
    let typo = Sweep::parse(
        &BASE.replace("replicates = 2", "replicates = 200"),
        "typo.toml",
    )
    .unwrap();
    drop(claim(&out, &typo, &resume).unwrap());
    assert!(std::fs::read_to_string(out.join("sweep.toml"))
        .unwrap()
        .contains("replicates = 200"));
    let (code, err) = run(&out, BASE, &["--resume"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("6 of 6 trials written, 6 written before"),
        "{err}"
    );
}

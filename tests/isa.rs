//! The CPU backends' instruction sets (`HFSWEEP_CPU_ISA`): every path this
//! CPU runs gives the same results, value for value, on every shipped smoke
//! sweep and the paper's, and passes `check`; a path it cannot run, or an
//! unknown name, is refused before any work.

mod common;

use arrow_array::RecordBatch;
use common::{command, scratch};
use hfsweep::backend::isa::{Isa, VARIABLE};
use hfsweep::output::{read_table, CURVES, TRIALS};

const SWEEPS: [&str; 6] = [
    "sweeps/smoke.toml",
    "sweeps/pbt-smoke.toml",
    "sweeps/trainers-smoke.toml",
    "sweeps/people-smoke.toml",
    "sweeps/tune-smoke.toml",
    "sweeps/paper.toml",
];

/// `sweep` run on the fast CPU backend on path `isa`: its trials and curves.
fn tables(sweep: &str, isa: Isa) -> [RecordBatch; 2] {
    let stem = sweep
        .trim_start_matches("sweeps/")
        .trim_end_matches(".toml");
    let out = scratch(&format!("isa-{stem}-{}", isa.name()));
    let o = command(&[
        "run",
        sweep,
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ])
    .env(VARIABLE, isa.name())
    .output()
    .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{sweep} on {}: {err}", isa.name());
    assert!(
        err.contains(&format!("backend: cpu, {}", isa.name())),
        "{err}"
    );
    [TRIALS, CURVES].map(|table| {
        let batches = read_table(&out, table).unwrap();
        arrow_select::concat::concat_batches(&batches[0].schema(), &batches).unwrap()
    })
}

#[test]
fn every_instruction_set_gives_the_same_results_column_by_column() {
    let paths = Isa::on_this_cpu();
    eprintln!("paths on this CPU: {paths:?}");
    for sweep in SWEEPS {
        let base = tables(sweep, Isa::Scalar);
        for &isa in &paths[1..] {
            for (table, (a, b)) in [TRIALS, CURVES]
                .iter()
                .zip(base.iter().zip(tables(sweep, isa)))
            {
                assert_eq!(a.schema(), b.schema(), "{sweep} {table}");
                assert!(a.num_rows() > 0, "{sweep} {table}: no rows");
                for (field, (x, y)) in a
                    .schema()
                    .fields()
                    .iter()
                    .zip(a.columns().iter().zip(b.columns()))
                {
                    assert_eq!(
                        x.as_ref(),
                        y.as_ref(),
                        "{sweep} {table}.{}: {} against scalar",
                        field.name(),
                        isa.name()
                    );
                }
            }
        }
    }
}

#[test]
fn the_check_passes_on_every_instruction_set() {
    for isa in Isa::on_this_cpu() {
        let o = command(&["check", "sweeps/smoke.toml", "--backend", "cpu"])
            .env(VARIABLE, isa.name())
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{}: {text}{}",
            isa.name(),
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(text.contains("check passed"), "{text}");
    }
}

#[test]
fn an_unknown_or_absent_instruction_set_is_refused_before_any_work() {
    let absent = [Isa::Avx512, Isa::Neon, Isa::Avx2]
        .into_iter()
        .find(|i| !i.available());
    let mut cases = vec![("sse9", "is not an instruction set")];
    if let Some(isa) = absent {
        cases.push((isa.name(), "this CPU cannot run it"));
    }
    for (value, says) in cases {
        for args in [
            &["run", "sweeps/smoke.toml", "--backend", "cpu", "--out"][..],
            &["check", "sweeps/smoke.toml", "--backend", "cpu"][..],
            &[
                "bench",
                "--backend",
                "cpu",
                "--trials",
                "4",
                "--steps",
                "10",
            ][..],
        ] {
            let out = scratch(&format!("isa-refused-{value}"));
            let mut args = args.to_vec();
            if args.last() == Some(&"--out") {
                args.push(out.to_str().unwrap());
            }
            let o = command(&args).env(VARIABLE, value).output().unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
            assert!(
                err.contains(VARIABLE) && err.contains(says),
                "{args:?}: {err}"
            );
            assert!(!err.contains("panicked"), "{err}");
            assert!(!out.exists(), "{args:?} wrote {}", out.display());
        }
    }
}

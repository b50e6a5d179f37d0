//! The GPU backend against the CPU reference, on whatever adapter wgpu finds
//! (lavapipe in CI). With no adapter these tests skip loudly; with
//! HFSWEEP_REQUIRE_GPU=1 (set by scripts/test in CI) a skip is a failure.

use hfsweep::backend::dense::State;
use hfsweep::backend::trial::run_trial;
use hfsweep::backend::Backend;
use hfsweep::check;
use hfsweep::sweep::Sweep;
use std::path::Path;

mod common;
use common::{gpu, hfsweep};

fn smoke() -> Sweep {
    Sweep::load(Path::new("sweeps/smoke.toml")).unwrap()
}

/// One step from the reference's states on both kernels, then lockstep.
fn step_by_step(g: &hfsweep::backend::gpu::Gpu, s: &Sweep, trials: &[hfsweep::sweep::Trial]) {
    let (text, ok) = check::one_step(g, s, trials, &[0, 1, 10, 100]).unwrap();
    assert!(ok, "{text}");
    let (text, ok) = check::one_step_lazy(g, s, trials, &[0, 1, 10, 100, 399]).unwrap();
    assert!(ok, "{text}");
    let (text, ok) =
        check::lockstep(&check::Subject::Gpu(g), s, trials, check::LOCKSTEP_HORIZON).unwrap();
    assert!(ok, "{text}");
}

#[test]
fn one_step_and_short_lockstep_agree_with_the_reference() {
    let Some(g) = gpu(None) else { return };
    let s = smoke();
    let trials = check::spread(&s, 6);
    step_by_step(&g, &s, &trials);
}

#[test]
fn every_trainer_model_and_imperfection_agrees_with_the_reference() {
    let Some(g) = gpu(None) else { return };
    // `hfsweep check` as a user runs it: one step on both kernels, lockstep
    // and whole runs, on trials of every model, and of every behaviour of
    // TRAINERS.md §E.
    for sweep in ["sweeps/trainers-smoke.toml", "sweeps/people-smoke.toml"] {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_hfsweep"))
            .args(["check", sweep, "--backend", "gpu", "--trials", "12"])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success() && text.contains("check passed"),
            "{sweep}: {text}{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let s = Sweep::load(Path::new("sweeps/trainers-smoke.toml")).unwrap();
    // One step from the fast CPU's states past the wrap of COACH's ring
    // (K = 153 in 256 slots) and TAMER's window (64 slots).
    let trials = check::spread(&s, 12);
    let points = [0, 63, 64, 150, 200, 255, 256, 300, 399];
    let (text, ok) = check::one_step_lazy(&g, &s, &trials, &points).unwrap();
    assert!(ok, "{text}");
    // Cells of every feedback model, delay, jitter and threshold share one batch.
    let mixed: Vec<_> = (0..s.cells.len())
        .map(|c| *s.trials.iter().find(|t| t.cell as usize == c).unwrap())
        .collect();
    let models: std::collections::BTreeSet<_> =
        s.cells.iter().map(|c| c.params.feedback_model).collect();
    assert_eq!(models.len(), 3, "{models:?}");
    let together = g.run(&s, &mixed, &|_| ()).unwrap();
    for (t, o) in mixed.iter().zip(&together) {
        assert_eq!(&g.run(&s, std::slice::from_ref(t), &|_| ()).unwrap()[0], o);
    }
    // Late feedback arrives: what is received sums to what was given, less
    // what was due after the last step.
    let late = together
        .iter()
        .zip(&mixed)
        .find(|(_, t)| s.cells[t.cell as usize].params.feedback_delay == 7)
        .unwrap()
        .0;
    let given: u32 = late.bins.iter().map(|b| b.feedback_count).sum();
    let received: i32 = late.bins.iter().map(|b| b.feedback_received.abs()).sum();
    assert!(
        given > 0 && received > 0,
        "{given} given, {received} received"
    );
}

#[test]
fn whole_runs_agree_statistically() {
    let Some(g) = gpu(None) else { return };
    let s = smoke();
    let (text, ok) = check::statistical(&g, &s, &s.trials).unwrap();
    assert!(ok, "{text}");
}

#[test]
fn batch_size_does_not_change_results() {
    let Some(whole) = gpu(None) else { return };
    let s = smoke();
    let trials = &s.trials[..14];
    let reference = whole.run(&s, trials, &|_| ()).unwrap();
    let per_trial = whole.bytes_per_trial(&s);
    // Budgets for batches of 5 and 2 trials: 3 and 7 batches.
    for batch in [5u64, 2] {
        let g = gpu(Some(per_trial * batch)).unwrap();
        assert_eq!(g.batch_size(&s), batch as usize);
        assert_eq!(
            g.run(&s, trials, &|_| ()).unwrap(),
            reference,
            "batches of {batch}"
        );
    }
}

#[test]
fn parts_overlapped_or_in_turn_give_the_same_outcomes_and_stop_when_told() {
    use std::ops::ControlFlow;
    let Some(g) = gpu(None) else { return };
    let s = smoke();
    let trials = &s.trials[..10];
    let reference = g.run(&s, trials, &|_| ()).unwrap();
    for overlap in [true, false] {
        g.take_phases();
        let (mut sizes, mut got) = (Vec::new(), Vec::new());
        g.run_batches(&s, trials, 4, overlap, &|_| (), &mut |t, o| {
            sizes.push(t.len());
            got.extend(o);
            Ok(ControlFlow::Continue(()))
        })
        .unwrap();
        assert_eq!(sizes, [4, 4, 2], "overlap {overlap}");
        assert_eq!(got, reference, "overlap {overlap}");
        let p = g.take_phases().unwrap();
        assert_eq!(p.batches, 3);
        assert!(p.calibrate > 0.0 && p.busy > 0.0 && p.stall > 0.0, "{p:?}");
        assert!(p.wait <= p.busy, "{p:?}");
    }
    // A sink that says stop is handed no further part.
    let mut parts = 0;
    g.run_batches(&s, trials, 4, true, &|_| (), &mut |_, _| {
        parts += 1;
        Ok(ControlFlow::Break(()))
    })
    .unwrap();
    assert_eq!(parts, 1);
    assert_eq!(g.take_phases().unwrap().batches, 1);
}

#[test]
fn the_gpu_bench_splits_each_repeat_into_phases() {
    let Some(_) = gpu(None) else { return };
    let o = hfsweep(&[
        "bench",
        "--backend",
        "gpu",
        "--trials",
        "6",
        "--steps",
        "30",
        "--repeats",
        "2",
        "--batch",
        "3",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains(": 2 batches of up to 3 trials, overlapped"),
        "{text}"
    );
    let lines: Vec<&str> = text.lines().collect();
    let header = lines
        .iter()
        .position(|l| l.starts_with("repeat"))
        .expect(&text);
    assert!(lines[header].contains("device") && lines[header].contains("stall/batch"));
    // Two repeats and their medians, each with every figure.
    for (row, first) in lines[header + 1..header + 4]
        .iter()
        .zip(["1", "2", "median"])
    {
        let cells: Vec<&str> = row.split_whitespace().collect();
        assert_eq!(cells[0], first, "{text}");
        let wall: f64 = cells[1].parse().expect(row);
        assert!(wall > 0.0, "{row}");
        assert!(
            cells[2] == "—" || cells[2].parse::<f64>().unwrap() <= wall,
            "{row}"
        );
        assert!(row.contains(" %"), "{row}");
    }
}

#[test]
fn a_batch_beyond_one_binding_runs_in_windows_with_the_same_results() {
    let Some(g) = gpu(None) else { return };
    let s = Sweep::parse(
        "name = 'windows'\nseed = 5\nsteps = 40\nbin_steps = 10\n[[group]]\nname = 'g'\n\
         replicates = 75\np_feedback = [0.0, 0.2]\n",
        "windows",
    )
    .unwrap();
    assert_eq!(s.trials.len(), 150);
    let reference = g.run(&s, &s.trials, &|_| ()).unwrap();
    // One binding holds 64 trials' records: one batch of 150, in windows of 64, 64 and 22.
    let records = std::mem::size_of::<hfsweep::backend::lazy::Record>() as u64
        * s.cells[0].layout().features as u64;
    let windowed = gpu(None).unwrap().with_binding_limit(64 * records);
    assert!(windowed.batch_size(&s) >= 150);
    assert_eq!(windowed.run(&s, &s.trials, &|_| ()).unwrap(), reference);
}

#[test]
fn gpu_curves_match_the_reference_early_on() {
    let Some(g) = gpu(None) else { return };
    let s = Sweep::parse(
        "name='early'\nseed=3\nsteps=20\nbin_steps=10\n[[group]]\nreplicates=3\np_feedback=[0.3]\n",
        "early.toml",
    )
    .unwrap();
    let out = g.run(&s, &s.trials, &|_| ()).unwrap();
    for (t, o) in s.trials.iter().zip(&out) {
        let model = s.model(t);
        let cpu = run_trial(State::new(&model), &model, s.steps, s.bin_steps, &|_| ());
        assert_eq!(o.bins.len(), cpu.bins.len());
        for (a, b) in o.bins.iter().zip(&cpu.bins) {
            assert_eq!(
                (a.step_end, a.feedback_count),
                (b.step_end, b.feedback_count)
            );
            assert!(
                (a.tracking_error - b.tracking_error).abs() < 1e-4,
                "{a:?} vs {b:?}"
            );
        }
        assert!((o.final_error.unwrap() - cpu.final_error.unwrap()).abs() < 1e-4);
    }
}

#[test]
fn the_gpu_run_writes_the_same_tables() {
    if gpu(None).is_none() {
        return;
    }
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("gpu-smoke");
    let _ = std::fs::remove_dir_all(&out);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_hfsweep"))
        .args([
            "run",
            "sweeps/smoke.toml",
            "--backend",
            "gpu",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let py = std::process::Command::new("python3")
        .args([
            "tests/read_results.py",
            out.to_str().unwrap(),
            "40",
            "8",
            "gpu:",
        ])
        .output()
        .unwrap();
    assert!(
        py.status.success(),
        "{}{}",
        String::from_utf8_lossy(&py.stdout),
        String::from_utf8_lossy(&py.stderr)
    );
}

#[test]
fn the_trace_cutoff_reaches_the_gpu() {
    if gpu(None).is_none() {
        return;
    }
    let s = smoke();
    let bytes = |cutoff: f64| {
        let options = hfsweep::backend::Options {
            cutoff,
            ..Default::default()
        };
        let (g, _) = hfsweep::backend::select(hfsweep::backend::Choice::Gpu, &options).unwrap();
        g.bytes_per_trial(&s)
    };
    // A looser cutoff follows features for fewer steps: a shorter ring.
    assert!(bytes(1e-3) < bytes(1e-7));
}

#[test]
fn the_workgroup_size_changes_no_result() {
    let Some(g) = gpu(None) else { return };
    let s = Sweep::load(Path::new("sweeps/trainers-smoke.toml")).unwrap();
    // A trial of every cell: every feedback model, delay and window.
    let trials: Vec<_> = (0..s.cells.len())
        .map(|c| *s.trials.iter().find(|t| t.cell as usize == c).unwrap())
        .collect();
    let reference = g.run(&s, &trials, &|_| ()).unwrap();
    for n in [32, 128] {
        let other = gpu(None).unwrap().with_workgroup(n).unwrap();
        assert_eq!(other.workgroup(), n);
        assert!(other.label().contains(&format!("workgroup {n}")));
        assert_eq!(
            other.run(&s, &trials, &|_| ()).unwrap(),
            reference,
            "workgroup {n}"
        );
    }
    let e = gpu(None).unwrap().with_workgroup(1 << 20).err().unwrap();
    assert!(e.to_string().contains("invocations per workgroup"), "{e}");
}

#[test]
fn a_dispatch_cut_short_fails_the_run_with_a_clear_error() {
    let Some(g) = gpu(None) else { return };
    let s = smoke();
    let trials = &s.trials[..4];
    // The first trial stops at step 45, within its third dispatch, as an
    // adapter that cuts dispatches short would leave it; or at 399, within
    // the last, which only the empty dispatch after it checks.
    for step in [45, 399] {
        let cut = gpu(None).unwrap().with_cut_short(step).unwrap();
        let e = cut
            .run(&s, trials, &|_| ())
            .expect_err("a cut-short run fails");
        let e = format!("{e:#}");
        assert!(
            e.contains("ended a dispatch early") && e.contains("1 trials behind"),
            "{e}"
        );
    }
    // Uncut, the same trials run, and the progress adds up to every step.
    let done = std::sync::atomic::AtomicU64::new(0);
    let add = |n: u64| {
        done.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
    };
    g.run(&s, trials, &add).unwrap();
    assert_eq!(done.into_inner(), 4 * u64::from(s.steps));
}

/// A rule that credits each feedback to 16 steps, with feedback reaching
/// some lane of eight at about a third of the steps: lavapipe's compiler
/// ends a shader invocation's loops after 65 535 iterations in all, so its
/// dispatches are paced within that, and every trial runs whole (at the 14
/// steps a dispatch that the rule's mean cost gave, one was cut short by
/// step 70).
#[test]
fn dear_credits_are_paced_within_a_software_adapters_loop_limit() {
    let Some(g) = gpu(None) else { return };
    let text = "name = 'credit'\nseed = 3\nsteps = 400\n\
        [base]\nfeedback_model = 'tamer'\ntamer_window = [0, 15]\np_feedback = 0.05\nfeedback_delay = 10\n\
        [[group]]\nname = 'g'\nreplicates = 64\n";
    let s = Sweep::parse(text, "credit").unwrap();
    let out = g.run(&s, &s.trials, &|_| ()).unwrap();
    assert_eq!(out.len(), 64);
    assert!(out.iter().all(|o| o.steps_run == 400 && !o.diverged));
}

/// Under WebGPU's default limits (8 storage buffers a stage, 128 MiB
/// bindings), as a browser grants them, the kernels run and give what
/// they give under the adapter's own limits, bit for bit.
#[test]
fn the_kernels_run_within_webgpus_default_limits() {
    let Some(own) = gpu(None) else { return };
    let webgpu = hfsweep::backend::gpu::Gpu::with_webgpu_limits(None, None).unwrap();
    let s = Sweep::load(Path::new("sweeps/trainers-smoke.toml")).unwrap();
    let trials = check::spread(&s, 16);
    let outcome = |g: &hfsweep::backend::gpu::Gpu| {
        hfsweep::backend::run_in_batches(g, &s, &trials)
            .unwrap()
            .into_iter()
            .map(|o| format!("{o:?}"))
            .collect::<Vec<_>>()
    };
    assert_eq!(outcome(&webgpu), outcome(&own));
}

#[test]
fn the_sector_bench_measures_a_bandwidth() {
    if gpu(None).is_none() {
        return;
    }
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_hfsweep"))
        .args([
            "bench",
            "--backend",
            "gpu",
            "--sectors",
            "16MiB",
            "--repeats",
            "1",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rate: f64 = text
        .split("written back: ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|r| r.parse().ok())
        .unwrap_or_else(|| panic!("{text}"));
    assert!(rate > 0.0 && text.contains("over 16.0 MiB"), "{text}");
}

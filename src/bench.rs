//! `hfsweep bench` and `cargo bench`: trial-steps per second of a backend on a
//! synthetic sweep of default-model trials with varied feedback, used as
//! reward or by another feedback model, and the ratio to the dense CPU
//! reference measured in the same run.

use crate::backend::cpu_ref::CpuRef;
use crate::backend::{run_in_batches, Backend, Phases};
use crate::run::RunOptions;
use crate::sweep::Sweep;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// A sweep of `trials` trials × `steps` steps: four feedback cells,
/// replicated, whose agents use the feedback as `feedback_model` says.
pub fn sweep(trials: usize, steps: u32, feedback_model: &str) -> Sweep {
    let text = format!(
        "name = 'bench'\nseed = 1\nsteps = {steps}\nbin_steps = {steps}\n\
         [base]\nfeedback_model = '{feedback_model}'\n\
         [[group]]\nname = 'bench'\nreplicates = {}\n\
         p_feedback = [0.03, 0.09]\np_correct = [0.6, 0.9]\nsmear = [0.5]\n",
        trials.div_ceil(4).max(1)
    );
    let mut s = Sweep::parse(&text, "bench").expect("the bench sweep is valid");
    s.trials.truncate(trials);
    s
}

/// One backend's measured speed.
#[derive(Clone, Debug)]
pub struct Measure {
    pub backend: String,
    pub trials: usize,
    pub steps: u32,
    pub seconds: f64,
    pub bytes_per_trial: u64,
    /// Where the time went, for backends that measure it.
    pub phases: Option<Phases>,
}

impl Measure {
    pub fn trial_steps_per_second(&self) -> f64 {
        self.trials as f64 * f64::from(self.steps) / self.seconds
    }
}

/// Runs every trial of `sweep` on `backend`, in its own batches, and times it.
/// Building the trials' models (their calibration runs) is timed too: a
/// sweep pays for it.
pub fn measure(backend: &dyn Backend, sweep: &Sweep) -> anyhow::Result<Measure> {
    let start = Instant::now();
    run_in_batches(backend, sweep, &sweep.trials)?;
    Ok(Measure {
        backend: backend.name(),
        trials: sweep.trials.len(),
        steps: sweep.steps,
        seconds: start.elapsed().as_secs_f64(),
        bytes_per_trial: backend.bytes_per_trial(sweep),
        phases: backend.take_phases(),
    })
}

/// How `hfsweep bench` runs its sweeps.
#[derive(Clone, Copy, Debug, Default)]
pub struct Runs {
    /// Measurements per backend.
    pub repeats: u32,
    /// Trials per batch, instead of the backend's own.
    pub batch: Option<usize>,
    /// Each batch's phases one after another rather than overlapped.
    pub serial: bool,
}

impl Runs {
    /// The run options of each measured run: a fresh directory, `batch`.
    fn options(&self) -> RunOptions {
        RunOptions {
            batch: self.batch,
            ..RunOptions::default()
        }
    }
}

/// Runs `sweep` on `backend` as `hfsweep run` does, into a scratch
/// directory that is removed after, and times it: calibration, the
/// backend's batches and the Parquet parts, overlapped unless `serial`.
pub fn measure_run(backend: &dyn Backend, sweep: &Sweep, how: Runs) -> anyhow::Result<Measure> {
    static RUNS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let out = std::env::temp_dir().join(format!("hfsweep-bench-{}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let measured = (|| {
        let opts = how.options();
        let claim = crate::run::claim(&out, sweep, &opts)?;
        let batch = opts.batch_size(backend, sweep);
        backend.take_phases();
        let start = Instant::now();
        let progress = crate::progress::Progress::hidden();
        let report = crate::run::run(
            sweep,
            backend,
            claim,
            batch,
            !how.serial,
            &progress,
            &AtomicBool::new(false),
        )?;
        let seconds = start.elapsed().as_secs_f64();
        let phases = backend.take_phases().map(|mut p| {
            p.write = report.write;
            p
        });
        anyhow::Ok(Measure {
            backend: backend.name(),
            trials: sweep.trials.len(),
            steps: sweep.steps,
            seconds,
            bytes_per_trial: backend.bytes_per_trial(sweep),
            phases,
        })
    })();
    let _ = std::fs::remove_dir_all(&out);
    measured
}

/// The trials the reference is timed on: it is linear in trials, so a few
/// batches' worth gives its rate without running a large sweep densely.
pub fn reference_trials(trials: usize) -> usize {
    trials.min(32 * rayon::current_num_threads()).max(1)
}

/// The median of `values` (not empty).
fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        (values[n / 2 - 1] + values[n / 2]) / 2.0
    }
}

/// Each backend and the reference, `repeats` times each, for each feedback
/// model, run as sweeps run (`measure_run`): a table of the median rate with
/// its least and greatest, and the ratio of medians to the reference's on
/// the same model; then, for backends that measure their phases, one row
/// per repeat of where its time went, and their medians.
pub fn report(
    backends: &[&dyn Backend],
    trials: usize,
    steps: u32,
    feedback_models: &[&str],
    how: Runs,
) -> anyhow::Result<String> {
    let mut rows = vec![[
        "model",
        "backend",
        "trials",
        "steps",
        "median",
        "min",
        "max",
        "bytes/trial",
        "× ref",
    ]
    .map(String::from)
    .to_vec()];
    let mut split = Vec::new();
    for &model in feedback_models {
        let reference = sweep(reference_trials(trials), steps, model);
        let measured = std::iter::once((&CpuRef as &dyn Backend, &reference));
        let own = sweep(trials, steps, model);
        let mut base = None;
        for (backend, s) in measured.chain(backends.iter().map(|b| (*b, &own))) {
            let runs = (0..how.repeats.max(1))
                .map(|_| measure_run(backend, s, how))
                .collect::<anyhow::Result<Vec<Measure>>>()?;
            let rates: Vec<f64> = runs.iter().map(Measure::trial_steps_per_second).collect();
            let rate = median(rates.clone());
            let base = *base.get_or_insert(rate);
            let m = &runs[0];
            rows.push(vec![
                model.to_string(),
                backend.label(),
                m.trials.to_string(),
                m.steps.to_string(),
                crate::progress::number(rate),
                crate::progress::number(rates.iter().copied().fold(f64::INFINITY, f64::min)),
                crate::progress::number(rates.iter().copied().fold(0.0, f64::max)),
                crate::memory::bytes(m.bytes_per_trial),
                format!("{:.1}", rate / base),
            ]);
            if runs.iter().all(|r| r.phases.is_some()) {
                let size = how.options().batch_size(backend, s).min(s.trials.len());
                split.push((model, backend.label(), size, runs));
            }
        }
    }
    let mut text = crate::table::aligned(&rows, &[0, 1], "");
    for (model, label, size, runs) in split {
        let batches = runs[0].phases.map_or(0, |p| p.batches);
        text.push_str(&format!(
            "\n{label}, {model}: {} of up to {size} trials, {}; seconds per repeat\n",
            crate::output::plural(batches as usize, "batch"),
            if how.serial {
                "each phase in turn"
            } else {
                "overlapped"
            }
        ));
        text.push_str(&phase_table(&runs));
    }
    Ok(text)
}

/// How a figure of the phase table reads.
#[derive(Clone, Copy)]
enum Shown {
    Seconds,
    Share,
    Rate,
}

/// A column of the phase table: its name, its figure for a run (none where
/// the run did not measure it), and how it reads.
type Column = (&'static str, fn(&Measure, &Phases) -> Option<f64>, Shown);

/// The phase table's columns. `device` is the kernels' time by timestamp
/// queries; `start` the device's wait for the first batch (its models and
/// upload); `stall/batch` its wait for the host between two batches; `idle`
/// the share of the wall time it had no work, by the timestamps where there
/// are some, else by when the host had work queued.
const COLUMNS: [Column; 12] = [
    ("wall", |m, _| Some(m.seconds), Shown::Seconds),
    ("device", |_, p| p.device, Shown::Seconds),
    ("start", |_, p| Some(p.start), Shown::Seconds),
    ("calibrate", |_, p| Some(p.calibrate), Shown::Seconds),
    ("upload", |_, p| Some(p.upload), Shown::Seconds),
    ("submit", |_, p| Some(p.submit), Shown::Seconds),
    ("wait", |_, p| Some(p.wait), Shown::Seconds),
    ("read back", |_, p| Some(p.read_back), Shown::Seconds),
    ("write", |_, p| Some(p.write), Shown::Seconds),
    (
        "stall/batch",
        |_, p| (p.batches > 1).then(|| p.stall / f64::from(p.batches - 1)),
        Shown::Seconds,
    ),
    (
        "idle",
        |m, p| Some((1.0 - p.device.unwrap_or(p.busy) / m.seconds).max(0.0)),
        Shown::Share,
    ),
    (
        "trial-steps/s",
        |m, _| Some(m.trial_steps_per_second()),
        Shown::Rate,
    ),
];

/// One row per run of where its time went, in seconds, and a row of medians.
fn phase_table(runs: &[Measure]) -> String {
    let shown = |how: Shown, v: Option<f64>| match (how, v) {
        (_, None) => "—".to_string(),
        (Shown::Seconds, Some(v)) => format!("{v:.3}"),
        (Shown::Share, Some(v)) => format!("{:.0} %", 100.0 * v),
        (Shown::Rate, Some(v)) => crate::progress::number(v),
    };
    let figures: Vec<Vec<Option<f64>>> = runs
        .iter()
        .map(|m| {
            let p = m.phases.expect("runs that measured their phases");
            COLUMNS.iter().map(|(_, f, _)| f(m, &p)).collect()
        })
        .collect();
    let mut rows = vec![std::iter::once("repeat")
        .chain(COLUMNS.iter().map(|c| c.0))
        .map(String::from)
        .collect::<Vec<_>>()];
    for (r, f) in figures.iter().enumerate() {
        let cells = COLUMNS.iter().zip(f).map(|(c, &v)| shown(c.2, v));
        rows.push(std::iter::once((r + 1).to_string()).chain(cells).collect());
    }
    let medians = COLUMNS.iter().enumerate().map(|(i, c)| {
        let values: Option<Vec<f64>> = figures.iter().map(|f| f[i]).collect();
        shown(c.2, values.map(median))
    });
    rows.push(
        std::iter::once("median".to_string())
            .chain(medians)
            .collect(),
    );
    crate::table::aligned(&rows, &[], "")
}

/// About how long `sweep` takes on `backend` here, from short runs of a
/// spread of its own trials (a second or two): seconds, and what was run.
/// Two lengths of run separate a trial's fixed cost (its calibration, its
/// share of a batch's set-up) from its cost per step.
pub fn estimate(backend: &dyn Backend, sweep: &Sweep) -> anyhow::Result<(f64, String)> {
    // A trial's first hundred steps cost less than its later ones (its
    // traces have touched fewer features): runs of 100 and 200 steps put
    // the paper's sweep at half its time, of 500 and 1000 within 10 %.
    let short = sweep.steps.min(500);
    let mut sample = sweep.clone();
    let mut timed = |n: usize, steps: u32| -> anyhow::Result<Measure> {
        let stride = (sweep.trials.len() / n).max(1);
        sample.trials = sweep
            .trials
            .iter()
            .step_by(stride)
            .take(n)
            .copied()
            .collect();
        sample.steps = steps;
        sample.bin_steps = steps;
        measure(backend, &sample)
    };
    // Enough trials to fill a batch of the backend's, up to a budget of
    // time; a GPU's batch runs in lockstep, so it is timed whole.
    let most = sweep.trials.len().min(backend.batch_size(sweep)).max(1);
    let mut n = if backend.states_in_host_memory() {
        rayon::current_num_threads().min(most)
    } else {
        most
    };
    let first = loop {
        let m = timed(n, short)?;
        if m.seconds > 0.25 || n == most {
            break m;
        }
        n = (n * 4).min(most);
    };
    let per_trial = |m: &Measure| m.seconds / m.trials as f64;
    let long = (2 * short).min(sweep.steps);
    let (fixed, per_step, lengths) = if long > short {
        let second = timed(n, long)?;
        let per_step =
            ((per_trial(&second) - per_trial(&first)) / f64::from(long - short)).max(0.0);
        let fixed = (per_trial(&first) - per_step * f64::from(short)).max(0.0);
        (fixed, per_step, format!("{short} and {long}"))
    } else {
        (0.0, per_trial(&first) / f64::from(short), short.to_string())
    };
    // Every trial pays its model once; a tuned group's budget is its ladder and finals.
    let trials = sweep.planned();
    let batches = trials.div_ceil(n) as f64;
    let seconds = batches * n as f64 * fixed + per_step * sweep.planned_steps() as f64;
    Ok((seconds, format!("{n} trials × {lengths} steps")))
}

/// The lazy kernel's cost model for the first trial of each of `models`'
/// synthetic sweeps (`crate::cost`), its active sets measured over `steps`
/// steps on the CPU.
pub fn cost(steps: u32, models: &[&str], cutoff: f64) -> String {
    models
        .iter()
        .map(|name| crate::cost::report(name, &cost_shape(steps, name, cutoff)))
        .collect::<Vec<_>>()
        .join("\n\n")
}

/// The shape of the first trial of the synthetic sweep whose agents use
/// feedback as `feedback_model` says, followed as `cutoff` says.
pub fn cost_shape(steps: u32, feedback_model: &str, cutoff: f64) -> crate::cost::Shape {
    let sweep = sweep(1, steps, feedback_model);
    let trial = &sweep.trials[0];
    let params = &sweep.cells[trial.cell as usize].params;
    let follow = crate::backend::lazy::follow_of(params, cutoff, steps);
    crate::cost::Shape::measure(&sweep.model(trial), follow, steps)
}

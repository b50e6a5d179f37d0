//! `hfsweep bench` and `cargo bench`: trial-steps per second of a backend on a
//! synthetic sweep of default-model trials with varied feedback, used as
//! reward or by another feedback model, and the ratio to the dense CPU
//! reference measured in the same run.

use crate::backend::cpu_ref::CpuRef;
use crate::backend::{run_in_batches, Backend};
use crate::sweep::Sweep;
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
    })
}

/// The trials the reference is timed on: it is linear in trials, so a few
/// batches' worth gives its rate without running a large sweep densely.
pub fn reference_trials(trials: usize) -> usize {
    trials.min(32 * rayon::current_num_threads()).max(1)
}

/// The median, least and greatest of `repeats` measurements of `backend`
/// on `sweep`, in trial-steps per second, and the last measure.
fn repeated(
    backend: &dyn Backend,
    sweep: &Sweep,
    repeats: u32,
) -> anyhow::Result<(f64, f64, f64, Measure)> {
    let mut rates = Vec::new();
    let mut last = None;
    for _ in 0..repeats.max(1) {
        let m = measure(backend, sweep)?;
        rates.push(m.trial_steps_per_second());
        last = Some(m);
    }
    rates.sort_by(f64::total_cmp);
    let n = rates.len();
    let median = if n % 2 == 1 {
        rates[n / 2]
    } else {
        (rates[n / 2 - 1] + rates[n / 2]) / 2.0
    };
    Ok((
        median,
        rates[0],
        rates[n - 1],
        last.expect("at least one measure"),
    ))
}

/// Each backend and the reference, `repeats` times each, for each feedback
/// model, as a table of the median rate with its least and greatest, and the
/// ratio of medians to the reference's on the same model.
pub fn report(
    backends: &[&dyn Backend],
    trials: usize,
    steps: u32,
    repeats: u32,
    feedback_models: &[&str],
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
    for &model in feedback_models {
        let reference = sweep(reference_trials(trials), steps, model);
        let measured = std::iter::once((&CpuRef as &dyn Backend, &reference));
        let own = sweep(trials, steps, model);
        let mut base = None;
        for (backend, s) in measured.chain(backends.iter().map(|b| (*b, &own))) {
            let (median, min, max, m) = repeated(backend, s, repeats)?;
            let base = *base.get_or_insert(median);
            rows.push(vec![
                model.to_string(),
                backend.label(),
                m.trials.to_string(),
                m.steps.to_string(),
                crate::progress::number(median),
                crate::progress::number(min),
                crate::progress::number(max),
                crate::memory::bytes(m.bytes_per_trial),
                format!("{:.1}", median / base),
            ]);
        }
    }
    Ok(crate::table::aligned(&rows, &[0, 1], ""))
}

/// About how long `sweep` takes on `backend` here, from short runs of a
/// spread of its own trials (a second or two): seconds, and what was run.
/// Two lengths of run separate a trial's fixed cost (its calibration, its
/// share of a batch's set-up) from its cost per step.
pub fn estimate(backend: &dyn Backend, sweep: &Sweep) -> anyhow::Result<(f64, String)> {
    let short = sweep.steps.min(100);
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
    let batches = sweep.trials.len().div_ceil(n) as f64;
    let seconds = batches * n as f64 * (fixed + per_step * f64::from(sweep.steps));
    Ok((seconds, format!("{n} trials × {lengths} steps")))
}

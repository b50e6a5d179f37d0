//! `hfsweep bench` and `cargo bench`: trial-steps per second of a backend on a
//! synthetic sweep of default-model trials with varied feedback, and the
//! ratio to the dense CPU reference measured in the same run.

use crate::backend::cpu_ref::CpuRef;
use crate::backend::{run_in_batches, Backend};
use crate::sweep::Sweep;
use std::time::Instant;

/// A sweep of `trials` trials × `steps` steps: four feedback cells, replicated.
pub fn sweep(trials: usize, steps: u32) -> Sweep {
    let text = format!(
        "name = 'bench'\nseed = 1\nsteps = {steps}\nbin_steps = {steps}\n\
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

/// Each backend and the reference, as a table with the ratio to the reference.
pub fn report(backends: &[&dyn Backend], trials: usize, steps: u32) -> anyhow::Result<String> {
    let reference = measure(&CpuRef, &sweep(reference_trials(trials), steps))?;
    let base = reference.trial_steps_per_second();
    let mut rows = vec![reference];
    for b in backends {
        rows.push(measure(*b, &sweep(trials, steps))?);
    }
    let mut s = format!(
        "{:<34} {:>7} {:>7} {:>9} {:>16} {:>12} {:>8}\n",
        "backend", "trials", "steps", "seconds", "trial-steps/s", "bytes/trial", "× ref"
    );
    for m in &rows {
        s += &format!(
            "{:<34} {:>7} {:>7} {:>9.2} {:>16.3e} {:>12} {:>8.1}\n",
            m.backend,
            m.trials,
            m.steps,
            m.seconds,
            m.trial_steps_per_second(),
            m.bytes_per_trial,
            m.trial_steps_per_second() / base
        );
    }
    Ok(s)
}

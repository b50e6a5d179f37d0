//! One trial from step 0 to its end, on either CPU backend's state, and a
//! batch of them across all cores.

use super::cpu_ref::StepReport;
use super::{ftz, Recorder, TrialOutcome};
use crate::model::Model;
use crate::sweep::{Sweep, Trial};
use rayon::prelude::*;

/// Steps between two progress reports of one trial.
const PROGRESS_EVERY: u32 = 1024;

/// A trial's learning state, stepped by Algorithm 1 (MODEL.md §4).
pub trait Stepper {
    /// Step `t`; `None` when the trial diverges (a non-finite μ, σ or δ).
    fn step(&mut self, model: &Model, t: u32) -> Option<StepReport>;
    /// Whether every weight is finite once the trial has ended.
    fn weights_finite(&mut self, model: &Model) -> bool;
}

/// Runs one trial from its state before step 0 to the end, or until it diverges.
pub fn run_trial<S: Stepper>(
    mut state: S,
    model: &Model,
    steps: u32,
    bin_steps: u32,
    progress: &(dyn Fn(u64) + Sync),
) -> TrialOutcome {
    let mut recorder = Recorder::new(steps, bin_steps);
    for t in 0..steps {
        let Some(r) = state.step(model, t) else {
            progress(u64::from(steps - t / PROGRESS_EVERY * PROGRESS_EVERY));
            return recorder.finish(true);
        };
        recorder.step(
            t,
            r.error,
            r.mdp_reward,
            r.human_reward,
            r.feedback,
            r.sigma,
        );
        if (t + 1) % PROGRESS_EVERY == 0 {
            progress(u64::from(PROGRESS_EVERY));
        }
    }
    progress(u64::from(steps % PROGRESS_EVERY));
    let finite = state.weights_finite(model);
    recorder.finish(!finite)
}

/// Trials per batch on the CPU: enough to keep every core busy, few enough
/// that an interrupted run loses little.
pub fn batch_size() -> usize {
    64 * rayon::current_num_threads()
}

/// Runs `trials` in parallel on threads that flush subnormals, each from the
/// state `start` makes of its model.
pub fn run_all<S: Stepper>(
    sweep: &Sweep,
    trials: &[Trial],
    progress: &(dyn Fn(u64) + Sync),
    start: &(dyn Fn(&Model) -> S + Sync),
) -> anyhow::Result<Vec<TrialOutcome>> {
    Ok(ftz::pool()?.install(|| {
        trials
            .par_iter()
            .map(|trial| {
                let model = sweep.model(trial);
                run_trial(
                    start(&model),
                    &model,
                    sweep.steps,
                    sweep.bin_steps,
                    progress,
                )
            })
            .collect()
    }))
}

/// Steps every state whose `alive` flag is set from step `from` to `to`, on
/// threads that flush subnormals as the backends' own runs do; a trial that
/// diverges is marked not alive.
pub fn step_all<S: Stepper + Send>(
    models: &[Model],
    states: &mut [S],
    alive: &mut [bool],
    from: u32,
    to: u32,
) -> anyhow::Result<()> {
    ftz::pool()?.install(|| {
        states
            .par_iter_mut()
            .zip(models)
            .zip(alive.par_iter_mut())
            .for_each(|((state, model), alive)| {
                for t in from..to {
                    if !*alive {
                        return;
                    }
                    *alive = state.step(model, t).is_some();
                }
            })
    });
    Ok(())
}

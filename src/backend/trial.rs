//! One trial from step 0 to its end, on either CPU backend's state, and a
//! batch of them across all cores.

use super::{ftz, Recorder, StepReport, TrialOutcome};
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
#[inline(always)]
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
        recorder.step(t, &r);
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
                #[cfg(target_arch = "x86_64")]
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: this CPU has AVX2.
                    return unsafe { one_trial_avx2(sweep, trial, progress, start) };
                }
                one_trial(sweep, trial, progress, start)
            })
            .collect()
    }))
}

/// Builds a trial's model (its calibration run) and runs the trial.
#[inline(always)]
fn one_trial<S: Stepper>(
    sweep: &Sweep,
    trial: &Trial,
    progress: &(dyn Fn(u64) + Sync),
    start: &(dyn Fn(&Model) -> S + Sync),
) -> TrialOutcome {
    let model = sweep.model(trial);
    run_trial(
        start(&model),
        &model,
        sweep.steps,
        sweep.bin_steps,
        progress,
    )
}

/// [`one_trial`] compiled for AVX2. It gives the same bits as the baseline
/// build: Rust neither fuses nor reorders floating-point operations, so wider
/// vectors only do the same operations several at a time. The hot functions
/// of a step are `#[inline(always)]` so that they are compiled in here.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn one_trial_avx2<S: Stepper>(
    sweep: &Sweep,
    trial: &Trial,
    progress: &(dyn Fn(u64) + Sync),
    start: &(dyn Fn(&Model) -> S + Sync),
) -> TrialOutcome {
    one_trial(sweep, trial, progress, start)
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

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;
    use crate::backend::dense::State;
    use crate::backend::lazy::{Lazy, DEFAULT_CUTOFF};

    fn outcomes<S: Stepper>(start: &(dyn Fn(&Model) -> S + Sync)) -> [Vec<TrialOutcome>; 2] {
        let sweep = Sweep::parse(
            "name = 'wide'\nseed = 3\nsteps = 600\nbin_steps = 100\n[[group]]\nname = 'g'\n\
             replicates = 2\np_feedback = [0.0, 0.3]\np_correct = [0.8]\nsmear = [0.7]\n",
            "wide",
        )
        .unwrap();
        let run = |avx2: bool| {
            sweep
                .trials
                .iter()
                .map(|trial| {
                    if avx2 {
                        // SAFETY: the caller checked that this CPU has AVX2.
                        unsafe { one_trial_avx2(&sweep, trial, &|_| {}, start) }
                    } else {
                        one_trial(&sweep, trial, &|_| {}, start)
                    }
                })
                .collect()
        };
        [run(false), run(true)]
    }

    #[test]
    fn the_avx2_build_gives_the_baseline_bits() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!(
                "no AVX2 on this CPU: every trial runs the baseline build, nothing to compare"
            );
            return;
        }
        ftz::enable();
        let [base, wide] = outcomes(&|m| Lazy::new(m, DEFAULT_CUTOFF, 600));
        assert_eq!(base, wide);
        let [base, wide] = outcomes(&State::new);
        assert_eq!(base, wide);
    }
}

//! One trial from step 0 to its end, on either CPU backend's state, and a
//! batch of them across all cores.

use super::isa::{self, Isa};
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
    /// Takes `from`'s learned state before step `t`: its weights and
    /// traces, its rule's per-feature state and its smeared H; it keeps its
    /// own arm, EMG, trainer and the rule's record of its own recent steps
    /// (the rule's head; `model` is its own), as population-based
    /// training's exploit does (docs/MODEL-CHOICES.md §9).
    fn take_learned(&mut self, from: &Self, model: &Model, t: u32)
    where
        Self: Sized;
    /// Carries the learned state, made under `old`'s step sizes, over to
    /// `new`'s, between two steps (what a method folds in later).
    fn retune(&mut self, _old: &Model, _new: &Model) {}
}

/// A CPU backend: how it makes each trial's state (the method it runs)
/// and what that state costs. Each is a [`Backend`](super::Backend) that
/// runs its trials across all cores, `batch_size` at a time.
pub trait Threads: Sync {
    type State: Stepper + Send;
    /// What the `backend` column calls it.
    const NAME: &'static str;
    /// The lazy method's trace cutoff, where the state depends on it.
    fn cutoff(&self) -> Option<f64> {
        None
    }
    /// Bytes of state one trial of `sweep` needs while it runs.
    fn bytes(&self, sweep: &Sweep) -> u64;
    /// A trial's state before step 0, for a run of `steps` steps.
    fn state(&self, model: &Model, steps: u32) -> Self::State;
}

impl<T: Threads> super::Backend for T {
    fn name(&self) -> String {
        T::NAME.into()
    }

    fn trace_cutoff(&self) -> Option<f64> {
        self.cutoff()
    }

    fn bytes_per_trial(&self, sweep: &Sweep) -> u64 {
        self.bytes(sweep)
    }

    fn batch_size(&self, _sweep: &Sweep) -> usize {
        batch_size()
    }

    fn start<'a>(
        &'a self,
        sweep: &Sweep,
        trials: &[Trial],
    ) -> anyhow::Result<Box<dyn super::Resident + 'a>> {
        let steps = sweep.steps;
        Ok(Box::new(Staged::new(sweep, trials, &|m| {
            self.state(m, steps)
        })?))
    }

    fn run(
        &self,
        sweep: &Sweep,
        trials: &[Trial],
        progress: &(dyn Fn(u64) + Sync),
    ) -> anyhow::Result<Vec<TrialOutcome>> {
        run_all(sweep, trials, progress, &|m| self.state(m, sweep.steps))
    }
}

/// Runs one trial from its state before step 0 to the end, or until it diverges.
#[inline(always)]
pub fn run_trial<S: Stepper>(
    state: S,
    model: &Model,
    steps: u32,
    bin_steps: u32,
    progress: &(dyn Fn(u64) + Sync),
) -> TrialOutcome {
    let mut trial = Staging::new(state, model, steps, bin_steps);
    trial.advance(model, 0, steps, progress);
    trial.end(model)
}

/// Where a trial stands between stages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Status {
    Running,
    Diverged,
    Stopped,
}

/// One trial's state and record, stepped a stretch at a time.
struct Staging<S> {
    state: S,
    recorder: Recorder,
    status: Status,
}

impl<S: Stepper> Staging<S> {
    fn new(state: S, model: &Model, steps: u32, bin_steps: u32) -> Staging<S> {
        Staging {
            state,
            recorder: Recorder::new(steps, bin_steps, model.records),
            status: Status::Running,
        }
    }

    /// Steps `from` to `to` while the trial runs; `progress` hears of every
    /// step of the stretch, the rest of it at once when the trial diverges.
    #[inline(always)]
    fn advance(&mut self, model: &Model, from: u32, to: u32, progress: &(dyn Fn(u64) + Sync)) {
        if self.status != Status::Running {
            return;
        }
        let mut told = 0;
        for t in from..to {
            let Some(r) = self.state.step(model, t) else {
                self.status = Status::Diverged;
                break;
            };
            self.recorder.step(t, &r);
            if (t + 1 - from).is_multiple_of(PROGRESS_EVERY) {
                progress(u64::from(PROGRESS_EVERY));
                told += PROGRESS_EVERY;
            }
        }
        progress(u64::from(to.saturating_sub(from) - told));
    }

    /// Its outcome so far, or at its end: a trial that ran every step is
    /// diverged if any weight is not finite.
    fn end(mut self, model: &Model) -> TrialOutcome {
        match self.status {
            Status::Diverged => self.recorder.finish(true),
            Status::Running if self.recorder.done() => {
                let finite = self.state.weights_finite(model);
                self.recorder.finish(!finite)
            }
            Status::Running | Status::Stopped => self.recorder.stopped(),
        }
    }
}

/// A batch of trials on a CPU backend, stepped in stages (`Resident`).
pub struct Staged<S> {
    models: Vec<Model>,
    trials: Vec<Staging<S>>,
    t: u32,
    steps: u32,
}

impl<S: Stepper + Send> Staged<S> {
    /// `trials` at their start, each from the state `start` makes of its model.
    pub fn new(
        sweep: &Sweep,
        trials: &[Trial],
        start: &(dyn Fn(&Model) -> S + Sync),
    ) -> anyhow::Result<Staged<S>> {
        let (models, trials) = ftz::pool()?.install(|| {
            trials
                .par_iter()
                .map(|t| {
                    let model = sweep.model(t);
                    let state = Staging::new(start(&model), &model, sweep.steps, sweep.bin_steps);
                    (model, state)
                })
                .unzip()
        });
        Ok(Staged {
            models,
            trials,
            t: 0,
            steps: sweep.steps,
        })
    }
}

impl<S: Stepper + Send> super::Resident for Staged<S> {
    fn advance(&mut self, to: u32, progress: &(dyn Fn(u64) + Sync)) -> anyhow::Result<()> {
        let (from, to) = (self.t, to.min(self.steps));
        if to <= from {
            return Ok(());
        }
        let isa = Isa::in_use();
        ftz::pool()?.install(|| {
            self.trials
                .par_iter_mut()
                .zip(&self.models)
                .for_each(|(trial, model)| {
                    isa::dispatch(
                        isa,
                        Advance {
                            trial,
                            model,
                            from,
                            to,
                            progress,
                        },
                    )
                })
        });
        self.t = to;
        Ok(())
    }

    fn so_far(&self) -> anyhow::Result<Vec<TrialOutcome>> {
        Ok(self
            .trials
            .iter()
            .map(|trial| match trial.status {
                Status::Diverged => trial.recorder.clone().finish(true),
                _ => trial.recorder.clone().stopped(),
            })
            .collect())
    }

    fn stop(&mut self, trials: &[usize]) -> anyhow::Result<()> {
        for &i in trials {
            let trial = &mut self.trials[i];
            if trial.status == Status::Running {
                trial.status = Status::Stopped;
            }
        }
        Ok(())
    }

    fn exploit(&mut self, copies: &[super::Exploit]) -> anyhow::Result<()> {
        for c in copies {
            let live = |i: usize| self.trials[i].status == Status::Running;
            if !live(c.to) {
                continue;
            }
            let made_under = c.made_under(live)?;
            if let Some(from) = c.from {
                let (to, from_trial) = pair(&mut self.trials, c.to, from);
                to.state
                    .take_learned(&from_trial.state, &self.models[c.to], self.t);
            }
            let new = self.models[c.to].retuned(&c.params);
            self.trials[c.to]
                .state
                .retune(&self.models[made_under], &new);
            self.models[c.to] = new;
        }
        Ok(())
    }

    fn finish(self: Box<Self>) -> anyhow::Result<Vec<TrialOutcome>> {
        let Staged { models, trials, .. } = *self;
        Ok(trials
            .into_iter()
            .zip(&models)
            .map(|(t, m)| t.end(m))
            .collect())
    }
}

/// Elements `a` and `b` (distinct) of `xs`, the first mutable.
fn pair<T>(xs: &mut [T], a: usize, b: usize) -> (&mut T, &T) {
    if a < b {
        let (low, high) = xs.split_at_mut(b);
        (&mut low[a], &high[0])
    } else {
        let (low, high) = xs.split_at_mut(a);
        (&mut high[0], &low[b])
    }
}

/// [`Staging::advance`] as one path's work (`isa::Kernel`).
struct Advance<'a, S> {
    trial: &'a mut Staging<S>,
    model: &'a Model,
    from: u32,
    to: u32,
    progress: &'a (dyn Fn(u64) + Sync),
}

impl<S: Stepper> isa::Kernel for Advance<'_, S> {
    type Out = ();

    #[inline(always)]
    fn run(self) {
        self.trial
            .advance(self.model, self.from, self.to, self.progress)
    }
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
    let isa = Isa::in_use();
    Ok(ftz::pool()?.install(|| {
        trials
            .par_iter()
            .map(|trial| {
                isa::dispatch(
                    isa,
                    OneTrial {
                        sweep,
                        trial,
                        progress,
                        start,
                    },
                )
            })
            .collect()
    }))
}

/// A trial's model built (its calibration run) and the trial run, as one
/// path's work (`isa::Kernel`).
struct OneTrial<'a, S> {
    sweep: &'a Sweep,
    trial: &'a Trial,
    progress: &'a (dyn Fn(u64) + Sync),
    start: &'a (dyn Fn(&Model) -> S + Sync),
}

impl<S: Stepper> isa::Kernel for OneTrial<'_, S> {
    type Out = TrialOutcome;

    #[inline(always)]
    fn run(self) -> TrialOutcome {
        let model = self.sweep.model(self.trial);
        run_trial(
            (self.start)(&model),
            &model,
            self.sweep.steps,
            self.sweep.bin_steps,
            self.progress,
        )
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::dense::State;
    use crate::backend::lazy::{Lazy, DEFAULT_CUTOFF};

    /// A small sweep's outcomes on each path this CPU runs.
    fn outcomes<S: Stepper>(start: &(dyn Fn(&Model) -> S + Sync)) -> Vec<Vec<TrialOutcome>> {
        let sweep = Sweep::parse(
            "name = 'wide'\nseed = 3\nsteps = 600\nbin_steps = 100\n[[group]]\nname = 'g'\n\
             replicates = 2\np_feedback = [0.0, 0.3]\np_correct = [0.8]\nsmear = [0.7]\n",
            "wide",
        )
        .unwrap();
        Isa::on_this_cpu()
            .into_iter()
            .map(|isa| {
                let run = |trial| {
                    let one = OneTrial {
                        sweep: &sweep,
                        trial,
                        progress: &|_| {},
                        start,
                    };
                    isa::dispatch(isa, one)
                };
                sweep.trials.iter().map(run).collect()
            })
            .collect()
    }

    #[test]
    fn every_instruction_set_gives_the_baseline_bits() {
        ftz::enable();
        for runs in [
            outcomes(&|m| Lazy::new(m, DEFAULT_CUTOFF, 600)),
            outcomes(&State::new),
        ] {
            for (isa, run) in Isa::on_this_cpu().into_iter().zip(&runs) {
                assert_eq!(run, &runs[0], "{} against scalar", isa.name());
            }
        }
    }
}

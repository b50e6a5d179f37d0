//! Successive halving inside every condition of the tuned groups, all
//! conditions in lockstep (docs/TUNING.md): the backend holds every live
//! tuning trial resident and advances them to a rung; there each
//! condition's configurations are ranked, the best go on in place, and the
//! rest stop and are written with their decision. After the last rung each
//! condition's winner runs its final trials, afresh.

use super::Writer;
use crate::backend::{Backend, Resident, TrialOutcome};
use crate::model::failure;
use crate::output::manifest::Rung;
use crate::sweep::{Objective, Role, Sweep, Trial, Tune};
use std::collections::{BTreeSet, HashMap, HashSet};
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};

/// One condition of a tuned group, where its search stands.
struct Condition<'a> {
    group: &'a str,
    key: u64,
    tune: &'a Tune,
    /// Each configuration's tuning trials, by configuration index.
    configurations: Vec<Vec<Trial>>,
    /// The configurations still running, in index order.
    alive: Vec<u32>,
    /// The index in `tune.ladder` of the next rung to decide.
    next: usize,
    winner: Option<u32>,
}

impl Condition<'_> {
    fn hex(&self) -> String {
        Rung::condition_of(self.key)
    }
}

/// The tuned groups' conditions of `share`, each where the manifest's
/// ladder leaves it. A condition whose written trials the ladder does not
/// explain (a part lost and dropped on resume, or a manifest rebuilt by
/// `repair`, which keeps no ladder) is searched again from its start: its
/// decisions come out the same, and no trial is written twice.
fn conditions<'a>(sweep: &'a Sweep, share: &[Trial], writer: &mut Writer) -> Vec<Condition<'a>> {
    let mut by_key: HashMap<u64, Condition<'a>> = HashMap::new();
    for t in share {
        let cell = &sweep.cells[t.cell as usize];
        let Some(tuned) = cell.tuned.filter(|c| c.role == Role::Tune) else {
            continue;
        };
        let group = &sweep.groups[cell.group];
        let (tune, _) = group.tune.as_ref().expect("a tuned cell's group tunes");
        let c = by_key.entry(tuned.condition).or_insert_with(|| Condition {
            group: &group.name,
            key: tuned.condition,
            tune,
            configurations: Vec::new(),
            alive: Vec::new(),
            next: 0,
            winner: None,
        });
        let k = tuned.configuration as usize;
        if c.configurations.len() <= k {
            c.configurations.resize(k + 1, Vec::new());
        }
        c.configurations[k].push(*t);
    }
    let written: HashSet<u64> = writer.manifest.written();
    let mut all: Vec<Condition> = by_key.into_values().collect();
    all.sort_by_key(|c| (c.group.to_string(), c.key));
    for c in &mut all {
        c.alive = (0..c.configurations.len() as u32).collect();
        let hex = c.hex();
        let rungs: Vec<&Rung> = writer
            .manifest
            .ladder
            .iter()
            .filter(|r| r.group == c.group && r.condition == hex)
            .collect();
        for r in &rungs {
            c.alive = r.ranked[..r.kept.min(r.ranked.len())]
                .iter()
                .map(|(k, _)| *k)
                .collect();
            c.alive.sort_unstable();
            c.next += 1;
        }
        if c.next == c.tune.ladder.len() {
            c.winner = rungs.last().map(|r| r.ranked[0].0);
        }
        // The ladder explains what is written where every trial of a
        // configuration it stopped is written, and none that still runs.
        let is_written = |k: &u32| {
            c.configurations[*k as usize]
                .iter()
                .map(|t| written.contains(&t.trial_id))
        };
        let explained = (0..c.configurations.len() as u32).all(|k| {
            match c.winner.is_none() && c.alive.binary_search(&k).is_ok() {
                true => is_written(&k).all(|w| !w),
                false => is_written(&k).all(|w| w),
            }
        });
        let misplaced = rungs.len() > c.tune.ladder.len()
            || rungs.iter().zip(&c.tune.ladder).any(|(r, &s)| r.steps != s);
        if !explained || misplaced {
            writer
                .manifest
                .ladder
                .retain(|r| !(r.group == c.group && r.condition == hex));
            c.alive = (0..c.configurations.len() as u32).collect();
            (c.next, c.winner) = (0, None);
        }
    }
    all
}

/// The tracking error's place among the curve columns (a test checks it).
pub(super) const TRACKING_ERROR: usize = 0;

/// A configuration's objective at a rung: its replicates' aggregated
/// (`aggregate`: their mean by default) over those that did not diverge
/// (`failures` ranks a configuration with a diverged one by `max_failed`);
/// `None` (ranked worst) where every one diverged.
fn objective(tune: &Tune, outcomes: &[&TrialOutcome], at: u32, steps: u32) -> Option<f64> {
    let values: Vec<f64> = outcomes
        .iter()
        .filter_map(|o| {
            let x = match tune.objective {
                _ if o.diverged => None,
                Objective::FinalError if at == steps => o.final_error,
                Objective::FinalError => Some(half_mean(o, TRACKING_ERROR, at)),
                Objective::Column(c) => Some(half_mean(o, c, at)),
            };
            x.filter(|x| !x.is_nan())
        })
        .collect();
    (!values.is_empty()).then(|| tune.aggregate.of(&values, tune.maximise))
}

/// How many of a configuration's replicates (`trials`, their `outcomes`)
/// failed or diverged by rung `at`: at the sweep's end as the trials table
/// judges them, before it by collapse alone (model/failure.rs).
fn failures(sweep: &Sweep, trials: &[Trial], outcomes: &[&TrialOutcome], at: u32) -> usize {
    let failed = |(t, o): (&Trial, &&TrialOutcome)| {
        let cell = &sweep.cells[t.cell as usize];
        o.diverged
            || match at == sweep.steps {
                true => failure::judge(o, &cell.params, at, sweep.fail_above(cell)).failed,
                false => failure::collapsed(&o.bins, &cell.params, at),
            }
    };
    trials.iter().zip(outcomes).filter(|x| failed(*x)).count()
}

/// Column `c`'s mean over the bins of the second half of the first `at`
/// steps, each weighted by its steps (exact where the half starts on a
/// bin's edge, as a rung's does).
fn half_mean(o: &TrialOutcome, c: usize, at: u32) -> f64 {
    window_mean(o, c, crate::backend::final_from(at), at)
}

/// Column `c`'s mean over the bins that end in (`from`, `at`], each
/// weighted by its steps; NaN where none does.
pub(super) fn window_mean(o: &TrialOutcome, c: usize, from: u32, at: u32) -> f64 {
    let (mut sum, mut n, mut start) = (0.0, 0.0, 0);
    for b in &o.bins {
        if b.step_end > from && b.step_end <= at {
            let w = f64::from(b.step_end - start);
            sum += b.value(c) * w;
            n += w;
        }
        start = b.step_end;
    }
    sum / n
}

/// Two objectives in rank order, best first (`maximise` ranks the
/// highest first); one that could not be read ranks last.
pub(super) fn by_objective(maximise: bool, a: Option<f64>, b: Option<f64>) -> std::cmp::Ordering {
    let sign = if maximise { -1.0 } else { 1.0 };
    match (a.map(|v| sign * v), b.map(|v| sign * v)) {
        (Some(x), Some(y)) => x.total_cmp(&y),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => std::cmp::Ordering::Equal,
    }
}

/// A configuration's index, objective and replicates failed at a rung.
type Scored = (u32, Option<f64>, usize);

/// Ranks `alive` best first: those within `max_failed` before the rest,
/// each by objective (`None` last; ties to the lower index).
fn rank(tune: &Tune, mut scored: Vec<Scored>) -> Vec<Scored> {
    scored.sort_by(|a, b| {
        tune.too_many_failed(a.2)
            .cmp(&tune.too_many_failed(b.2))
            .then(by_objective(tune.maximise, a.1, b.1))
            .then(a.0.cmp(&b.0))
    });
    scored
}

/// Resident batches of the live tuning trials: one tile layout each, at
/// most `batch` trials; and where each trial is.
struct Batches<'a> {
    resident: Vec<Held<'a>>,
    place: HashMap<u64, (usize, usize)>,
}

/// A resident batch, its trials, and whether each still runs.
struct Held<'a> {
    batch: Box<dyn Resident + 'a>,
    trials: Vec<Trial>,
    running: Vec<bool>,
}

impl Held<'_> {
    /// Whether a trial of the batch still runs: one whose every trial
    /// stopped is neither advanced nor read again.
    fn live(&self) -> bool {
        self.running.iter().any(|&x| x)
    }
}

impl<'a> Batches<'a> {
    fn start(
        backend: &'a dyn Backend,
        sweep: &Sweep,
        live: Vec<Trial>,
        batch: usize,
    ) -> anyhow::Result<Batches<'a>> {
        let mut by_layout: Vec<(crate::model::tiles::Layout, Vec<Trial>)> = Vec::new();
        for t in live {
            let layout = sweep.cells[t.cell as usize].layout();
            match by_layout.iter_mut().find(|(l, _)| *l == layout) {
                Some((_, ts)) => ts.push(t),
                None => by_layout.push((layout, vec![t])),
            }
        }
        let mut b = Batches {
            resident: Vec::new(),
            place: HashMap::new(),
        };
        for (_, trials) in by_layout {
            for chunk in trials.chunks(batch.max(1)) {
                for (i, t) in chunk.iter().enumerate() {
                    b.place.insert(t.trial_id, (b.resident.len(), i));
                }
                b.resident.push(Held {
                    batch: backend.start(sweep, chunk)?,
                    trials: chunk.to_vec(),
                    running: vec![true; chunk.len()],
                });
            }
        }
        Ok(b)
    }

    fn advance(&mut self, to: u32, progress: &(dyn Fn(u64) + Sync)) -> anyhow::Result<()> {
        for held in self.resident.iter_mut().filter(|h| h.live()) {
            held.batch.advance(to, progress)?;
        }
        Ok(())
    }

    /// The outcome so far, by id, of every trial of a batch that still
    /// runs (the rest were written when they stopped); at the `end`, as a
    /// whole run gives it (the batches are then done with).
    fn outcomes(&mut self, end: bool) -> anyhow::Result<HashMap<u64, TrialOutcome>> {
        let mut out = HashMap::new();
        if end {
            for held in std::mem::take(&mut self.resident)
                .into_iter()
                .filter(|h| h.live())
            {
                let ids = held.trials.iter().map(|t| t.trial_id);
                out.extend(ids.zip(held.batch.finish()?));
            }
        } else {
            for held in self.resident.iter().filter(|h| h.live()) {
                let ids = held.trials.iter().map(|t| t.trial_id);
                out.extend(ids.zip(held.batch.so_far()?));
            }
        }
        Ok(out)
    }

    fn stop(&mut self, ids: &[u64]) -> anyhow::Result<()> {
        let mut each: HashMap<usize, Vec<usize>> = HashMap::new();
        for id in ids {
            let (b, i) = self.place[id];
            each.entry(b).or_default().push(i);
        }
        for (b, indices) in each {
            let held = &mut self.resident[b];
            held.batch.stop(&indices)?;
            for i in indices {
                held.running[i] = false;
            }
        }
        Ok(())
    }
}

/// The rungs a search decided, and the host's seconds at them: reading the
/// curves so far, ranking, stopping and writing (for `bench`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Decided {
    pub rungs: usize,
    pub seconds: f64,
}

/// Runs the share's tuned conditions to their winners, writing each rung's
/// stopped trials with its decisions; gives the final trials still to run
/// (the winners', of `share`), or `Break` if `stop` was set between rungs,
/// and what deciding cost.
pub(super) fn search(
    sweep: &Sweep,
    backend: &dyn Backend,
    share: &[Trial],
    batch: usize,
    writer: &mut Writer,
    progress: &(dyn Fn(u64) + Sync),
    stop: &AtomicBool,
) -> anyhow::Result<(ControlFlow<(), Vec<Trial>>, Decided)> {
    let mut conditions = conditions(sweep, share, writer);
    let mut decided = Decided::default();
    let live: Vec<Trial> = conditions
        .iter()
        .filter(|c| c.winner.is_none())
        .flat_map(|c| {
            c.alive
                .iter()
                .flat_map(|&k| c.configurations[k as usize].clone())
        })
        .collect();
    if !live.is_empty() {
        let mut batches = Batches::start(backend, sweep, live, batch)?;
        let rungs: BTreeSet<u32> = conditions
            .iter()
            .filter(|c| c.winner.is_none())
            .flat_map(|c| c.tune.ladder[c.next..].iter().copied())
            .collect();
        for at in rungs {
            if stop.load(Ordering::SeqCst) {
                return Ok((ControlFlow::Break(()), decided));
            }
            batches.advance(at, progress)?;
            let began = std::time::Instant::now();
            let end = at == sweep.steps;
            let outcomes = batches.outcomes(end)?;
            let mut stopped = Vec::new();
            for c in conditions.iter_mut().filter(|c| c.winner.is_none()) {
                if c.tune.ladder[c.next] == at {
                    stopped.extend(decide(c, &outcomes, at, sweep, writer));
                }
            }
            if !end {
                batches.stop(&stopped.iter().map(|t| t.trial_id).collect::<Vec<_>>())?;
            }
            write_rung(writer, &stopped, &outcomes, at, end)?;
            decided.rungs += 1;
            decided.seconds += began.elapsed().as_secs_f64();
        }
    }
    let written = writer.manifest.written();
    let finals = finals(sweep, share);
    let finals = conditions
        .iter()
        .filter_map(|c| c.winner.and_then(|w| finals.get(&(c.key, w))))
        .flatten()
        .filter(|t| !written.contains(&t.trial_id))
        .copied()
        .collect();
    Ok((ControlFlow::Continue(finals), decided))
}

/// Condition `c`'s decision at rung `at`, recorded in the manifest's
/// ladder; the trials it stops (at the last rung, every trial still live:
/// each ran to the end).
fn decide(
    c: &mut Condition,
    outcomes: &HashMap<u64, TrialOutcome>,
    at: u32,
    sweep: &Sweep,
    writer: &mut Writer,
) -> Vec<Trial> {
    let scored = c
        .alive
        .iter()
        .map(|&k| {
            let trials = &c.configurations[k as usize];
            let os: Vec<&TrialOutcome> = trials.iter().map(|t| &outcomes[&t.trial_id]).collect();
            let failed = failures(sweep, trials, &os, at);
            (k, objective(c.tune, &os, at, sweep.steps), failed)
        })
        .collect();
    let ranked = rank(c.tune, scored);
    let last = at == sweep.steps;
    let kept = if last { 1 } else { c.tune.kept(ranked.len()) };
    let ended: Vec<u32> = match last {
        true => ranked.iter().map(|r| r.0).collect(),
        false => ranked[kept..].iter().map(|r| r.0).collect(),
    };
    c.alive = ranked[..kept].iter().map(|r| r.0).collect();
    c.alive.sort_unstable();
    c.next += 1;
    if last {
        c.winner = Some(ranked[0].0);
    }
    writer.manifest.ladder.push(Rung {
        group: c.group.to_string(),
        condition: c.hex(),
        steps: at,
        ranked: ranked.iter().map(|r| (r.0, r.1)).collect(),
        kept,
        failed: ranked
            .iter()
            .filter(|r| r.2 > 0)
            .map(|r| (r.0, r.2))
            .collect(),
    });
    ended
        .iter()
        .flat_map(|&k| c.configurations[k as usize].iter().copied())
        .collect()
}

/// Writes the trials stopped at rung `at`, each with the final error of the
/// steps it ran, and the manifest with the rung's decisions.
fn write_rung(
    writer: &mut Writer,
    stopped: &[Trial],
    outcomes: &HashMap<u64, TrialOutcome>,
    at: u32,
    end: bool,
) -> anyhow::Result<()> {
    // A condition searched again (its ladder lost) writes only what is missing.
    let written = writer.manifest.written();
    let stopped: Vec<Trial> = stopped
        .iter()
        .filter(|t| !written.contains(&t.trial_id))
        .copied()
        .collect();
    if stopped.is_empty() {
        return writer.save();
    }
    let rows: Vec<TrialOutcome> = stopped
        .iter()
        .map(|t| {
            let mut o = outcomes[&t.trial_id].clone();
            if !end && !o.diverged {
                o.final_error = Some(half_mean(&o, TRACKING_ERROR, at));
            }
            o
        })
        .collect();
    writer.write(&stopped, &rows, std::time::Duration::ZERO)
}

/// The final trials of `share`, by (condition, configuration).
fn finals(sweep: &Sweep, share: &[Trial]) -> HashMap<(u64, u32), Vec<Trial>> {
    let mut finals: HashMap<(u64, u32), Vec<Trial>> = HashMap::new();
    for t in share {
        if let Some(c) = sweep.cells[t.cell as usize]
            .tuned
            .filter(|c| c.role == Role::Final)
        {
            finals
                .entry((c.condition, c.configuration))
                .or_default()
                .push(*t);
        }
    }
    finals
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::cpu::Cpu;
    use crate::progress::Progress;
    use crate::run::{claim, run, RunOptions};
    use crate::sweep::Trial;
    use std::sync::Mutex;

    #[test]
    fn the_tracking_error_is_the_first_curve_column() {
        assert_eq!(
            crate::backend::COLUMNS[TRACKING_ERROR].name,
            "tracking_error"
        );
    }

    #[test]
    fn configurations_rank_by_objective_failed_and_diverged_last_ties_to_the_lower_index() {
        let sweep = Sweep::load(std::path::Path::new("sweeps/tune-smoke.toml")).unwrap();
        let (tune, _) = sweep.groups[0].tune.clone().unwrap();
        let scored = vec![
            (3, Some(0.5), 0),
            (1, None, 1),
            (2, Some(0.5), 0),
            (0, Some(0.7), 0),
        ];
        let order: Vec<u32> = rank(&tune, scored.clone()).iter().map(|r| r.0).collect();
        assert_eq!(order, [2, 3, 0, 1]);
        let maximise = Tune {
            maximise: true,
            ..tune.clone()
        };
        let order: Vec<u32> = rank(&maximise, scored.clone())
            .iter()
            .map(|r| r.0)
            .collect();
        assert_eq!(order, [0, 2, 3, 1]);
        // A failed replicate ranks a configuration below every one without,
        // unless `max_failed` allows it.
        let mut failing = scored;
        failing[2].2 = 1;
        let order: Vec<u32> = rank(&tune, failing.clone()).iter().map(|r| r.0).collect();
        assert_eq!(order, [3, 0, 2, 1]);
        let lenient = Tune {
            max_failed: 1.0 / f64::from(tune.replicates),
            ..tune.clone()
        };
        let order: Vec<u32> = rank(&lenient, failing).iter().map(|r| r.0).collect();
        assert_eq!(order, [2, 3, 0, 1]);
        // ⌈0.34 · n⌉, at least one.
        assert_eq!([8, 3, 2, 1].map(|n| tune.kept(n)), [3, 2, 1, 1]);
    }

    /// The fast CPU backend, recording every trial it is given resident;
    /// `stop`, once the first advance is done, asks the run to stop.
    struct Watch<'a> {
        cpu: Cpu,
        started: Mutex<Vec<u64>>,
        stop: Option<&'a AtomicBool>,
    }

    struct Watched<'a> {
        inner: Box<dyn Resident + 'a>,
        stop: Option<&'a AtomicBool>,
    }

    impl Resident for Watched<'_> {
        fn advance(&mut self, to: u32, progress: &(dyn Fn(u64) + Sync)) -> anyhow::Result<()> {
            self.inner.advance(to, progress)?;
            if let Some(stop) = self.stop {
                stop.store(true, Ordering::SeqCst);
            }
            Ok(())
        }
        fn so_far(&self) -> anyhow::Result<Vec<TrialOutcome>> {
            self.inner.so_far()
        }
        fn stop(&mut self, trials: &[usize]) -> anyhow::Result<()> {
            self.inner.stop(trials)
        }
        fn finish(self: Box<Self>) -> anyhow::Result<Vec<TrialOutcome>> {
            self.inner.finish()
        }
        fn exploit(&mut self, copies: &[crate::backend::Exploit]) -> anyhow::Result<()> {
            self.inner.exploit(copies)
        }
    }

    impl Backend for Watch<'_> {
        fn name(&self) -> String {
            self.cpu.name()
        }
        fn bytes_per_trial(&self, sweep: &Sweep) -> u64 {
            self.cpu.bytes_per_trial(sweep)
        }
        fn batch_size(&self, sweep: &Sweep) -> usize {
            self.cpu.batch_size(sweep)
        }
        fn start<'a>(
            &'a self,
            sweep: &Sweep,
            trials: &[Trial],
        ) -> anyhow::Result<Box<dyn Resident + 'a>> {
            self.started
                .lock()
                .unwrap()
                .extend(trials.iter().map(|t| t.trial_id));
            Ok(Box::new(Watched {
                inner: self.cpu.start(sweep, trials)?,
                stop: self.stop,
            }))
        }
        fn run(
            &self,
            sweep: &Sweep,
            trials: &[Trial],
            progress: &(dyn Fn(u64) + Sync),
        ) -> anyhow::Result<Vec<TrialOutcome>> {
            self.cpu.run(sweep, trials, progress)
        }
    }

    /// Runs (or resumes) `sweep` into `out` on `backend`, stopped by `stop`.
    fn run_on(
        sweep: &Sweep,
        out: &std::path::Path,
        backend: &Watch,
        stop: &AtomicBool,
    ) -> crate::run::RunReport {
        let opts = RunOptions {
            resume: true,
            ..RunOptions::default()
        };
        let claim = claim(out, sweep, &opts).unwrap();
        run(sweep, backend, claim, 64, false, &Progress::hidden(), stop).unwrap()
    }

    #[test]
    fn a_resumed_search_starts_only_the_configurations_still_running() {
        let sweep = Sweep::load(std::path::Path::new("sweeps/tune-smoke.toml")).unwrap();
        let out = std::env::temp_dir().join(format!("hfsweep-tune-resume-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let cpu = || Cpu {
            cutoff: crate::backend::lazy::DEFAULT_CUTOFF,
        };
        // Stopped once the first rung is reached: its decisions are written.
        let stop = AtomicBool::new(false);
        let first = Watch {
            cpu: cpu(),
            started: Mutex::default(),
            stop: Some(&stop),
        };
        assert!(run_on(&sweep, &out, &first, &stop).interrupted);
        let ladder = crate::output::manifest::Manifest::load(&out, None)
            .unwrap()
            .unwrap()
            .ladder;
        assert_eq!((ladder.len(), ladder[0].steps), (4, 100));
        let cells = &sweep.cells;
        let trials_of = |kept: bool| -> BTreeSet<u64> {
            ladder
                .iter()
                .flat_map(|r| {
                    let ks: Vec<u32> = match kept {
                        true => r.ranked[..r.kept].iter().map(|x| x.0).collect(),
                        false => r.ranked[r.kept..].iter().map(|x| x.0).collect(),
                    };
                    let condition = r.condition.clone();
                    sweep.trials.iter().filter(move |t| {
                        cells[t.cell as usize].tuned.is_some_and(|c| {
                            c.role == Role::Tune
                                && Rung::condition_of(c.condition) == condition
                                && ks.contains(&c.configuration)
                        })
                    })
                })
                .map(|t| t.trial_id)
                .collect()
        };
        // The resume starts exactly the survivors; the stopped never again.
        let calm = AtomicBool::new(false);
        let second = Watch {
            cpu: cpu(),
            started: Mutex::default(),
            stop: None,
        };
        assert!(!run_on(&sweep, &out, &second, &calm).interrupted);
        let started: BTreeSet<u64> = second.started.lock().unwrap().iter().copied().collect();
        assert_eq!(started, trials_of(true));
        assert!(started.is_disjoint(&trials_of(false)));
        // A finished search starts nothing.
        let third = Watch {
            cpu: cpu(),
            started: Mutex::default(),
            stop: None,
        };
        run_on(&sweep, &out, &third, &calm);
        assert!(third.started.lock().unwrap().is_empty());
        std::fs::remove_dir_all(&out).unwrap();
    }
}

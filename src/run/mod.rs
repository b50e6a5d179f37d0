//! Running a sweep into an output directory, batch by batch: each batch's
//! results are written (atomically) as the next batch runs, and only after
//! the run has claimed its share of the directory (`claim`). Tuned
//! groups are searched first (`tune`), then the rest run with their winners'
//! final trials.

mod claim;
mod pbt;
mod tune;
pub use claim::{claim, Claim};
pub use tune::Decided;

use crate::backend::{Backend, Bin, TrialOutcome};
use crate::memory;
use crate::output::manifest::{Manifest, Part, Shard};
use crate::output::{self, Provenance, CURVES, FEEDBACK, PATHS, TRIALS};
use crate::progress::Progress;
use crate::sweep::{InputError, Sweep, Trial};
use std::collections::HashSet;
use std::ops::ControlFlow;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// A run's cancellation, shared by whoever may cancel it (a signal
/// handler, a caller's thread) and the run: set once, the run stops after
/// its batch in flight, and a claim waiting for the lock stops waiting.
#[derive(Clone, Debug, Default)]
pub struct Cancel(std::sync::Arc<AtomicBool>);

impl Cancel {
    /// Cancels; whether it was cancelled already.
    pub fn cancel(&self) -> bool {
        self.0.swap(true, Ordering::SeqCst)
    }

    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }

    /// The flag the run's stages read.
    pub fn flag(&self) -> &AtomicBool {
        &self.0
    }
}

/// The most trials a batch may hold (`--batch`).
pub const MOST_BATCH: u32 = 1_000_000;

/// How a run treats its output directory and which trials it runs.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Replace what a previous run wrote.
    pub force: bool,
    /// Continue a previous run of the same sweep: run only what is missing.
    pub resume: bool,
    pub shard: Option<Shard>,
    /// Trials per batch (one part each), instead of the backend's own.
    pub batch: Option<usize>,
    /// How long to wait for the directory's lock; `None` waits as long as
    /// its holder keeps it.
    pub lock_timeout: Option<Duration>,
    /// Set by a signal: a claim waiting for the lock stops waiting.
    pub stop: Option<Cancel>,
    /// The backend's trace cutoff (`Backend::trace_cutoff`): a directory's
    /// parts run at another are not resumed at this one.
    pub trace_cutoff: Option<f64>,
}

impl RunOptions {
    /// Trials per batch: `--batch`, else the backend's own.
    pub fn batch_size(&self, backend: &dyn Backend, sweep: &Sweep) -> usize {
        self.batch
            .unwrap_or_else(|| backend.batch_size(sweep))
            .max(1)
    }
}

/// Refuses, before any work, a sweep whose batches cannot fit: in the
/// backend's own limits (a GPU's buffers) or in the memory this process may
/// still take (the machine's, its cgroup's, its address-space limit).
pub fn check_fits(
    sweep: &Sweep,
    backend: &dyn Backend,
    opts: &RunOptions,
) -> Result<(), InputError> {
    let origin = &sweep.origin;
    backend
        .check_fits(sweep)
        .map_err(|e| InputError::in_origin(origin, e))?;
    let batch = opts.batch_size(backend, sweep).min(sweep.trials.len());
    let state = if backend.states_in_host_memory() {
        backend.bytes_per_trial(sweep)
    } else {
        0
    };
    // A batch's outcomes (its curves) are held until its parts are written.
    let needed = (state + curve_bytes(sweep)) * batch as u64;
    if let Some(available) = memory::available() {
        if needed > available.bytes {
            return Err(InputError::in_origin(
                origin,
                format!(
                "a batch of {batch} trials needs {} on {} but {} leaves {}; pass a smaller --batch",
                memory::bytes(needed),
                backend.name(),
                available.limit,
                memory::bytes(available.bytes)
            ),
            ));
        }
    }
    check_population_fits(sweep, backend, opts)?;
    check_trains(sweep, backend, opts)
}

/// Refuses a share whose largest population cannot be held at once: a
/// population trains resident in one batch, its states in the device's
/// memory on a GPU and its curves in the host's.
fn check_trains(sweep: &Sweep, backend: &dyn Backend, opts: &RunOptions) -> Result<(), InputError> {
    let mut members: std::collections::HashMap<u64, u64> = Default::default();
    for t in sweep
        .trials
        .iter()
        .filter(|t| opts.shard.is_none_or(|s| s.holds(t.deal)))
    {
        if let Some(m) = sweep.cells[t.cell as usize].member() {
            *members.entry(m.condition).or_default() += 1;
        }
    }
    let Some(&largest) = members.values().max() else {
        return Ok(());
    };
    let origin = &sweep.origin;
    let states = backend.bytes_per_trial(sweep) * largest;
    let too_many = |needed: u64, room: u64, of: &str| -> InputError {
        InputError::in_origin(origin, format!("a population of {largest} members trains resident in one batch and needs {}, more than the {} that {of} leaves; lower `population` in [group.pbt]", memory::bytes(needed), memory::bytes(room)))
    };
    if let Some(budget) = backend.device_budget().filter(|&b| states > b) {
        return Err(too_many(
            states,
            budget,
            &format!("{}'s memory budget (--gpu-memory)", backend.name()),
        ));
    }
    // A device's batch is bounded by its buffers' limits too.
    let holds = backend.batch_size(sweep) as u64;
    if !backend.states_in_host_memory() && largest > holds {
        return Err(InputError::in_origin(origin, format!("a population of {largest} members trains resident in one batch, and {} holds at most {holds} trials of this sweep in one; lower `population` in [group.pbt], raise --gpu-memory, or use --backend cpu", backend.name())));
    }
    let host = curve_bytes(sweep) * largest
        + if backend.states_in_host_memory() {
            states
        } else {
            0
        };
    match memory::available() {
        Some(a) if host > a.bytes => Err(too_many(host, a.bytes, a.limit)),
        _ => Ok(()),
    }
}

/// The bytes of one trial's curve, held in host memory until it is written.
fn curve_bytes(sweep: &Sweep) -> u64 {
    let path = match sweep.records() {
        true => u64::from(sweep.steps) * std::mem::size_of::<[f32; 2]>() as u64,
        false => 0,
    };
    u64::from(sweep.bins()) * std::mem::size_of::<Bin>() as u64 + path
}

/// Refuses a share whose tuning trials cannot all be held at once: a
/// tuned condition's configurations stay resident from rung to rung.
pub fn check_population_fits(
    sweep: &Sweep,
    backend: &dyn Backend,
    opts: &RunOptions,
) -> Result<(), InputError> {
    let population = sweep
        .trials
        .iter()
        .filter(|t| opts.shard.is_none_or(|s| s.holds(t.deal)))
        .filter(|t| {
            sweep.cells[t.cell as usize]
                .tuned
                .is_some_and(|c| c.role == crate::sweep::Role::Tune)
        })
        .count() as u64;
    if population == 0 {
        return Ok(());
    }
    let per_trial = backend.bytes_per_trial(sweep) + curve_bytes(sweep);
    let needed = per_trial * population;
    let (budget, whose) = match backend.device_budget() {
        Some(b) => (
            Some(b),
            format!("the {} budget (--gpu-memory)", backend.name()),
        ),
        None => (
            memory::available().map(|a| a.bytes),
            "this machine's free memory".into(),
        ),
    };
    match budget {
        Some(b) if needed > b => Err(InputError::in_origin(&sweep.origin, format!("the tuned groups' {population} tuning trials stay resident from rung to rung and need {}, more than {whose} of {}: at most {} fit; lower `configurations` or `replicates` in [group.tune], or split the conditions over shards (--shard)",
            memory::bytes(needed),
            memory::bytes(b),
            b / per_trial.max(1)
        ))),
        _ => Ok(()),
    }
}

/// What a run reports.
#[derive(Debug)]
pub struct RunReport {
    /// Trials of this run's share that are now written, earlier runs' included.
    pub trials: usize,
    /// Of those, written by earlier runs.
    pub resumed: usize,
    /// Trials of this run's share.
    pub total: usize,
    pub diverged: usize,
    /// Trials of this run that failed without diverging (model/failure.rs).
    pub failed: usize,
    pub parts: usize,
    pub elapsed: Duration,
    /// Seconds spent writing parts and the manifest.
    pub write: f64,
    /// The tuned groups' rungs decided, and the host's time at them.
    pub decided: Decided,
    /// Stopped early by a signal, after writing the batch in flight.
    pub interrupted: bool,
}

/// Runs the trials of `claim` on `backend`, `batch` at a time: each batch's
/// trials and curves parts, then the manifest, each written atomically. A
/// writer thread writes each batch while the backend runs the next (in turn
/// where `overlap` is false); a batch the backend finished is written even
/// when a later one fails. Between batches, `stop` ends the run.
pub fn run(
    sweep: &Sweep,
    backend: &dyn Backend,
    claim: Claim,
    batch: usize,
    overlap: bool,
    progress: &Progress,
    stop: &AtomicBool,
) -> anyhow::Result<RunReport> {
    let start = Instant::now();
    let Claim {
        out,
        mut manifest,
        share,
        mut todo,
        tuned,
        members,
        // Held to the end of the run.
        _lock: _held,
        ..
    } = claim;
    let provenance = Provenance::new(sweep, backend.name(), backend.trace_cutoff());
    let cells = || crate::analysis::index_tables(&out, sweep);
    output::write_index(&out, sweep, &provenance, cells)?;
    let resumed = manifest.parts.iter().map(|p| p.trial_ids.len()).sum();
    let searching = searching_steps(sweep, &tuned, &members, &manifest.written());
    let total = todo.len() as u64 * u64::from(sweep.steps) + searching;
    progress.start(total, sweep.steps, resumed);
    let mut writer = Writer::new(&out, sweep, &mut manifest, &provenance, resumed, stop);
    crate::hold::at(format_args!("start"), Some(stop));
    let inc = |steps| progress.inc(steps);
    let next = || match stop.load(Ordering::SeqCst) {
        true => ControlFlow::Break(()),
        false => ControlFlow::Continue(()),
    };
    // Each batch's share of the wall time, for its manifest entry.
    let mut last = Instant::now();
    let mut lap = move || std::mem::replace(&mut last, Instant::now()).elapsed();
    // Populations first, then tuned conditions: their winners' finals
    // then run with the rest.
    pbt::train(sweep, backend, &members, batch, &mut writer, &inc, stop)?;
    let mut decided = Decided::default();
    if !tuned.is_empty() && !stop.load(Ordering::SeqCst) {
        let searched;
        (searched, decided) = tune::search(sweep, backend, &tuned, batch, &mut writer, &inc, stop)?;
        if let ControlFlow::Continue(finals) = searched {
            todo.extend(finals);
        }
    }
    let writer = if stop.load(Ordering::SeqCst) {
        writer
    } else if overlap {
        run_overlapped(sweep, backend, &todo, batch, writer, &inc, &next, &mut lap)?
    } else {
        backend.run_batches(sweep, &todo, batch, false, &inc, &mut |trials, outcomes| {
            writer.write(trials, &outcomes, lap())?;
            Ok(next())
        })?;
        writer
    };
    let report = RunReport {
        trials: writer.written,
        resumed,
        total: share,
        diverged: writer.diverged,
        failed: writer.failed,
        parts: writer.parts,
        elapsed: start.elapsed(),
        write: writer.seconds,
        decided,
        interrupted: writer.written < share,
    };
    // The cells' figures over every trial written, this run's too; a
    // failure here loses nothing written, so it is a warning.
    if let Err(e) = output::write_index(&out, sweep, &provenance, cells) {
        crate::say!("warning: {}", output::index_warning(&out, &e));
    }
    Ok(report)
}

/// The backend runs each batch while a writer thread writes the one before;
/// `next` says, after each, whether to go on, and `lap` gives its share of
/// the wall time.
#[allow(clippy::too_many_arguments)] // the run's parts, lent for its length
fn run_overlapped<'a>(
    sweep: &Sweep,
    backend: &dyn Backend,
    todo: &[Trial],
    batch: usize,
    mut writer: Writer<'a>,
    inc: &(dyn Fn(u64) + Sync),
    next: &dyn Fn() -> ControlFlow<()>,
    lap: &mut dyn FnMut() -> Duration,
) -> anyhow::Result<Writer<'a>> {
    std::thread::scope(|s| {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Batch>(0);
        let writing = s.spawn(move || {
            for (trials, outcomes, seconds) in rx {
                writer.write(&trials, &outcomes, seconds)?;
            }
            anyhow::Ok(writer)
        });
        let ran = backend.run_batches(sweep, todo, batch, true, inc, &mut |trials, outcomes| {
            tx.send((trials.to_vec(), outcomes, lap()))
                .map_err(|_| WriterStopped)?;
            Ok(next())
        });
        drop(tx);
        // The writer's own error first, with the backend's where it
        // failed on its own rather than because the writer stopped.
        let writer = writing.join().expect("the writer does not panic");
        let writer = writer.map_err(|e| match &ran {
            Err(b) if b.downcast_ref::<WriterStopped>().is_none() => {
                e.context(format!("(the backend failed as well: {b:#})"))
            }
            _ => e,
        })?;
        ran.map(|()| writer)
    })
}

/// The backend's error when the writer has stopped, which reports its own.
#[derive(Debug, thiserror::Error)]
#[error("the writer stopped")]
struct WriterStopped;

/// A batch the backend finished: its trials, their outcomes, and its share
/// of the wall time.
type Batch = (Vec<Trial>, Vec<TrialOutcome>, Duration);

/// Writes each batch's parts, then the manifest that lists them.
struct Writer<'a> {
    out: &'a Path,
    sweep: &'a Sweep,
    manifest: &'a mut Manifest,
    provenance: &'a Provenance,
    /// Trials of the share written, batches written, trials of them that
    /// diverged or failed, and seconds spent writing.
    written: usize,
    parts: usize,
    diverged: usize,
    failed: usize,
    seconds: f64,
    /// Releases a test's hold (crate::hold).
    stop: &'a AtomicBool,
}

/// The work of a fresh run of the trials `holds` keeps, in trials, as its
/// progress counts it: a trial of an untuned group is one, and a tuning
/// trial stopped at a rung the part of its steps it ran.
pub fn work(sweep: &Sweep, holds: impl Fn(&Trial) -> bool) -> usize {
    let (tuned, plain): (Vec<Trial>, Vec<Trial>) = sweep
        .trials
        .iter()
        .filter(|t| holds(t))
        .partition(|t| sweep.cells[t.cell as usize].searched(&sweep.groups));
    let searching = tuning_steps(sweep, &tuned, &HashSet::new());
    plain.len() + (searching / u64::from(sweep.steps)) as usize
}

/// The trial-steps the tuned trials and population members still take.
fn searching_steps(
    sweep: &Sweep,
    tuned: &[Trial],
    members: &[Trial],
    written: &HashSet<u64>,
) -> u64 {
    tuning_steps(sweep, tuned, written) + pbt::training_steps(sweep, members, written)
}

/// The trial-steps the tuned trials `tuned` take, if any is not `written`:
/// each condition's ladder and its winner's finals.
fn tuning_steps(sweep: &Sweep, tuned: &[Trial], written: &HashSet<u64>) -> u64 {
    let mut conditions: std::collections::HashMap<u64, (usize, u32)> = Default::default();
    for t in tuned.iter().filter(|t| !written.contains(&t.trial_id)) {
        let cell = &sweep.cells[t.cell as usize];
        let tuned = cell.tuned.expect("a tuned trial");
        let entry = conditions.entry(tuned.condition).or_insert((cell.group, 0));
        entry.1 = entry.1.max(tuned.configuration + 1);
    }
    conditions
        .values()
        .map(|&(g, configurations)| {
            let (tune, _) = sweep.groups[g].tune.as_ref().expect("a tuned group");
            tune.ladder_steps(configurations as usize)
                + u64::from(tune.final_replicates) * u64::from(sweep.steps)
        })
        .sum()
}

impl<'a> Writer<'a> {
    /// A writer into `out`'s `manifest`, which lists `written` trials.
    fn new(
        out: &'a Path,
        sweep: &'a Sweep,
        manifest: &'a mut Manifest,
        provenance: &'a Provenance,
        written: usize,
        stop: &'a AtomicBool,
    ) -> Writer<'a> {
        Writer {
            out,
            sweep,
            manifest,
            provenance,
            written,
            parts: 0,
            diverged: 0,
            failed: 0,
            seconds: 0.0,
            stop,
        }
    }

    /// Saves the manifest (a rung's decisions that stopped no trial).
    fn save(&mut self) -> anyhow::Result<()> {
        self.manifest.save(self.out)
    }

    /// The part's feedback log, where any of its trials records one.
    fn write_log(
        &self,
        file: &str,
        trials: &[Trial],
        outcomes: &[TrialOutcome],
    ) -> anyhow::Result<Option<[output::FileSum; 2]>> {
        if outcomes.iter().all(|o| o.path.is_none()) {
            return Ok(None);
        }
        let (out, provenance) = (self.out, self.provenance);
        let logs = output::feedback::logs(self.sweep, trials, outcomes);
        let k = self.parts + 1;
        crate::hold::at(format_args!("{k}:feedback"), Some(self.stop));
        let batch = output::feedback::feedback_batch(&logs);
        let feedback = output::write_part(out, FEEDBACK, file, &batch, provenance)?;
        let batch = output::feedback::paths_batch(&logs);
        let paths = output::write_part(out, PATHS, file, &batch, provenance)?;
        Ok(Some([feedback, paths]))
    }

    fn write(
        &mut self,
        trials: &[Trial],
        outcomes: &[TrialOutcome],
        ran: Duration,
    ) -> anyhow::Result<()> {
        let began = Instant::now();
        let (out, provenance) = (self.out, self.provenance);
        let (k, stop) = (self.parts + 1, Some(self.stop));
        let file = self.manifest.next_free_part_file(out);
        let rows = output::trials_batch(self.sweep, trials, outcomes, &provenance.backend);
        crate::hold::at(format_args!("{k}:trials"), stop);
        let trials_sum = output::write_part(out, TRIALS, &file, &rows, provenance)?;
        let curves = output::curves_batch(trials, outcomes);
        crate::hold::at(format_args!("{k}:curves"), stop);
        let curves_sum = output::write_part(out, CURVES, &file, &curves, provenance)?;
        let feedback_sums = self.write_log(&file, trials, outcomes)?;
        self.manifest.parts.push(Part {
            file,
            backend: provenance.backend.clone(),
            trial_ids: trials.iter().map(|t| t.trial_id).collect(),
            seconds: ran.as_secs_f64(),
            trials_sum,
            curves_sum,
            feedback_sums,
            host: output::manifest::host(),
            written: output::manifest::now(),
            engine: env!("CARGO_PKG_VERSION").into(),
            trace_cutoff: provenance.trace_cutoff,
        });
        crate::hold::at(format_args!("{k}:manifest"), stop);
        self.manifest.save(out)?;
        crate::hold::at(format_args!("{k}:written"), stop);
        self.written += trials.len();
        self.diverged += outcomes.iter().filter(|o| o.diverged).count();
        let failed: &arrow_array::BooleanArray = output::column(&rows, TRIALS, "failed")?;
        self.failed += failed.true_count();
        self.parts += 1;
        self.seconds += began.elapsed().as_secs_f64();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::cpu::Cpu;
    use std::path::PathBuf;
    use std::sync::atomic::AtomicUsize;

    /// The fast CPU backend in batches of 3, but before its `at`-th batch
    /// (from 0) it runs `before`, and then fails if `fails`.
    struct Failing {
        cpu: Cpu,
        batches: AtomicUsize,
        at: usize,
        fails: bool,
        before: Box<dyn Fn() + Sync>,
    }

    impl Backend for Failing {
        fn name(&self) -> String {
            self.cpu.name()
        }
        fn bytes_per_trial(&self, sweep: &Sweep) -> u64 {
            self.cpu.bytes_per_trial(sweep)
        }
        fn batch_size(&self, _: &Sweep) -> usize {
            3
        }
        fn start<'a>(
            &'a self,
            sweep: &Sweep,
            trials: &[Trial],
        ) -> anyhow::Result<Box<dyn crate::backend::Resident + 'a>> {
            self.cpu.start(sweep, trials)
        }
        fn run(
            &self,
            sweep: &Sweep,
            trials: &[Trial],
            progress: &(dyn Fn(u64) + Sync),
        ) -> anyhow::Result<Vec<TrialOutcome>> {
            if self.batches.fetch_add(1, Ordering::SeqCst) == self.at {
                (self.before)();
                if self.fails {
                    anyhow::bail!("batch {} failed", self.at);
                }
            }
            self.cpu.run(sweep, trials, progress)
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("hfsweep-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    fn sweep() -> Sweep {
        let text = "name = 'pipe'\nseed = 3\nsteps = 20\nbin_steps = 10\n\
                    [[group]]\nname = 'g'\nreplicates = 10\n";
        Sweep::parse(text, "pipe").unwrap()
    }

    fn run_on(backend: &Failing, out: &Path, overlap: bool) -> anyhow::Result<RunReport> {
        let s = sweep();
        let claim = claim(out, &s, &RunOptions::default())?;
        let batch = backend.batch_size(&s);
        let stop = AtomicBool::new(false);
        run(
            &s,
            backend,
            claim,
            batch,
            overlap,
            &Progress::hidden(),
            &stop,
        )
    }

    fn failing(at: usize, fails: bool, before: impl Fn() + Sync + 'static) -> Failing {
        Failing {
            cpu: Cpu {
                cutoff: crate::backend::lazy::DEFAULT_CUTOFF,
            },
            batches: AtomicUsize::new(0),
            at,
            fails,
            before: Box::new(before),
        }
    }

    #[test]
    fn a_failing_batch_keeps_every_batch_before_it_written() {
        for overlap in [true, false] {
            let out = scratch(&format!("fails-{overlap}"));
            let e = run_on(&failing(2, true, || ()), &out, overlap).unwrap_err();
            assert_eq!(format!("{e:#}"), "batch 2 failed");
            let m = Manifest::load(&out, None).unwrap().unwrap();
            let ids: Vec<u64> = m.parts.iter().flat_map(|p| p.trial_ids.clone()).collect();
            let first: Vec<u64> = sweep().trials[..6].iter().map(|t| t.trial_id).collect();
            assert_eq!(ids, first, "overlap {overlap}");
            for part in &m.parts {
                crate::repair::check_part(&out, &sweep().id(), part).unwrap();
            }
            // And the run resumes from there.
            let resumed = claim(
                &out,
                &sweep(),
                &RunOptions {
                    resume: true,
                    ..RunOptions::default()
                },
            )
            .unwrap();
            assert_eq!(resumed.todo.len(), 4);
            assert!(resumed.notes.is_empty(), "{:?}", resumed.notes);
            std::fs::remove_dir_all(&out).unwrap();
        }
    }

    #[test]
    fn a_writer_that_fails_stops_the_run_with_its_own_error() {
        let out = scratch("writer-fails");
        // Once the first batch is listed, a file takes the curves
        // directory's place (which is put back before the check below).
        let (dir, curves) = (out.clone(), out.join(CURVES));
        let moved = out.join("curves-moved");
        let blocked = failing(1, false, move || {
            while Manifest::load(&dir, None)
                .unwrap()
                .is_none_or(|m| m.parts.is_empty())
            {
                std::thread::yield_now();
            }
            std::fs::rename(&curves, dir.join("curves-moved")).unwrap();
            std::fs::write(&curves, "in the way").unwrap();
        });
        let e = run_on(&blocked, &out, true).unwrap_err();
        let text = format!("{e:#}");
        assert!(
            text.contains(CURVES) && !text.contains("writer stopped"),
            "{text}"
        );
        // The first batch is written, whole, and listed alone.
        std::fs::remove_file(out.join(CURVES)).unwrap();
        std::fs::rename(&moved, out.join(CURVES)).unwrap();
        let parts = Manifest::load(&out, None).unwrap().unwrap().parts;
        assert_eq!(parts.len(), 1);
        crate::repair::check_part(&out, &sweep().id(), &parts[0]).unwrap();
        std::fs::remove_dir_all(&out).unwrap();
    }
}

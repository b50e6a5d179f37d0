//! Running a sweep into an output directory, batch by batch: each batch's
//! results are written (atomically) before the next batch starts.

use crate::backend::Backend;
use crate::output::manifest::{Manifest, Part, Shard};
use crate::output::{self, Provenance, CURVES, TRIALS};
use crate::sweep::{InputError, Sweep, Trial};
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::HashSet;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How a run treats its output directory and which trials it runs.
#[derive(Clone, Copy, Debug, Default)]
pub struct RunOptions {
    /// Replace what a previous run wrote.
    pub force: bool,
    /// Continue a previous run of the same sweep: run only what is missing.
    pub resume: bool,
    pub shard: Option<Shard>,
    /// Trials per batch (one part each), instead of the backend's own.
    pub batch: Option<usize>,
}

impl RunOptions {
    /// Trials per batch: `--batch`, else the backend's own.
    pub fn batch_size(&self, backend: &dyn Backend, sweep: &Sweep) -> usize {
        self.batch
            .unwrap_or_else(|| backend.batch_size(sweep))
            .max(1)
    }
}

/// Whether the output directory `out` exists and holds anything.
pub fn holds_files(out: &Path) -> Result<bool, InputError> {
    match std::fs::read_dir(out) {
        Ok(mut entries) => Ok(entries.next().is_some()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(InputError::new(format!(
            "{}: cannot read the output directory: {e}",
            out.display()
        ))),
    }
}

/// Refuses, touching nothing, an output directory that holds results unless
/// `--force` or, for the same sweep, `--resume`.
pub fn check_output(out: &Path, sweep: &Sweep, opts: &RunOptions) -> Result<(), InputError> {
    if !holds_files(out)? || opts.force {
        return Ok(());
    }
    if !opts.resume {
        return Err(InputError::new(format!(
            "{}: the output directory is not empty; pass --resume to continue the run there, --force to replace its results, or choose another --out",
            out.display()
        )));
    }
    match std::fs::read_to_string(out.join("sweep.toml")) {
        Ok(text) if text == sweep.source => Ok(()),
        Ok(_) => Err(InputError::new(format!(
            "{}: holds the results of another sweep (its sweep.toml differs from this one); --resume needs the same sweep file",
            out.display()
        ))),
        Err(_) => Err(InputError::new(format!(
            "{}: has no sweep.toml, so it is not an hfsweep run to resume; choose another --out or pass --force",
            out.display()
        ))),
    }
}

/// Refuses, before any work, a sweep whose batches cannot fit: in the
/// backend's own limits (a GPU's buffers) or in the memory the machine has.
pub fn check_fits(
    sweep: &Sweep,
    backend: &dyn Backend,
    opts: &RunOptions,
) -> Result<(), InputError> {
    let origin = &sweep.origin;
    backend
        .check_fits(sweep)
        .map_err(|e| InputError::new(format!("{origin}: {e}")))?;
    let batch = opts.batch_size(backend, sweep).min(sweep.trials.len());
    let needed = backend.bytes_per_trial(sweep) * batch as u64;
    if let Some(available) = available_memory() {
        if backend.states_in_host_memory() && needed > available {
            return Err(InputError::new(format!(
                "{origin}: a batch of {batch} trials needs {} on {} but the machine has {} available; pass a smaller --batch",
                crate::plan::bytes(needed),
                backend.name(),
                crate::plan::bytes(available)
            )));
        }
    }
    Ok(())
}

/// MemAvailable from /proc/meminfo, where there is one.
fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// With `--force`, clears what previous runs wrote (tables, manifests,
/// sweep.toml) and nothing else.
pub fn prepare_output(out: &Path, opts: &RunOptions) -> Result<(), InputError> {
    if !opts.force {
        return Ok(());
    }
    let clear = || -> std::io::Result<()> {
        for table in [TRIALS, CURVES] {
            let dir = out.join(table);
            if dir.exists() {
                std::fs::remove_dir_all(dir)?;
            }
        }
        if let Ok(entries) = std::fs::read_dir(out) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if name == "sweep.toml" || Manifest::is_manifest(&name) {
                    std::fs::remove_file(e.path())?;
                }
            }
        }
        Ok(())
    };
    clear().map_err(|e| {
        InputError::new(format!(
            "{}: cannot clear the previous results: {e}",
            out.display()
        ))
    })
}

/// What a run reports.
pub struct RunReport {
    /// Trials of this run's share that are now written, earlier runs' included.
    pub trials: usize,
    /// Of those, written by earlier runs.
    pub resumed: usize,
    /// Trials of this run's share.
    pub total: usize,
    pub diverged: usize,
    pub parts: usize,
    pub elapsed: Duration,
    /// Stopped early by a signal, after writing the batch in flight.
    pub interrupted: bool,
}

/// Runs the trials of `sweep` (of its shard, those not yet written) on
/// `backend`, batch by batch: each batch's trials and curves parts, then the
/// manifest, each written atomically. Between batches, `stop` ends the run.
pub fn run(
    sweep: &Sweep,
    backend: &dyn Backend,
    out: &Path,
    progress: &ProgressBar,
    opts: &RunOptions,
    stop: &AtomicBool,
) -> anyhow::Result<RunReport> {
    let start = Instant::now();
    for table in [TRIALS, CURVES] {
        std::fs::create_dir_all(out.join(table))?;
    }
    if !out.join("sweep.toml").exists() {
        output::write_file_atomic(&out.join("sweep.toml"), sweep.source.as_bytes())?;
    }
    let share: Vec<Trial> = sweep
        .trials
        .iter()
        .filter(|t| opts.shard.is_none_or(|s| s.holds(t.trial_id)))
        .copied()
        .collect();
    let mut manifest = Manifest::load(out, opts.shard)?.unwrap_or(Manifest {
        sweep: sweep.name.clone(),
        shard: opts.shard,
        trials: share.len(),
        parts: Vec::new(),
    });
    remove_unlisted(out, &manifest)?;
    let done: HashSet<u64> = manifest
        .parts
        .iter()
        .flat_map(|p| p.trial_ids.iter().copied())
        .collect();
    let todo: Vec<Trial> = share
        .iter()
        .filter(|t| !done.contains(&t.trial_id))
        .copied()
        .collect();
    let provenance = Provenance {
        sweep_source: sweep.source.clone(),
        backend: backend.name(),
    };

    progress.set_length(todo.len() as u64 * u64::from(sweep.steps));
    progress.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {wide_bar} {percent:>3}%  {msg}  {per_sec} trial-steps  ETA {eta}")
            .expect("a valid template"),
    );
    let batch = opts.batch_size(backend, sweep);
    let (mut written, mut diverged, mut parts) = (done.len(), 0, 0);
    let mut interrupted = false;
    for trials in todo.chunks(batch) {
        if stop.load(Ordering::SeqCst) {
            interrupted = true;
            break;
        }
        progress.set_message(format!("trials {written}/{}", share.len()));
        let began = Instant::now();
        let outcomes = backend.run(sweep, trials, &|steps| progress.inc(steps))?;
        let file = Manifest::part_file(opts.shard, manifest.parts.len());
        let rows = output::trials_batch(sweep, trials, &outcomes, &provenance.backend);
        output::write_part(out, TRIALS, &file, &rows, &provenance)?;
        let curves = output::curves_batch(trials, &outcomes);
        output::write_part(out, CURVES, &file, &curves, &provenance)?;
        manifest.parts.push(Part {
            file,
            backend: provenance.backend.clone(),
            trial_ids: trials.iter().map(|t| t.trial_id).collect(),
            seconds: began.elapsed().as_secs_f64(),
        });
        manifest.save(out)?;
        written += trials.len();
        diverged += outcomes.iter().filter(|o| o.diverged).count();
        parts += 1;
    }
    progress.set_message(format!("trials {written}/{}", share.len()));
    progress.finish();
    Ok(RunReport {
        trials: written,
        resumed: done.len(),
        total: share.len(),
        diverged,
        parts,
        elapsed: start.elapsed(),
        interrupted,
    })
}

/// Deletes this shard's parts and temporary files that its manifest does not
/// list: what a killed run left between a part and its manifest entry.
fn remove_unlisted(out: &Path, manifest: &Manifest) -> anyhow::Result<()> {
    let listed: HashSet<&str> = manifest.parts.iter().map(|p| p.file.as_str()).collect();
    for table in [TRIALS, CURVES] {
        for entry in std::fs::read_dir(out.join(table))?.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if Manifest::owns(manifest.shard, &name) && !listed.contains(name.as_str()) {
                std::fs::remove_file(entry.path())?;
            }
        }
    }
    Ok(())
}

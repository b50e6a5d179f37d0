//! Running a sweep into an output directory, batch by batch: each batch's
//! results are written (atomically) before the next batch starts.

use crate::backend::Backend;
use crate::output::{self, Provenance, CURVES, TRIALS};
use crate::sweep::{InputError, Sweep};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;
use std::time::{Duration, Instant};

/// Refuses a non-empty output directory unless `force`, touching nothing.
pub fn check_output(out: &Path, force: bool) -> Result<(), InputError> {
    let non_empty = match std::fs::read_dir(out) {
        Ok(mut entries) => entries.next().is_some(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => false,
        Err(e) => {
            return Err(InputError::new(format!(
                "{}: cannot read the output directory: {e}",
                out.display()
            )))
        }
    };
    if non_empty && !force {
        return Err(InputError::new(format!(
            "{}: the output directory is not empty; choose another --out, or pass --force to replace its results",
            out.display()
        )));
    }
    Ok(())
}

/// Refuses a non-empty output directory unless `force`; with `force`, clears
/// only what a previous run wrote there (`trials/`, `curves/`, `sweep.toml`).
pub fn prepare_output(out: &Path, force: bool) -> Result<(), InputError> {
    check_output(out, force)?;
    let clear = || -> std::io::Result<()> {
        for table in [TRIALS, CURVES] {
            let dir = out.join(table);
            if dir.exists() {
                std::fs::remove_dir_all(dir)?;
            }
        }
        let sweep = out.join("sweep.toml");
        if sweep.exists() {
            std::fs::remove_file(sweep)?;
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

/// What a finished run reports.
pub struct RunReport {
    pub trials: usize,
    pub diverged: usize,
    pub parts: usize,
    pub elapsed: Duration,
}

/// Runs every trial of `sweep` on `backend`, writing `out/sweep.toml`, then one
/// part of each table per batch. `progress` shows trial-steps.
pub fn run(
    sweep: &Sweep,
    backend: &dyn Backend,
    out: &Path,
    progress: &ProgressBar,
) -> anyhow::Result<RunReport> {
    let start = Instant::now();
    for table in [TRIALS, CURVES] {
        std::fs::create_dir_all(out.join(table))?;
    }
    output::write_file_atomic(&out.join("sweep.toml"), sweep.source.as_bytes())?;
    let provenance = Provenance {
        sweep_source: sweep.source.clone(),
        backend: backend.name(),
    };

    progress.set_length(sweep.trial_steps());
    progress.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {wide_bar} {percent:>3}%  {msg}  {per_sec} trial-steps  ETA {eta}")
            .expect("a valid template"),
    );
    let batch = backend.batch_size(sweep).max(1);
    let (mut done, mut diverged, mut parts) = (0, 0, 0);
    for (index, trials) in sweep.trials.chunks(batch).enumerate() {
        progress.set_message(format!("trials {done}/{}", sweep.trials.len()));
        let outcomes = backend.run(sweep, trials, &|steps| progress.inc(steps))?;
        output::write_part(
            out,
            TRIALS,
            index,
            &output::trials_batch(sweep, trials, &outcomes, &provenance.backend),
            &provenance,
        )?;
        output::write_part(
            out,
            CURVES,
            index,
            &output::curves_batch(trials, &outcomes),
            &provenance,
        )?;
        done += trials.len();
        diverged += outcomes.iter().filter(|o| o.diverged).count();
        parts += 1;
    }
    progress.set_message(format!("trials {done}/{}", sweep.trials.len()));
    progress.finish();
    Ok(RunReport {
        trials: done,
        diverged,
        parts,
        elapsed: start.elapsed(),
    })
}

//! `hfsweep run`: a sweep into a results directory, stopped cleanly by a signal.

use super::args::RunArgs;
use hfsweep::backend;
use hfsweep::output::manifest::Shard;
use hfsweep::run::{Cancel, Claim, RunOptions, RunReport};
use hfsweep::say;
use hfsweep::sweep::{InputError, Sweep};
use std::path::{Path, PathBuf};

pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let stop = stop_on_signal()?;
    let RunArgs {
        sweep,
        out,
        backend,
        force,
        resume,
        shard,
        batch,
        progress_interval,
        lock_timeout,
        how,
    } = args;
    let sweep = Sweep::load(&sweep)?;
    let out = out.unwrap_or_else(|| PathBuf::from("results").join(&sweep.name));
    let shard = match shard {
        Some(s) => Some(s),
        None => slurm_shard()?,
    };
    let mut opts = RunOptions {
        force,
        resume,
        shard,
        batch: batch.map(|b| b as usize),
        lock_timeout,
        stop: Some(stop.clone()),
        trace_cutoff: None,
    };
    let (backend, picked) = backend::select(backend, &how.into_options())?;
    opts.trace_cutoff = backend.trace_cutoff();
    hfsweep::run::check_fits(&sweep, backend.as_ref(), &opts)?;
    let claim = hfsweep::run::claim(&out, &sweep, &opts)?;
    say!("{picked}");
    say_claimed(&claim, &sweep, shard, &out);
    let mut progress = hfsweep::progress::Progress::new(progress_interval);
    let batch = opts.batch_size(backend.as_ref(), &sweep);
    let report = hfsweep::run::run(
        &sweep,
        backend.as_ref(),
        claim,
        batch,
        true,
        &progress,
        stop.flag(),
    )?;
    progress.finish();
    say_done(&report, &out);
    say_failed(&report, &sweep);
    if sweep.groups.iter().any(|g| g.tune.is_some()) {
        say_edges(&out);
    }
    if report.interrupted {
        return Err(hfsweep::error::Interrupted.into());
    }
    Ok(())
}

/// SIGINT or SIGTERM, from the start: finish and write the batch in flight,
/// then stop (before the first batch, or while waiting for the directory's
/// lock: run none); a second signal stops now.
fn stop_on_signal() -> anyhow::Result<Cancel> {
    let stop = Cancel::default();
    let cancel = stop.clone();
    ctrlc::set_handler(move || {
        if cancel.cancel() {
            // Every written part is already whole.
            std::process::exit(130);
        }
        say!("\nstopping once the batch in flight is written, if one runs (signal again to stop now)");
    })?;
    Ok(stop)
}

/// What the claim found and what the run will do.
fn say_claimed(claim: &Claim, sweep: &Sweep, shard: Option<Shard>, out: &Path) {
    for note in &claim.notes {
        say!("warning: {note}");
    }
    if let Some(earlier) = claim.grew {
        say!(
            "the sweep has {} trials (it had {earlier}); every trial already written is kept",
            sweep.planned()
        );
    }
    let share = match shard {
        Some(s) => format!(" (shard {}/{})", s.k, s.n),
        None => String::new(),
    };
    say!(
        "sweep `{}`{share}: {} trials × {} steps into {}",
        sweep.name,
        sweep.planned(),
        sweep.steps,
        out.display()
    );
}

/// What failed means, where a trial of this run failed, and a word where
/// most did: short trials are often still learning.
fn say_failed(report: &RunReport, sweep: &Sweep) {
    if report.failed == 0 {
        return;
    }
    let ran = report.trials - report.resumed;
    let most = match 2 * report.failed >= ran {
        true => format!("; most did: a trial of {} steps may still be learning (set `fail_above` in the sweep, or read with --fail-above X)", sweep.steps),
        false => String::new(),
    };
    say!(
        "note: {} failed: {} (the trials table's `failed`; summaries leave them out as they do diverged ones){most}",
        hfsweep::output::plural(report.failed, "trial"),
        sweep.failure_rule()
    );
}

/// The run's last line: `done: …` or `interrupted: …`.
fn say_done(report: &RunReport, out: &Path) {
    let resumed = if report.resumed > 0 {
        format!(", {} written before", report.resumed)
    } else {
        String::new()
    };
    say!(
        "{}: {} of {} trials written{resumed} ({} diverged, {} failed this run) in {:.1} s, {} in {}",
        if report.interrupted {
            "interrupted"
        } else {
            "done"
        },
        report.trials,
        report.total,
        report.diverged,
        report.failed,
        report.elapsed.as_secs_f64(),
        hfsweep::output::plural(report.parts, "new part"),
        out.display()
    );
}

/// How many of the directory's tuned winners lie at the edge of their
/// range, where a wider range may hold a better one.
fn say_edges(out: &Path) {
    let Ok(data) = hfsweep::output::Dataset::open(out) else {
        return;
    };
    let ladder = &hfsweep::analysis::ladder::winners_at_an_edge(&data);
    if let Some(note) = hfsweep::analysis::ladder::edge_note(ladder) {
        say!(
            "warning: {note}: `summarize --tuning` names them; a wider range may hold a better one"
        );
    }
}

/// The shard of a Slurm job array's task, if this runs in one.
fn slurm_shard() -> Result<Option<Shard>, InputError> {
    Shard::from_slurm(|name| std::env::var(name).ok())
}

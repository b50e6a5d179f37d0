//! `hfsweep plan`: what a sweep will run and what it will need, computed
//! without running anything.

use crate::backend::Backend;
use crate::model::params::SPECS;
use crate::sweep::{Method, Sweep};
use std::fmt::Write;

/// A human-readable plan of the sweep.
pub fn describe(sweep: &Sweep, backends: &[&dyn Backend]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "sweep `{}` (seed {}): {} groups, {} cells, {} trials × {} steps = {:.3e} trial-steps",
        sweep.name,
        sweep.seed,
        sweep.groups.len(),
        planned_cells(sweep),
        sweep.planned(),
        sweep.steps,
        sweep.planned_steps() as f64
    );
    s += &tuning(sweep);
    s += &groups(sweep);
    let features = sweep
        .cells
        .iter()
        .map(|c| c.layout().features)
        .max()
        .unwrap_or(0);
    let _ = writeln!(s, "memory (largest layout: {features} features):");
    // A trial carries its own rule's state: with several rules, each's figure.
    let rules: Vec<&str> = crate::model::rules::NAMES
        .iter()
        .copied()
        .filter(|r| sweep.cells.iter().any(|c| c.params.feedback_model == *r))
        .collect();
    let width = backends.iter().map(|b| b.name().len()).max().unwrap_or(0);
    for backend in backends {
        let per_trial = backend.bytes_per_trial(sweep);
        let batch = backend.batch_size(sweep).min(sweep.trials.len());
        let _ = writeln!(
            s,
            "  {:<width$}  {} per trial; batches of {batch} trials: {}",
            backend.name(),
            crate::memory::bytes(per_trial),
            crate::memory::bytes(per_trial * batch as u64)
        );
        for rule in rules.iter().filter(|_| rules.len() > 1) {
            let only = sweep.only(|c| c.params.feedback_model == *rule);
            let _ = writeln!(
                s,
                "  {:<width$}  {} per trial",
                format!("  {rule}"),
                crate::memory::bytes(backend.bytes_per_trial(&only)),
            );
        }
    }
    let _ = writeln!(
        s,
        "output: {} trial rows, at most {} curve rows ({} bins of {} steps per trial)",
        sweep.planned(),
        sweep.planned() as u64 * u64::from(sweep.bins()),
        sweep.bins(),
        sweep.bin_steps
    );
    s
}

/// About how long the sweep takes on each backend here, each estimated
/// from a short run of a spread of its trials.
/// A backend whose short run fails (a sweep too large for its batches, say)
/// gets a line saying so and why, in place of its estimate: the plan stands.
pub fn estimates(sweep: &Sweep, backends: &[&dyn Backend]) -> String {
    let mut rows = Vec::new();
    for backend in backends {
        rows.push(match crate::bench::estimate(*backend, sweep) {
            Ok((seconds, measured)) => vec![
                backend.label(),
                format!("about {}", duration(seconds)),
                format!("(from {measured})"),
            ],
            Err(e) => vec![
                backend.label(),
                "not estimated:".into(),
                format!("its short timing run failed: {}", why(&e)),
            ],
        });
    }
    format!(
        "time, estimated from a short run on this machine:\n{}",
        crate::table::aligned(&rows, &[0, 1, 2], "  ")
    )
}

/// Why a timing run failed, without advice about results it never wrote.
fn why(e: &anyhow::Error) -> String {
    match e
        .chain()
        .find_map(|c| c.downcast_ref::<crate::backend::Failed>())
    {
        Some(failed) => failed.what.clone(),
        None => e.root_cause().to_string(),
    }
}

/// A duration for reading: `2.4 s`, `40 s`, `12 min`, `3.5 h`, `2.1 days`.
fn duration(seconds: f64) -> String {
    match seconds {
        s if s < 10.0 => format!("{:.1} s", s.max(0.1)),
        s if s < 90.0 => format!("{} s", s.ceil()),
        s if s < 5400.0 => format!("{:.0} min", s / 60.0),
        s if s < 172_800.0 => format!("{:.1} h", s / 3600.0),
        s => format!("{:.1} days", s / 86_400.0),
    }
}

/// Every parameter as a Markdown table: key, MODEL.md section, default, range, meaning.
pub fn parameters() -> String {
    let mut s =
        String::from("| key | MODEL.md | default | allowed | meaning |\n|---|---|---|---|---|\n");
    for spec in SPECS {
        let _ = writeln!(
            s,
            "| `{}` | §{} | {} | {} | {} |",
            spec.name,
            spec.section,
            spec.default_value(),
            spec.allowed_shown(),
            spec.doc.trim()
        );
    }
    s
}

/// The cells a whole run writes: a tuned condition's final cell only for
/// its winner.
fn planned_cells(sweep: &Sweep) -> usize {
    // (A population's one final cell runs whatever its training finds.)
    let finals = |c: &&crate::sweep::Cell| {
        c.searched(&sweep.groups) && c.tuned.is_some_and(|t| t.role == crate::sweep::Role::Final)
    };
    let conditions: usize = (0..sweep.groups.len())
        .filter_map(|g| sweep.tuning(g))
        .map(|t| t.conditions)
        .sum();
    sweep.cells.iter().filter(|c| !finals(c)).count() + conditions
}

/// Each tuned group's trial-steps, its ladder's and its winners' finals,
/// beside those of running every configuration to the end.
fn tuning(sweep: &Sweep) -> String {
    let mut s = String::new();
    for (g, group) in sweep.groups.iter().enumerate() {
        let Some(t) = sweep.tuning(g) else { continue };
        let _ = writeln!(
            s,
            "  `{}` tunes {}{} × {}: its ladder takes {:.3e} trial-steps, against {:.3e} to run every configuration's tuning trials to the end ({:.2}×); its winners' finals {:.3e} more",
            group.name,
            crate::output::plural(t.conditions / t.repeats.max(1) as usize, "condition"),
            match t.repeats {
                1 => String::new(),
                k => format!(" (each searched {k} times)"),
            },
            crate::output::plural(t.configurations, "configuration"),
            t.ladder as f64,
            t.full as f64,
            t.ladder as f64 / t.full.max(1) as f64,
            t.finals as f64,
        );
    }
    s
}

/// The groups as a table: method, cells, replicates, trials and keys.
fn groups(sweep: &Sweep) -> String {
    let mut rows = vec![["group", "method", "cells", "replicates", "trials", "keys"]
        .map(String::from)
        .to_vec()];
    for (g, group) in sweep.groups.iter().enumerate() {
        let cells = sweep.cells.iter().filter(|c| c.group == g).count();
        let planned = sweep.planned_in(|t| sweep.cells[t.cell as usize].group == g);
        let (cells, replicates) = match (&group.tune, &group.pbt) {
            // A tuned group's cells: its conditions × configurations.
            (Some((tune, _)), _) => (
                cells / 2,
                format!("{} + {} final", tune.replicates, tune.final_replicates),
            ),
            (_, Some(pbt)) => (cells, format!("1 + {} final", pbt.final_replicates)),
            _ => (cells, group.replicates.to_string()),
        };
        rows.push(vec![
            group.name.clone(),
            match group.method {
                Method::Grid => "grid".into(),
                Method::Random if group.cross.is_empty() => "random".into(),
                Method::Random => {
                    let samples = sweep.cells.iter().filter(|c| c.group == g);
                    let samples = samples.filter_map(|c| c.sample).max().map_or(0, |s| s + 1);
                    format!(
                        "random: {samples} samples × {} points",
                        cells / (samples as usize).max(1)
                    )
                }
                Method::Tune => "tune".into(),
                Method::Pbt => {
                    let pbt = group.pbt.as_ref().expect("a population-trained group");
                    format!(
                        "pbt: {} members, every {} steps",
                        pbt.population, pbt.interval
                    )
                }
            },
            cells.to_string(),
            replicates,
            planned.to_string(),
            if group.keys.is_empty() {
                "(base only)".into()
            } else {
                group.keys.join(", ")
            },
        ]);
    }
    crate::table::aligned(&rows, &[0, 1, 2, 3, 4, 5], "  ")
}

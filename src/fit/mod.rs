//! `hfsweep fit`: the trainer model of TRAINERS.md fitted to a feedback
//! log by maximum likelihood (docs/PEOPLE.md): each parameter's estimate
//! and 95 % interval, the nested models compared, and a sweep around the
//! person (`person.rs`).

mod estimate;
mod evidence;
mod intervals;
mod optimize;
pub mod person;
mod signs;
pub mod table;
mod timing;

use crate::output::feedback::{read_logs, TrialLog, FEEDBACK, PATHS};
use crate::output::Dataset;
use crate::sweep::InputError;
use estimate::{Estimate, Person, MODELS};
use rayon::prelude::*;
use std::path::Path;

/// The models a fit may stop at (`--model`), each with one family more.
pub const MODEL_NAMES: [&str; 5] = ["paper", "delay", "judgment", "attention", "fatigue"];

/// One person's log: a results directory's cell, or a whole imported log.
pub struct Log {
    /// The group and cell it came from, where it came from a run.
    pub group: Option<String>,
    pub cell: Option<u64>,
    pub trials: Vec<TrialLog>,
}

/// A parameter's row of a fit.
#[derive(Clone, Debug)]
pub struct Row {
    pub parameter: &'static str,
    /// `None` where the log does not identify it.
    pub estimate: Option<f64>,
    pub interval: Option<[f64; 2]>,
    /// The first model that has it, and whether AIC chose a model with it.
    pub model: &'static str,
    pub chosen: bool,
    pub note: String,
}

/// A nested model's row.
#[derive(Clone, Debug)]
pub struct ModelRow {
    pub model: &'static str,
    pub parameters: usize,
    pub log_likelihood: f64,
    pub aic: f64,
    /// Against the model before it: 2·Δℓ, its degrees of freedom, its p.
    pub test: Option<(f64, usize, f64)>,
    pub chosen: bool,
}

/// What a fit says of one person.
pub struct Fitted {
    pub group: Option<String>,
    pub cell: Option<u64>,
    pub trials: usize,
    pub steps: usize,
    pub events: usize,
    pub rows: Vec<Row>,
    /// The rows of the model AIC chose, at its own estimate: what a sweep
    /// around the person draws from (`person.rs`).
    pub around: Vec<Row>,
    pub models: Vec<ModelRow>,
}

/// Reads the logs under `path`: a results directory's (one person per
/// cell), or a directory holding `feedback.parquet` and `paths.parquet`;
/// with a note for each cell that gave no feedback (a control), which is
/// not fitted.
pub fn read(path: &Path) -> anyhow::Result<(Vec<Log>, Vec<String>)> {
    let origin = path.display().to_string();
    if path.join("sweep.toml").exists() {
        let data = Dataset::open(path)?;
        if !data.parts().any(|p| p.feedback_sums.is_some()) {
            return Err(InputError::in_origin(&origin, "no trial of it recorded its feedback; run the sweep with `record_feedback = true` (on the sweep or a group)").key("record_feedback").into());
        }
        let trials = read_logs(&origin, &data.read(FEEDBACK)?, &data.read(PATHS)?)?;
        let sweep = &data.sweep;
        let cell_of: std::collections::HashMap<u64, u32> =
            sweep.trials.iter().map(|t| (t.trial_id, t.cell)).collect();
        let mut logs: Vec<Log> = Vec::new();
        let mut log_of: std::collections::HashMap<u64, usize> = Default::default();
        for t in trials {
            let cell = &sweep.cells[cell_of[&t.trial_id] as usize];
            let at = *log_of.entry(cell.key).or_insert_with(|| {
                logs.push(Log {
                    group: Some(sweep.groups[cell.group].name.clone()),
                    cell: Some(cell.key),
                    trials: Vec::new(),
                });
                logs.len() - 1
            });
            logs[at].trials.push(t);
        }
        let (silent, logs): (Vec<Log>, Vec<Log>) = logs
            .into_iter()
            .partition(|l| l.trials.iter().all(|t| t.events.is_empty()));
        let notes = silent
            .iter()
            .map(|l| {
                format!(
                    "cell {} (group `{}`) gave no feedback, so it is not fitted",
                    l.cell.unwrap_or_default(),
                    l.group.as_deref().unwrap_or_default()
                )
            })
            .collect();
        return Ok((logs, notes));
    }
    let table = |name: &str| -> anyhow::Result<Vec<arrow_array::RecordBatch>> {
        let file = path.join(format!("{name}.parquet"));
        let bytes = crate::output::read_file(&file).map_err(|e| {
            InputError::in_origin(&origin, format!("neither a results directory (no sweep.toml) nor a log: {} cannot be read ({e}); a log is a directory with feedback.parquet and paths.parquet (docs/OUTPUT.md)", file.display()))
        })?;
        crate::output::read_parquet(&file, &bytes.into())
    };
    let trials = read_logs(&origin, &table(FEEDBACK)?, &table(PATHS)?)?;
    let log = Log {
        group: None,
        cell: None,
        trials,
    };
    Ok((vec![log], Vec::new()))
}

/// What each parameter needs of a log before a fit can say anything of
/// it: (parameter, events, steps).
const NEEDS: [(&str, usize, usize); 10] = [
    ("p_feedback", 1, 100),
    ("p_correct", 10, 100),
    ("feedback_delay", 20, 128),
    ("delay_jitter", 20, 128),
    ("trainer_horizon", 20, 128),
    ("perception_threshold", 20, 128),
    ("trainer_noise", 20, 128),
    ("attention_on", 20, 500),
    ("attention_off", 20, 500),
    ("feedback_half_life", 20, 500),
];

/// Refuses, parameter by parameter, a log too short for the model.
fn check_length(log: &Log, upto: usize) -> Result<(), InputError> {
    let events: usize = log.trials.iter().map(|t| t.events.len()).sum();
    let steps: usize = log.trials.iter().map(TrialLog::steps).sum();
    let asked: Vec<&str> = MODELS[..=upto]
        .iter()
        .flat_map(|m| m.1.iter().copied())
        .collect();
    let short: Vec<String> = NEEDS
        .iter()
        .filter(|(name, e, s)| asked.contains(name) && (events < *e || steps < *s))
        .map(|(name, e, s)| format!("{name} needs at least {e} events over {s} steps"))
        .collect();
    if short.is_empty() {
        return Ok(());
    }
    let who = log.cell.map_or("the log".into(), |c| format!("cell {c}"));
    Err(InputError::new(format!(
        "{who} has {events} events over {steps} steps, too few to identify: {}; record a longer log, or fit a smaller model with --model",
        short.join("; ")
    )))
}

/// Fits every log up to the model `upto` (an index of `MODEL_NAMES`).
pub fn fit(logs: &[Log], upto: usize) -> anyhow::Result<Vec<Fitted>> {
    for log in logs {
        check_length(log, upto)?;
    }
    Ok(logs.par_iter().map(|log| fit_one(log, upto)).collect())
}

fn fit_one(log: &Log, upto: usize) -> Fitted {
    let refs: Vec<&TrialLog> = log.trials.iter().collect();
    let person = Person::new(&refs);
    let mut estimates: Vec<Estimate> = Vec::new();
    for (i, (family, _)) in MODELS[..=upto].iter().enumerate() {
        let from = estimates
            .last()
            .cloned()
            .unwrap_or_else(|| estimate::start(&person));
        let rounds = if i <= 2 { 3 } else { 0 };
        estimates.push(estimate::search(&person, *family, &from, rounds));
    }
    let models = compare(&estimates);
    let chosen = models.iter().position(|m| m.chosen).expect("one chosen");
    let found = intervals::all(&person, &estimates[upto], MODELS[upto].0);
    let rows = rows(found, upto, chosen);
    let around = match chosen == upto {
        true => rows.clone(),
        false => {
            let found = intervals::all(&person, &estimates[chosen], MODELS[chosen].0);
            self::rows(found, chosen, chosen)
        }
    };
    Fitted {
        group: log.group.clone(),
        cell: log.cell,
        trials: log.trials.len(),
        steps: person.steps(),
        events: person.events(),
        rows,
        around,
        models,
    }
}

/// The models' likelihoods, AIC and each likelihood-ratio test against the
/// model before it (χ² with the added parameters' count: approximate for
/// discrete and bounded ones, docs/PEOPLE.md).
fn compare(estimates: &[Estimate]) -> Vec<ModelRow> {
    use statrs::distribution::{ChiSquared, ContinuousCDF};
    let mut rows: Vec<ModelRow> = Vec::new();
    let mut k = 0;
    for (i, e) in estimates.iter().enumerate() {
        k += MODELS[i].1.len();
        let ll = e.ll();
        let test = rows.last().map(|prev| {
            let stat = (2.0 * (ll - prev.log_likelihood)).max(0.0);
            let df = MODELS[i].1.len();
            let p = ChiSquared::new(df as f64).map_or(f64::NAN, |d| d.sf(stat));
            (stat, df, p)
        });
        rows.push(ModelRow {
            model: MODEL_NAMES[i],
            parameters: k,
            log_likelihood: ll,
            aic: 2.0 * k as f64 - 2.0 * ll,
            test,
            chosen: false,
        });
    }
    let best = (0..rows.len())
        .min_by(|&a, &b| rows[a].aic.total_cmp(&rows[b].aic))
        .expect("a model");
    rows[best].chosen = true;
    rows
}

/// The parameters' rows in the sweep file's units, from the intervals in
/// the fit's own (`intervals::all`).
fn rows(found: Vec<intervals::Found>, upto: usize, chosen: usize) -> Vec<Row> {
    let mut out = Vec::new();
    for (i, (_, names)) in MODELS[..=upto].iter().enumerate() {
        for &name in names.iter() {
            let (_, at, [lo, hi], range) =
                *found.iter().find(|f| f.0 == name).expect("every parameter");
            let width = range[1] - range[0];
            let flat =
                width.is_finite() && lo <= range[0] + 1e-3 * width && hi >= range[1] - 1e-3 * width;
            let (estimate, interval, note) = match name {
                _ if flat => (
                    None,
                    None,
                    "not identifiable from this log: its likelihood is flat over its whole range"
                        .to_string(),
                ),
                // Chances to spells, and a rate to a half-life: 1/x, and
                // infinite (always attentive, never tiring) at 0.
                "attention_on" | "attention_off" | "feedback_half_life" => {
                    let inv = |x: f64| {
                        if x <= range[0] + 1e-3 * width {
                            f64::INFINITY
                        } else {
                            1.0 / x
                        }
                    };
                    let note = match name {
                        "attention_on" => {
                            "mean attentive spell, steps; inf: always attentive (0 in a sweep file)"
                        }
                        "attention_off" => "mean inattentive spell, steps",
                        _ => "steps; inf: never tires (0 in a sweep file)",
                    };
                    (Some(inv(at)), Some([inv(hi), inv(lo)]), note.to_string())
                }
                _ => (Some(at), Some([lo, hi]), String::new()),
            };
            out.push(Row {
                parameter: name,
                estimate,
                interval,
                model: MODEL_NAMES[i],
                chosen: i <= chosen,
                note,
            });
        }
    }
    out
}

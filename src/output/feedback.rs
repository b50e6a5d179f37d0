//! The feedback log (docs/OUTPUT.md): `feedback/`, one row per feedback
//! event a trainer gave and the agent received, and `paths/`, the arm and
//! its target at every step of the same trials, which a fit needs for the
//! steps at which no feedback came. Written by trials that record their
//! feedback (`record_feedback = true`), and by a person's recording, in the
//! same schemas; read back, and checked, as one [`Log`].

use super::column;
use crate::model::feedback::Trainer;
use crate::model::record::TrialOutcome;
use crate::model::rng::key_of;
use crate::model::task::Task;
use crate::sweep::{InputError, Sweep, Trial};
use arrow_array::{
    Array, ArrayRef, Float32Array, Int8Array, RecordBatch, UInt32Array, UInt64Array,
};
use arrow_schema::{DataType, Field, Schema};
use std::sync::Arc;

pub const FEEDBACK: &str = "feedback";
pub const PATHS: &str = "paths";

/// One recorded trial, as a fit reads it.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialLog {
    pub trial_id: u64,
    /// θ_t and θ*(t) for t = 0 … n: the arm at the start of step t, and its
    /// target; n steps ran.
    pub theta: Vec<f32>,
    pub target: Vec<f32>,
    /// Each event: the step s at which the agent received it (as h_{s+1}),
    /// its sign, and the step it was about where that is known (a simulated
    /// trainer's), in order of s.
    pub events: Vec<Event>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    pub step: u32,
    pub sign: i8,
    pub about: Option<u32>,
}

impl TrialLog {
    /// The steps that ran.
    pub fn steps(&self) -> usize {
        self.theta.len() - 1
    }
}

/// Each recording trial's log, from the path its outcome kept: its events
/// arrive where the trainer's lateness sends them (TRAINERS.md §A); those
/// due after its last step never arrived, and are not events.
pub fn logs(sweep: &Sweep, trials: &[Trial], outcomes: &[TrialOutcome]) -> Vec<TrialLog> {
    trials
        .iter()
        .zip(outcomes)
        .filter_map(|(t, o)| {
            // A trial that diverged at its first step has no path to fit.
            let path = o.path.as_ref().filter(|p| !p.is_empty())?;
            let params = &sweep.cells[t.cell as usize].params;
            let (task, trainer, key) = (Task::new(params), Trainer::new(params), key_of(t.seed));
            let theta: Vec<f32> = std::iter::once(task.center)
                .chain(path.iter().map(|p| p[0]))
                .collect();
            let target = (0..theta.len() as u32).map(|t| task.target(t)).collect();
            let mut events: Vec<Event> = path
                .iter()
                .enumerate()
                .filter(|(_, p)| p[1] != 0.0)
                .map(|(about, p)| Event {
                    step: about as u32 + trainer.lateness(key, about as u32),
                    sign: p[1] as i8,
                    about: Some(about as u32),
                })
                .filter(|e| (e.step as usize) < path.len())
                .collect();
            events.sort_by_key(|e| e.step);
            Some(TrialLog {
                trial_id: t.trial_id,
                theta,
                target,
                events,
            })
        })
        .collect()
}

/// The `feedback` table of `logs`.
pub fn feedback_batch(logs: &[TrialLog]) -> RecordBatch {
    let rows = || {
        logs.iter()
            .flat_map(|l| l.events.iter().map(move |e| (l, e)))
    };
    let fields = vec![
        Field::new("trial_id", DataType::UInt64, false),
        Field::new("step", DataType::UInt32, false),
        Field::new("sign", DataType::Int8, false),
        Field::new("theta", DataType::Float32, false),
        Field::new("target", DataType::Float32, false),
        Field::new("about", DataType::UInt32, true),
    ];
    // θ and θ* as the agent saw them on receiving it: after step s.
    let at = |e: &Event, of: &[f32]| of[e.step as usize + 1];
    let columns: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from_iter_values(
            rows().map(|(l, _)| l.trial_id),
        )),
        Arc::new(UInt32Array::from_iter_values(rows().map(|(_, e)| e.step))),
        Arc::new(Int8Array::from_iter_values(rows().map(|(_, e)| e.sign))),
        Arc::new(Float32Array::from_iter_values(
            rows().map(|(l, e)| at(e, &l.theta)),
        )),
        Arc::new(Float32Array::from_iter_values(
            rows().map(|(l, e)| at(e, &l.target)),
        )),
        Arc::new(UInt32Array::from_iter(rows().map(|(_, e)| e.about))),
    ];
    RecordBatch::try_new(Arc::new(Schema::new(fields)), columns).expect("columns match the schema")
}

/// The `paths` table of `logs`: one row per trial and step t = 0 … n.
pub fn paths_batch(logs: &[TrialLog]) -> RecordBatch {
    let rows = || {
        logs.iter()
            .flat_map(|l| (0..l.theta.len()).map(move |t| (l, t)))
    };
    let fields = vec![
        Field::new("trial_id", DataType::UInt64, false),
        Field::new("step", DataType::UInt32, false),
        Field::new("theta", DataType::Float32, false),
        Field::new("target", DataType::Float32, false),
    ];
    let columns: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from_iter_values(
            rows().map(|(l, _)| l.trial_id),
        )),
        Arc::new(UInt32Array::from_iter_values(rows().map(|(_, t)| t as u32))),
        Arc::new(Float32Array::from_iter_values(
            rows().map(|(l, t)| l.theta[t]),
        )),
        Arc::new(Float32Array::from_iter_values(
            rows().map(|(l, t)| l.target[t]),
        )),
    ];
    RecordBatch::try_new(Arc::new(Schema::new(fields)), columns).expect("columns match the schema")
}

/// Writes `logs` into `dir` as a log from any apparatus reads:
/// `feedback.parquet` and `paths.parquet`, each whole or not at all.
pub fn write_log(dir: &std::path::Path, logs: &[TrialLog]) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)?;
    for (name, batch) in [(FEEDBACK, feedback_batch(logs)), (PATHS, paths_batch(logs))] {
        let bytes = super::parquet_bytes(&batch, None)?;
        super::write_file_atomic(&dir.join(format!("{name}.parquet")), &bytes)?;
    }
    Ok(())
}

/// Reads logs back from the tables' batches, refusing what no trainer
/// could have written; `origin` names the log in errors.
pub fn read_logs(
    origin: &str,
    feedback: &[RecordBatch],
    paths: &[RecordBatch],
) -> anyhow::Result<Vec<TrialLog>> {
    let bad = |why: String| -> anyhow::Error { InputError::in_origin(origin, why).into() };
    let mut logs = read_paths(paths, &bad)?;
    read_events(feedback, &mut logs, &bad)?;
    if logs.iter().all(|l| l.events.is_empty()) {
        return Err(bad(
            "the log has no feedback events, so there is nothing to fit".into(),
        ));
    }
    Ok(logs)
}

/// Each trial's path, its steps 0, 1, 2, … in order.
fn read_paths(
    paths: &[RecordBatch],
    bad: &dyn Fn(String) -> anyhow::Error,
) -> anyhow::Result<Vec<TrialLog>> {
    let mut logs: Vec<TrialLog> = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for batch in paths {
        let ids: &UInt64Array = column(batch, PATHS, "trial_id")?;
        let steps: &UInt32Array = column(batch, PATHS, "step")?;
        let theta: &Float32Array = column(batch, PATHS, "theta")?;
        let target: &Float32Array = column(batch, PATHS, "target")?;
        for i in 0..batch.num_rows() {
            let (id, t) = (ids.value(i), steps.value(i) as usize);
            if logs.last().is_none_or(|l| l.trial_id != id) {
                if !seen.insert(id) {
                    return Err(bad(format!(
                        "paths: the rows of trial {id} are not together"
                    )));
                }
                logs.push(TrialLog {
                    trial_id: id,
                    theta: Vec::new(),
                    target: Vec::new(),
                    events: Vec::new(),
                });
            }
            let log = logs.last_mut().expect("just pushed");
            if t != log.theta.len() {
                return Err(bad(format!(
                    "paths: trial {id} has step {t} where step {} belongs: a path's steps run 0, 1, 2, … in order",
                    log.theta.len()
                )));
            }
            let (x, y) = (theta.value(i), target.value(i));
            if !(x.is_finite() && y.is_finite()) {
                return Err(bad(format!(
                    "paths: trial {id}, step {t}: θ and θ* must be finite"
                )));
            }
            log.theta.push(x);
            log.target.push(y);
        }
    }
    if let Some(l) = logs.iter().find(|l| l.theta.len() < 2) {
        return Err(bad(format!("paths: trial {} has no step", l.trial_id)));
    }
    Ok(logs)
}

/// Each event into its trial's log: of a trial with a path, a sign ±1,
/// within the path, in the order of its steps.
fn read_events(
    feedback: &[RecordBatch],
    logs: &mut [TrialLog],
    bad: &dyn Fn(String) -> anyhow::Error,
) -> anyhow::Result<()> {
    let at: std::collections::HashMap<u64, usize> = logs
        .iter()
        .enumerate()
        .map(|(i, l)| (l.trial_id, i))
        .collect();
    for batch in feedback {
        let ids: &UInt64Array = column(batch, FEEDBACK, "trial_id")?;
        let steps: &UInt32Array = column(batch, FEEDBACK, "step")?;
        let signs: &Int8Array = column(batch, FEEDBACK, "sign")?;
        let about = batch
            .column_by_name("about")
            .and_then(|c| c.as_any().downcast_ref::<UInt32Array>());
        for i in 0..batch.num_rows() {
            let (id, step, sign) = (ids.value(i), steps.value(i), signs.value(i));
            let Some(log) = at.get(&id).map(|&i| &mut logs[i]) else {
                return Err(bad(format!(
                    "feedback: trial {id} has events but no path in paths"
                )));
            };
            if sign != 1 && sign != -1 {
                return Err(bad(format!(
                    "feedback: trial {id}, step {step}: sign {sign}; a sign is +1 or −1"
                )));
            }
            if step as usize >= log.steps() {
                return Err(bad(format!(
                    "feedback: trial {id}, step {step}: beyond its path, whose last step is {}",
                    log.steps() - 1
                )));
            }
            if let Some(last) = log.events.last().filter(|e| e.step > step) {
                return Err(bad(format!(
                    "feedback: trial {id}: step {step} comes after step {}; a log's events are in the order of their steps",
                    last.step
                )));
            }
            let about = about.and_then(|a| a.is_valid(i).then(|| a.value(i)));
            log.events.push(Event { step, sign, about });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log() -> TrialLog {
        TrialLog {
            trial_id: 7,
            theta: vec![0.0, 0.1, 0.2, 0.3],
            target: vec![0.5; 4],
            events: vec![
                Event {
                    step: 0,
                    sign: 1,
                    about: Some(0),
                },
                Event {
                    step: 2,
                    sign: -1,
                    about: None,
                },
            ],
        }
    }

    #[test]
    fn a_log_reads_back_as_written() {
        let l = log();
        let back = read_logs(
            "x",
            &[feedback_batch(std::slice::from_ref(&l))],
            &[paths_batch(std::slice::from_ref(&l))],
        );
        assert_eq!(back.unwrap(), vec![l]);
    }

    #[test]
    fn bad_logs_are_refused_with_what_is_wrong() {
        let mut l = log();
        l.events[0].sign = 2;
        let paths = paths_batch(&[l.clone()]);
        let e = read_logs("x", &[feedback_batch(&[l])], std::slice::from_ref(&paths)).unwrap_err();
        assert!(e.to_string().contains("sign 2"), "{e}");
        let mut l = log();
        l.events.swap(0, 1);
        let e = read_logs("x", &[feedback_batch(&[l])], std::slice::from_ref(&paths)).unwrap_err();
        assert!(e.to_string().contains("comes after step 2"), "{e}");
        let mut l = log();
        l.events.clear();
        let e = read_logs("x", &[feedback_batch(&[l])], std::slice::from_ref(&paths)).unwrap_err();
        assert!(e.to_string().contains("no feedback events"), "{e}");
        let fb = feedback_batch(&[log()]);
        let without = fb.project(&[0, 1, 3, 4]).unwrap();
        let e = read_logs("x", &[without], &[paths]).unwrap_err();
        assert!(e.to_string().contains("`sign`"), "{e}");
    }
}

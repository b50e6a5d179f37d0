//! The two tables' columns. Column names equal the sweep-file keys.

use crate::backend::TrialOutcome;
use crate::model::params::{Kind, Value, SPECS};
use crate::sweep::{Sweep, Trial};
use arrow_array::{
    ArrayRef, BooleanArray, Float32Array, Float64Array, Int64Array, RecordBatch, StringArray,
    UInt32Array, UInt64Array,
};
use arrow_schema::{DataType, Field, Schema};
use std::sync::Arc;

pub const TRIALS: &str = "trials";
pub const CURVES: &str = "curves";

/// The trials table: one row per trial.
pub fn trials_batch(
    sweep: &Sweep,
    trials: &[Trial],
    outcomes: &[TrialOutcome],
    backend: &str,
) -> RecordBatch {
    let mut fields = vec![
        Field::new("trial_id", DataType::UInt64, false),
        Field::new("group", DataType::Utf8, false),
        Field::new("cell", DataType::UInt32, false),
        Field::new("replicate", DataType::UInt32, false),
        Field::new("seed", DataType::UInt64, false),
    ];
    let cell = |t: &Trial| &sweep.cells[t.cell as usize];
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from_iter_values(
            trials.iter().map(|t| t.trial_id),
        )),
        Arc::new(StringArray::from_iter_values(
            trials
                .iter()
                .map(|t| sweep.groups[cell(t).group].name.as_str()),
        )),
        Arc::new(UInt32Array::from_iter_values(trials.iter().map(|t| t.cell))),
        Arc::new(UInt32Array::from_iter_values(
            trials.iter().map(|t| t.replicate),
        )),
        Arc::new(UInt64Array::from_iter_values(trials.iter().map(|t| t.seed))),
    ];
    for (i, spec) in SPECS.iter().enumerate() {
        let values = trials.iter().map(|t| &cell(t).values[i]);
        let (ty, column): (DataType, ArrayRef) = match spec.kind {
            Kind::Real => (
                DataType::Float64,
                Arc::new(Float64Array::from_iter_values(values.map(real))),
            ),
            Kind::Int => (
                DataType::Int64,
                Arc::new(Int64Array::from_iter_values(values.map(int))),
            ),
            Kind::RealList | Kind::IntList => (
                DataType::Utf8,
                Arc::new(StringArray::from_iter_values(values.map(|v| v.to_string()))),
            ),
        };
        fields.push(Field::new(spec.name, ty, false));
        columns.push(column);
    }
    fields.extend([
        Field::new("steps", DataType::UInt32, false),
        Field::new("final_error", DataType::Float64, true),
        Field::new("diverged", DataType::Boolean, false),
        Field::new("backend", DataType::Utf8, false),
    ]);
    columns.extend::<[ArrayRef; 4]>([
        Arc::new(UInt32Array::from_iter_values(
            outcomes.iter().map(|o| o.steps_run),
        )),
        Arc::new(Float64Array::from_iter(
            outcomes.iter().map(|o| o.final_error),
        )),
        Arc::new(BooleanArray::from_iter(
            outcomes.iter().map(|o| Some(o.diverged)),
        )),
        Arc::new(StringArray::from_iter_values(
            outcomes.iter().map(|_| backend),
        )),
    ]);
    RecordBatch::try_new(Arc::new(Schema::new(fields)), columns).expect("columns match the schema")
}

/// The curves table: long format, one row per trial and bin.
pub fn curves_batch(trials: &[Trial], outcomes: &[TrialOutcome]) -> RecordBatch {
    let rows = || {
        trials.iter().zip(outcomes).flat_map(|(t, o)| {
            o.bins
                .iter()
                .enumerate()
                .map(move |(b, bin)| (t.trial_id, b as u32, bin))
        })
    };
    let fields = vec![
        Field::new("trial_id", DataType::UInt64, false),
        Field::new("bin", DataType::UInt32, false),
        Field::new("step_end", DataType::UInt32, false),
        Field::new("tracking_error", DataType::Float32, false),
        Field::new("mdp_reward", DataType::Float32, false),
        Field::new("human_reward", DataType::Float32, false),
        Field::new("feedback_count", DataType::UInt32, false),
        Field::new("sigma", DataType::Float32, false),
    ];
    let columns: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from_iter_values(rows().map(|r| r.0))),
        Arc::new(UInt32Array::from_iter_values(rows().map(|r| r.1))),
        Arc::new(UInt32Array::from_iter_values(rows().map(|r| r.2.step_end))),
        Arc::new(Float32Array::from_iter_values(
            rows().map(|r| r.2.tracking_error),
        )),
        Arc::new(Float32Array::from_iter_values(
            rows().map(|r| r.2.mdp_reward),
        )),
        Arc::new(Float32Array::from_iter_values(
            rows().map(|r| r.2.human_reward),
        )),
        Arc::new(UInt32Array::from_iter_values(
            rows().map(|r| r.2.feedback_count),
        )),
        Arc::new(Float32Array::from_iter_values(rows().map(|r| r.2.sigma))),
    ];
    RecordBatch::try_new(Arc::new(Schema::new(fields)), columns).expect("columns match the schema")
}

fn real(v: &Value) -> f64 {
    match v {
        Value::Real(x) => *x,
        other => unreachable!("checked kind: {other:?}"),
    }
}

fn int(v: &Value) -> i64 {
    match v {
        Value::Int(x) => *x,
        other => unreachable!("checked kind: {other:?}"),
    }
}

//! The two tables' columns. Column names equal the sweep-file keys.

use crate::backend::{Accumulate, TrialOutcome, COLUMNS};
use crate::model::params::{Kind, Value, SPECS};
use crate::sweep::{Sweep, Trial};
use arrow_array::types::Int32Type;
use arrow_array::{
    Array, ArrayRef, BooleanArray, DictionaryArray, Float32Array, Float64Array, Int32Array,
    Int64Array, RecordBatch, StringArray, UInt32Array, UInt64Array,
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
        Field::new("cell", DataType::UInt64, false),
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
        Arc::new(UInt64Array::from_iter_values(
            trials.iter().map(|t| cell(t).key),
        )),
        Arc::new(UInt32Array::from_iter_values(
            trials.iter().map(|t| t.replicate),
        )),
        Arc::new(UInt64Array::from_iter_values(trials.iter().map(|t| t.seed))),
    ];
    for (i, spec) in SPECS.iter().enumerate() {
        let values = trials.iter().map(|t| &cell(t).values[i]);
        let (ty, column) = param_column(spec.kind, values);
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

/// A parameter's column: f64 or i64 numbers, lists as text, and a choice
/// as a dictionary-encoded string (pandas reads it as a categorical).
fn param_column<'a>(kind: Kind, values: impl Iterator<Item = &'a Value>) -> (DataType, ArrayRef) {
    match kind {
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
        Kind::Choice => {
            let column: DictionaryArray<Int32Type> = values.map(choice).map(Some).collect();
            (column.data_type().clone(), Arc::new(column))
        }
    }
}

/// The curves table: long format, one row per trial and bin; after
/// `trial_id`, `bin` and `step_end`, one column per entry of the outcomes
/// table (`backend::COLUMNS`).
pub fn curves_batch(trials: &[Trial], outcomes: &[TrialOutcome]) -> RecordBatch {
    let rows = || {
        trials.iter().zip(outcomes).flat_map(|(t, o)| {
            o.bins
                .iter()
                .enumerate()
                .map(move |(b, bin)| (t.trial_id, b as u32, bin))
        })
    };
    let mut fields = vec![
        Field::new("trial_id", DataType::UInt64, false),
        Field::new("bin", DataType::UInt32, false),
        Field::new("step_end", DataType::UInt32, false),
    ];
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from_iter_values(rows().map(|r| r.0))),
        Arc::new(UInt32Array::from_iter_values(rows().map(|r| r.1))),
        Arc::new(UInt32Array::from_iter_values(rows().map(|r| r.2.step_end))),
    ];
    for (c, column) in COLUMNS.iter().enumerate() {
        let values = rows().map(move |r| r.2.value(c));
        let (ty, array): (DataType, ArrayRef) = match column.accumulate {
            Accumulate::Mean => (
                DataType::Float32,
                Arc::new(Float32Array::from_iter_values(values.map(|x| x as f32))),
            ),
            Accumulate::Count => (
                DataType::UInt32,
                Arc::new(UInt32Array::from_iter_values(values.map(|x| x as u32))),
            ),
            Accumulate::Sum => (
                DataType::Int32,
                Arc::new(Int32Array::from_iter_values(values.map(|x| x as i32))),
            ),
        };
        fields.push(Field::new(column.name, ty, false));
        columns.push(array);
    }
    RecordBatch::try_new(Arc::new(Schema::new(fields)), columns).expect("columns match the schema")
}

/// The README's table of the curves columns.
pub fn curves_markdown() -> String {
    let mut s = String::from(
        "| column | type | meaning |\n|---|---|---|\n\
         | `trial_id` | uint64 | joins with `trials` |\n\
         | `bin` | uint32 | bin index |\n\
         | `step_end` | uint32 | one past the bin's last step |\n",
    );
    for c in COLUMNS {
        let ty = match c.accumulate {
            Accumulate::Mean => "float32",
            Accumulate::Count => "uint32",
            Accumulate::Sum => "int32",
        };
        s += &format!(
            "| `{}` | {ty} | {} |\n",
            c.name,
            c.doc.trim().replace('|', "\\|")
        );
    }
    s
}

fn real(v: &Value) -> f64 {
    match v {
        Value::Real(x) => *x,
        other => unreachable!("checked kind: {other:?}"),
    }
}

fn choice(v: &Value) -> &'static str {
    match v {
        Value::Choice(name) => name,
        other => unreachable!("checked kind: {other:?}"),
    }
}

fn int(v: &Value) -> i64 {
    match v {
        Value::Int(x) => *x,
        other => unreachable!("checked kind: {other:?}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_choice_is_a_dictionary_of_its_names() {
        let values = [
            Value::Choice("coach"),
            Value::Choice("reward"),
            Value::Choice("coach"),
        ];
        let (ty, column) = param_column(Kind::Choice, values.iter());
        assert_eq!(
            ty,
            DataType::Dictionary(Box::new(DataType::Int32), Box::new(DataType::Utf8))
        );
        let dict = column
            .as_any()
            .downcast_ref::<DictionaryArray<Int32Type>>()
            .unwrap();
        assert_eq!(dict.values().len(), 2, "each name is stored once");
        let batch = RecordBatch::try_new(
            Arc::new(Schema::new(vec![Field::new("model", ty, false)])),
            vec![column],
        )
        .unwrap();
        assert_eq!(
            crate::output::summary::text_column(&batch, "model").unwrap(),
            ["coach", "reward", "coach"]
        );
    }
}

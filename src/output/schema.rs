//! The two tables' columns. Column names equal the sweep-file keys.

use super::named;
use crate::model::failure::{self, Judgement};
use crate::model::params::{Kind, Value, SPECS};
use crate::model::record::{Accumulate, TrialOutcome, COLUMNS};
use crate::sweep::{Sweep, Trial};
use anyhow::{bail, Context};
use arrow_array::types::{ArrowPrimitiveType, Float64Type, Int32Type, Int64Type};
use arrow_array::{
    Array, ArrayRef, BooleanArray, DictionaryArray, Float32Array, Float64Array, Int32Array,
    Int64Array, ListArray, RecordBatch, StringArray, UInt32Array, UInt64Array,
};
use arrow_schema::{DataType, Field, Schema};
use std::sync::Arc;

pub const TRIALS: &str = "trials";
pub const CURVES: &str = "curves";

/// The cells table's file, beside `trials/` and `curves/`.
pub const CELLS: &str = "cells.parquet";

/// The tables' columns as of this version of the engine: it grows when a
/// column is added, renamed or retyped (`dataset.json`, each part's metadata).
pub const SCHEMA_VERSION: u32 = 3;

/// The cells table: one row per cell of the sweep, with its key (the trials
/// table's `cell`, to join on), its group, its value of each key the sweep
/// varies, and then the columns `figures` (a summary's, one row per cell).
pub fn cells_batch(sweep: &Sweep, figures: Vec<(Field, ArrayRef)>) -> RecordBatch {
    let mut fields = vec![
        Field::new("cell", DataType::UInt64, false),
        Field::new("group", dictionary_type(), false),
    ];
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from_iter_values(
            sweep.cells.iter().map(|c| c.key),
        )),
        Arc::new(dictionary(
            sweep
                .cells
                .iter()
                .map(|c| sweep.groups[c.group].name.as_str()),
        )),
    ];
    for name in sweep.varying() {
        let i = SPECS
            .iter()
            .position(|s| s.name == name)
            .expect("a parameter");
        let (ty, column) = param_column(SPECS[i].kind, sweep.cells.iter().map(|c| &c.values[i]));
        fields.push(Field::new(name, ty, false));
        columns.push(column);
    }
    for (field, column) in figures {
        fields.push(field);
        columns.push(column);
    }
    RecordBatch::try_new(Arc::new(Schema::new(fields)), columns).expect("columns match the schema")
}

/// The trials table: one row per trial.
pub fn trials_batch(
    sweep: &Sweep,
    trials: &[Trial],
    outcomes: &[TrialOutcome],
    backend: &str,
) -> RecordBatch {
    let mut fields = vec![
        Field::new("trial_id", DataType::UInt64, false),
        Field::new("group", dictionary_type(), false),
        Field::new("cell", DataType::UInt64, false),
        Field::new("replicate", DataType::UInt32, false),
        Field::new("seed", DataType::UInt64, false),
    ];
    let cell = |t: &Trial| &sweep.cells[t.cell as usize];
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from_iter_values(
            trials.iter().map(|t| t.trial_id),
        )),
        Arc::new(dictionary(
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
    for (field, column) in optional_columns(sweep, trials) {
        fields.push(field);
        columns.push(column);
    }
    for (i, spec) in SPECS.iter().enumerate() {
        let values = trials.iter().map(|t| &cell(t).values[i]);
        let (ty, column) = param_column(spec.kind, values);
        fields.push(Field::new(spec.name, ty, false));
        columns.push(column);
    }
    let mut thresholds = std::collections::HashMap::new();
    let judged: Vec<Judgement> = trials
        .iter()
        .zip(outcomes)
        .map(|(t, o)| {
            let fail_above = *thresholds
                .entry(t.cell)
                .or_insert_with(|| sweep.fail_above(cell(t)));
            failure::judge(o, &cell(t).params, sweep.steps, fail_above)
        })
        .collect();
    fields.extend([
        Field::new("steps", DataType::UInt32, false),
        Field::new("final_error", DataType::Float64, true),
        Field::new("diverged", DataType::Boolean, false),
    ]);
    columns.extend::<[ArrayRef; 3]>([
        Arc::new(UInt32Array::from_iter_values(
            outcomes.iter().map(|o| o.steps_run),
        )),
        Arc::new(Float64Array::from_iter(
            outcomes.iter().map(|o| o.final_error),
        )),
        Arc::new(BooleanArray::from_iter(
            outcomes.iter().map(|o| Some(o.diverged)),
        )),
    ]);
    for (field, column) in failure_columns(&judged) {
        fields.push(field);
        columns.push(column);
    }
    fields.push(Field::new("backend", DataType::Utf8, false));
    columns.push(Arc::new(StringArray::from_iter_values(
        outcomes.iter().map(|_| backend),
    )));
    RecordBatch::try_new(Arc::new(Schema::new(fields)), columns).expect("columns match the schema")
}

/// The trials table's `collapsed`, `fail_above` and `failed`
/// (model/failure.rs).
fn failure_columns(judged: &[Judgement]) -> [(Field, ArrayRef); 3] {
    [
        (
            Field::new("collapsed", DataType::Boolean, false),
            Arc::new(BooleanArray::from_iter(
                judged.iter().map(|j| Some(j.collapsed)),
            )),
        ),
        (
            Field::new("fail_above", DataType::Float64, true),
            Arc::new(Float64Array::from_iter(judged.iter().map(|j| j.fail_above))),
        ),
        (
            Field::new("failed", DataType::Boolean, false),
            Arc::new(BooleanArray::from_iter(
                judged.iter().map(|j| Some(j.failed)),
            )),
        ),
    ]
}

/// The trials table's columns that only some sweeps have
/// (`Sweep::optional_columns`).
fn optional_columns(sweep: &Sweep, trials: &[Trial]) -> Vec<(Field, ArrayRef)> {
    let cell = |t: &Trial| &sweep.cells[t.cell as usize];
    let optional = sweep.optional_columns();
    let mut fields = Vec::new();
    let mut columns: Vec<ArrayRef> = Vec::new();
    // A sweep that tunes says which trials tuned and which measure a
    // winner, and of which configuration (null outside tuned groups).
    if optional.contains(&"role") {
        fields.extend([
            Field::new("role", dictionary_type(), true),
            Field::new("configuration", DataType::UInt32, true),
        ]);
        let tuned = |t: &Trial| cell(t).tuned;
        columns.push(Arc::new(
            trials
                .iter()
                .map(|t| tuned(t).map(|c| c.role.name()))
                .collect::<DictionaryArray<Int32Type>>(),
        ));
        columns.push(Arc::new(UInt32Array::from_iter(
            trials.iter().map(|t| tuned(t).map(|c| c.configuration)),
        )));
    }
    // A sweep whose search repeats says each tuned trial's repeat.
    if optional.contains(&"search_repeat") {
        fields.push(Field::new("search_repeat", DataType::UInt32, true));
        columns.push(Arc::new(UInt32Array::from_iter(
            trials.iter().map(|t| cell(t).tuned.map(|c| c.repeat)),
        )));
    }
    // A sweep that crosses samples with a grid says each trial's sample,
    // which its cell no longer is (null outside random groups).
    if optional.contains(&"sample") {
        fields.push(Field::new("sample", DataType::UInt32, true));
        columns.push(Arc::new(UInt32Array::from_iter(
            trials.iter().map(|t| cell(t).sample),
        )));
    }
    fields.into_iter().zip(columns).collect()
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
        Kind::RealList => list_column::<Float64Type>(values.map(real_list)),
        Kind::IntList => list_column::<Int64Type>(values.map(int_list)),
        Kind::Choice => {
            let column = dictionary(values.map(choice));
            (column.data_type().clone(), Arc::new(column))
        }
    }
}

/// A list-valued parameter's column: a Parquet list of its numbers.
fn list_column<'a, T: ArrowPrimitiveType>(
    lists: impl Iterator<Item = &'a [T::Native]>,
) -> (DataType, ArrayRef) {
    let lists = lists.map(|xs| Some(xs.iter().map(|&x| Some(x)).collect::<Vec<_>>()));
    let column = ListArray::from_iter_primitive::<T, _, _>(lists);
    (column.data_type().clone(), Arc::new(column))
}

/// Strings stored once each, as pandas' categoricals and duckdb's enums are.
fn dictionary<'a>(values: impl Iterator<Item = &'a str>) -> DictionaryArray<Int32Type> {
    values.map(Some).collect()
}

fn dictionary_type() -> DataType {
    DataType::Dictionary(Box::new(DataType::Int32), Box::new(DataType::Utf8))
}

/// A trials batch in today's columns, from a part an earlier version wrote
/// (the values are the same; only how they are stored changed): `group` as
/// text, list-valued parameters as text, or a parameter added since (its
/// trials ran at its default) missing; or, before failures were judged,
/// `collapsed`, `fail_above` and `failed` missing (judged from the final
/// error alone, as `sweep` judges it: a part keeps no curve to judge
/// collapse by).
pub(crate) fn upgrade(batch: RecordBatch, sweep: &Sweep) -> anyhow::Result<RecordBatch> {
    let mut fields = Vec::new();
    let mut columns: Vec<ArrayRef> = Vec::new();
    let text = |name: &str| text_column(&batch, name);
    for field in batch.schema().fields() {
        let name = field.name().as_str();
        let column = batch.column_by_name(name).expect("a field of the batch");
        let spec = SPECS.iter().find(|s| s.name == name);
        let stale = column.data_type() == &DataType::Utf8;
        let (ty, column) = match (name, spec) {
            ("group", _) if stale => {
                let names = text(name)?;
                let column = dictionary(names.iter().map(String::as_str));
                (dictionary_type(), Arc::new(column) as ArrayRef)
            }
            (_, Some(spec)) if stale && matches!(spec.kind, Kind::RealList | Kind::IntList) => {
                let values = text(name)?
                    .iter()
                    .map(|t| list_value(spec.kind, t))
                    .collect::<anyhow::Result<Vec<_>>>()?;
                param_column(spec.kind, values.iter())
            }
            _ => (field.data_type().clone(), column.clone()),
        };
        fields.push(Field::new(name, ty, field.is_nullable()));
        columns.push(column);
        if name == "diverged" && batch.column_by_name("failed").is_none() {
            for (field, column) in failure_columns(&judged_before(&batch, sweep)?) {
                fields.push(field);
                columns.push(column);
            }
        }
        // A parameter the part predates goes where today's table has it.
        if let Some(i) = SPECS.iter().position(|s| s.name == name) {
            for later in SPECS[i + 1..]
                .iter()
                .take_while(|s| batch.column_by_name(s.name).is_none())
            {
                let default = vec![later.default_value(); batch.num_rows()];
                let (ty, column) = param_column(later.kind, default.iter());
                fields.push(Field::new(later.name, ty, false));
                columns.push(column);
            }
        }
    }
    Ok(RecordBatch::try_new(
        Arc::new(Schema::new(fields)),
        columns,
    )?)
}

/// The judgement of the trials of a part written before failures were
/// judged, from their final errors: never collapsed.
fn judged_before(batch: &RecordBatch, sweep: &Sweep) -> anyhow::Result<Vec<Judgement>> {
    let cell: &UInt64Array = super::column(batch, TRIALS, "cell")?;
    let steps: &UInt32Array = super::column(batch, TRIALS, "steps")?;
    let error: &Float64Array = super::column(batch, TRIALS, "final_error")?;
    let diverged: &BooleanArray = super::column(batch, TRIALS, "diverged")?;
    let cells: std::collections::HashMap<u64, &crate::sweep::Cell> =
        sweep.cells.iter().map(|c| (c.key, c)).collect();
    let mut thresholds: std::collections::HashMap<u64, f64> = Default::default();
    (0..batch.num_rows())
        .map(|r| {
            let key = cell.value(r);
            let c = cells.get(&key).with_context(|| {
                format!("the {TRIALS} table holds cell {key}, which the sweep has not")
            })?;
            let whole = !diverged.value(r) && steps.value(r) == sweep.steps;
            let fail_above =
                whole.then(|| *thresholds.entry(key).or_insert_with(|| sweep.fail_above(c)));
            let failed = matches!(fail_above, Some(x) if !error.is_null(r) && error.value(r) > x);
            Ok(Judgement {
                collapsed: false,
                fail_above,
                failed,
            })
        })
        .collect()
}

/// A list-valued parameter from its old text form, `[a, b]`.
fn list_value(kind: Kind, text: &str) -> anyhow::Result<Value> {
    let inner = text
        .trim()
        .strip_prefix('[')
        .and_then(|t| t.strip_suffix(']'));
    let inner = inner.with_context(|| format!("`{text}` is not a list"))?;
    let items = inner.split(',').map(str::trim).filter(|t| !t.is_empty());
    Ok(match kind {
        Kind::RealList => Value::RealList(items.map(str::parse).collect::<Result<_, _>>()?),
        _ => Value::IntList(items.map(str::parse).collect::<Result<_, _>>()?),
    })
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

/// The table of the curves columns in docs/OUTPUT.md.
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

fn real_list(v: &Value) -> &[f64] {
    match v {
        Value::RealList(xs) => xs,
        other => unreachable!("checked kind: {other:?}"),
    }
}

fn int_list(v: &Value) -> &[i64] {
    match v {
        Value::IntList(xs) => xs,
        other => unreachable!("checked kind: {other:?}"),
    }
}

/// A parameter's (or `group`'s) column as text, one string per row.
pub(crate) fn text_column(batch: &RecordBatch, name: &str) -> anyhow::Result<Vec<String>> {
    let col = named(batch, TRIALS, name)?;
    (0..col.len())
        .map(|r| text_value(col.as_ref(), name, r))
        .collect()
}

/// Row `r` of column `name` as text, as `Value` prints it (`[a, b]` for a
/// list).
pub(crate) fn text_value(col: &dyn Array, name: &str, r: usize) -> anyhow::Result<String> {
    let any = col.as_any();
    if let Some(a) = any.downcast_ref::<Float64Array>() {
        Ok(crate::model::params::real_text(a.value(r)))
    } else if let Some(a) = any.downcast_ref::<Int64Array>() {
        Ok(a.value(r).to_string())
    } else if let Some(a) = any.downcast_ref::<StringArray>() {
        Ok(a.value(r).to_string())
    } else if let Some(a) = any.downcast_ref::<ListArray>() {
        let item = a.value(r);
        let items: Vec<String> = (0..item.len())
            .map(|i| text_value(item.as_ref(), name, i))
            .collect::<anyhow::Result<_>>()?;
        Ok(format!("[{}]", items.join(", ")))
    } else if let Some(a) = any.downcast_ref::<DictionaryArray<Int32Type>>() {
        // A choice parameter's column, or `group`.
        let names = a.values().as_any().downcast_ref::<StringArray>();
        let names = names.with_context(|| {
            format!("the {TRIALS} table's column `{name}` is a dictionary of other than strings")
        })?;
        Ok(names.value(a.keys().value(r) as usize).to_string())
    } else {
        bail!(
            "the {TRIALS} table's column `{name}` has type {}, not the one hfsweep writes",
            col.data_type()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A part as versions before list columns, a dictionary `group`,
    /// `feedback_model` and the failure columns wrote it reads as today's.
    #[test]
    fn an_earlier_versions_part_upgrades_to_todays_columns() {
        let text = "name = \"u\"\nseed = 1\nsteps = 10\n[[group]]\nname = \"g\"\nreplicates = 2\nsmear = [0.1, 0.2]\n";
        let sweep = Sweep::parse(text, "u.toml").unwrap();
        let outcome = TrialOutcome {
            final_error: Some(0.25),
            diverged: false,
            steps_run: 10,
            bins: Vec::new(),
            path: None,
        };
        let today = trials_batch(
            &sweep,
            &sweep.trials,
            &vec![outcome; sweep.trials.len()],
            "cpu",
        );
        let (mut fields, mut columns) = (Vec::new(), Vec::new());
        for (field, column) in today.schema().fields().iter().zip(today.columns()) {
            let name = field.name().as_str();
            let old: ArrayRef = match name {
                "feedback_model" | "collapsed" | "fail_above" | "failed" => continue,
                "group" | "tile_resolutions" | "emg_gains" => {
                    let text = text_column(&today, name).unwrap();
                    Arc::new(StringArray::from(text))
                }
                _ => column.clone(),
            };
            fields.push(Field::new(
                name,
                old.data_type().clone(),
                field.is_nullable(),
            ));
            columns.push(old);
        }
        let old = RecordBatch::try_new(Arc::new(Schema::new(fields)), columns).unwrap();
        assert_ne!(old.schema(), today.schema());
        assert_eq!(upgrade(old, &sweep).unwrap(), today);
        assert_eq!(
            upgrade(today.clone(), &sweep).unwrap(),
            today,
            "today's parts stay as they are"
        );
    }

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
            text_column(&batch, "model").unwrap(),
            ["coach", "reward", "coach"]
        );
    }
}

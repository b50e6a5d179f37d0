//! An answer's table as an Arrow record batch, built column by column, and
//! written from the batch as CSV or JSON: every answer by the same rules, so
//! that the command line, the report's downloads and Python read one table.
//!
//! CSV writes numbers at full precision (Rust's shortest text that reads
//! back the same f64), JSON as numbers (non-finite ones as the strings
//! `"inf"`, `"-inf"`, `"nan"`), a missing value as an empty field or null.
//! Two field metadata keys carry what the type alone does not say:
//! - `hfsweep.param`: a parameter's column (its name is the key), written as
//!   the trials table writes the parameter (`0.5`, `1e-12`, `[5, 8]`);
//! - `hfsweep.nan`: the word a NaN stands for (`diverged` in the tuning
//!   ladder), written in its place in CSV and as null in JSON.

use crate::model::params::{real_text, Kind, SPECS};
use arrow_array::builder::{Float64Builder, Int64Builder, ListBuilder};
use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, Int64Type, UInt64Type};
use arrow_array::{
    Array, ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt64Array,
};
use arrow_schema::{DataType, Field, Schema};
use std::collections::HashMap;
use std::sync::Arc;

const PARAM: &str = "hfsweep.param";
const NAN: &str = "hfsweep.nan";

/// A batch's columns, added in order.
#[derive(Default)]
pub struct Columns {
    fields: Vec<Field>,
    arrays: Vec<ArrayRef>,
}

impl Columns {
    fn push(&mut self, field: Field, array: ArrayRef) {
        self.fields.push(field);
        self.arrays.push(array);
    }

    fn plain(&mut self, name: &str, array: ArrayRef) {
        let field = Field::new(name, array.data_type().clone(), true);
        self.push(field, array);
    }

    pub fn text<S: AsRef<str>>(&mut self, name: &str, values: impl IntoIterator<Item = Option<S>>) {
        let array: StringArray = values.into_iter().collect();
        self.plain(name, Arc::new(array));
    }

    pub fn count(&mut self, name: &str, values: impl IntoIterator<Item = Option<u64>>) {
        let array: UInt64Array = values.into_iter().collect();
        self.plain(name, Arc::new(array));
    }

    pub fn number(&mut self, name: &str, values: impl IntoIterator<Item = Option<f64>>) {
        let array: Float64Array = values.into_iter().collect();
        self.plain(name, Arc::new(array));
    }

    pub fn boolean(&mut self, name: &str, values: impl IntoIterator<Item = Option<bool>>) {
        let array: BooleanArray = values.into_iter().collect();
        self.plain(name, Arc::new(array));
    }

    /// Numbers where a NaN stands for `word`.
    pub fn number_or(
        &mut self,
        name: &str,
        word: &str,
        values: impl IntoIterator<Item = Option<f64>>,
    ) {
        let array: Float64Array = values.into_iter().collect();
        let field = Field::new(name, DataType::Float64, true)
            .with_metadata(HashMap::from([(NAN.to_string(), word.to_string())]));
        self.push(field, Arc::new(array));
    }

    /// The key `key`'s values, given as the trials table writes them, typed
    /// as the parameter is (a sample's index as a whole number); as text
    /// where a value is not of that type (a bin's label, `[0.01, 0.02)`) or
    /// where the key is no parameter (a group's name). A missing value is
    /// null.
    pub fn param<S: AsRef<str>>(&mut self, key: &str, values: &[Option<S>]) {
        let texts: Vec<Option<&str>> = values
            .iter()
            .map(|v| v.as_ref().map(|s| s.as_ref()))
            .collect();
        let array = typed(kind_of(key), &texts)
            .unwrap_or_else(|| Arc::new(texts.iter().copied().collect::<StringArray>()));
        let field = Field::new(key, array.data_type().clone(), true)
            .with_metadata(HashMap::from([(PARAM.to_string(), "true".to_string())]));
        self.push(field, array);
    }

    /// The batch, with `metadata` on its schema.
    pub fn batch(self, metadata: HashMap<String, String>) -> RecordBatch {
        let schema = Arc::new(Schema::new(self.fields).with_metadata(metadata));
        if self.arrays.is_empty() {
            return RecordBatch::new_empty(schema);
        }
        RecordBatch::try_new(schema, self.arrays).expect("columns of one length")
    }
}

/// How a key's values are typed, as the trials table types them: a
/// parameter's by its kind, a sample's index as a whole number, anything
/// else (a group) as text.
fn kind_of(key: &str) -> Option<Kind> {
    match key {
        "sample" => Some(Kind::Int),
        _ => SPECS.iter().find(|s| s.name == key).map(|s| s.kind),
    }
}

/// The values as an array of `kind`, where each reads back as the same
/// text; None where one does not (or the kind is text).
fn typed(kind: Option<Kind>, texts: &[Option<&str>]) -> Option<ArrayRef> {
    fn all<T>(texts: &[Option<&str>], read: impl Fn(&str) -> Option<T>) -> Option<Vec<Option<T>>> {
        texts
            .iter()
            .map(|t| t.map_or(Some(None), |s| read(s).map(Some)))
            .collect()
    }
    fn list<T>(s: &str, item: impl Fn(&str) -> Option<T>) -> Option<Vec<T>> {
        let inner = s.strip_prefix('[')?.strip_suffix(']')?;
        inner.split(", ").map(item).collect()
    }
    let real = |s: &str| s.parse::<f64>().ok().filter(|&x| real_text(x) == s);
    let int = |s: &str| s.parse::<i64>().ok().filter(|x| x.to_string() == s);
    Some(match kind? {
        Kind::Real => Arc::new(Float64Array::from(all(texts, real)?)),
        Kind::Int => Arc::new(arrow_array::Int64Array::from(all(texts, int)?)),
        Kind::RealList => {
            let mut b = ListBuilder::new(Float64Builder::new());
            for l in all(texts, |s| list(s, real))? {
                b.append_option(l.map(|l| l.into_iter().map(Some)));
            }
            Arc::new(b.finish())
        }
        Kind::IntList => {
            let mut b = ListBuilder::new(Int64Builder::new());
            for l in all(texts, |s| list(s, int))? {
                b.append_option(l.map(|l| l.into_iter().map(Some)));
            }
            Arc::new(b.finish())
        }
        Kind::Choice => return None,
    })
}

/// The batch as CSV: a header of its column names, then a line a row.
pub fn csv(batch: &RecordBatch) -> String {
    let schema = batch.schema();
    let names: Vec<String> = schema
        .fields()
        .iter()
        .map(|f| csv_field(f.name()))
        .collect();
    let mut out = names.join(",") + "\n";
    for row in 0..batch.num_rows() {
        let fields: Vec<String> = (0..batch.num_columns())
            .map(|c| csv_field(&text(schema.field(c), batch.column(c), row).unwrap_or_default()))
            .collect();
        out += &(fields.join(",") + "\n");
    }
    out
}

/// The batch as JSON: an array of one object a row, its keys sorted.
pub fn json(batch: &RecordBatch) -> String {
    let schema = batch.schema();
    let rows: Vec<serde_json::Value> = (0..batch.num_rows())
        .map(|row| {
            let object = schema
                .fields()
                .iter()
                .zip(batch.columns())
                .map(|(field, array)| (field.name().clone(), json_value(field, array, row)));
            serde_json::Value::Object(object.collect())
        })
        .collect();
    serde_json::to_string_pretty(&rows).expect("answers serialise") + "\n"
}

/// A value as CSV writes it; None where it is missing.
pub fn text(field: &Field, array: &ArrayRef, row: usize) -> Option<String> {
    if array.is_null(row) {
        return None;
    }
    let param = field.metadata().contains_key(PARAM);
    let join = |parts: Vec<String>| format!("[{}]", parts.join(", "));
    Some(match array.data_type() {
        DataType::Utf8 => array.as_string::<i32>().value(row).to_string(),
        DataType::Boolean => array.as_boolean().value(row).to_string(),
        DataType::UInt64 => array.as_primitive::<UInt64Type>().value(row).to_string(),
        DataType::Int64 => array.as_primitive::<Int64Type>().value(row).to_string(),
        DataType::Float64 => {
            let x = array.as_primitive::<Float64Type>().value(row);
            match field.metadata().get(NAN) {
                Some(word) if x.is_nan() => word.clone(),
                _ if param => real_text(x),
                _ => x.to_string(),
            }
        }
        DataType::List(item) => {
            let values = array.as_list::<i32>().value(row);
            let item = Field::new("item", item.data_type().clone(), true)
                .with_metadata(field.metadata().clone());
            join(
                (0..values.len())
                    .filter_map(|i| text(&item, &values, i))
                    .collect(),
            )
        }
        other => unreachable!("answers hold no {other} column"),
    })
}

/// A value as JSON writes it: a parameter's as the trials table's text
/// reads (`[1, 0.8]` an array of numbers as written), a NaN that stands
/// for a word null.
fn json_value(field: &Field, array: &ArrayRef, row: usize) -> serde_json::Value {
    use serde_json::Value;
    if array.is_null(row) {
        return Value::Null;
    }
    if field.metadata().contains_key(PARAM) {
        let text = text(field, array, row).expect("not null");
        return param_json(kind_of(field.name()), &text);
    }
    match array.data_type() {
        DataType::Utf8 => Value::from(array.as_string::<i32>().value(row)),
        DataType::Boolean => Value::from(array.as_boolean().value(row)),
        DataType::UInt64 => Value::from(array.as_primitive::<UInt64Type>().value(row)),
        DataType::Int64 => Value::from(array.as_primitive::<Int64Type>().value(row)),
        DataType::Float64 => {
            let x = array.as_primitive::<Float64Type>().value(row);
            match field.metadata().contains_key(NAN) && x.is_nan() {
                true => Value::Null,
                false => crate::output::json_float(x),
            }
        }
        other => unreachable!("answers hold no {other} column"),
    }
}

/// A parameter's text as JSON: a number as a number, a list as an array,
/// anything else (a name, a bin's label) as a string.
fn param_json(kind: Option<Kind>, s: &str) -> serde_json::Value {
    use serde_json::Value;
    let number = crate::output::json_float;
    match kind {
        Some(Kind::Int) => s.parse::<i64>().map_or(Value::from(s), Value::from),
        Some(Kind::Real) => s.parse::<f64>().map_or(Value::from(s), number),
        // The trials table's list text, `[5, 8, 12, 20]`, is a JSON array.
        Some(Kind::RealList | Kind::IntList) => {
            serde_json::from_str(s).unwrap_or_else(|_| Value::from(s))
        }
        Some(Kind::Choice) | None => Value::from(s),
    }
}

/// A CSV field: quoted where it holds a comma, a quote or a line break.
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `batch` as an aligned table to read (`left`: the columns aligned left),
/// each valid float of a column written as `number` writes it where it
/// does (given the column's name), every other value as `text` writes it.
pub fn readable(
    batch: &RecordBatch,
    left: &[usize],
    number: impl Fn(&str, f64) -> Option<String>,
) -> String {
    let schema = batch.schema();
    let mut all = vec![schema
        .fields()
        .iter()
        .map(|f| f.name().clone())
        .collect::<Vec<_>>()];
    all.extend((0..batch.num_rows()).map(|row| {
        (0..batch.num_columns())
            .map(|c| {
                let (field, array) = (schema.field(c), batch.column(c));
                let float = array.as_primitive_opt::<Float64Type>();
                float
                    .filter(|x| x.is_valid(row))
                    .and_then(|x| number(field.name(), x.value(row)))
                    .or_else(|| text(field, array, row))
                    .unwrap_or_default()
            })
            .collect()
    }));
    crate::table::aligned(&all, left, "")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(key: &str, values: &[&str]) -> RecordBatch {
        let mut c = Columns::default();
        let values: Vec<Option<&str>> = values.iter().copied().map(Some).collect();
        c.param(key, &values);
        c.batch(HashMap::new())
    }

    #[test]
    fn csv_quotes_lists() {
        assert_eq!(csv_field("[5, 8]"), "\"[5, 8]\"");
        assert_eq!(csv_field("0.5"), "0.5");
    }

    #[test]
    fn a_parameter_keeps_its_kind_and_its_text() {
        let b = one("tile_resolutions", &["[5, 8]", "[12]"]);
        assert!(matches!(b.column(0).data_type(), DataType::List(_)));
        assert_eq!(csv(&b), "tile_resolutions\n\"[5, 8]\"\n[12]\n");
        assert_eq!(json(&b), "[\n  {\n    \"tile_resolutions\": [\n      5,\n      8\n    ]\n  },\n  {\n    \"tile_resolutions\": [\n      12\n    ]\n  }\n]\n");
        let b = one("emg_gains", &["[1, 0.8]"]);
        assert!(
            json(&b).contains("1,\n") && csv(&b).contains("\"[1, 0.8]\""),
            "{}",
            json(&b)
        );
        let b = one("p_feedback", &["0.5", "1e-12"]);
        assert_eq!(b.column(0).data_type(), &DataType::Float64);
        assert_eq!(csv(&b), "p_feedback\n0.5\n1e-12\n");
        let b = one("sample", &["3"]);
        assert_eq!(b.column(0).data_type(), &DataType::Int64);
        assert_eq!(json(&b), "[\n  {\n    \"sample\": 3\n  }\n]\n");
    }

    #[test]
    fn a_value_not_of_its_kind_makes_the_column_text() {
        let b = one("p_feedback", &["[0.01, 0.02)", "0.5"]);
        assert_eq!(b.column(0).data_type(), &DataType::Utf8);
        assert_eq!(csv(&b), "p_feedback\n\"[0.01, 0.02)\"\n0.5\n");
        assert!(
            json(&b).contains("\"p_feedback\": 0.5"),
            "a number stays one in JSON"
        );
        let b = one("group", &["coach"]);
        assert_eq!(json(&b), "[\n  {\n    \"group\": \"coach\"\n  }\n]\n");
    }

    #[test]
    fn numbers_keep_every_digit_and_a_nan_may_be_a_word() {
        let mut c = Columns::default();
        c.number("x", [Some(0.1), None, Some(f64::INFINITY)]);
        c.number_or("at_100", "diverged", [Some(f64::NAN), None, Some(2.5)]);
        c.count("cell", [Some(u64::MAX), None, Some(1)]);
        let b = c.batch(HashMap::new());
        assert_eq!(
            csv(&b),
            format!("x,at_100,cell\n0.1,diverged,{}\n,,\ninf,2.5,1\n", u64::MAX)
        );
        let json: serde_json::Value = serde_json::from_str(&json(&b)).unwrap();
        assert_eq!(json[0]["at_100"], serde_json::Value::Null);
        assert_eq!(json[2]["x"], "inf");
        assert_eq!(
            json[0]["cell"].as_u64(),
            Some(u64::MAX),
            "a cell key is exact"
        );
    }
}

//! A table for Python: record batches behind the Arrow PyCapsule interface
//! (`__arrow_c_stream__`), which pyarrow, polars and duckdb read without a
//! copy and without this package depending on any of them.

use arrow_array::ffi_stream::FFI_ArrowArrayStream;
use arrow_array::{ArrayRef, RecordBatch, RecordBatchIterator};
use arrow_schema::ffi::FFI_ArrowSchema;
use arrow_schema::{ArrowError, Field, Schema, SchemaRef};
use pyo3::prelude::*;
use pyo3::types::PyCapsule;
use std::sync::Arc;

/// A table of results. Read it with `pyarrow.table(t)`, `polars.DataFrame(t)`
/// or duckdb (`duckdb.sql("select * from t")`), which take it through the
/// Arrow PyCapsule interface.
#[pyclass(module = "hfsweep", frozen)]
pub struct Table {
    schema: SchemaRef,
    batches: Vec<RecordBatch>,
}

impl Table {
    pub fn new(schema: SchemaRef, batches: Vec<RecordBatch>) -> Table {
        Table { schema, batches }
    }

    /// The batches, all of the first's schema (a results directory's parts
    /// are read with the columns of the first).
    pub fn of(batches: Vec<RecordBatch>, empty: impl FnOnce() -> SchemaRef) -> Table {
        let schema = batches.first().map_or_else(empty, RecordBatch::schema);
        Table::new(schema, batches)
    }
}

#[pymethods]
impl Table {
    /// The table as an Arrow C stream, in a capsule (the PyCapsule interface).
    /// The requested schema is not applied: the table comes as it is.
    #[pyo3(signature = (requested_schema=None))]
    fn __arrow_c_stream__<'py>(
        &self,
        py: Python<'py>,
        requested_schema: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyCapsule>> {
        let _ = requested_schema;
        let batches: Vec<Result<RecordBatch, ArrowError>> =
            self.batches.iter().cloned().map(Ok).collect();
        let reader = RecordBatchIterator::new(batches, self.schema.clone());
        let stream = FFI_ArrowArrayStream::new(Box::new(reader));
        PyCapsule::new_with_value(py, stream, c"arrow_array_stream")
    }

    /// The table's schema as an Arrow C schema, in a capsule.
    fn __arrow_c_schema__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyCapsule>> {
        let schema = FFI_ArrowSchema::try_from(self.schema.as_ref())
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
        PyCapsule::new_with_value(py, schema, c"arrow_schema")
    }

    #[getter]
    fn num_rows(&self) -> usize {
        self.batches.iter().map(RecordBatch::num_rows).sum()
    }

    #[getter]
    fn column_names(&self) -> Vec<String> {
        self.schema
            .fields()
            .iter()
            .map(|f| f.name().clone())
            .collect()
    }

    fn __len__(&self) -> usize {
        self.num_rows()
    }

    fn __repr__(&self) -> String {
        format!(
            "hfsweep.Table({} rows: {})",
            self.num_rows(),
            self.column_names().join(", ")
        )
    }

    /// The table as a pandas DataFrame (through pyarrow, which pandas reads
    /// Arrow with).
    fn to_pandas<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        needs(slf.py(), "pyarrow", "to_pandas")?
            .call_method1("table", (slf,))?
            .call_method0("to_pandas")
    }

    /// The table as a polars DataFrame.
    fn to_polars<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        needs(slf.py(), "polars", "to_polars")?.call_method1("DataFrame", (slf,))
    }

    /// The table as HTML, which a notebook shows: its first and last rows
    /// where it has many.
    fn _repr_html_(&self) -> String {
        crate::html::table(&self.schema, &self.batches)
    }
}

/// Python's module `name`, or an ImportError saying what `method` needs.
fn needs<'py>(py: Python<'py>, name: &str, method: &str) -> PyResult<Bound<'py, PyModule>> {
    py.import(name).map_err(|_| {
        pyo3::exceptions::PyImportError::new_err(format!(
            "Table.{method}() needs {name}: pip install {name}"
        ))
    })
}

/// A table from an answer's JSON with its columns in the order of its
/// CSV header, each typed by the values it holds: booleans, unsigned or
/// signed integers, numbers (integers among them become numbers), text,
/// or lists of these; a column of mixed kinds is its values' JSON text,
/// one of no values Arrow's null type. An answer whose JSON is not an
/// array of rows (a comparison's) is read from its CSV, its numbers as
/// numbers.
pub fn from_answer(json: &str, csv: &str) -> anyhow::Result<Table> {
    let mut lines = csv_rows(csv).into_iter();
    let names = lines.next().unwrap_or_default();
    let rows: Vec<serde_json::Map<String, serde_json::Value>> = match serde_json::from_str(json) {
        Ok(rows) => rows,
        Err(_) => lines
            .map(|fields| {
                names
                    .iter()
                    .cloned()
                    .zip(fields.into_iter().map(|f| match f.parse::<f64>() {
                        Ok(x) => serde_json::json!(x),
                        Err(_) => serde_json::Value::String(f),
                    }))
                    .collect()
            })
            .collect(),
    };
    let mut fields = Vec::new();
    let mut columns = Vec::new();
    for name in names {
        let values: Vec<&serde_json::Value> = rows
            .iter()
            .map(|r| r.get(&name).unwrap_or(&serde_json::Value::Null))
            .collect();
        let column = json_column(&values);
        fields.push(Field::new(name, column.data_type().clone(), true));
        columns.push(column);
    }
    let schema = Arc::new(Schema::new(fields));
    let batch = RecordBatch::try_new(schema.clone(), columns)?;
    Ok(Table::new(schema, vec![batch]))
}

/// What a JSON column holds.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Null,
    Bool,
    UInt,
    Int,
    Float,
    Text,
    Mixed,
}

impl Kind {
    fn of(v: &serde_json::Value) -> Kind {
        use serde_json::Value as V;
        match v {
            V::Null => Kind::Null,
            V::Bool(_) => Kind::Bool,
            V::Number(n) if n.is_u64() => Kind::UInt,
            V::Number(n) if n.is_i64() => Kind::Int,
            V::Number(_) => Kind::Float,
            V::String(s) if non_finite(s).is_some() => Kind::Float,
            V::String(_) => Kind::Text,
            V::Array(_) | V::Object(_) => Kind::Mixed,
        }
    }

    /// The kind of a column holding both.
    fn join(self, other: Kind) -> Kind {
        use Kind::*;
        match (self, other) {
            (a, b) if a == b => a,
            (Null, k) | (k, Null) => k,
            (UInt, Int) | (Int, UInt) => Int,
            (UInt | Int | Float, UInt | Int | Float) => Float,
            _ => Mixed,
        }
    }

    fn of_all<'a>(values: impl IntoIterator<Item = &'a serde_json::Value>) -> Kind {
        values
            .into_iter()
            .map(Kind::of)
            .fold(Kind::Null, Kind::join)
    }
}

/// The float an answer's JSON writes as a string (`"inf"`, `"-inf"`,
/// `"nan"`: JSON has no such numbers).
fn non_finite(s: &str) -> Option<f64> {
    match s {
        "inf" => Some(f64::INFINITY),
        "-inf" => Some(f64::NEG_INFINITY),
        "nan" => Some(f64::NAN),
        _ => None,
    }
}

/// A JSON value as a float: a number, or a non-finite one's string.
fn float(v: &serde_json::Value) -> Option<f64> {
    v.as_f64().or_else(|| v.as_str().and_then(non_finite))
}

/// One column of JSON values as an Arrow array: lists of one kind as a
/// list array of that kind.
fn json_column(values: &[&serde_json::Value]) -> ArrayRef {
    use arrow_array::builder::{Float64Builder, Int64Builder, ListBuilder, UInt64Builder};
    use arrow_array::{BooleanArray, Float64Array, Int64Array, StringArray, UInt64Array};
    let lists: Option<Vec<Option<&Vec<serde_json::Value>>>> = values
        .iter()
        .map(|v| match v {
            serde_json::Value::Array(a) => Some(Some(a)),
            serde_json::Value::Null => Some(None),
            _ => None,
        })
        .collect();
    if let Some(lists) = lists.filter(|l| l.iter().any(Option::is_some)) {
        let kind = Kind::of_all(lists.iter().flatten().flat_map(|l| l.iter()));
        macro_rules! list {
            ($builder:expr, $get:expr) => {{
                let mut b = ListBuilder::new($builder);
                for l in &lists {
                    match l {
                        Some(l) => {
                            for v in l.iter() {
                                b.values().append_option($get(v));
                            }
                            b.append(true);
                        }
                        None => b.append(false),
                    }
                }
                Arc::new(b.finish()) as ArrayRef
            }};
        }
        match kind {
            Kind::UInt => return list!(UInt64Builder::new(), serde_json::Value::as_u64),
            Kind::Int => return list!(Int64Builder::new(), serde_json::Value::as_i64),
            Kind::Float => return list!(Float64Builder::new(), float),
            _ => {}
        }
    }
    match Kind::of_all(values.iter().copied()) {
        Kind::Null => Arc::new(arrow_array::NullArray::new(values.len())),
        Kind::Bool => Arc::new(values.iter().map(|v| v.as_bool()).collect::<BooleanArray>()),
        Kind::UInt => Arc::new(values.iter().map(|v| v.as_u64()).collect::<UInt64Array>()),
        Kind::Int => Arc::new(values.iter().map(|v| v.as_i64()).collect::<Int64Array>()),
        Kind::Float => Arc::new(values.iter().map(|v| float(v)).collect::<Float64Array>()),
        Kind::Text => Arc::new(values.iter().map(|v| v.as_str()).collect::<StringArray>()),
        Kind::Mixed => Arc::new(
            values
                .iter()
                .map(|v| (!v.is_null()).then(|| v.to_string()))
                .collect::<StringArray>(),
        ),
    }
}

/// CSV's rows, each as its fields: a field in double quotes may hold
/// commas, line breaks and doubled quotes.
fn csv_rows(csv: &str) -> Vec<Vec<String>> {
    let mut rows = Vec::new();
    let (mut row, mut field, mut quoted) = (Vec::new(), String::new(), false);
    let mut chars = csv.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => row.push(std::mem::take(&mut field)),
            ('\n', false) => {
                row.push(std::mem::take(&mut field));
                rows.push(std::mem::take(&mut row));
            }
            (c, _) => field.push(c),
        }
    }
    if !field.is_empty() || !row.is_empty() {
        row.push(field);
        rows.push(row);
    }
    rows
}

/// The schema of a table with no rows and no known columns.
pub fn no_columns() -> SchemaRef {
    Arc::new(Schema::new(Vec::<Field>::new()))
}

//! A table for Python: record batches behind the Arrow PyCapsule interface
//! (`__arrow_c_stream__`), which pyarrow, polars and duckdb read without a
//! copy and without this package depending on any of them.

use arrow_array::ffi_stream::FFI_ArrowArrayStream;
use arrow_array::{RecordBatch, RecordBatchIterator};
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

/// The schema of a table with no rows and no known columns.
pub fn no_columns() -> SchemaRef {
    Arc::new(Schema::new(Vec::<Field>::new()))
}

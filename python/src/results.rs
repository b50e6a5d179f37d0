//! `hfsweep.Results`: a results directory, read through its manifests as
//! every command reads it, its tables and its answers as Arrow tables.

use crate::error::{from_input, input, to_py};
use crate::table::{self, Table};
use hfsweep::analysis::summary;
use hfsweep::answers::{self, Question};
use hfsweep::output::{Dataset, CURVES, FEEDBACK, PATHS, TRIALS};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::PathBuf;

/// A results directory: what `hfsweep run` writes, and the CLI's commands
/// read. `hfsweep.open(path)` opens one; `hfsweep.run` returns one.
#[pyclass(module = "hfsweep", frozen)]
pub struct Results {
    dir: PathBuf,
    /// A run's own directory (`out=None`), removed with this object by the
    /// process that made it: a child made by `os.fork()` leaves it.
    temporary: Option<u32>,
    run: Option<Py<PyDict>>,
}

impl Results {
    pub fn new(dir: PathBuf, temporary: bool, run: Option<Py<PyDict>>) -> Results {
        Results {
            dir,
            temporary: temporary.then(std::process::id),
            run,
        }
    }

    fn data(&self, py: Python<'_>) -> PyResult<Dataset> {
        py.detach(|| Dataset::open(&self.dir)).map_err(to_py)
    }

    fn table(&self, py: Python<'_>, name: &str) -> PyResult<Table> {
        let data = self.data(py)?;
        let batches = py.detach(|| data.read(name)).map_err(to_py)?;
        warn(py, &data.warnings)?;
        Ok(Table::of(batches, table::no_columns))
    }

    /// An answer as a table, its notes as warnings.
    fn answer(&self, py: Python<'_>, answer: answers::Answer) -> PyResult<Table> {
        warn(py, &answer.notes)?;
        Ok(Table::new(answer.batch.schema(), vec![answer.batch]))
    }
}

impl Drop for Results {
    fn drop(&mut self) {
        if self.temporary == Some(std::process::id()) {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

#[pymethods]
impl Results {
    /// The directory (a private temporary one for a run with `out=None`,
    /// removed with this object).
    #[getter]
    fn dir(&self) -> PathBuf {
        self.dir.clone()
    }

    /// What the run that returned this did (hfsweep.pyi lists its keys);
    /// None for a directory opened with `hfsweep.open`.
    #[getter]
    fn run<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.run.as_ref().map(|r| r.bind(py).copy()).transpose()
    }

    /// The trials table: one row per trial, with its parameters, seed,
    /// final error and whether it diverged.
    fn trials(&self, py: Python<'_>) -> PyResult<Table> {
        self.table(py, TRIALS)
    }

    /// The curves table: one row per trial and bin of steps.
    fn curves(&self, py: Python<'_>) -> PyResult<Table> {
        self.table(py, CURVES)
    }

    /// The feedback log's events (docs/OUTPUT.md), of the trials that
    /// recorded theirs (`record_feedback = true`).
    fn feedback(&self, py: Python<'_>) -> PyResult<Table> {
        self.table(py, FEEDBACK)
    }

    /// The feedback log's paths: the arm and its target at every step.
    fn paths(&self, py: Python<'_>) -> PyResult<Table> {
        self.table(py, PATHS)
    }

    /// The cells table (`cells.parquet`'s columns): one row per cell, with
    /// its figures over the trials the manifests list now, read from the
    /// parts as the other tables are (the file is as of its run's end).
    fn cells(&self, py: Python<'_>) -> PyResult<Table> {
        let data = self.data(py)?;
        let summary = py
            .detach(|| summary::summarize(&data, summary::Options::default()))
            .map_err(to_py)?;
        warn(py, &data.warnings)?;
        let batch = hfsweep::analysis::summary::cells_table(&data.sweep, Some(&summary));
        Ok(Table::new(batch.schema(), vec![batch]))
    }

    /// The table `hfsweep summarize` prints, as the library builds it
    /// (docs/OUTPUT.md, Answers): one row per cell; per combination of levels of `by` (a key,
    /// `"a,b"` or a list); each parameter's share of the variance
    /// (`importance=True`, over `bins` curve bins); the tuned groups'
    /// ladders (`tuning=True`); the trained populations' best schedules
    /// (`pbt=True`); or groups compared (`compare=["A", "B", …]`,
    /// as `compare` gives it).
    /// `failures`, `test` and `fail_above` are the command's `--failures`,
    /// `--test` and `--fail-above`.
    #[pyo3(signature = (by = None, *, bins = summary::BINS as i64, importance = false, tuning = false, pbt = false, compare = None, failures = "exclude", test = "t", fail_above = None))]
    #[allow(clippy::too_many_arguments)] // the command's flags, by name
    fn summarize(
        &self,
        py: Python<'_>,
        by: Option<&Bound<'_, PyAny>>,
        bins: i64,
        importance: bool,
        tuning: bool,
        pbt: bool,
        compare: Option<&Bound<'_, PyAny>>,
        failures: &str,
        test: &str,
        fail_above: Option<f64>,
    ) -> PyResult<Table> {
        let bins = answers::bins(bins).map_err(|e| from_input(&e))?;
        let by = keys(by)?;
        let compare = compare.map(|c| keys(Some(c))).transpose()?;
        let question =
            Question::asked(by, importance, [tuning, pbt], compare).map_err(|e| from_input(&e))?;
        let options =
            summary::Options::parse(failures, test, fail_above).map_err(|e| from_input(&e))?;
        let data = self.data(py)?;
        let answer = py
            .detach(|| answers::summarize(&data, question, bins, options))
            .map_err(to_py)?;
        self.answer(py, answer)
    }

    /// Groups compared inside every condition they share, and over all
    /// of them, as `hfsweep summarize --compare` compares them: `groups` a
    /// list of names, names joined by commas, or `"all"`. One table
    /// (docs/OUTPUT.md): per condition a row per group (its rank) and per
    /// pair (the difference, its test, p and p_holm); over all the
    /// conditions a row per group (its IQM, wins and ties) and per pair.
    #[pyo3(signature = (groups, *, failures = "exclude", test = "t", fail_above = None))]
    fn compare(
        &self,
        py: Python<'_>,
        groups: &Bound<'_, PyAny>,
        failures: &str,
        test: &str,
        fail_above: Option<f64>,
    ) -> PyResult<Table> {
        let question = Question::Compare(keys(Some(groups))?);
        let options =
            summary::Options::parse(failures, test, fail_above).map_err(|e| from_input(&e))?;
        let data = self.data(py)?;
        let answer = py
            .detach(|| answers::summarize(&data, question, summary::BINS as u32, options))
            .map_err(to_py)?;
        self.answer(py, answer)
    }

    /// The paper's claims, each with its verdict, as `hfsweep claims`
    /// gives them; with `by`, at each combination of its keys' levels.
    #[pyo3(signature = (by = None, *, failures = "exclude", test = "t", fail_above = None))]
    fn claims(
        &self,
        py: Python<'_>,
        by: Option<&Bound<'_, PyAny>>,
        failures: &str,
        test: &str,
        fail_above: Option<f64>,
    ) -> PyResult<Table> {
        let by = keys(by)?;
        let options =
            summary::Options::parse(failures, test, fail_above).map_err(|e| from_input(&e))?;
        let data = self.data(py)?;
        let answer = py
            .detach(|| answers::claims(&data, &by, options))
            .map_err(to_py)?;
        self.answer(py, answer)
    }

    /// Draws the figures `hfsweep plot` draws (PNG, SVG and each one's
    /// numbers as CSV) into `out`, by default the directory's `figures/`;
    /// returns the paths written. `by`, `x`, `y`, `bins`, `compare` and
    /// `pbt` are the command's flags: `compare=True` draws the study
    /// figure, groups (a list, names joined by commas, or `"all"`) the
    /// figure of those groups in each condition, and `pbt=True` every
    /// trained population's schedules.
    #[pyo3(signature = (out = None, *, by = None, x = None, y = None, bins = summary::BINS as i64, compare = None, pbt = false, fail_above = None))]
    #[allow(clippy::too_many_arguments)] // the command's flags, by name
    fn plot(
        &self,
        py: Python<'_>,
        out: Option<PathBuf>,
        by: Option<String>,
        x: Option<String>,
        y: Option<String>,
        bins: i64,
        compare: Option<&Bound<'_, PyAny>>,
        pbt: bool,
        fail_above: Option<f64>,
    ) -> PyResult<Vec<PathBuf>> {
        let (study, versus) = match compare {
            Some(c) if c.is_instance_of::<pyo3::types::PyBool>() => (c.extract()?, Vec::new()),
            other => (false, keys(other)?),
        };
        let request = hfsweep::plot::Request {
            by,
            x,
            y,
            bins: Some(hfsweep::plot::bins(bins).map_err(|e| from_input(&e))?),
            compare: study,
            versus,
            fail_above: fail_above
                .map(summary::fail_above)
                .transpose()
                .map_err(|e| from_input(&e))?,
            pbt,
        };
        let mut notes = Vec::new();
        let written = py
            .detach(|| {
                hfsweep::plot::draw(&self.dir, out.as_deref(), &request, |n| notes = n.to_vec())
            })
            .map_err(to_py)?;
        warn(py, &notes)?;
        Ok(written)
    }

    /// Writes the report `hfsweep report` writes, at `out` (by default the
    /// directory's `report.html`); returns its path. `claims_by`,
    /// `failures` and `test` are the command's flags.
    #[pyo3(signature = (out = None, *, claims_by = None, failures = "exclude", test = "t", fail_above = None))]
    fn report(
        &self,
        py: Python<'_>,
        out: Option<PathBuf>,
        claims_by: Option<&Bound<'_, PyAny>>,
        failures: &str,
        test: &str,
        fail_above: Option<f64>,
    ) -> PyResult<PathBuf> {
        let claims_by = keys(claims_by)?;
        let options =
            summary::Options::parse(failures, test, fail_above).map_err(|e| from_input(&e))?;
        let mut notes = Vec::new();
        let page = py
            .detach(|| {
                hfsweep::report::write(&self.dir, out.as_deref(), &claims_by, options, |n| {
                    notes = n.to_vec()
                })
            })
            .map_err(to_py)?;
        warn(py, &notes)?;
        Ok(page)
    }

    fn __repr__(&self) -> String {
        format!("hfsweep.Results({:?})", self.dir.display().to_string())
    }
}

/// Opens a results directory, checking its manifests and parts as every
/// command does.
#[pyfunction]
pub fn open(py: Python<'_>, path: PathBuf) -> PyResult<Results> {
    let results = Results::new(path, false, None);
    results.data(py)?;
    Ok(results)
}

/// `hfsweep fit`'s table of a feedback log (a results directory whose
/// trials recorded their feedback, or a directory holding feedback.parquet
/// and paths.parquet): one row per person and parameter, or with
/// `models=True` per person and nested model; `model` is the largest to fit.
#[pyfunction]
#[pyo3(signature = (path, *, model = "fatigue", models = false))]
pub fn fit(py: Python<'_>, path: PathBuf, model: &str, models: bool) -> PyResult<Table> {
    let names = hfsweep::fit::MODEL_NAMES;
    let Some(upto) = names.iter().position(|m| *m == model) else {
        return Err(input(&format!(
            "model {model:?} is not one of {}",
            names.join(", ")
        )));
    };
    let (fitted, notes) = py
        .detach(|| {
            let (logs, notes) = hfsweep::fit::read(&path)?;
            Ok::<_, anyhow::Error>((hfsweep::fit::fit(&logs, upto)?, notes))
        })
        .map_err(to_py)?;
    warn(py, &notes)?;
    let answer = match models {
        true => hfsweep::fit::table::models(&fitted),
        false => hfsweep::fit::table::parameters(&fitted),
    };
    warn(py, &answer.notes)?;
    Ok(Table::new(answer.batch.schema(), vec![answer.batch]))
}

/// `by` (or `compare`) as keys: None, a key, keys joined by commas, or a
/// list of keys.
fn keys(by: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    let Some(by) = by else {
        return Ok(Vec::new());
    };
    if by.is_instance_of::<PyString>() {
        let s: String = by.extract()?;
        return Ok(s.split(',').map(|k| k.trim().to_string()).collect());
    }
    by.extract::<Vec<String>>()
        .map_err(|_| input("give a key, keys joined by commas, or a list of keys"))
}

/// Notes a reader should know, as Python warnings: each once a call.
pub fn warn(py: Python<'_>, notes: &[String]) -> PyResult<()> {
    let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
    let mut said = std::collections::HashSet::new();
    for note in notes.iter().filter(|n| said.insert(n.as_str())) {
        let text = std::ffi::CString::new(note.replace('\0', " ")).expect("no NUL left");
        PyErr::warn(py, category.as_any(), &text, 1)?;
    }
    Ok(())
}

//! `hfsweep.Sweep`: a sweep file's sweep, read from a file, from TOML text
//! or from a dict of the file's structure, and its plan.

use crate::error::{from_input, input, to_py};
use hfsweep::backend::{self, Choice};
use hfsweep::sweep::Sweep as Inner;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;

/// A validated, expanded sweep: its groups, cells and trials, each with its
/// parameters and seed. Make one with `Sweep.from_file(path)`,
/// `Sweep.from_toml(text)` or `Sweep(dict)`, the dict having the sweep
/// file's structure: `{"name": "x", "steps": 3000, "group": [{"name": "fb",
/// "p_feedback": [0.0, 0.1]}]}`.
#[pyclass(module = "hfsweep", frozen)]
pub struct Sweep {
    pub inner: Inner,
}

#[pymethods]
impl Sweep {
    /// A sweep from a dict of the sweep file's structure. Its messages
    /// name `<dict>` and the line of the TOML it is written as (`to_toml`).
    #[new]
    fn new(spec: &Bound<'_, PyDict>) -> PyResult<Sweep> {
        Sweep::from_toml(&crate::dict::to_toml(spec)?, "<dict>")
    }

    /// A sweep from a sweep file.
    #[staticmethod]
    fn from_file(path: PathBuf) -> PyResult<Sweep> {
        let inner = Inner::load(&path).map_err(|e| from_input(&e))?;
        Ok(Sweep { inner })
    }

    /// A sweep from a sweep file's text; `origin` names it in messages.
    #[staticmethod]
    #[pyo3(signature = (text, origin = "<string>"))]
    fn from_toml(text: &str, origin: &str) -> PyResult<Sweep> {
        let inner = Inner::parse(text, origin).map_err(|e| from_input(&e))?;
        Ok(Sweep { inner })
    }

    /// The sweep file's text, as a run keeps it in `sweep.toml`.
    fn to_toml(&self) -> String {
        self.inner.source.clone()
    }

    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    /// Steps per trial.
    #[getter]
    fn steps(&self) -> u32 {
        self.inner.steps
    }

    /// Trials a whole run writes.
    #[getter]
    fn trials(&self) -> usize {
        self.inner.planned()
    }

    /// What the sweep runs and needs, as `hfsweep plan` prints it: its
    /// groups, cells, trials and steps, the CPU backend's memory, and with
    /// `estimate=True` the seconds it takes on the CPU backend here,
    /// estimated from a short run of a spread of its trials.
    #[pyo3(signature = (estimate = false))]
    fn plan<'py>(&self, py: Python<'py>, estimate: bool) -> PyResult<Bound<'py, PyDict>> {
        let sweep = &self.inner;
        let plan = PyDict::new(py);
        plan.set_item("name", &sweep.name)?;
        plan.set_item("seed", sweep.seed)?;
        let groups = PyList::empty(py);
        for (g, group) in sweep.groups.iter().enumerate() {
            let entry = PyDict::new(py);
            entry.set_item("name", &group.name)?;
            entry.set_item("method", format!("{:?}", group.method).to_lowercase())?;
            entry.set_item("cells", sweep.cells.iter().filter(|c| c.group == g).count())?;
            let trials = sweep.planned_in(|t| sweep.cells[t.cell as usize].group == g);
            entry.set_item("trials", trials)?;
            groups.append(entry)?;
        }
        plan.set_item("groups", groups)?;
        plan.set_item("cells", sweep.cells.len())?;
        plan.set_item("trials", sweep.planned())?;
        plan.set_item("steps", sweep.steps)?;
        plan.set_item("trial_steps", sweep.planned_steps())?;
        plan.set_item("bins", sweep.bins())?;
        let (cpu, _) = backend::select(Choice::Cpu, &backend::Options::default()).map_err(to_py)?;
        let memory = PyDict::new(py);
        memory.set_item("backend", cpu.name())?;
        memory.set_item("bytes_per_trial", cpu.bytes_per_trial(sweep))?;
        memory.set_item(
            "batch_trials",
            cpu.batch_size(sweep).min(sweep.trials.len()),
        )?;
        plan.set_item("memory", memory)?;
        let seconds = match estimate {
            true => {
                let (seconds, _) = py
                    .detach(|| hfsweep::bench::estimate(cpu.as_ref(), sweep))
                    .map_err(to_py)?;
                Some(seconds)
            }
            false => None,
        };
        plan.set_item("seconds", seconds)?;
        Ok(plan)
    }

    fn __repr__(&self) -> String {
        let s = &self.inner;
        format!(
            "hfsweep.Sweep({:?}: {} groups, {} cells, {} trials × {} steps)",
            s.name,
            s.groups.len(),
            s.cells.len(),
            s.planned(),
            s.steps
        )
    }
}

impl Sweep {
    /// The sweep `run` is given: a `Sweep`, a sweep file's path, or a dict.
    pub fn given(sweep: &Bound<'_, PyAny>) -> PyResult<Inner> {
        if let Ok(s) = sweep.cast::<Sweep>() {
            return Ok(s.get().inner.clone());
        }
        if let Ok(d) = sweep.cast::<PyDict>() {
            return Ok(Sweep::new(d)?.inner);
        }
        match sweep.extract::<PathBuf>() {
            Ok(path) => Ok(Sweep::from_file(path)?.inner),
            Err(_) => Err(input(&format!(
                "sweep: a {} is not a sweep; give an hfsweep.Sweep, a sweep file's path or a dict of its structure",
                sweep.get_type().name()?
            ))),
        }
    }
}

//! `hfsweep.run`: a sweep into a results directory, as `hfsweep run` runs
//! it, with the interpreter free while trials run. Ctrl-C (or an exception
//! from the progress callback) stops the run after the batch in flight,
//! which is written, and is raised once it is.

use crate::error::{input, to_py};
use crate::results::{fresh_dir, warn, Results};
use crate::sweep::Sweep;
use hfsweep::backend::{self, Choice};
use hfsweep::output::manifest::Shard;
use hfsweep::progress::Progress;
use hfsweep::run::{RunOptions, RunReport};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How often the callback is called and Ctrl-C looked for.
const POLL: Duration = Duration::from_millis(100);

/// Runs `sweep` (an `hfsweep.Sweep`, a sweep file's path, or a dict of its
/// structure) into `out`, exactly as `hfsweep run` does: the CLI and
/// Python resume and merge each other's runs. With `out=None` the results
/// go to a private temporary directory that the returned `Results` removes
/// when it is garbage collected.
///
/// `backend` is `auto` (a hardware GPU, else the CPU backend), `gpu`,
/// `cpu` or `cpu-ref`; `resume`, `force`, `shard` ("K/N") and `batch` are
/// the command's flags. `progress` is None (the command's bar or lines on
/// standard error), False (nothing), or a callable called with the trials
/// done and the trials in the run's share, about ten times a second.
#[pyfunction]
#[pyo3(signature = (sweep, out = None, *, backend = "auto", resume = false, force = false, shard = None, batch = None, progress = None))]
#[allow(clippy::too_many_arguments)] // the command's flags, by name
pub fn run(
    py: Python<'_>,
    sweep: &Bound<'_, PyAny>,
    out: Option<PathBuf>,
    backend: &str,
    resume: bool,
    force: bool,
    shard: Option<&str>,
    batch: Option<usize>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<Results> {
    let sweep = Sweep::given(sweep)?;
    let choice = match backend {
        "auto" => Choice::Auto,
        "gpu" => Choice::Gpu,
        "cpu" => Choice::Cpu,
        "cpu-ref" => Choice::CpuRef,
        other => {
            return Err(input(&format!(
                "backend: {other:?} is not allowed (allowed: auto, gpu, cpu, cpu-ref)"
            )))
        }
    };
    let shard: Option<Shard> = shard
        .map(|s| s.parse().map_err(|e: String| input(&format!("shard: {e}"))))
        .transpose()?;
    if batch == Some(0) {
        return Err(input(
            "batch: 0 is out of range (allowed range [1, 1000000])",
        ));
    }
    let callback = match progress {
        Some(p) if p.is_callable() => Some(p.clone().unbind()),
        Some(p) if p.extract::<bool>().is_ok_and(|shown| !shown) => None,
        None => None,
        Some(p) => {
            return Err(input(&format!(
                "progress: a {} is not allowed (allowed: None for the command's bar, False for none, or a callable)",
                p.get_type().name()?
            )))
        }
    };
    let shown = progress.is_none();
    let (out, temporary) = match out {
        Some(out) => (out, false),
        None => (fresh_dir(), true),
    };
    // A run's stop flag outlives it: the library keeps it for its lock waits.
    let stop: &'static AtomicBool = Box::leak(Box::new(AtomicBool::new(false)));
    let opts = RunOptions {
        force,
        resume,
        shard,
        batch,
        lock_timeout: None,
        stop: Some(stop),
    };
    let (backend, _) = backend::select(choice, &backend::Options::default()).map_err(to_py)?;
    hfsweep::run::check_fits(&sweep, backend.as_ref(), &opts).map_err(|e| input(&e.0))?;
    let claim = py
        .detach(|| hfsweep::run::claim(&out, &sweep, &opts))
        .map_err(to_py)?;
    warn(py, &claim.notes)?;
    let mut bar = match shown {
        true => Progress::new(Duration::from_secs(30)),
        false => Progress::hidden(),
    };
    let batch = opts.batch_size(backend.as_ref(), &sweep);
    let mut raised: Option<PyErr> = None;
    let report = py.detach(|| {
        std::thread::scope(|s| {
            let worker = s.spawn(|| {
                hfsweep::run::run(&sweep, backend.as_ref(), claim, batch, true, &bar, stop)
            });
            while !worker.is_finished() {
                std::thread::sleep(POLL);
                Python::attach(|py| {
                    let called = py.check_signals().and_then(|()| match &callback {
                        Some(f) => f.call1(py, bar.trials()).map(drop),
                        None => Ok(()),
                    });
                    if let Err(e) = called {
                        stop.store(true, Ordering::SeqCst);
                        raised.get_or_insert(e);
                    }
                });
            }
            worker.join().expect("a run does not panic")
        })
    });
    bar.finish();
    let report = report.map_err(to_py)?;
    if let Some(f) = &callback {
        f.call1(py, bar.trials())?;
    }
    if let Some(e) = raised {
        return Err(e);
    }
    if report.interrupted {
        return Err(to_py(hfsweep::error::Interrupted.into()));
    }
    let about = about(py, &report)?;
    Ok(Results::new(out, temporary, Some(about)))
}

/// The run's report as a dict.
fn about(py: Python<'_>, report: &RunReport) -> PyResult<Py<PyDict>> {
    let d = PyDict::new(py);
    d.set_item("trials", report.trials)?;
    d.set_item("resumed", report.resumed)?;
    d.set_item("total", report.total)?;
    d.set_item("diverged", report.diverged)?;
    d.set_item("parts", report.parts)?;
    d.set_item("seconds", report.elapsed.as_secs_f64())?;
    d.set_item("interrupted", report.interrupted)?;
    Ok(d.unbind())
}

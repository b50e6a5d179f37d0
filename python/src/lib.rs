//! The Python package: the library's sweeps, runs and results directories,
//! with tables handed over by the Arrow PyCapsule interface. Nothing of the
//! model or of the results' layout is stated here; every call goes to the
//! `hfsweep` library the command line uses.

mod dict;
mod error;
mod html;
mod results;
mod run;
mod sweep;
mod table;

use pyo3::prelude::*;

#[pymodule]
#[pyo3(name = "hfsweep")]
fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // On import, before a run's threads: as the command line does at its start.
    hfsweep::backend::gpu::quiet_loader();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("InputError", m.py().get_type::<error::InputError>())?;
    m.add_class::<sweep::Sweep>()?;
    m.add_class::<results::Results>()?;
    m.add_class::<table::Table>()?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(results::open, m)?)?;
    m.add_function(wrap_pyfunction!(results::fit, m)?)?;
    Ok(())
}

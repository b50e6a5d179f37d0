//! The library's errors as Python exceptions: bad input as `InputError`
//! (a `ValueError`) with where it stands as attributes, an interrupted run
//! as `KeyboardInterrupt`, anything else as `RuntimeError` with its causes.

use hfsweep::error::Kind;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

pyo3::create_exception!(
    hfsweep,
    InputError,
    PyValueError,
    "Bad input, refused before any work: the message the command line prints, \
with `file`, `line`, `column`, `group` and `key` where it names them (else None)."
);

/// What an interrupted run raises (the library's words are the command line's).
pub const INTERRUPTED: &str =
    "interrupted; every batch written is whole: run again with resume=True to continue";

/// The exception for a library error.
pub fn to_py(e: anyhow::Error) -> PyErr {
    match Kind::of(&e) {
        Kind::Input => match e.downcast_ref::<hfsweep::error::InputError>() {
            Some(input) => from_input(input),
            None => PyValueError::new_err(e.to_string()),
        },
        Kind::Interrupted => PyKeyboardInterrupt::new_err(INTERRUPTED),
        Kind::Failed => PyRuntimeError::new_err(format!("{e:#}")),
    }
}

/// One of the command line's named choices (`--backend`, `--test`), by the
/// name it takes there; `key` names the argument in the message.
pub fn one_of<T: clap::ValueEnum>(key: &str, value: &str) -> PyResult<T> {
    hfsweep::error::one_of(key, value).map_err(|e| from_input(&e))
}

/// An `InputError` that names no place.
pub fn input(message: &str) -> PyErr {
    from_input(&hfsweep::error::InputError::new(message))
}

/// The library's input error as an `InputError`, its message the command
/// line's and its place and names the error's own fields.
pub fn from_input(e: &hfsweep::error::InputError) -> PyErr {
    let err = InputError::new_err(e.to_string());
    Python::attach(|py| {
        let value = err.value(py);
        // Setting an attribute of a fresh exception does not fail.
        let _ = value.setattr("file", e.origin.clone());
        let _ = value.setattr("line", e.line);
        let _ = value.setattr("column", e.column);
        let _ = value.setattr("group", e.group.clone());
        let _ = value.setattr("key", e.key.clone());
    });
    err
}

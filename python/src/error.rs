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

/// The exception for a library error.
pub fn to_py(e: anyhow::Error) -> PyErr {
    match Kind::of(&e) {
        Kind::Input => input(&e.to_string()),
        Kind::Interrupted => PyKeyboardInterrupt::new_err(e.to_string()),
        Kind::Failed => PyRuntimeError::new_err(format!("{e:#}")),
    }
}

/// An `InputError` with its message's place and names as attributes.
pub fn input(message: &str) -> PyErr {
    let err = InputError::new_err(message.to_string());
    let place = Place::of(message);
    Python::attach(|py| {
        let value = err.value(py);
        // Setting an attribute of a fresh exception does not fail.
        let _ = value.setattr("file", place.file);
        let _ = value.setattr("line", place.line);
        let _ = value.setattr("column", place.column);
        let _ = value.setattr("group", named(message, "group `"));
        let _ = value.setattr("key", named(message, "key `"));
    });
    err
}

/// Where a message says it stands: `file:line:column: …`, or `file: …`
/// where its first word is a path.
struct Place {
    file: Option<String>,
    line: Option<u32>,
    column: Option<u32>,
}

impl Place {
    fn of(message: &str) -> Place {
        for (i, _) in message.match_indices(": ") {
            let mut parts = message[..i].rsplitn(3, ':');
            let (Some(column), Some(line), Some(file)) = (parts.next(), parts.next(), parts.next())
            else {
                break;
            };
            if let (Ok(line), Ok(column)) = (line.parse(), column.parse()) {
                return Place {
                    file: Some(file.to_string()),
                    line: Some(line),
                    column: Some(column),
                };
            }
        }
        let file = message
            .split_once(": ")
            .map(|(first, _)| first)
            .filter(|first| !first.contains(' ') && first.contains(['/', '.']));
        Place {
            file: file.map(str::to_string),
            line: None,
            column: None,
        }
    }
}

/// The first name a message gives after `prefix` (``key ` ``), up to its closing backtick.
fn named(message: &str, prefix: &str) -> Option<String> {
    let (_, rest) = message.split_once(prefix)?;
    rest.split_once('`').map(|(name, _)| name.to_string())
}

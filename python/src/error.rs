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
        Kind::Input => input(&e.to_string()),
        Kind::Interrupted => PyKeyboardInterrupt::new_err(INTERRUPTED),
        Kind::Failed => PyRuntimeError::new_err(format!("{e:#}")),
    }
}

/// One of the command line's named choices (`--backend`, `--test`), by the
/// name it takes there; `key` names the argument in the message.
pub fn one_of<T: clap::ValueEnum>(key: &str, value: &str) -> PyResult<T> {
    T::from_str(value, false).map_err(|_| {
        let names: Vec<String> = T::value_variants()
            .iter()
            .filter_map(|v| v.to_possible_value())
            .map(|p| p.get_name().to_string())
            .collect();
        input(&format!(
            "{key}: {value:?} is not allowed (allowed: {})",
            names.join(", ")
        ))
    })
}

/// An `InputError` with its message's place and names as attributes.
pub fn input(message: &str) -> PyErr {
    input_from(message, None)
}

/// `input` for a message about the sweep read from `origin` (a path,
/// `<string>` or `<dict>`), which its message starts with.
pub fn input_from(message: &str, origin: Option<&str>) -> PyErr {
    let err = InputError::new_err(message.to_string());
    let place = Place::of(message, origin);
    let key = named(message, "key `").or_else(|| named(message, "field `"));
    Python::attach(|py| {
        let value = err.value(py);
        // Setting an attribute of a fresh exception does not fail.
        let _ = value.setattr("file", place.file);
        let _ = value.setattr("line", place.line);
        let _ = value.setattr("column", place.column);
        let _ = value.setattr("group", named(message, "group `"));
        let _ = value.setattr("key", key);
    });
    err
}

/// Where a message says it stands: `file:line:column: …`, `file: TOML
/// parse error at line L, column C`, or `file: …`.
struct Place {
    file: Option<String>,
    line: Option<u32>,
    column: Option<u32>,
}

impl Place {
    fn of(message: &str, origin: Option<&str>) -> Place {
        let file = origin
            .filter(|o| message.starts_with(&format!("{o}:")))
            .map(str::to_string)
            .or_else(|| guessed_file(message));
        let rest = match &file {
            Some(f) => &message[f.len()..],
            None => message,
        };
        let (line, column) = line_column(rest).unzip();
        Place { file, line, column }
    }
}

/// A message's place after its file: `:line:column: …`, or a TOML parse
/// error's `at line L, column C`.
fn line_column(rest: &str) -> Option<(u32, u32)> {
    let numbers = |s: &str, sep: &str| -> Option<(u32, u32)> {
        let (l, c) = s.split_once(sep)?;
        let c: String = c.chars().take_while(char::is_ascii_digit).collect();
        Some((l.trim().parse().ok()?, c.parse().ok()?))
    };
    if let Some(after) = rest.strip_prefix(':') {
        if let Some((head, _)) = after.split_once(": ") {
            if let Some(place) = numbers(head, ":") {
                return Some(place);
            }
        }
    }
    let (_, after) = rest.split_once("parse error at line ")?;
    numbers(after, ", column ")
}

/// A message's file where none is known: the text before its first `: `,
/// if it names a file (a path, or a TOML file).
fn guessed_file(message: &str) -> Option<String> {
    let (first, _) = message.split_once(": ")?;
    let first = first.split(':').next().unwrap_or(first);
    (first.contains('/') || first.ends_with(".toml")).then(|| first.to_string())
}

/// The first name a message gives after `prefix` (``key ` ``), up to its closing backtick.
fn named(message: &str, prefix: &str) -> Option<String> {
    let (_, rest) = message.split_once(prefix)?;
    rest.split_once('`').map(|(name, _)| name.to_string())
}

//! A sweep given as a dict, written as the sweep file it stands for: the
//! file's structure, with distributions and ranges as inline tables so
//! that the text reads as a hand-written file does.

use crate::error::from_input;
use hfsweep::error::InputError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::fmt::Write;

/// How deep a sweep's values nest at most (a sweep file's go four deep).
const DEEPEST: usize = 16;

/// The sweep file's text for `spec`.
pub fn to_toml(spec: &Bound<'_, PyDict>) -> PyResult<String> {
    let toml::Value::Table(table) = value(spec.as_any(), "", 0)? else {
        unreachable!("a dict is a table")
    };
    let mut text = String::new();
    write_table(&mut text, "", &table);
    Ok(text)
}

/// A Python value as TOML; `at` is where it stands (`group[1].cross`), for messages.
fn value(v: &Bound<'_, PyAny>, at: &str, depth: usize) -> PyResult<toml::Value> {
    let refuse = |what: String| {
        // The key the value is under, without its places in lists.
        let last = at.rsplit('.').next().unwrap_or(at);
        let key = last.split('[').next().unwrap_or(last);
        from_input(
            &InputError::in_origin("<dict>", format!("key `{key}` (at `{at}`): {what}")).key(key),
        )
    };
    if depth > DEEPEST {
        return Err(refuse(format!(
            "nested more than {DEEPEST} deep (or inside itself); a sweep's values are numbers, strings, booleans, lists and dicts of them"
        )));
    }
    // A bool is an int in Python: test it first.
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return v
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| refuse(format!("{v} is outside TOML's integers (64-bit)")));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut table = toml::Table::new();
        for (key, item) in d.iter() {
            let Ok(key) = key.extract::<String>() else {
                return Err(refuse(format!(
                    "has the key {key}, not a string; a sweep's keys are names"
                )));
            };
            let inside = match at {
                "" => key.clone(),
                _ => format!("{at}.{key}"),
            };
            let item = value(&item, &inside, depth + 1)?;
            table.insert(key, item);
        }
        return Ok(toml::Value::Table(table));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = v.try_iter()?.collect::<PyResult<_>>()?;
        return items
            .iter()
            .enumerate()
            .map(|(i, item)| value(item, &format!("{at}[{i}]"), depth + 1))
            .collect::<PyResult<Vec<_>>>()
            .map(toml::Value::Array);
    }
    // A numpy scalar (np.int64, np.float32, np.bool_) as the Python value
    // it holds, an array as the (nested) list of them: `tolist` gives both.
    let numpy = v.get_type().module().is_ok_and(|m| m == "numpy");
    if numpy && v.hasattr("tolist")? {
        return value(&v.call_method0("tolist")?, at, depth + 1);
    }
    Err(refuse(if v.is_none() {
        "None; leave the key out for its default".into()
    } else {
        format!(
            "a {}; a sweep holds numbers, strings, booleans, lists and dicts",
            v.get_type().name()?
        )
    }))
}

/// A table's plain keys, then its sections: a table that holds tables as
/// `[path]`, a list of tables as `[[path]]` each.
fn write_table(out: &mut String, path: &str, table: &toml::Table) {
    for (k, v) in table.iter().filter(|(_, v)| !is_section(v)) {
        let _ = writeln!(out, "{} = {v}", key(k));
    }
    for (k, v) in table.iter().filter(|(_, v)| is_section(v)) {
        let path = match path {
            "" => key(k),
            _ => format!("{path}.{}", key(k)),
        };
        match v {
            toml::Value::Table(t) => {
                let _ = writeln!(out, "\n[{path}]");
                write_table(out, &path, t);
            }
            toml::Value::Array(items) => {
                for item in items.iter().filter_map(toml::Value::as_table) {
                    let _ = writeln!(out, "\n[[{path}]]");
                    write_table(out, &path, item);
                }
            }
            _ => unreachable!("a section is a table or a list of tables"),
        }
    }
}

/// Whether a value is written as a section: a table that holds tables (a
/// group's `[group.cross]`), or a non-empty list of tables (`[[group]]`).
fn is_section(v: &toml::Value) -> bool {
    match v {
        toml::Value::Table(t) => t.values().any(|v| v.is_table() || is_tables(v)),
        v => is_tables(v),
    }
}

fn is_tables(v: &toml::Value) -> bool {
    v.as_array()
        .is_some_and(|a| !a.is_empty() && a.iter().all(toml::Value::is_table))
}

/// A key as TOML writes it: bare where it can be, else a basic string on
/// one line, its quotes, backslashes and control characters escaped (a key
/// cannot be a multi-line string, which a value with a newline becomes).
fn key(k: &str) -> String {
    let bare = !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if bare {
        return k.to_string();
    }
    let mut quoted = String::from('"');
    for c in k.chars() {
        match c {
            '"' => quoted.push_str("\\\""),
            '\\' => quoted.push_str("\\\\"),
            '\n' => quoted.push_str("\\n"),
            '\t' => quoted.push_str("\\t"),
            '\r' => quoted.push_str("\\r"),
            c if c.is_control() => quoted.push_str(&format!("\\u{:04X}", c as u32)),
            c => quoted.push(c),
        }
    }
    quoted.push('"');
    quoted
}

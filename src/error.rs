//! What went wrong, by kind, and the exit code each kind gives: the command
//! line takes its status from these types, never from a message's words.

use std::fmt;

/// Bad input, refused before any work (exit 2): what to fix, and where it
/// stands where that is known. `Display` prints the place before the
/// message, as the command line shows it: `origin:line:column: message`,
/// `origin: message`, or the message alone.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputError {
    /// What the input came from: a sweep file's path (or `<string>`,
    /// `<dict>`), an output directory, a part, `environment`.
    pub origin: Option<String>,
    /// The line and column of the value in the origin's text, from 1.
    pub line: Option<u32>,
    pub column: Option<u32>,
    /// The sweep group the input belongs to.
    pub group: Option<String>,
    /// The key (a parameter, a sweep or group key) the message is about.
    pub key: Option<String>,
    /// What is wrong and what to do, after the place.
    pub message: String,
    /// Whether the message itself names the line and column (a TOML parse
    /// error's does), so that `Display` shows the origin alone before it.
    placed: bool,
}

impl InputError {
    /// An error that names no place.
    pub fn new(message: impl Into<String>) -> InputError {
        InputError {
            origin: None,
            line: None,
            column: None,
            group: None,
            key: None,
            message: message.into(),
            placed: false,
        }
    }

    /// An error about `origin` as a whole (a file, a directory).
    pub fn in_origin(origin: impl fmt::Display, message: impl Into<String>) -> InputError {
        InputError {
            origin: Some(origin.to_string()),
            ..InputError::new(message)
        }
    }

    /// This error at `line` and `column` of its origin; `placed` where the
    /// message already says so in its own words.
    pub fn at(mut self, line: u32, column: u32, placed: bool) -> InputError {
        (self.line, self.column, self.placed) = (Some(line), Some(column), placed);
        self
    }

    /// This error with its message rewritten by `f` (to say more).
    pub fn map_message(mut self, f: impl FnOnce(&str) -> String) -> InputError {
        self.message = f(&self.message);
        self
    }

    /// This error as one about group `name`.
    pub fn group(mut self, name: impl Into<String>) -> InputError {
        self.group = Some(name.into());
        self
    }

    /// This error as one about key `name`.
    pub fn key(mut self, name: impl Into<String>) -> InputError {
        self.key = Some(name.into());
        self
    }
}

/// One of a named choice's values (`--backend`, `--test`) by the name the
/// command line takes, for callers without its parser; `key` names the
/// argument in the message.
pub fn one_of<T: clap::ValueEnum>(key: &str, value: &str) -> Result<T, InputError> {
    T::from_str(value, false).map_err(|_| {
        let names: Vec<String> = T::value_variants()
            .iter()
            .filter_map(|v| v.to_possible_value())
            .map(|p| p.get_name().to_string())
            .collect();
        InputError::new(format!(
            "{key}: {value:?} is not allowed (allowed: {})",
            names.join(", ")
        ))
    })
}

/// A count `key` given as `n`, where 1 to `most` are allowed.
pub fn count(key: &str, n: i64, most: u32) -> Result<u32, InputError> {
    match u32::try_from(n) {
        Ok(c) if (1..=most).contains(&c) => Ok(c),
        _ => Err(InputError::new(format!(
            "{key}: {n} is out of range (allowed range [1, {most}])"
        ))),
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.origin, self.line, self.column) {
            (Some(o), Some(l), Some(c)) if !self.placed => write!(f, "{o}:{l}:{c}: ")?,
            (Some(o), _, _) => write!(f, "{o}: ")?,
            _ => {}
        }
        f.write_str(&self.message)
    }
}

impl std::error::Error for InputError {}

/// A run stopped by a signal after writing the batch in flight (exit 130,
/// as a shell reports an interrupted command).
#[derive(Debug, thiserror::Error)]
#[error("interrupted; continue with the same command and --resume")]
pub struct Interrupted;

/// How a failure is reported: its exit status, and whether its message is
/// the user's to act on alone (no chain of causes).
pub enum Kind {
    Input,
    Interrupted,
    /// Anything else (a device, the file system): exit 1, with its causes.
    Failed,
}

impl Kind {
    pub fn of(e: &anyhow::Error) -> Kind {
        if e.downcast_ref::<InputError>().is_some() {
            Kind::Input
        } else if e.downcast_ref::<Interrupted>().is_some() {
            Kind::Interrupted
        } else {
            Kind::Failed
        }
    }

    pub fn exit_code(&self) -> u8 {
        match self {
            Kind::Input => 2,
            Kind::Interrupted => 130,
            Kind::Failed => 1,
        }
    }
}

//! What went wrong, by kind, and the exit code each kind gives: the command
//! line takes its status from these types, never from a message's words.

use std::fmt;

/// Bad input: a message that says what to fix (exit 2).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputError(pub String);

impl InputError {
    pub fn new(message: impl Into<String>) -> InputError {
        InputError(message.into())
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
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

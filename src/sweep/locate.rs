//! Where a sweep file's values stand, for messages that name the file,
//! line and column: the file's tables with their places, and how a value
//! is shown.

use crate::error::InputError;
use std::collections::BTreeMap;
use std::fmt;
use toml::Spanned;

/// A table's entries, each with its place in the file.
pub(super) type Entries = BTreeMap<String, Spanned<toml::Value>>;

/// Where a value stands, for messages: `file:line:column`.
pub(super) struct Locator<'a> {
    pub text: &'a str,
    pub origin: &'a str,
}

impl Locator<'_> {
    pub fn at(&self, span: std::ops::Range<usize>, message: impl fmt::Display) -> InputError {
        let before = &self.text[..span.start.min(self.text.len())];
        let line = before.matches('\n').count() + 1;
        let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
        InputError(format!("{}:{line}:{column}: {message}", self.origin))
    }
}

/// A value as the file wrote it, for messages: toml prints a bare date or
/// time as its private table (`{ "$__toml_private_datetime" = … }`).
pub(super) fn shown(value: &toml::Value) -> String {
    match value {
        toml::Value::Datetime(d) => d.to_string(),
        v => v.to_string(),
    }
}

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
        let (line, column) = self.place(span.start);
        InputError::in_origin(self.origin, message.to_string()).at(line, column, false)
    }

    /// An error about `key` of `within`, its message led by where the key is.
    pub fn key_at(
        &self,
        span: std::ops::Range<usize>,
        within: &Within,
        key: &str,
        message: impl fmt::Display,
    ) -> InputError {
        let error = match within {
            Within::Base => self.at(span, format!("[base], key `{key}`: {message}")),
            Within::Group(g) => self
                .at(span, format!("group `{g}`, key `{key}`: {message}"))
                .group(*g),
            Within::Table(g, t) => self
                .at(
                    span,
                    format!("group `{g}`, [group.{t}], key `{key}`: {message}"),
                )
                .group(*g),
        };
        error.key(key)
    }

    /// A TOML parse error, whose message names its own line and column.
    pub fn parse_error(&self, e: &toml::de::Error) -> InputError {
        let error = InputError::in_origin(self.origin, e.to_string());
        match e.span() {
            Some(span) => {
                let (line, column) = self.place(span.start);
                error.at(line, column, true)
            }
            None => error,
        }
    }

    /// The line and column, from 1, of byte `at` of the text.
    fn place(&self, at: usize) -> (u32, u32) {
        let before = &self.text[..at.min(self.text.len())];
        let line = before.matches('\n').count() + 1;
        let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
        (line as u32, column as u32)
    }
}

/// Where a key is written: in `[base]`, in a group, or in one of a group's
/// tables (`tune`, `cross`).
pub(super) enum Within<'a> {
    Base,
    Group(&'a str),
    Table(&'a str, &'static str),
}

/// A value as the file wrote it, for messages: toml prints a bare date or
/// time as its private table (`{ "$__toml_private_datetime" = … }`).
pub(super) fn shown(value: &toml::Value) -> String {
    match value {
        toml::Value::Datetime(d) => d.to_string(),
        v => v.to_string(),
    }
}

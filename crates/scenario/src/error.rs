//! Configuration errors that name the file, line, column, key and reason.

use crate::locate::{self, Doc};
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    pub file: PathBuf,
    /// 1-based line and column (in characters) of the offending key or value, or of the table
    /// a missing key belongs in (0 only when the file could not be read at all).
    pub line: usize,
    pub column: usize,
    /// Dotted key path, e.g. `controller.kd`, capped at `locate::ECHO_MAX` characters a key.
    pub key: String,
    pub reason: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if self.line > 0 {
            write!(f, ":{}:{}", self.line, self.column)?;
        }
        if self.key.is_empty() {
            write!(f, ": {}", self.reason)
        } else {
            write!(f, ": {}: {}", self.key, self.reason)
        }
    }
}

impl std::error::Error for ConfigError {}

/// Turns byte spans into line/column, and keys into spans, for errors about one source file.
#[derive(Clone, Copy)]
pub struct Source<'a> {
    pub file: &'a Path,
    pub text: &'a str,
    /// The parsed document, to locate a key given without a span.
    pub doc: Option<&'a Doc<'a>>,
}

impl Source<'_> {
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        line_col(self.text, offset)
    }

    /// An error at `span`; without one, at the key in the document (or the table it belongs in).
    pub fn error(&self, span: Option<Range<usize>>, key: &str, reason: impl Into<String>) -> ConfigError {
        let span = span.or_else(|| self.doc.map(|d| locate::span_of(d, key)));
        let (line, column) = span.map_or((1, 1), |s| self.line_col(s.start));
        ConfigError {
            file: self.file.to_path_buf(),
            line,
            column,
            key: key.split('.').map(locate::cap).collect::<Vec<_>>().join("."),
            reason: locate::cap_reason(&reason.into()),
        }
    }
}

/// 1-based line and column (in characters) of byte `offset` of `text`.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..locate::floor_boundary(text, offset)];
    let line = before.matches('\n').count() + 1;
    let col = before[before.rfind('\n').map_or(0, |nl| nl + 1)..].chars().count() + 1;
    (line, col)
}

//! Diagnostics: what is wrong with a scene, where (file, line, column, key path) and what was
//! expected.

use std::fmt;
use std::path::PathBuf;

/// Error or warning.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Severity {
    /// The scene cannot run.
    Error,
    /// The scene runs, but probably not as meant.
    Warning,
}

/// A 1-based line and column (column counted in characters).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Location {
    /// Line, from 1.
    pub line: usize,
    /// Column, from 1, in characters.
    pub column: usize,
}

impl Location {
    /// The line and column of byte offset `offset` of `text`.
    pub fn of_offset(text: &str, offset: usize) -> Location {
        let offset = offset.min(text.len());
        let before = &text[..floor_char_boundary(text, offset)];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |p| p + 1);
        let column = before[line_start..].chars().count() + 1;
        Location { line, column }
    }
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// One finding about a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    /// Error or warning.
    pub severity: Severity,
    /// The scene file.
    pub file: PathBuf,
    /// The sweep case it concerns (`None`: the scene as written).
    pub case: Option<String>,
    /// Key path, e.g. `bodies.soil.horizon_ratio` (empty for the whole document).
    pub path: String,
    /// Line and column in the file, where known.
    pub location: Option<Location>,
    /// What is wrong.
    pub message: String,
    /// What was expected, where that is not already in the message.
    pub expected: Option<String>,
}

impl Diagnostic {
    /// True for errors.
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let sev = match self.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        write!(f, "{sev}: {}", self.file.display())?;
        if let Some(l) = self.location {
            write!(f, ":{}:{}", l.line, l.column)?;
        }
        if let Some(c) = &self.case {
            write!(f, " [case {c}]")?;
        }
        if !self.path.is_empty() {
            write!(f, ": {}", self.path)?;
        }
        write!(f, ": {}", self.message)?;
        if let Some(e) = &self.expected {
            write!(f, " (expected {e})")?;
        }
        Ok(())
    }
}

/// A finding before it is placed in the file: key path, message, expectation.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    /// Error or warning.
    pub severity: Severity,
    /// Key path.
    pub path: String,
    /// What is wrong.
    pub message: String,
    /// What was expected.
    pub expected: Option<String>,
}

/// Collects findings with their key paths.
#[derive(Clone, Debug, Default)]
pub struct Findings {
    /// Everything found, in order.
    pub items: Vec<Finding>,
}

impl Findings {
    /// An error at `path`.
    pub fn error(&mut self, path: impl Into<String>, message: impl Into<String>) {
        self.push(Severity::Error, path, message, None);
    }
    /// An error at `path`, with what was expected.
    pub fn expected(
        &mut self,
        path: impl Into<String>,
        message: impl Into<String>,
        expected: impl Into<String>,
    ) {
        self.push(Severity::Error, path, message, Some(expected.into()));
    }
    /// A warning at `path`.
    pub fn warn(&mut self, path: impl Into<String>, message: impl Into<String>) {
        self.push(Severity::Warning, path, message, None);
    }
    fn push(
        &mut self,
        severity: Severity,
        path: impl Into<String>,
        message: impl Into<String>,
        expected: Option<String>,
    ) {
        self.items.push(Finding {
            severity,
            path: path.into(),
            message: message.into(),
            expected,
        });
    }
    /// True if any error was found.
    pub fn has_errors(&self) -> bool {
        self.items.iter().any(|f| f.severity == Severity::Error)
    }
}

/// Errors of reading a scene.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("{}: cannot read the scene file: {source}", file.display())]
    Unreadable {
        /// The file.
        file: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not UTF-8 text.
    #[error("{}:{}:{}: the scene file is not UTF-8 text (expected a UTF-8 TOML file)", file.display(), location.line, location.column)]
    NotUtf8 {
        /// The file.
        file: PathBuf,
        /// Where the first invalid byte is.
        location: Location,
    },
    /// Syntax, schema or validation errors (warnings may be among them).
    #[error("{}", format_diagnostics(diagnostics))]
    Invalid {
        /// All findings, errors and warnings.
        diagnostics: Vec<Diagnostic>,
    },
}

impl SceneError {
    /// The diagnostics of an invalid scene (empty for I/O errors).
    pub fn diagnostics(&self) -> &[Diagnostic] {
        match self {
            SceneError::Invalid { diagnostics } => diagnostics,
            _ => &[],
        }
    }
}

fn format_diagnostics(d: &[Diagnostic]) -> String {
    let mut s = String::new();
    for (k, x) in d.iter().enumerate() {
        if k > 0 {
            s.push('\n');
        }
        s.push_str(&x.to_string());
    }
    s
}

#[cfg(test)]
mod tests {
    use super::Location;

    #[test]
    fn line_and_column_from_offsets() {
        let t = "ab\ncdé\nf";
        assert_eq!(Location::of_offset(t, 0), Location { line: 1, column: 1 });
        assert_eq!(Location::of_offset(t, 3), Location { line: 2, column: 1 });
        // 'é' is two bytes: the 'f' line starts at byte 8.
        assert_eq!(Location::of_offset(t, 8), Location { line: 3, column: 1 });
        assert_eq!(Location::of_offset(t, 5), Location { line: 2, column: 3 });
        // An offset inside a multi-byte character falls back to its start.
        assert_eq!(Location::of_offset(t, 6), Location { line: 2, column: 3 });
        assert_eq!(Location::of_offset(t, 7), Location { line: 2, column: 4 });
    }
}

//! The error of every reader and writer in [`crate::io`]: [`TrialError`], located by file,
//! line and column, with a machine-readable [`ErrorKind`].

use std::fmt;
use std::path::{Path, PathBuf};

/// What kind of problem a [`TrialError`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The file could not be opened, read or written, or a line is not valid UTF-8.
    Io,
    /// The file has no header line at all.
    EmptyFile,
    /// The file has a header but no data rows.
    NoRows,
    /// There is no `t` (or, for OpenSim files, no time/first) column.
    MissingTimeColumn,
    /// A header cell is empty (e.g. a trailing comma in the header).
    EmptyColumnName,
    /// Two columns have the same name.
    DuplicateColumn,
    /// A row has fewer cells than the header.
    TruncatedRow,
    /// A row has more cells than the header.
    TooManyCells,
    /// A cell is not a number (and not `NaN`/`nan`/empty).
    NonNumeric,
    /// A time cell is NaN, empty or infinite.
    NonFiniteTime,
    /// A data cell is `inf`/`-inf` where only finite numbers or NaN are allowed.
    InfiniteValue,
    /// A time stamp is not strictly after the previous one (only from the explicit checks
    /// [`Trial::require_monotonic_time`]; reading tolerates it).
    NonMonotonicTime,
    /// A column that the caller requires is not in the file.
    MissingColumn,
    /// Only part of a block of columns exists (e.g. `imu_1.gyr_x` without `imu_1.gyr_y`).
    PartialBlock,
    /// A flag column holds a value other than 0 or 1.
    NotAFlag,
    /// An in-memory table given to a writer or constructor is inconsistent (lengths, names).
    InvalidTable,
    /// An OpenSim header is malformed (no `endheader`, bad `version=`/`inDegrees=`/counts).
    BadHeader,
    /// The number of rows or columns does not match the header's `nRows=`/`nColumns=`.
    CountMismatch,
    /// The file, or one of its lines, is over the reader's limit, or the path is not a
    /// regular file or a pipe (a directory, a device).
    TooLarge,
    /// A carriage return inside a line: CR-only (classic Mac) line ends.
    CrLineEnds,
}

/// A located error of the readers and writers in [`crate::io`].
///
/// `Display` prints `path:line:col: message`, with `line` the 1-based line number in the file and
/// `col` the 1-based column (cell) index; the message names the column too. Parts that do not
/// apply are left out (`path:line: message`, `path: message`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialError {
    /// What went wrong, for programs and tests.
    pub kind: ErrorKind,
    /// The file concerned (`<memory>` for in-memory tables).
    pub path: PathBuf,
    /// 1-based line number in the file, when the problem is at a line.
    pub line: Option<usize>,
    /// 1-based column (cell) index, when the problem is in one column.
    pub column: Option<usize>,
    /// Name of the column concerned, when known.
    pub column_name: Option<String>,
    /// Human-readable description (without the location prefix).
    pub message: String,
}

impl TrialError {
    /// A new error without line or column.
    pub fn new(kind: ErrorKind, path: &Path, message: impl Into<String>) -> Self {
        TrialError {
            kind,
            path: path.to_path_buf(),
            line: None,
            column: None,
            column_name: None,
            message: message.into(),
        }
    }

    /// Sets the 1-based line number.
    pub fn at_line(mut self, line: usize) -> Self {
        self.line = Some(line);
        self
    }

    /// Sets the 1-based column index and the column's name.
    pub fn at_column(mut self, index: usize, name: &str) -> Self {
        self.column = Some(index);
        self.column_name = Some(name.to_string());
        self
    }

    /// Names the column concerned (without locating it in the file).
    pub fn naming_column(mut self, name: &str) -> Self {
        self.column_name = Some(name.to_string());
        self
    }

    /// A `kind` error at the 1-based `line` and `column` (named `name`) of `path`.
    pub(crate) fn at_cell(
        kind: ErrorKind,
        path: &Path,
        (line, column): (usize, usize),
        name: &str,
        message: impl Into<String>,
    ) -> Self {
        TrialError::new(kind, path, message)
            .at_line(line)
            .at_column(column, name)
    }

    pub(crate) fn io(path: &Path, what: &str, err: &std::io::Error) -> Self {
        TrialError::new(ErrorKind::Io, path, format!("{what}: {err}"))
    }
}

impl fmt::Display for TrialError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
            if let Some(col) = self.column {
                write!(f, ":{col}")?;
            }
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for TrialError {}

/// Path shown for tables that do not come from a file.
pub(crate) fn memory_path() -> PathBuf {
    PathBuf::from("<memory>")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_format() {
        let e = TrialError::new(ErrorKind::NonNumeric, Path::new("a.csv"), "bad")
            .at_line(3)
            .at_column(2, "x");
        assert_eq!(e.to_string(), "a.csv:3:2: bad");
        let e = TrialError::new(ErrorKind::MissingColumn, Path::new("a.csv"), "missing");
        assert_eq!(e.to_string(), "a.csv: missing");
    }
}

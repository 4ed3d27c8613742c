//! File formats of the host tools.
//!
//! - [`trial`]: the trial CSV of `../shared/data/README.md` (IMU readings, markers, ground truth,
//!   flags), read by name, with per-column NaN counts and strict, located errors; plus a writer of
//!   the same format (simulators use it).
//! - [`estimates`]: the per-sample estimates CSV written by `dynamocap run` (joint angles,
//!   velocities, torques, their standard deviations, and diagnostics columns).
//! - [`opensim`]: OpenSim `.mot` (joint angles, degrees) and `.sto` (joint moments) writer and
//!   reader.
//!
//! All readers and writers in this module report failures as a [`TrialError`]: an error value
//! (never a panic) that names the file, the 1-based line and column where the problem is, and has a
//! machine-readable [`ErrorKind`] for tests and callers. Its `Display` is
//! `path:line:col: message` (parts that are unknown are left out, e.g. `path: message`).
//!
//! The CSV dialect shared by trials and estimates: one header row of unique, non-empty column
//! names; comma separated; one row per sample; every row has exactly as many cells as the header;
//! cells are decimal floating point numbers as accepted by Rust's `f64::from_str` (which is an
//! Eisel-Lemire/fast-float style parser, fast enough that no parsing crate is needed: see
//! `trial::tests::parse_speed_kuka`), or `NaN`/`nan`/an empty cell for a missing value.
//! Surrounding ASCII whitespace, a UTF-8 byte order mark, `\r\n` line ends and blank lines are
//! tolerated.

use std::fmt;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

pub mod estimates;
pub mod opensim;
pub mod staged;
pub mod trial;

pub use estimates::EstimatesTable;
pub use opensim::OpenSimTable;
pub use trial::{ImuColumns, JointTruth, MarkerColumns, TimeProblem, TimeProblemKind, Trial};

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

/// A parsed CSV table of the shared dialect (see the module documentation).
#[derive(Debug, Clone)]
pub(crate) struct CsvTable {
    /// Column names in file order (including `t`).
    pub columns: Vec<String>,
    /// Column-major values, `data[c][row]`.
    pub data: Vec<Vec<f64>>,
    /// NaN cells per column.
    pub nan_counts: Vec<usize>,
    /// 1-based file line number of each row.
    pub row_lines: Vec<usize>,
    /// Index of the `t` column.
    pub t_index: usize,
}

/// Parses one cell: empty or `NaN`/`nan` (any case) is NaN; otherwise `f64::from_str`.
#[inline]
pub(crate) fn parse_cell(cell: &str) -> Option<f64> {
    let s = cell.trim_ascii();
    if s.is_empty() {
        return Some(f64::NAN);
    }
    match s.parse::<f64>() {
        Ok(v) => Some(v),
        Err(_) if s.eq_ignore_ascii_case("nan") => Some(f64::NAN),
        Err(_) => None,
    }
}

/// Quotes a cell for an error message, shortened if very long.
pub(crate) fn quote_cell(cell: &str) -> String {
    let s = cell.trim_ascii();
    if s.chars().count() > 40 {
        let short: String = s.chars().take(40).collect();
        format!("{short:?}...")
    } else {
        format!("{s:?}")
    }
}

/// Reads a CSV table of the shared dialect, streaming the file through a `BufReader`.
///
/// Requires a `t` column with finite values. `allow_infinite` decides whether `inf` cells in other
/// columns are accepted (estimates diagnostics) or an [`ErrorKind::InfiniteValue`] error (trials).
/// The error for a data row of `count` cells where one per label is expected, if any
/// (truncated: names the first missing column; too long). `expected` words the expected
/// width for the message ("the header has 7", "7 labels").
pub(crate) fn row_width_error(
    path: &Path,
    line: usize,
    count: usize,
    labels: &[String],
    expected: &str,
) -> Option<TrialError> {
    let n = labels.len();
    if count < n {
        Some(
            TrialError::new(
                ErrorKind::TruncatedRow,
                path,
                format!(
                    "truncated row: {count} cells, {expected}; first missing column {} {:?}",
                    count + 1,
                    labels[count]
                ),
            )
            .at_line(line)
            .at_column(count + 1, &labels[count]),
        )
    } else if count > n {
        Some(
            TrialError::new(
                ErrorKind::TooManyCells,
                path,
                format!("too many cells: {count}, {expected}"),
            )
            .at_line(line)
            .at_column(n + 1, ""),
        )
    } else {
        None
    }
}

pub(crate) fn read_csv_table(path: &Path, allow_infinite: bool) -> Result<CsvTable, TrialError> {
    let file = std::fs::File::open(path).map_err(|e| TrialError::io(path, "cannot open", &e))?;
    let mut reader = BufReader::with_capacity(1 << 16, file);
    let mut buf = String::with_capacity(4096);
    let mut line_no = 0usize;

    // Header: first non-blank line.
    let header_line = loop {
        buf.clear();
        let n = reader
            .read_line(&mut buf)
            .map_err(|e| TrialError::io(path, "cannot read", &e).at_line(line_no + 1))?;
        if n == 0 {
            return Err(TrialError::new(
                ErrorKind::EmptyFile,
                path,
                "empty file: no header line",
            ));
        }
        line_no += 1;
        let l = buf.trim_end_matches(['\n', '\r']);
        let l = l.strip_prefix('\u{feff}').unwrap_or(l);
        if !l.trim_ascii().is_empty() {
            break l.to_string();
        }
    };
    let header_no = line_no;
    let mut columns: Vec<String> = Vec::new();
    for (i, name) in header_line.split(',').enumerate() {
        let name = name.trim_ascii();
        if name.is_empty() {
            return Err(TrialError::new(
                ErrorKind::EmptyColumnName,
                path,
                format!("column {}: empty column name in the header", i + 1),
            )
            .at_line(header_no)
            .at_column(i + 1, ""));
        }
        if let Some(first) = columns.iter().position(|c| c == name) {
            return Err(TrialError::new(
                ErrorKind::DuplicateColumn,
                path,
                format!(
                    "column {} {name:?}: duplicate column name (also column {})",
                    i + 1,
                    first + 1
                ),
            )
            .at_line(header_no)
            .at_column(i + 1, name));
        }
        columns.push(name.to_string());
    }
    let ncols = columns.len();
    let Some(t_index) = columns.iter().position(|c| c == "t") else {
        return Err(TrialError::new(
            ErrorKind::MissingTimeColumn,
            path,
            "no `t` column in the header",
        )
        .at_line(header_no));
    };

    let mut data: Vec<Vec<f64>> = (0..ncols).map(|_| Vec::with_capacity(4096)).collect();
    let mut nan_counts = vec![0usize; ncols];
    let mut row_lines: Vec<usize> = Vec::with_capacity(4096);

    loop {
        buf.clear();
        let n = reader
            .read_line(&mut buf)
            .map_err(|e| TrialError::io(path, "cannot read", &e).at_line(line_no + 1))?;
        if n == 0 {
            break;
        }
        line_no += 1;
        let l = buf.trim_end_matches(['\n', '\r']);
        if l.trim_ascii().is_empty() {
            continue;
        }
        let mut count = 0usize;
        for (c, cell) in l.split(',').enumerate() {
            count = c + 1;
            if c >= ncols {
                continue; // counted, reported below
            }
            let Some(v) = parse_cell(cell) else {
                return Err(TrialError::new(
                    ErrorKind::NonNumeric,
                    path,
                    format!(
                        "column {} {:?}: non-numeric cell {}",
                        c + 1,
                        columns[c],
                        quote_cell(cell)
                    ),
                )
                .at_line(line_no)
                .at_column(c + 1, &columns[c]));
            };
            if c == t_index {
                if !v.is_finite() {
                    return Err(TrialError::new(
                        ErrorKind::NonFiniteTime,
                        path,
                        format!(
                            "column {} \"t\": time must be finite, found {}",
                            c + 1,
                            quote_cell(cell)
                        ),
                    )
                    .at_line(line_no)
                    .at_column(c + 1, "t"));
                }
            } else if v.is_nan() {
                nan_counts[c] += 1;
            } else if v.is_infinite() && !allow_infinite {
                return Err(TrialError::new(
                    ErrorKind::InfiniteValue,
                    path,
                    format!(
                        "column {} {:?}: infinite value {} (use NaN for a missing value)",
                        c + 1,
                        columns[c],
                        quote_cell(cell)
                    ),
                )
                .at_line(line_no)
                .at_column(c + 1, &columns[c]));
            }
            data[c].push(v);
        }
        if let Some(e) = row_width_error(
            path,
            line_no,
            count,
            &columns,
            &format!("the header has {ncols}"),
        ) {
            return Err(e);
        }
        row_lines.push(line_no);
    }
    if row_lines.is_empty() {
        return Err(TrialError::new(
            ErrorKind::NoRows,
            path,
            "header only: no data rows",
        ));
    }
    Ok(CsvTable {
        columns,
        data,
        nan_counts,
        row_lines,
        t_index,
    })
}

/// Appends `x` in a form that parses back to the identical `f64` (shortest round trip):
/// integers below 2^53 without a fraction (`0`, `1`, `-3`; `-0` keeps its sign), NaN as `NaN`,
/// infinities as `inf`/`-inf`, everything else with Rust's shortest round-trip `{:?}` formatting
/// (`0.1`, `1e-7`).
pub(crate) fn push_exact(out: &mut String, x: f64) {
    use std::fmt::Write as _;
    if x.is_nan() {
        out.push_str("NaN");
    } else if x == 0.0 {
        out.push_str(if x.is_sign_negative() { "-0" } else { "0" });
    } else if x.fract() == 0.0 && x.abs() < 9.007_199_254_740_992e15 {
        let _ = write!(out, "{}", x as i64);
    } else {
        let _ = write!(out, "{x:?}");
    }
}

/// Writes a CSV table (header + column-major data, all columns of equal length) through a
/// `BufWriter`; errors are reported with the path.
pub(crate) fn write_csv_table(
    path: &Path,
    names: &[&str],
    cols: &[&[f64]],
) -> Result<(), TrialError> {
    debug_assert_eq!(names.len(), cols.len());
    let file =
        std::fs::File::create(path).map_err(|e| TrialError::io(path, "cannot create", &e))?;
    let mut w = std::io::BufWriter::with_capacity(1 << 16, file);
    let werr = |e: std::io::Error| TrialError::io(path, "cannot write", &e);
    let mut line = String::with_capacity(4096);
    line.push_str(&names.join(","));
    line.push('\n');
    w.write_all(line.as_bytes()).map_err(werr)?;
    let rows = cols.first().map_or(0, |c| c.len());
    for r in 0..rows {
        line.clear();
        for (c, col) in cols.iter().enumerate() {
            if c > 0 {
                line.push(',');
            }
            push_exact(&mut line, col[r]);
        }
        line.push('\n');
        w.write_all(line.as_bytes()).map_err(werr)?;
    }
    w.flush().map_err(werr)?;
    Ok(())
}

/// Checks a column name for the CSV dialect: non-empty, no comma, no line break, not padded.
pub(crate) fn check_column_name(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("empty column name".into());
    }
    if name.contains([',', '\n', '\r', '\t']) {
        return Err(format!(
            "column name {name:?} contains a comma, tab or line break"
        ));
    }
    if name.trim_ascii() != name {
        return Err(format!(
            "column name {name:?} has leading or trailing whitespace"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_formatting_round_trips() {
        let vals = [
            0.0,
            -0.0,
            1.0,
            -3.0,
            0.1,
            1e-7,
            -2.5e-300,
            f64::MIN_POSITIVE,
            5e-324,
            1.7976931348623157e308,
            9.007_199_254_740_993e15,
            123456789.0,
            std::f64::consts::PI,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for &v in &vals {
            let mut s = String::new();
            push_exact(&mut s, v);
            let back = parse_cell(&s).unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{v:?} -> {s}");
        }
        let mut s = String::new();
        push_exact(&mut s, f64::NAN);
        assert_eq!(s, "NaN");
        assert!(parse_cell(&s).unwrap().is_nan());
    }

    #[test]
    fn cells() {
        assert!(parse_cell("").unwrap().is_nan());
        assert!(parse_cell(" nan ").unwrap().is_nan());
        assert!(parse_cell("NaN").unwrap().is_nan());
        assert_eq!(parse_cell(" 1.5e3\r"), Some(1500.0));
        assert_eq!(parse_cell("abc"), None);
        assert_eq!(parse_cell("1,5"), None);
    }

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

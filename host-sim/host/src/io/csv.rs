//! The CSV dialect shared by trials and estimates (see [`crate::io`]): reading, writing
//! and the cell and column-name rules.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;

use dynamocap_codegen::files::{limit_text, open_capped, too_large};

use super::error::{ErrorKind, TrialError};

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

/// Largest CSV file (a trial or estimates): 2 GiB (about 1.6 GiB of values in memory).
pub const CSV_LIMIT: u64 = 2 << 30;
/// Longest line of a CSV file: 1 MiB (a row of 10,000 columns of 100 characters).
pub const CSV_LINE_LIMIT: u64 = 1 << 20;

/// Reads the next line into `buf` (cleared by the caller), at most [`CSV_LINE_LIMIT`]
/// bytes; the bytes read (0 at the end). A longer line is an error, named as CR-only line
/// ends when it holds a carriage return.
fn next_line(
    reader: &mut impl BufRead,
    buf: &mut String,
    path: &Path,
    line_no: usize,
) -> Result<usize, TrialError> {
    let n = reader
        .take(CSV_LINE_LIMIT + 1)
        .read_line(buf)
        .map_err(|e| TrialError::io(path, "cannot read", &e).at_line(line_no + 1))?;
    if n as u64 > CSV_LINE_LIMIT {
        if buf.contains('\r') {
            return Err(cr_line_ends(path, line_no + 1));
        }
        return Err(TrialError::new(
            ErrorKind::TooLarge,
            path,
            format!(
                "line longer than the {} limit of a line (is this a CSV file?)",
                limit_text(CSV_LINE_LIMIT)
            ),
        )
        .at_line(line_no + 1));
    }
    Ok(n)
}

/// The error of a carriage return inside line `line`.
fn cr_line_ends(path: &Path, line: usize) -> TrialError {
    TrialError::new(
        ErrorKind::CrLineEnds,
        path,
        "carriage return (CR) inside a line: the file has CR-only (classic Mac) line ends; \
         convert them to LF or CRLF",
    )
    .at_line(line)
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

/// Checks the names of a header row at `line`: the first empty one, or the first that
/// repeats an earlier one, is an error. `what` words a name in the messages ("column name",
/// "label"), and `empty_where` ends the message of an empty one (" in the header").
pub(crate) fn check_header_names(
    path: &Path,
    line: usize,
    names: &[String],
    what: &str,
    empty_where: &str,
) -> Result<(), TrialError> {
    // first column of each name: a linear pass (a 1 MiB header holds 100,000 names, which a
    // search of the earlier names for each took 20 s over)
    let mut first = std::collections::HashMap::with_capacity(names.len());
    for (i, name) in names.iter().enumerate() {
        if name.is_empty() {
            return Err(TrialError::at_cell(
                ErrorKind::EmptyColumnName,
                path,
                (line, i + 1),
                "",
                format!("column {}: empty {what}{empty_where}", i + 1),
            ));
        }
        if let Some(&first) = first.get(name.as_str()) {
            return Err(TrialError::at_cell(
                ErrorKind::DuplicateColumn,
                path,
                (line, i + 1),
                name,
                format!(
                    "column {} {name:?}: duplicate {what} (also column {})",
                    i + 1,
                    first + 1
                ),
            ));
        }
        first.insert(name.as_str(), i);
    }
    Ok(())
}

/// The error for `cell` at `line` of the 0-based column `c` (named `name`), which is not a
/// number.
pub(crate) fn non_numeric_cell(
    path: &Path,
    line: usize,
    c: usize,
    name: &str,
    cell: &str,
) -> TrialError {
    TrialError::at_cell(
        ErrorKind::NonNumeric,
        path,
        (line, c + 1),
        name,
        format!(
            "column {} {name:?}: non-numeric cell {}",
            c + 1,
            quote_cell(cell)
        ),
    )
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
        Some(TrialError::at_cell(
            ErrorKind::TruncatedRow,
            path,
            (line, count + 1),
            &labels[count],
            format!(
                "truncated row: {count} cells, {expected}; first missing column {} {:?}",
                count + 1,
                labels[count]
            ),
        ))
    } else if count > n {
        Some(TrialError::at_cell(
            ErrorKind::TooManyCells,
            path,
            (line, n + 1),
            "",
            format!("too many cells: {count}, {expected}"),
        ))
    } else {
        None
    }
}
/// Reads a CSV table of the shared dialect, streaming the file through a `BufReader`: a
/// regular file (or a pipe) of at most [`CSV_LIMIT`] bytes and lines of at most
/// [`CSV_LINE_LIMIT`] bytes, else a [`ErrorKind::TooLarge`] error saying the limit.
///
/// Requires a `t` column with finite values. `allow_infinite` decides whether `inf` cells in other
/// columns are accepted (estimates diagnostics) or an [`ErrorKind::InfiniteValue`] error (trials).
pub(crate) fn read_csv_table(path: &Path, allow_infinite: bool) -> Result<CsvTable, TrialError> {
    let what = if allow_infinite {
        "estimates file"
    } else {
        "trial file"
    };
    let file = open_capped(path, CSV_LIMIT, what).map_err(|e| {
        let kind = if e.starts_with("the ") {
            ErrorKind::TooLarge
        } else {
            ErrorKind::Io
        };
        TrialError::new(kind, path, format!("cannot open: {e}"))
    })?;
    let mut reader = BufReader::with_capacity(1 << 16, file.take(CSV_LIMIT + 1));
    let mut total = 0u64;
    let mut buf = String::with_capacity(4096);
    let mut line_no = 0usize;

    // Header: first non-blank line.
    let header_line = loop {
        buf.clear();
        let n = next_line(&mut reader, &mut buf, path, line_no)?;
        total += n as u64;
        if n == 0 {
            return Err(TrialError::new(
                ErrorKind::EmptyFile,
                path,
                "empty file: no header line",
            ));
        }
        line_no += 1;
        let l = buf.trim_end_matches(['\n', '\r']);
        if l.contains('\r') {
            return Err(cr_line_ends(path, line_no));
        }
        let l = l.strip_prefix('\u{feff}').unwrap_or(l);
        if !l.trim_ascii().is_empty() {
            break l.to_string();
        }
    };
    let header_no = line_no;
    let columns: Vec<String> = header_line
        .split(',')
        .map(|name| name.trim_ascii().to_string())
        .collect();
    check_header_names(path, header_no, &columns, "column name", " in the header")?;
    let ncols = columns.len();
    let Some(t_index) = columns.iter().position(|c| c == "t") else {
        return Err(TrialError::new(
            ErrorKind::MissingTimeColumn,
            path,
            "no `t` column in the header",
        )
        .at_line(header_no));
    };

    // room for 4096 rows, or 1 Mi values in all on a wide table (100,000 columns reserved
    // 3 GiB before)
    let rows = ((1usize << 20) / ncols).clamp(1, 4096);
    let mut data: Vec<Vec<f64>> = (0..ncols).map(|_| Vec::with_capacity(rows)).collect();
    let mut nan_counts = vec![0usize; ncols];
    let mut row_lines: Vec<usize> = Vec::with_capacity(4096);

    loop {
        buf.clear();
        let n = next_line(&mut reader, &mut buf, path, line_no)?;
        total += n as u64;
        if n == 0 {
            break;
        }
        line_no += 1;
        let l = buf.trim_end_matches(['\n', '\r']);
        if l.contains('\r') {
            return Err(cr_line_ends(path, line_no));
        }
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
                return Err(non_numeric_cell(path, line_no, c, &columns[c], cell));
            };
            if c == t_index {
                if !v.is_finite() {
                    return Err(TrialError::at_cell(
                        ErrorKind::NonFiniteTime,
                        path,
                        (line_no, c + 1),
                        "t",
                        format!(
                            "column {} \"t\": time must be finite, found {}",
                            c + 1,
                            quote_cell(cell)
                        ),
                    ));
                }
            } else if v.is_nan() {
                nan_counts[c] += 1;
            } else if v.is_infinite() && !allow_infinite {
                return Err(TrialError::at_cell(
                    ErrorKind::InfiniteValue,
                    path,
                    (line_no, c + 1),
                    &columns[c],
                    format!(
                        "column {} {:?}: infinite value {} (use NaN for a missing value)",
                        c + 1,
                        columns[c],
                        quote_cell(cell)
                    ),
                ));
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
    if total > CSV_LIMIT {
        return Err(TrialError::new(
            ErrorKind::TooLarge,
            path,
            too_large(what, CSV_LIMIT),
        ));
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

    /// Found by reasoning over the CSV fuzz target's inputs (its cases are too short to
    /// show it): a header of 100,000 names, which the line limit allows, took 20 s in the
    /// duplicate check (each name compared with every earlier one). Now a linear pass.
    #[test]
    fn a_wide_header_is_checked_in_linear_time() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("wide.csv");
        let n = 100_000;
        let mut names: Vec<String> = (0..n).map(|i| format!("c{i:06}")).collect();
        names[0] = "t".into();
        let row = vec!["0"; n].join(",");
        std::fs::write(&p, format!("{}\n{row}\n", names.join(","))).unwrap();
        let start = std::time::Instant::now();
        let table = read_csv_table(&p, false).unwrap();
        assert_eq!(table.columns.len(), n);
        names[n - 1] = "c000007".into();
        std::fs::write(&p, format!("{}\n{row}\n", names.join(","))).unwrap();
        let e = read_csv_table(&p, false).unwrap_err();
        assert_eq!(e.kind, ErrorKind::DuplicateColumn);
        assert!(e.message.contains("also column 8"), "{}", e.message);
        let s = start.elapsed().as_secs_f64();
        assert!(s < 5.0, "two reads of a 100,000-column file took {s:.1} s");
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
}

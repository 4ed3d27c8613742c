//! OpenSim `.mot` / `.sto` storage files: writer and reader.
//!
//! Layout (see `../shared/docs/survey.md`, section 4):
//!
//! ```text
//! Coordinates                 <- name line (optional when reading)
//! version=1
//! nRows=3
//! nColumns=3                  <- includes the time column
//! inDegrees=yes               <- absent in old files: then radians
//! endheader
//! time    joint_1 joint_2     <- labels, separated by tabs
//! 0       1.5     -3          <- values, separated by tabs
//! ```
//!
//! What we write:
//! - joint angles: `.mot`, name line `Coordinates` (as OpenSim's inverse kinematics writes),
//!   `inDegrees=yes`, columns named by the joints (an `.osim` model's coordinate names),
//!   rotational coordinates in degrees and translational ones in metres, as OpenSim reads
//!   them ([`OpenSimTable::joint_angles`], [`write_mot_angles`]);
//! - joint torques: `.sto`, name line `Inverse Dynamics Generalized Forces`, `inDegrees=no`,
//!   columns `<joint>_moment` in N m, which is how OpenSim's inverse dynamics tool names the
//!   generalized force of a rotational coordinate, and `<joint>_force` in N for a
//!   translational one ([`OpenSimTable::joint_moments`], [`write_sto_moments`]).
//!
//! Values are written with 10 significant digits (`%.10g` style). The reader accepts
//! `version=1` and `version=3` headers (OpenSense's `DataRate=`, `DataType=`,
//! `OpenSimVersion=` lines are kept in [`OpenSimTable::header`]), files with and without the
//! name line and `inDegrees` (default: radians), and tab- or whitespace-separated rows.
//! Quaternion cells (`w,x,y,z`) of OpenSense orientation files are not supported (reported as
//! non-numeric cells).

use std::io::Write;
use std::path::Path;

use super::csv::{check_header_names, non_numeric_cell, parse_cell, row_width_error};
use super::error::{ErrorKind, TrialError};
use super::estimates::EstimatesTable;

/// Name line of the joint-angle `.mot` files we write.
pub const MOT_NAME: &str = "Coordinates";
/// Name line of the joint-moment `.sto` files we write.
pub const STO_MOMENTS_NAME: &str = "Inverse Dynamics Generalized Forces";
/// Suffix of a rotational coordinate's generalized force column in OpenSim's ID output.
pub const MOMENT_SUFFIX: &str = "_moment";
/// Suffix of a translational coordinate's generalized force column in OpenSim's ID output.
pub const FORCE_SUFFIX: &str = "_force";

/// An OpenSim storage table: header, a time (first) column and data columns.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct OpenSimTable {
    /// The name line (first header line without `=`), if any.
    pub name: Option<String>,
    /// `version=` (we write 1 when `None`).
    pub version: Option<u32>,
    /// `inDegrees=`: `Some(true)` for `yes`, `Some(false)` for `no`, `None` if absent (radians).
    pub in_degrees: Option<bool>,
    /// Other `key=value` header lines, in order (e.g. `DataRate`, `DataType`,
    /// `OpenSimVersion`). `nRows`/`nColumns` are not kept here: they are derived when writing.
    pub header: Vec<(String, String)>,
    /// Label of the first column (usually `time`).
    pub time_label: String,
    /// Values of the first column.
    pub time: Vec<f64>,
    /// Labels of the data columns (after the first).
    pub labels: Vec<String>,
    /// Data columns, `columns[i][row]`, one per label.
    pub columns: Vec<Vec<f64>>,
}

impl OpenSimTable {
    /// Joint angles of `table` as a `.mot` table: `inDegrees=yes`, one column per joint named
    /// after it, in degrees, or in metres where `translational[joint]` (a prismatic joint;
    /// joints past its end are rotational).
    pub fn joint_angles(table: &EstimatesTable, translational: &[bool]) -> Self {
        OpenSimTable {
            name: Some(MOT_NAME.into()),
            version: Some(1),
            in_degrees: Some(true),
            header: Vec::new(),
            time_label: "time".into(),
            time: table.t.clone(),
            labels: table.joint_names.clone(),
            columns: table
                .q
                .iter()
                .enumerate()
                .map(|(j, c)| match translational.get(j) {
                    Some(true) => c.clone(),
                    _ => c.iter().map(|v| v.to_degrees()).collect(),
                })
                .collect(),
        }
    }

    /// Joint torques of `table` as a `.sto` table: `inDegrees=no`, columns `<joint>_moment`
    /// (N m), or `<joint>_force` (N) where `translational[joint]`.
    pub fn joint_moments(table: &EstimatesTable, translational: &[bool]) -> Self {
        OpenSimTable {
            name: Some(STO_MOMENTS_NAME.into()),
            version: Some(1),
            in_degrees: Some(false),
            header: Vec::new(),
            time_label: "time".into(),
            time: table.t.clone(),
            labels: table
                .joint_names
                .iter()
                .enumerate()
                .map(|(k, j)| match translational.get(k) {
                    Some(true) => format!("{j}{FORCE_SUFFIX}"),
                    _ => format!("{j}{MOMENT_SUFFIX}"),
                })
                .collect(),
            columns: table.tau.clone(),
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// Whether angles are in degrees (`inDegrees=yes`); absent means radians.
    pub fn is_degrees(&self) -> bool {
        self.in_degrees.unwrap_or(false)
    }

    /// The column labelled `label` (the time label gives the time column).
    pub fn column(&self, label: &str) -> Option<&[f64]> {
        if label == self.time_label {
            return Some(&self.time);
        }
        self.labels
            .iter()
            .position(|l| l == label)
            .map(|i| self.columns[i].as_slice())
    }

    /// An angle column in radians, converting from degrees if the file is `inDegrees=yes`.
    pub fn column_radians(&self, label: &str) -> Option<Vec<f64>> {
        let c = self.column(label)?;
        Some(if self.is_degrees() {
            c.iter().map(|v| v.to_radians()).collect()
        } else {
            c.to_vec()
        })
    }

    fn check(&self, path: &Path) -> Result<(), TrialError> {
        let invalid = |m: String| Err(TrialError::new(ErrorKind::InvalidTable, path, m));
        if self.labels.len() != self.columns.len() {
            return invalid(format!(
                "{} labels but {} columns",
                self.labels.len(),
                self.columns.len()
            ));
        }
        for l in std::iter::once(&self.time_label).chain(&self.labels) {
            if l.is_empty() || l.contains(char::is_whitespace) {
                return invalid(format!("label {l:?} is empty or contains whitespace"));
            }
        }
        for (l, c) in self.labels.iter().zip(&self.columns) {
            if c.len() != self.time.len() {
                return invalid(format!(
                    "column {l:?} has {} values, time has {}",
                    c.len(),
                    self.time.len()
                ));
            }
        }
        if let Some(name) = &self.name {
            if name.contains(['=', '\n', '\r']) || name.trim().is_empty() {
                return invalid(format!("name line {name:?} must be non-empty without '='"));
            }
        }
        for (k, v) in &self.header {
            if k.is_empty() || k.contains(['=', '\n', '\r']) || v.contains(['\n', '\r']) {
                return invalid(format!("bad header entry {k:?}={v:?}"));
            }
        }
        Ok(())
    }

    /// Writes the table (tab separated, 10 significant digits).
    pub fn write(&self, path: impl AsRef<Path>) -> Result<(), TrialError> {
        let path = path.as_ref();
        self.check(path)?;
        let mut s = String::with_capacity(64 + self.time.len() * (self.columns.len() + 1) * 16);
        if let Some(name) = &self.name {
            s.push_str(name);
            s.push('\n');
        }
        s.push_str(&format!("version={}\n", self.version.unwrap_or(1)));
        s.push_str(&format!("nRows={}\n", self.time.len()));
        s.push_str(&format!("nColumns={}\n", self.columns.len() + 1));
        if let Some(d) = self.in_degrees {
            s.push_str(if d {
                "inDegrees=yes\n"
            } else {
                "inDegrees=no\n"
            });
        }
        for (k, v) in &self.header {
            s.push_str(&format!("{k}={v}\n"));
        }
        s.push_str("endheader\n");
        s.push_str(&self.time_label);
        for l in &self.labels {
            s.push('\t');
            s.push_str(l);
        }
        s.push('\n');
        for r in 0..self.time.len() {
            push_g10(&mut s, self.time[r]);
            for c in &self.columns {
                s.push('\t');
                push_g10(&mut s, c[r]);
            }
            s.push('\n');
        }
        let mut f =
            std::fs::File::create(path).map_err(|e| TrialError::io(path, "cannot create", &e))?;
        f.write_all(s.as_bytes())
            .and_then(|_| f.flush())
            .map_err(|e| TrialError::io(path, "cannot write", &e))
    }

    /// Reads a `.mot`/`.sto` file (see the module documentation for what is accepted).
    ///
    /// Errors: [`ErrorKind::BadHeader`] (no `endheader`, unparsable `version`/`inDegrees`/
    /// `nRows`/`nColumns`), [`ErrorKind::MissingTimeColumn`] (no label row),
    /// [`ErrorKind::DuplicateColumn`], [`ErrorKind::TruncatedRow`], [`ErrorKind::TooManyCells`],
    /// [`ErrorKind::NonNumeric`], [`ErrorKind::CountMismatch`] (`nRows`/`nColumns` disagree
    /// with the data), each with its line (and column).
    pub fn read(path: impl AsRef<Path>) -> Result<Self, TrialError> {
        let path = path.as_ref();
        let text =
            dynamocap_codegen::files::read_text_capped(path, super::CSV_LIMIT, "OpenSim file")
                .map_err(|e| TrialError::new(ErrorKind::Io, path, format!("cannot read: {e}")))?;
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
        let mut out = OpenSimTable::default();
        let mut n_rows: Option<(usize, usize)> = None; // (value, line)
        let mut n_cols: Option<(usize, usize)> = None;
        let bad = |line: usize, m: String| {
            Err(TrialError::new(ErrorKind::BadHeader, path, m).at_line(line))
        };
        let mismatch = |line: usize, m: String| {
            Err(TrialError::new(ErrorKind::CountMismatch, path, m).at_line(line))
        };
        let mut first = true;
        let mut ended = false;
        for (no, raw) in lines.by_ref() {
            let l = raw.trim();
            let l = if first {
                l.strip_prefix('\u{feff}').unwrap_or(l)
            } else {
                l
            };
            if l.eq_ignore_ascii_case("endheader") {
                ended = true;
                break;
            }
            match l.split_once('=') {
                None => {
                    if first && !l.is_empty() {
                        out.name = Some(l.to_string());
                    }
                    // Other lines without '=' (blank, comments) are ignored.
                }
                Some((k, v)) => {
                    let (k, v) = (k.trim(), v.trim());
                    match k.to_ascii_lowercase().as_str() {
                        "version" => match v.parse() {
                            Ok(x) => out.version = Some(x),
                            Err(_) => return bad(no, format!("bad version={v:?}")),
                        },
                        "indegrees" => match v.to_ascii_lowercase().as_str() {
                            "yes" | "true" => out.in_degrees = Some(true),
                            "no" | "false" => out.in_degrees = Some(false),
                            _ => return bad(no, format!("bad inDegrees={v:?} (yes or no)")),
                        },
                        "nrows" | "datarows" => match v.parse() {
                            Ok(x) => n_rows = Some((x, no)),
                            Err(_) => return bad(no, format!("bad {k}={v:?}")),
                        },
                        "ncolumns" | "datacolumns" => match v.parse() {
                            Ok(x) => n_cols = Some((x, no)),
                            Err(_) => return bad(no, format!("bad {k}={v:?}")),
                        },
                        _ => out.header.push((k.to_string(), v.to_string())),
                    }
                }
            }
            first = false;
        }
        if !ended {
            return Err(TrialError::new(
                ErrorKind::BadHeader,
                path,
                "no `endheader` line",
            ));
        }
        // Label row: first non-blank line after endheader.
        let Some((label_no, label_line)) = lines.by_ref().find(|(_, l)| !l.trim().is_empty())
        else {
            return Err(TrialError::new(
                ErrorKind::MissingTimeColumn,
                path,
                "no column label row after `endheader`",
            ));
        };
        let labels: Vec<String> = split_row(label_line).map(str::to_string).collect();
        check_header_names(path, label_no, &labels, "label", "")?;
        let ncols = labels.len();
        if let Some((n, no)) = n_cols {
            if n != ncols {
                return mismatch(
                    no,
                    format!("nColumns={n} but the label row on line {label_no} has {ncols} labels"),
                );
            }
        }
        let mut data: Vec<Vec<f64>> = vec![Vec::new(); ncols];
        for (no, line) in lines {
            if line.trim().is_empty() {
                continue;
            }
            let mut count = 0;
            for (c, cell) in split_row(line).enumerate() {
                count = c + 1;
                if c >= ncols {
                    continue;
                }
                let Some(v) = parse_cell(cell) else {
                    return Err(non_numeric_cell(path, no, c, &labels[c], cell));
                };
                data[c].push(v);
            }
            if let Some(e) = row_width_error(path, no, count, &labels, &format!("{ncols} labels")) {
                return Err(e);
            }
        }
        let rows = data.first().map_or(0, Vec::len);
        if let Some((n, no)) = n_rows {
            if n != rows {
                return mismatch(no, format!("nRows={n} but the file has {rows} data rows"));
            }
        }
        let mut labels = labels.into_iter();
        let mut data = data.into_iter();
        out.time_label = labels.next().unwrap_or_default();
        out.time = data.next().unwrap_or_default();
        out.labels = labels.collect();
        out.columns = data.collect();
        Ok(out)
    }
}

/// Splits a row on tabs if it has any (cells trimmed), else on runs of whitespace.
fn split_row(line: &str) -> Box<dyn Iterator<Item = &str> + '_> {
    let line = line.trim_end_matches(['\r', '\n']);
    if line.contains('\t') {
        Box::new(line.split('\t').map(str::trim))
    } else {
        Box::new(line.split_whitespace())
    }
}

/// Appends `x` with 10 significant digits, like C's `%.10g` (trailing zeros removed).
pub(crate) fn push_g10(out: &mut String, x: f64) {
    const SIG: i32 = 10;
    if x.is_nan() {
        out.push_str("NaN");
        return;
    }
    if x.is_infinite() {
        out.push_str(if x > 0.0 { "inf" } else { "-inf" });
        return;
    }
    if x == 0.0 {
        out.push('0');
        return;
    }
    // Exponent after rounding to SIG digits, read off the scientific formatting.
    let sci = format!("{:.*e}", (SIG - 1) as usize, x);
    let (mant, exp) = sci.split_once('e').unwrap_or((&sci, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    if (-5..SIG).contains(&exp) {
        let decimals = (SIG - 1 - exp).max(0) as usize;
        let fixed = format!("{x:.decimals$}");
        out.push_str(trim_zeros(&fixed));
    } else {
        out.push_str(trim_zeros(mant));
        out.push('e');
        out.push_str(&exp.to_string());
    }
}

fn trim_zeros(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

/// Writes the joint angles of `table` to a `.mot` file (`inDegrees=yes`: degrees, except
/// where `translational`, which is written as is: metres, or a coordinate OpenSim does not
/// convert).
pub fn write_mot_angles(
    path: impl AsRef<Path>,
    table: &EstimatesTable,
    translational: &[bool],
) -> Result<(), TrialError> {
    write_validated(path.as_ref(), table, |t| {
        OpenSimTable::joint_angles(t, translational)
    })
}

/// Writes the joint torques of `table` to a `.sto` file (`<joint>_moment` columns, N m, or
/// `<joint>_force`, N, where `translational`; `inDegrees=no`).
pub fn write_sto_moments(
    path: impl AsRef<Path>,
    table: &EstimatesTable,
    translational: &[bool],
) -> Result<(), TrialError> {
    write_validated(path.as_ref(), table, |t| {
        OpenSimTable::joint_moments(t, translational)
    })
}

/// Writes `storage(table)` to `path` once `table` is valid (an invalid one is an error
/// naming `path`, and nothing is written).
fn write_validated(
    path: &Path,
    table: &EstimatesTable,
    storage: impl Fn(&EstimatesTable) -> OpenSimTable,
) -> Result<(), TrialError> {
    table.validate().map_err(|e| TrialError {
        path: path.to_path_buf(),
        ..e
    })?;
    storage(table).write(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::estimates::tests::sample_table;
    use crate::testing::write;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-300) || (a.is_nan() && b.is_nan())
    }

    #[test]
    fn g10_format() {
        let f = |x: f64| {
            let mut s = String::new();
            push_g10(&mut s, x);
            s
        };
        assert_eq!(f(0.0), "0");
        assert_eq!(f(1.0), "1");
        assert_eq!(f(-2.5), "-2.5");
        assert_eq!(f(57.29577951308232), "57.29577951");
        assert_eq!(f(0.01), "0.01");
        assert_eq!(f(1.0 / 3.0), "0.3333333333");
        assert_eq!(f(1e-7), "1e-7");
        assert_eq!(f(-1.234567890123e-12), "-1.23456789e-12");
        assert_eq!(f(9999999999.9), "1e10");
        assert_eq!(f(123456789.0), "123456789");
        assert_eq!(f(0.99999999999), "1");
        assert_eq!(f(f64::NAN), "NaN");
        for x in [1e-300, 3.3e200, -0.000123456789012, 55.41, 1e9 + 0.5] {
            let back: f64 = f(x).parse().unwrap();
            assert!(close(back, x), "{x} -> {}", f(x));
        }
    }

    #[test]
    fn translational_coordinates_are_metres_and_forces() {
        let tab = sample_table(4);
        let n = tab.joint_names.len();
        let mut tr = vec![false; n];
        tr[0] = true;
        let a = OpenSimTable::joint_angles(&tab, &tr);
        assert_eq!(a.columns[0], tab.q[0]);
        assert_eq!(a.columns[1][2], tab.q[1][2].to_degrees());
        let m = OpenSimTable::joint_moments(&tab, &tr);
        assert_eq!(m.labels[0], format!("{}{FORCE_SUFFIX}", tab.joint_names[0]));
        assert_eq!(
            m.labels[1],
            format!("{}{MOMENT_SUFFIX}", tab.joint_names[1])
        );
    }

    #[test]
    fn mot_and_sto_round_trip() {
        let tab = sample_table(40);
        let dir = tempfile::tempdir().unwrap();
        let mot = dir.path().join("angles.mot");
        let sto = dir.path().join("moments.sto");
        write_mot_angles(&mot, &tab, &[]).unwrap();
        write_sto_moments(&sto, &tab, &[]).unwrap();

        let text = std::fs::read_to_string(&mot).unwrap();
        let head: Vec<&str> = text.lines().take(7).collect();
        assert_eq!(
            head,
            [
                "Coordinates",
                "version=1",
                "nRows=40",
                "nColumns=3",
                "inDegrees=yes",
                "endheader",
                "time\tjoint_1\tj2"
            ]
        );
        let m = OpenSimTable::read(&mot).unwrap();
        assert_eq!(m.name.as_deref(), Some("Coordinates"));
        assert_eq!((m.version, m.in_degrees), (Some(1), Some(true)));
        assert_eq!(m.labels, ["joint_1", "j2"]);
        for (j, name) in tab.joint_names.iter().enumerate() {
            let rad = m.column_radians(name).unwrap();
            for (a, b) in rad.iter().zip(&tab.q[j]) {
                assert!(close(*a, *b), "{a} vs {b}");
            }
        }
        for (a, b) in m.time.iter().zip(&tab.t) {
            assert!(close(*a, *b));
        }

        let text = std::fs::read_to_string(&sto).unwrap();
        assert!(text.starts_with(
            "Inverse Dynamics Generalized Forces\nversion=1\nnRows=40\nnColumns=3\ninDegrees=no\nendheader\ntime\tjoint_1_moment\tj2_moment\n"
        ));
        let s = OpenSimTable::read(&sto).unwrap();
        assert!(!s.is_degrees());
        for (j, name) in tab.joint_names.iter().enumerate() {
            let c = s.column(&format!("{name}_moment")).unwrap();
            for (a, b) in c.iter().zip(&tab.tau[j]) {
                assert!(close(*a, *b), "{a} vs {b}");
            }
        }
        // Generic write/read is lossless for the header too (up to the 10-digit values).
        let p = dir.path().join("again.sto");
        s.write(&p).unwrap();
        assert_eq!(OpenSimTable::read(&p).unwrap(), s);
    }

    #[test]
    fn reads_header_variants() {
        let dir = tempfile::tempdir().unwrap();
        // version=3 OpenSense-style header without name line and inDegrees, whitespace rows.
        let p = write(
            dir.path(),
            "v3.sto",
            "DataRate=100.000000\nDataType=double\nversion=3\nOpenSimVersion=4.5\nendheader\ntime a b\n0.0 1 2\n0.01   3\t4\n",
        );
        // the second row has a tab, so it is split on tabs: "0.01   3" is one (bad) cell
        let e = OpenSimTable::read(&p).unwrap_err();
        assert_eq!(e.kind, ErrorKind::NonNumeric);
        assert_eq!((e.line, e.column), (Some(8), Some(1)));
        let p = write(
            dir.path(),
            "v3b.sto",
            "DataRate=100.000000\nDataType=double\nversion=3\nOpenSimVersion=4.5\nendheader\ntime a b\n0.0 1 2\n0.01   3  4\n",
        );
        let t = OpenSimTable::read(&p).unwrap();
        assert_eq!(t.name, None);
        assert_eq!(t.version, Some(3));
        assert_eq!(t.in_degrees, None);
        assert!(!t.is_degrees());
        assert_eq!(t.header[0], ("DataRate".into(), "100.000000".into()));
        assert_eq!(t.column("b"), Some(&[2.0, 4.0][..]));
        assert_eq!(t.column_radians("a"), Some(vec![1.0, 3.0]));
        // Old .mot without inDegrees: radians; name line; tabs; CRLF.
        let p = write(
            dir.path(),
            "old.mot",
            "Coordinates\r\nversion=1\r\nnRows=1\r\nnColumns=2\r\nendheader\r\ntime\tknee\r\n0\t0.5\r\n",
        );
        let t = OpenSimTable::read(&p).unwrap();
        assert_eq!(t.name.as_deref(), Some("Coordinates"));
        assert_eq!(t.column_radians("knee"), Some(vec![0.5]));
    }

    #[test]
    fn read_errors() {
        let dir = tempfile::tempdir().unwrap();
        let cases: &[(&str, ErrorKind, Option<usize>)] = &[
            ("x\nversion=1\n", ErrorKind::BadHeader, None),
            (
                "x\nversion=one\nendheader\ntime\ta\n",
                ErrorKind::BadHeader,
                Some(2),
            ),
            (
                "x\ninDegrees=maybe\nendheader\ntime\ta\n",
                ErrorKind::BadHeader,
                Some(2),
            ),
            ("x\nendheader\n\n", ErrorKind::MissingTimeColumn, None),
            (
                "x\nendheader\ntime\ta\ta\n",
                ErrorKind::DuplicateColumn,
                Some(3),
            ),
            (
                "x\nendheader\ntime\ta\n0\n",
                ErrorKind::TruncatedRow,
                Some(4),
            ),
            (
                "x\nendheader\ntime\ta\n0\t1\t2\n",
                ErrorKind::TooManyCells,
                Some(4),
            ),
            (
                "x\nendheader\ntime\ta\n0\t1,0,0,0\n",
                ErrorKind::NonNumeric,
                Some(4),
            ),
            (
                "x\nnRows=2\nendheader\ntime\ta\n0\t1\n",
                ErrorKind::CountMismatch,
                Some(2),
            ),
            (
                "x\nnColumns=3\nendheader\ntime\ta\n0\t1\n",
                ErrorKind::CountMismatch,
                Some(2),
            ),
        ];
        for (i, (text, kind, line)) in cases.iter().enumerate() {
            let p = write(dir.path(), &format!("e{i}.sto"), text);
            let e = OpenSimTable::read(&p).unwrap_err();
            assert_eq!((e.kind, e.line), (*kind, *line), "case {i}: {e}");
        }
        let e = OpenSimTable::read(dir.path().join("missing.sto")).unwrap_err();
        assert_eq!(e.kind, ErrorKind::Io);
    }

    #[test]
    fn write_errors() {
        let mut t = OpenSimTable::joint_angles(&sample_table(3), &[]);
        t.columns[0].pop();
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(
            t.write(dir.path().join("x.mot")).unwrap_err().kind,
            ErrorKind::InvalidTable
        );
        let mut t = OpenSimTable::joint_angles(&sample_table(3), &[]);
        t.labels[0] = "has space".into();
        assert_eq!(
            t.write(dir.path().join("x.mot")).unwrap_err().kind,
            ErrorKind::InvalidTable
        );
        let mut tab = sample_table(3);
        tab.q.pop();
        assert_eq!(
            write_mot_angles(dir.path().join("y.mot"), &tab, &[])
                .unwrap_err()
                .kind,
            ErrorKind::InvalidTable
        );
    }
}

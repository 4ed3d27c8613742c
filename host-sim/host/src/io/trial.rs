//! Trial CSV reader and writer (format: `../shared/data/README.md`).
//!
//! A trial is one header row of column names `<entity>.<field>` plus a `t` column, and one row
//! per IMU sample. Columns are looked up by name; unknown columns are kept but ignored by the
//! helpers. Missing values (`NaN`, `nan`, empty cells; e.g. occluded markers) are NaN and are
//! counted per column ([`Trial::nan_count`]).
//!
//! ```no_run
//! use crate::io::Trial;
//! # fn main() -> Result<(), crate::io::TrialError> {
//! let trial = Trial::read("../shared/data/kuka_iiwa7/trial_1.csv")?;
//! for problem in trial.check_time() {
//!     eprintln!("warning: {problem}");
//! }
//! let imus = trial.require_imus(&["imu_1", "imu_2"])?;
//! let gyr_x_first = imus[0].gyr[0][0];
//! let joint = trial.joint_truth("joint_1")?; // Some(JointTruth { q, qd, tau, qdd })
//! # let _ = (gyr_x_first, joint); Ok(()) }
//! ```
//!
//! Reading checks the layout strictly (see [`crate::io::ErrorKind`]) but tolerates repeated or
//! backwards time stamps, which the estimator can handle: [`Trial::check_time`] lists them and
//! [`Trial::require_monotonic_time`] turns them into an error, for the caller to decide.

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use super::{
    check_column_name, memory_path, read_csv_table, write_csv_table, ErrorKind, TrialError,
};

/// The field names of an IMU block `<imu>.<field>`: gyroscope (rad/s) then accelerometer (m/s^2).
pub const IMU_FIELDS: [&str; 6] = ["gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z"];
/// The field names of a marker block `<marker>.<field>` (world frame, m).
pub const MARKER_FIELDS: [&str; 3] = ["x", "y", "z"];
/// The required field names of a joint ground-truth block `<joint>.<field>` (rad, rad/s, N m).
pub const JOINT_FIELDS: [&str; 3] = ["q", "qd", "tau"];

/// A recorded or simulated trial: time stamps plus named, column-major data columns.
///
/// Invariants (kept by every constructor): all columns have `t.len()` values, names are unique,
/// non-empty and not `t`, time stamps are finite, data values are finite or NaN.
#[derive(Debug, Clone)]
pub struct Trial {
    path: Option<PathBuf>,
    t: Vec<f64>,
    columns: Vec<String>,
    data: Vec<Vec<f64>>,
    nan_counts: Vec<usize>,
    /// 1-based file line of each row (for in-memory trials: the line it would have when written).
    row_lines: Vec<usize>,
    /// 1-based file column of each data column (for messages).
    file_cols: Vec<usize>,
    /// 1-based file column of `t`.
    t_col: usize,
    index: HashMap<String, usize>,
}

/// The six columns of one IMU, borrowed from a [`Trial`].
#[derive(Debug, Clone, Copy)]
pub struct ImuColumns<'a> {
    /// IMU name (the `<imu>` prefix).
    pub name: &'a str,
    /// Gyroscope x, y, z in the sensor frame, rad/s.
    pub gyr: [&'a [f64]; 3],
    /// Accelerometer (specific force) x, y, z in the sensor frame, m/s^2.
    pub acc: [&'a [f64]; 3],
}

impl ImuColumns<'_> {
    /// Gyroscope reading of sample `k` (panics if `k` is out of range, like slice indexing).
    pub fn gyr_at(&self, k: usize) -> [f64; 3] {
        [self.gyr[0][k], self.gyr[1][k], self.gyr[2][k]]
    }
    /// Accelerometer reading of sample `k` (panics if `k` is out of range, like slice indexing).
    pub fn acc_at(&self, k: usize) -> [f64; 3] {
        [self.acc[0][k], self.acc[1][k], self.acc[2][k]]
    }
    /// Whether any of the six readings of sample `k` is NaN (missing).
    pub fn missing_at(&self, k: usize) -> bool {
        self.gyr
            .iter()
            .chain(self.acc.iter())
            .any(|c| c[k].is_nan())
    }
}

/// The three columns of one optical marker (world frame, m; NaN when occluded).
#[derive(Debug, Clone, Copy)]
pub struct MarkerColumns<'a> {
    /// Marker name.
    pub name: &'a str,
    /// x, y, z.
    pub xyz: [&'a [f64]; 3],
}

impl MarkerColumns<'_> {
    /// Position at sample `k`, `None` if any coordinate is NaN (occluded). Panics if out of range.
    pub fn at(&self, k: usize) -> Option<[f64; 3]> {
        let p = [self.xyz[0][k], self.xyz[1][k], self.xyz[2][k]];
        p.iter().all(|v| !v.is_nan()).then_some(p)
    }
}

/// Ground truth of one joint: angle, velocity, generalized force, and acceleration if present.
#[derive(Debug, Clone, Copy)]
pub struct JointTruth<'a> {
    /// Joint name.
    pub name: &'a str,
    /// Angle, rad.
    pub q: &'a [f64],
    /// Velocity, rad/s.
    pub qd: &'a [f64],
    /// Generalized force (torque on the child link about the joint axis), N m.
    pub tau: &'a [f64],
    /// Acceleration, rad/s^2, where the file has `<joint>.qdd`.
    pub qdd: Option<&'a [f64]>,
}

/// Whether a time stamp repeats or goes back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeProblemKind {
    /// `t[k] == t[k-1]`.
    Repeated,
    /// `t[k] < t[k-1]`.
    Backwards,
}

/// A time stamp that is not strictly after the previous one (from [`Trial::check_time`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeProblem {
    /// Repeated or backwards.
    pub kind: TimeProblemKind,
    /// 0-based index of the offending sample `k` (the later one).
    pub row: usize,
    /// 1-based file line of sample `k`.
    pub line: usize,
    /// 1-based file line of sample `k-1`.
    pub prev_line: usize,
    /// `t[k]`, s.
    pub t: f64,
    /// `t[k-1]`, s.
    pub t_prev: f64,
}

impl fmt::Display for TimeProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = match self.kind {
            TimeProblemKind::Repeated => "repeated time stamp",
            TimeProblemKind::Backwards => "time goes backwards",
        };
        write!(
            f,
            "line {}: {what}: t = {:?} s is not after t = {:?} s on line {}",
            self.line, self.t, self.t_prev, self.prev_line
        )
    }
}

impl Trial {
    /// Reads a trial CSV, streaming it through a buffered reader.
    ///
    /// Errors (each located by file, line and column): unreadable file, empty file, header
    /// only, missing `t`, empty or duplicate column names, truncated rows, rows with too many
    /// cells, non-numeric cells, non-finite time, infinite data values. Repeated or backwards
    /// time stamps are NOT errors here: see [`Trial::check_time`].
    pub fn read(path: impl AsRef<Path>) -> Result<Trial, TrialError> {
        let path = path.as_ref();
        let mut table = read_csv_table(path, false)?;
        let t = std::mem::take(&mut table.data[table.t_index]);
        let mut columns = Vec::with_capacity(table.columns.len() - 1);
        let mut data = Vec::with_capacity(table.columns.len() - 1);
        let mut nan_counts = Vec::with_capacity(table.columns.len() - 1);
        let mut file_cols = Vec::with_capacity(table.columns.len() - 1);
        for (i, ((name, col), nans)) in table
            .columns
            .into_iter()
            .zip(table.data)
            .zip(table.nan_counts)
            .enumerate()
        {
            if i != table.t_index {
                columns.push(name);
                data.push(col);
                nan_counts.push(nans);
                file_cols.push(i + 1);
            }
        }
        let index = columns
            .iter()
            .enumerate()
            .map(|(i, c)| (c.clone(), i))
            .collect();
        Ok(Trial {
            path: Some(path.to_path_buf()),
            t,
            columns,
            data,
            nan_counts,
            row_lines: table.row_lines,
            file_cols,
            t_col: table.t_index + 1,
            index,
        })
    }

    /// Builds a trial in memory (e.g. in a simulator), to be written with [`Trial::write_csv`].
    ///
    /// `columns` are `(name, values)` pairs in output order, without `t`. Errors
    /// ([`ErrorKind::InvalidTable`], [`ErrorKind::DuplicateColumn`],
    /// [`ErrorKind::NonFiniteTime`], [`ErrorKind::InfiniteValue`]) if a column length differs
    /// from `t.len()`, a name is invalid (empty, `t`, contains a comma) or repeated, a time stamp
    /// is not finite, or a value is infinite.
    pub fn from_columns(
        t: Vec<f64>,
        columns: Vec<(String, Vec<f64>)>,
    ) -> Result<Trial, TrialError> {
        let path = memory_path();
        if let Some(k) = t.iter().position(|v| !v.is_finite()) {
            return Err(TrialError::new(
                ErrorKind::NonFiniteTime,
                &path,
                format!("t[{k}] = {:?} is not finite", t[k]),
            )
            .at_line(k + 2)
            .at_column(1, "t"));
        }
        let mut names = Vec::with_capacity(columns.len());
        let mut data = Vec::with_capacity(columns.len());
        let mut nan_counts = Vec::with_capacity(columns.len());
        let mut index = HashMap::with_capacity(columns.len());
        for (i, (name, values)) in columns.into_iter().enumerate() {
            if let Err(msg) = check_column_name(&name) {
                return Err(TrialError::new(ErrorKind::InvalidTable, &path, msg));
            }
            if name == "t" {
                return Err(TrialError::new(
                    ErrorKind::DuplicateColumn,
                    &path,
                    "column \"t\" is given separately",
                ));
            }
            if values.len() != t.len() {
                return Err(TrialError::new(
                    ErrorKind::InvalidTable,
                    &path,
                    format!(
                        "column {name:?} has {} values, t has {}",
                        values.len(),
                        t.len()
                    ),
                ));
            }
            if let Some(k) = values.iter().position(|v| v.is_infinite()) {
                return Err(TrialError::new(
                    ErrorKind::InfiniteValue,
                    &path,
                    format!("column {name:?}: value {k} is infinite"),
                )
                .at_line(k + 2)
                .at_column(i + 2, &name));
            }
            if index.insert(name.clone(), i).is_some() {
                return Err(TrialError::new(
                    ErrorKind::DuplicateColumn,
                    &path,
                    format!("duplicate column name {name:?}"),
                ));
            }
            nan_counts.push(values.iter().filter(|v| v.is_nan()).count());
            names.push(name);
            data.push(values);
        }
        let row_lines = (0..t.len()).map(|k| k + 2).collect();
        let file_cols = (0..names.len()).map(|i| i + 2).collect();
        Ok(Trial {
            path: None,
            t,
            columns: names,
            data,
            nan_counts,
            row_lines,
            file_cols,
            t_col: 1,
            index,
        })
    }

    /// Writes the trial in the same CSV format: `t` first, then the columns in order, values in
    /// shortest round-trip form (reading the file back gives bit-identical values; NaN is
    /// written as `NaN`).
    pub fn write_csv(&self, path: impl AsRef<Path>) -> Result<(), TrialError> {
        let mut names: Vec<&str> = Vec::with_capacity(self.columns.len() + 1);
        let mut cols: Vec<&[f64]> = Vec::with_capacity(self.columns.len() + 1);
        names.push("t");
        cols.push(&self.t);
        for (n, c) in self.columns.iter().zip(&self.data) {
            names.push(n);
            cols.push(c);
        }
        write_csv_table(path.as_ref(), &names, &cols)
    }

    /// The file this trial was read from (`None` for in-memory trials).
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    fn err_path(&self) -> PathBuf {
        self.path.clone().unwrap_or_else(memory_path)
    }

    /// Number of samples (rows).
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether the trial has no samples (never true for a trial read from a file).
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Sample times, s.
    pub fn t(&self) -> &[f64] {
        &self.t
    }

    /// Names of the data columns (all columns except `t`), in file order.
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// Column-major data, `data()[i]` being column `columns()[i]`.
    pub fn data(&self) -> &[Vec<f64>] {
        &self.data
    }

    /// The values of the column `name` (`"t"` gives the time stamps), `None` if absent.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        if name == "t" {
            return Some(&self.t);
        }
        self.index.get(name).map(|&i| self.data[i].as_slice())
    }

    /// Whether the column `name` exists (`"t"` always does).
    pub fn has_column(&self, name: &str) -> bool {
        name == "t" || self.index.contains_key(name)
    }

    /// Number of NaN (missing) cells in column `name`, `None` if the column is absent.
    pub fn nan_count(&self, name: &str) -> Option<usize> {
        if name == "t" {
            return Some(0);
        }
        self.index.get(name).map(|&i| self.nan_counts[i])
    }

    /// `(column, NaN count)` for every data column, in file order.
    pub fn nan_counts(&self) -> impl Iterator<Item = (&str, usize)> + '_ {
        self.columns
            .iter()
            .map(String::as_str)
            .zip(self.nan_counts.iter().copied())
    }

    /// Total number of NaN cells.
    pub fn total_nan_count(&self) -> usize {
        self.nan_counts.iter().sum()
    }

    /// The 1-based file line of sample `row`, `None` if out of range.
    pub fn line_of_row(&self, row: usize) -> Option<usize> {
        self.row_lines.get(row).copied()
    }

    /// Entity prefixes of columns `<prefix>.<field>` with `field` in `fields`, in order of first
    /// appearance.
    fn prefixes_with(&self, fields: &[&str]) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for c in &self.columns {
            if let Some((prefix, field)) = c.rsplit_once('.') {
                if fields.contains(&field) && !out.iter().any(|p| p == prefix) {
                    out.push(prefix.to_string());
                }
            }
        }
        out
    }

    /// Names of the IMUs in the file (prefixes of any `.gyr_*`/`.acc_*` column), in file order.
    pub fn imu_names(&self) -> Vec<String> {
        self.prefixes_with(&IMU_FIELDS)
    }

    /// Names of the markers in the file (prefixes of any `.x`/`.y`/`.z` column), in file order.
    pub fn marker_names(&self) -> Vec<String> {
        self.prefixes_with(&MARKER_FIELDS)
    }

    /// Names of the joints with ground truth (prefixes of any `.q`/`.qd`/`.tau` column).
    pub fn joint_names(&self) -> Vec<String> {
        self.prefixes_with(&JOINT_FIELDS)
    }

    /// Looks up the block `<prefix>.<field>` for all `fields`: `Ok(None)` if none exists,
    /// an [`ErrorKind::PartialBlock`] error naming the missing columns if only some do.
    fn block<const N: usize>(
        &self,
        what: &str,
        prefix: &str,
        fields: [&str; N],
    ) -> Result<Option<[&[f64]; N]>, TrialError> {
        let names = fields.map(|f| format!("{prefix}.{f}"));
        let found = names.each_ref().map(|n| self.column(n));
        if found.iter().all(Option::is_none) {
            return Ok(None);
        }
        let missing: Vec<&str> = names
            .iter()
            .zip(&found)
            .filter(|(_, f)| f.is_none())
            .map(|(n, _)| n.as_str())
            .collect();
        if !missing.is_empty() {
            let first = missing[0];
            return Err(TrialError {
                column_name: Some(first.to_string()),
                ..TrialError::new(
                    ErrorKind::PartialBlock,
                    &self.err_path(),
                    format!(
                        "{what} {prefix:?} is incomplete: missing column{} {}",
                        if missing.len() > 1 { "s" } else { "" },
                        missing.join(", ")
                    ),
                )
            });
        }
        // All present: unwrap_or is never taken.
        Ok(Some(found.map(|f| f.unwrap_or(&[]))))
    }

    /// The six columns of IMU `name`: `Ok(None)` if the file has none of them, an
    /// [`ErrorKind::PartialBlock`] error if it has only some.
    pub fn imu_block(&self, name: &str) -> Result<Option<ImuColumns<'_>>, TrialError> {
        let Some(c) = self.block("IMU", name, IMU_FIELDS)? else {
            return Ok(None);
        };
        let name = self.name_ref(name, "gyr_x");
        Ok(Some(ImuColumns {
            name,
            gyr: [c[0], c[1], c[2]],
            acc: [c[3], c[4], c[5]],
        }))
    }

    /// The borrowed prefix of the existing column `<prefix>.<field>`.
    fn name_ref(&self, prefix: &str, field: &str) -> &str {
        let full = format!("{prefix}.{field}");
        self.index
            .get_key_value(&full)
            .map(|(k, _)| &k[..prefix.len()])
            .unwrap_or("")
    }

    /// The IMUs `names`, in that order; an [`ErrorKind::MissingColumn`] error naming the first
    /// missing column (e.g. `imu_3.gyr_x`) if an IMU is absent, [`ErrorKind::PartialBlock`] if it
    /// is incomplete.
    pub fn require_imus<S: AsRef<str>>(
        &self,
        names: &[S],
    ) -> Result<Vec<ImuColumns<'_>>, TrialError> {
        let mut out = Vec::with_capacity(names.len());
        for name in names {
            let name = name.as_ref();
            match self.imu_block(name)? {
                Some(imu) => out.push(imu),
                None => {
                    let col = format!("{name}.{}", IMU_FIELDS[0]);
                    return Err(TrialError {
                        column_name: Some(col.clone()),
                        ..TrialError::new(
                            ErrorKind::MissingColumn,
                            &self.err_path(),
                            format!(
                                "IMU {name:?} required but column {col:?} (and the rest of its block) is missing; the file has IMUs [{}]",
                                self.imu_names().join(", ")
                            ),
                        )
                    });
                }
            }
        }
        Ok(out)
    }

    /// The x, y, z columns of marker `name`: `Ok(None)` if absent, [`ErrorKind::PartialBlock`]
    /// if incomplete.
    pub fn marker(&self, name: &str) -> Result<Option<MarkerColumns<'_>>, TrialError> {
        let Some(xyz) = self.block("marker", name, MARKER_FIELDS)? else {
            return Ok(None);
        };
        Ok(Some(MarkerColumns {
            name: self.name_ref(name, "x"),
            xyz,
        }))
    }

    /// Ground truth of joint `name` (`.q`, `.qd`, `.tau`, optional `.qdd`): `Ok(None)` if none
    /// of `.q`/`.qd`/`.tau` exists, [`ErrorKind::PartialBlock`] if only some do.
    pub fn joint_truth(&self, name: &str) -> Result<Option<JointTruth<'_>>, TrialError> {
        let Some([q, qd, tau]) = self.block("joint", name, JOINT_FIELDS)? else {
            return Ok(None);
        };
        Ok(Some(JointTruth {
            name: self.name_ref(name, "q"),
            q,
            qd,
            tau,
            qdd: self.column(&format!("{name}.qdd")),
        }))
    }

    /// A 0/1 flag column (e.g. `free_swing`, `ref_edge`, `<imu>.gapfill`) as booleans:
    /// `Ok(None)` if absent, an [`ErrorKind::NotAFlag`] error (line and column of the first bad
    /// cell) if a value is not exactly 0 or 1 (NaN included).
    pub fn flag(&self, name: &str) -> Result<Option<Vec<bool>>, TrialError> {
        let Some(&i) = self.index.get(name) else {
            return Ok(None);
        };
        let col = &self.data[i];
        let mut out = Vec::with_capacity(col.len());
        for (k, &v) in col.iter().enumerate() {
            if v == 0.0 {
                out.push(false);
            } else if v == 1.0 {
                out.push(true);
            } else {
                return Err(TrialError::new(
                    ErrorKind::NotAFlag,
                    &self.err_path(),
                    format!(
                        "column {} {name:?}: flag value {v:?} is neither 0 nor 1",
                        self.file_cols[i]
                    ),
                )
                .at_line(self.row_lines[k])
                .at_column(self.file_cols[i], name));
            }
        }
        Ok(Some(out))
    }

    /// Every time stamp that is not strictly after the previous one, with both file lines.
    /// Empty for a strictly increasing time.
    pub fn check_time(&self) -> Vec<TimeProblem> {
        self.t
            .windows(2)
            .enumerate()
            .filter(|(_, w)| w[1] <= w[0])
            .map(|(i, w)| TimeProblem {
                kind: if w[1] == w[0] {
                    TimeProblemKind::Repeated
                } else {
                    TimeProblemKind::Backwards
                },
                row: i + 1,
                line: self.row_lines[i + 1],
                prev_line: self.row_lines[i],
                t: w[1],
                t_prev: w[0],
            })
            .collect()
    }

    /// [`Trial::check_time`] as a `Result`: an [`ErrorKind::NonMonotonicTime`] error located at
    /// the first offending line (naming the previous line too, and the number of problems).
    pub fn require_monotonic_time(&self) -> Result<(), TrialError> {
        let problems = self.check_time();
        let Some(first) = problems.first() else {
            return Ok(());
        };
        let more = if problems.len() > 1 {
            format!(" ({} such time stamps in all)", problems.len())
        } else {
            String::new()
        };
        let what = match first.kind {
            TimeProblemKind::Repeated => "repeated time stamp",
            TimeProblemKind::Backwards => "time goes backwards",
        };
        Err(TrialError::new(
            ErrorKind::NonMonotonicTime,
            &self.err_path(),
            format!(
                "column {} \"t\": {what}: t = {:?} s is not after t = {:?} s on line {}{more}",
                self.t_col, first.t, first.t_prev, first.prev_line
            ),
        )
        .at_line(first.line)
        .at_column(self.t_col, "t"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{shared_dir, write};

    fn read_str(text: &str) -> (tempfile::TempDir, Result<Trial, TrialError>) {
        let dir = tempfile::tempdir().unwrap();
        let p = write(dir.path(), "trial.csv", text);
        let r = Trial::read(&p);
        (dir, r)
    }

    fn err_of(text: &str) -> TrialError {
        let (_d, r) = read_str(text);
        r.expect_err("expected an error")
    }

    const GOOD: &str = "t,imu_1.gyr_x,imu_1.gyr_y,imu_1.gyr_z,imu_1.acc_x,imu_1.acc_y,imu_1.acc_z,j1.q,j1.qd,j1.tau,m.x,m.y,m.z,free_swing,extra\n\
        0,0.1,0.2,0.3,1,2,9.81,0.5,0,1.5,1,2,3,0,7\n\
        0.01,0.1,0.2,0.3,1,2,9.81,0.5,0,1.5,NaN,nan,,1,7\n";

    #[test]
    fn reads_good_file() {
        let (_d, r) = read_str(GOOD);
        let tr = r.unwrap();
        assert_eq!(tr.len(), 2);
        assert_eq!(tr.t(), &[0.0, 0.01]);
        assert_eq!(tr.column("imu_1.acc_z"), Some(&[9.81, 9.81][..]));
        assert_eq!(tr.column("t"), Some(&[0.0, 0.01][..]));
        assert!(tr.column("nope").is_none());
        assert_eq!(tr.nan_count("m.x"), Some(1));
        assert_eq!(tr.nan_count("m.z"), Some(1));
        assert_eq!(tr.nan_count("imu_1.gyr_x"), Some(0));
        assert_eq!(tr.total_nan_count(), 3);
        assert_eq!(tr.imu_names(), vec!["imu_1"]);
        assert_eq!(tr.marker_names(), vec!["m"]);
        assert_eq!(tr.joint_names(), vec!["j1"]);
        let imu = tr.imu_block("imu_1").unwrap().unwrap();
        assert_eq!(imu.name, "imu_1");
        assert_eq!(imu.gyr_at(1), [0.1, 0.2, 0.3]);
        assert_eq!(imu.acc_at(0), [1.0, 2.0, 9.81]);
        assert!(!imu.missing_at(0));
        assert!(tr.imu_block("imu_2").unwrap().is_none());
        let m = tr.marker("m").unwrap().unwrap();
        assert_eq!(m.at(0), Some([1.0, 2.0, 3.0]));
        assert_eq!(m.at(1), None);
        let j = tr.joint_truth("j1").unwrap().unwrap();
        assert_eq!((j.name, j.q[0], j.tau[1], j.qdd), ("j1", 0.5, 1.5, None));
        assert_eq!(tr.flag("free_swing").unwrap(), Some(vec![false, true]));
        assert_eq!(tr.flag("absent").unwrap(), None);
        assert!(tr.check_time().is_empty());
        tr.require_monotonic_time().unwrap();
        assert_eq!(tr.line_of_row(1), Some(3));
        assert_eq!(tr.require_imus(&["imu_1"]).unwrap().len(), 1);
    }

    #[test]
    fn tolerates_crlf_bom_blank_lines_and_spaces() {
        let (_d, r) = read_str("\u{feff}t, a\r\n\r\n0, 1\r\n\n1 ,2\r\n\n");
        let tr = r.unwrap();
        assert_eq!(tr.t(), &[0.0, 1.0]);
        assert_eq!(tr.column("a"), Some(&[1.0, 2.0][..]));
        assert_eq!(tr.line_of_row(0), Some(3));
        assert_eq!(tr.line_of_row(1), Some(5));
    }

    #[test]
    fn error_missing_file() {
        let e = Trial::read("/nonexistent/dir/trial.csv").unwrap_err();
        assert_eq!(e.kind, ErrorKind::Io);
        assert!(e
            .to_string()
            .starts_with("/nonexistent/dir/trial.csv: cannot open"));
    }

    #[test]
    fn error_empty_and_header_only() {
        assert_eq!(err_of("").kind, ErrorKind::EmptyFile);
        assert_eq!(err_of("\n\n").kind, ErrorKind::EmptyFile);
        let e = err_of("t,a\n");
        assert_eq!(e.kind, ErrorKind::NoRows);
        assert!(
            e.to_string()
                .ends_with("trial.csv: header only: no data rows"),
            "{e}"
        );
    }

    #[test]
    fn error_missing_t() {
        let e = err_of("time,a\n0,1\n");
        assert_eq!(e.kind, ErrorKind::MissingTimeColumn);
        assert_eq!(e.line, Some(1));
    }

    #[test]
    fn error_duplicate_and_empty_names() {
        let e = err_of("t,a,b,a\n0,1,2,3\n");
        assert_eq!(e.kind, ErrorKind::DuplicateColumn);
        assert_eq!((e.line, e.column), (Some(1), Some(4)));
        assert_eq!(e.column_name.as_deref(), Some("a"));
        assert!(
            e.to_string()
                .ends_with(":1:4: column 4 \"a\": duplicate column name (also column 2)"),
            "{e}"
        );
        let e = err_of("t,a,\n0,1,2\n");
        assert_eq!(e.kind, ErrorKind::EmptyColumnName);
        assert_eq!(e.column, Some(3));
    }

    #[test]
    fn error_truncated_row() {
        let e = err_of("t,a,b\n0,1,2\n0.1,1\n");
        assert_eq!(e.kind, ErrorKind::TruncatedRow);
        assert_eq!((e.line, e.column), (Some(3), Some(3)));
        assert_eq!(e.column_name.as_deref(), Some("b"));
        let s = e.to_string();
        assert!(
            s.contains("trial.csv:3:3: truncated row: 2 cells, the header has 3"),
            "{s}"
        );
        assert!(s.contains("\"b\""), "{s}");
    }

    #[test]
    fn error_too_many_cells() {
        let e = err_of("t,a\n0,1\n0.1,1,5\n");
        assert_eq!(e.kind, ErrorKind::TooManyCells);
        assert_eq!((e.line, e.column), (Some(3), Some(3)));
        assert!(e
            .to_string()
            .contains(":3:3: too many cells: 3, the header has 2"));
    }

    #[test]
    fn error_non_numeric() {
        let e = err_of("t,a,b\n0,1,2\n0.1,1,abc\n");
        assert_eq!(e.kind, ErrorKind::NonNumeric);
        assert_eq!((e.line, e.column), (Some(3), Some(3)));
        assert_eq!(
            e.to_string().rsplit_once("trial.csv").unwrap().1,
            ":3:3: column 3 \"b\": non-numeric cell \"abc\""
        );
        let e = err_of("t,a\n0,\"1\"\n");
        assert_eq!(e.kind, ErrorKind::NonNumeric);
        assert!(e.message.contains("\"\\\"1\\\"\""), "{}", e.message);
    }

    #[test]
    fn error_non_finite_time() {
        for cell in ["NaN", "", "inf"] {
            let e = err_of(&format!("a,t\n1,0\n2,{cell}\n"));
            assert_eq!(e.kind, ErrorKind::NonFiniteTime, "{cell:?}");
            assert_eq!((e.line, e.column), (Some(3), Some(2)));
        }
    }

    #[test]
    fn error_infinite_value() {
        let e = err_of("t,a\n0,1\n1,-inf\n");
        assert_eq!(e.kind, ErrorKind::InfiniteValue);
        assert_eq!((e.line, e.column), (Some(3), Some(2)));
    }

    #[test]
    fn time_problems_listed_not_fatal() {
        let (_d, r) = read_str("t,a\n0,1\n0.1,1\n\n0.1,1\n0.05,1\n0.2,1\n");
        let tr = r.unwrap();
        let p = tr.check_time();
        assert_eq!(p.len(), 2);
        assert_eq!(p[0].kind, TimeProblemKind::Repeated);
        assert_eq!((p[0].row, p[0].line, p[0].prev_line), (2, 5, 3));
        assert_eq!(p[1].kind, TimeProblemKind::Backwards);
        assert_eq!((p[1].line, p[1].prev_line), (6, 5));
        assert_eq!(
            p[1].to_string(),
            "line 6: time goes backwards: t = 0.05 s is not after t = 0.1 s on line 5"
        );
        let e = tr.require_monotonic_time().unwrap_err();
        assert_eq!(e.kind, ErrorKind::NonMonotonicTime);
        assert_eq!((e.line, e.column), (Some(5), Some(1)));
        let s = e.to_string();
        assert!(
            s.contains(":5:1: column 1 \"t\": repeated time stamp"),
            "{s}"
        );
        assert!(s.contains("on line 3 (2 such time stamps in all)"), "{s}");
    }

    #[test]
    fn error_partial_blocks_and_missing_imu() {
        let (_d, r) = read_str(
            "t,imu_1.gyr_x,imu_1.gyr_y,imu_1.acc_x,imu_1.acc_y,imu_1.acc_z,m.x,m.y,j.q,j.tau,flag\n\
             0,1,1,1,1,1,1,1,1,1,0\n0.1,1,1,1,1,1,1,1,1,1,0.5\n",
        );
        let tr = r.unwrap();
        let e = tr.imu_block("imu_1").unwrap_err();
        assert_eq!(e.kind, ErrorKind::PartialBlock);
        assert_eq!(e.column_name.as_deref(), Some("imu_1.gyr_z"));
        assert!(e.to_string().contains("missing column imu_1.gyr_z"), "{e}");
        let e = tr.require_imus(&["imu_1"]).unwrap_err();
        assert_eq!(e.kind, ErrorKind::PartialBlock);
        let e = tr.require_imus(&["imu_9"]).unwrap_err();
        assert_eq!(e.kind, ErrorKind::MissingColumn);
        assert_eq!(e.column_name.as_deref(), Some("imu_9.gyr_x"));
        assert!(e.to_string().contains("\"imu_9.gyr_x\""), "{e}");
        let e = tr.marker("m").unwrap_err();
        assert_eq!(e.kind, ErrorKind::PartialBlock);
        assert!(e.message.contains("m.z"));
        let e = tr.joint_truth("j").unwrap_err();
        assert_eq!(e.kind, ErrorKind::PartialBlock);
        assert!(e.message.contains("j.qd"));
        let e = tr.flag("flag").unwrap_err();
        assert_eq!(e.kind, ErrorKind::NotAFlag);
        assert_eq!((e.line, e.column), (Some(3), Some(11)));
        assert!(
            e.to_string()
                .contains(":3:11: column 11 \"flag\": flag value 0.5"),
            "{e}"
        );
    }

    #[test]
    fn write_read_round_trip_bit_exact() {
        let n = 257;
        let t: Vec<f64> = (0..n)
            .map(|k| k as f64 / 128.0 + 1e-9 * (k as f64).sin())
            .collect();
        let mut cols = Vec::new();
        for c in 0..7 {
            let v: Vec<f64> = (0..n)
                .map(|k| {
                    let x = ((k * 7 + c * 13) as f64 * 0.37).sin() * 10f64.powi(c * 40 - 120);
                    if (k + c) % 31 == 0 {
                        f64::NAN
                    } else if k % 17 == 0 {
                        -0.0
                    } else {
                        x
                    }
                })
                .collect();
            cols.push((format!("imu_{c}.gyr_x"), v));
        }
        cols.push(("flag".into(), (0..n).map(|k| (k % 2) as f64).collect()));
        let tr = Trial::from_columns(t, cols).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("rt.csv");
        tr.write_csv(&p).unwrap();
        let back = Trial::read(&p).unwrap();
        assert_eq!(back.columns(), tr.columns());
        assert_eq!(back.len(), tr.len());
        let bits = |v: &[f64]| {
            v.iter()
                .map(|x| if x.is_nan() { u64::MAX } else { x.to_bits() })
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(back.t()), bits(tr.t()));
        for (a, b) in back.data().iter().zip(tr.data()) {
            assert_eq!(bits(a), bits(b));
        }
        assert_eq!(
            back.nan_counts().collect::<Vec<_>>(),
            tr.nan_counts().collect::<Vec<_>>()
        );
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with("t,imu_0.gyr_x,"));
    }

    #[test]
    fn from_columns_errors() {
        let e = Trial::from_columns(vec![0.0, 1.0], vec![("a".into(), vec![1.0])]).unwrap_err();
        assert_eq!(e.kind, ErrorKind::InvalidTable);
        let e = Trial::from_columns(
            vec![0.0],
            vec![("a".into(), vec![1.0]), ("a".into(), vec![1.0])],
        )
        .unwrap_err();
        assert_eq!(e.kind, ErrorKind::DuplicateColumn);
        let e = Trial::from_columns(vec![0.0], vec![("a,b".into(), vec![1.0])]).unwrap_err();
        assert_eq!(e.kind, ErrorKind::InvalidTable);
        let e = Trial::from_columns(vec![f64::NAN], vec![]).unwrap_err();
        assert_eq!(e.kind, ErrorKind::NonFiniteTime);
        let e =
            Trial::from_columns(vec![0.0], vec![("a".into(), vec![f64::INFINITY])]).unwrap_err();
        assert_eq!(e.kind, ErrorKind::InfiniteValue);
    }

    #[test]
    fn real_kuka_trial() {
        let Some(shared) = shared_dir() else { return };
        let p = shared.join("data/kuka_iiwa7/trial_1.csv");
        let tr = Trial::read(&p).unwrap();
        assert_eq!(tr.len(), 5541);
        assert!((tr.t()[5540] - 55.4).abs() < 1e-9);
        let names: Vec<String> = (1..=6).map(|k| format!("imu_{k}")).collect();
        let imus = tr.require_imus(&names).unwrap();
        assert_eq!(imus.len(), 6);
        assert_eq!(tr.imu_names(), names);
        for k in 1..=6 {
            let j = tr.joint_truth(&format!("joint_{k}")).unwrap().unwrap();
            assert_eq!(j.q.len(), 5541);
            assert!(j.qdd.is_none());
        }
        assert_eq!(tr.total_nan_count(), 0);
        assert!(tr.check_time().is_empty());
        // Gravity: the accelerometer norm of a sensor at rest is about 9.81 m/s^2.
        let a = imus[0].acc_at(0);
        let norm = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        assert!((norm - 9.81).abs() < 0.3, "{norm}");
    }

    #[test]
    fn real_pendulum_trial() {
        let Some(shared) = shared_dir() else { return };
        let p = shared.join("data/pendulum3/trial_1.csv");
        let tr = Trial::read(&p).unwrap();
        assert_eq!(tr.len(), 1023);
        assert_eq!(
            tr.imu_names(),
            ["imu_upper", "imu_middle", "imu_lower", "imu_static"]
        );
        tr.require_imus(&["imu_upper", "imu_middle", "imu_lower"])
            .unwrap();
        assert_eq!(tr.joint_names(), ["j1", "j2", "j3"]);
        let j = tr.joint_truth("j2").unwrap().unwrap();
        assert!(j.qdd.is_some());
        let free = tr.flag("free_swing").unwrap().unwrap();
        let edge = tr.flag("ref_edge").unwrap().unwrap();
        assert!(free.iter().any(|&b| b) && free.iter().any(|&b| !b));
        assert!(edge.iter().any(|&b| b));
        for imu in ["imu_upper", "imu_middle", "imu_lower", "imu_static"] {
            tr.flag(&format!("{imu}.gapfill")).unwrap().unwrap();
        }
        // Marker cells are NaN where occluded: counted, and NaN only in marker columns.
        assert!(tr.total_nan_count() > 0);
        let markers = tr.marker_names();
        assert!(markers.len() >= 10, "{markers:?}");
        for (col, n) in tr.nan_counts() {
            if n > 0 {
                let prefix = col.rsplit_once('.').map(|p| p.0).unwrap_or("");
                assert!(markers.iter().any(|m| m == prefix), "NaN in {col}");
            }
        }
        for m in &markers {
            tr.marker(m).unwrap().unwrap();
        }
        // Also every simulated trial parses.
        let sim = shared.join("sim");
        let mut n = 0;
        for entry in std::fs::read_dir(&sim).unwrap() {
            let p = entry.unwrap().path();
            if p.extension().is_some_and(|e| e == "csv") {
                let tr = Trial::read(&p).unwrap_or_else(|e| panic!("{e}"));
                assert!(!tr.imu_names().is_empty(), "{}", p.display());
                n += 1;
            }
        }
        assert!(n >= 3);
    }

    /// Parse time of the KUKA trial (5541 x 55). Prints the time; asserts a loose bound only in
    /// optimized builds (debug builds of the test harness are much slower).
    #[test]
    fn parse_speed_kuka() {
        let Some(shared) = shared_dir() else { return };
        let p = shared.join("data/kuka_iiwa7/trial_1.csv");
        let _ = Trial::read(&p).unwrap(); // warm the page cache
        let reps = 5;
        let start = std::time::Instant::now();
        for _ in 0..reps {
            let tr = Trial::read(&p).unwrap();
            assert_eq!(tr.len(), 5541);
        }
        let per = start.elapsed() / reps;
        println!(
            "parse_speed_kuka: {:.2} ms per read of {}",
            per.as_secs_f64() * 1e3,
            p.display()
        );
        if !cfg!(debug_assertions) {
            assert!(per.as_millis() < 50, "parsing took {per:?}");
        }
    }
}

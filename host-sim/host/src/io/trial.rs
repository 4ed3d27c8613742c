//! Trial CSV reader and writer (format: `../shared/data/README.md`).
//!
//! A trial is one header row of column names `<entity>.<field>` plus a `t` column, and one row
//! per IMU sample. Columns are looked up by name; unknown columns are kept but ignored by the
//! helpers. Missing values (`NaN`, `nan`, empty cells; e.g. occluded markers) are NaN and are
//! counted per column ([`Trial::nan_count`]).
//!
//! ```no_run
//! use dynamocap_host::io::Trial;
//! # fn main() -> Result<(), dynamocap_host::io::TrialError> {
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

use super::csv::{check_column_name, read_csv_table, write_csv_table};
use super::error::{memory_path, ErrorKind, TrialError};

/// The column names and the borrowed blocks live in [`crate::io::columns`]; re-exported here
/// where the trial's readers have always found them.
pub use super::columns::{
    column_name, BlockField, ImuColumns, ImuField, JointField, JointTruth, MarkerColumns,
    MarkerField, MissingColumn, IMU_FIELDS, JOINT_FIELDS, MARKER_FIELDS,
};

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

    /// The column `name`, or the [`MissingColumn`] naming it (for a column the caller names,
    /// such as a configured flag).
    pub fn require_column(&self, name: &str) -> Result<&[f64], MissingColumn> {
        self.column(name)
            .ok_or_else(|| MissingColumn(name.to_string()))
    }

    /// The columns `names`, in order; the first absent one is the error.
    fn require_columns<const N: usize>(
        &self,
        names: [String; N],
    ) -> Result<[&[f64]; N], MissingColumn> {
        let mut out: [&[f64]; N] = [&[]; N];
        for (slot, name) in out.iter_mut().zip(names) {
            *slot = self.column(&name).ok_or(MissingColumn(name))?;
        }
        Ok(out)
    }

    /// Column `field` of IMU `imu` (`<imu>.gyr_x`, ...).
    pub fn imu_column(&self, imu: &str, field: ImuField) -> Result<&[f64], MissingColumn> {
        self.require_column(&field.column(imu))
    }

    /// The gyroscope columns x, y, z of IMU `imu` (rad/s); the first absent one is the error.
    pub fn gyro(&self, imu: &str) -> Result<[&[f64]; 3], MissingColumn> {
        self.require_columns(ImuField::GYRO.map(|f| f.column(imu)))
    }

    /// The accelerometer columns x, y, z of IMU `imu` (m/s^2); the first absent one is the
    /// error.
    pub fn accel(&self, imu: &str) -> Result<[&[f64]; 3], MissingColumn> {
        self.require_columns(ImuField::ACC.map(|f| f.column(imu)))
    }

    /// The columns of IMU `imu`'s block that the trial has, with their names, in field order
    /// (an incomplete block gives the columns it has).
    pub fn imu_columns_present(&self, imu: &str) -> Vec<(String, &[f64])> {
        self.columns_present(ImuField::ALL.map(|f| f.column(imu)))
    }

    /// Column `field` of marker `marker` (`<marker>.x`, ...).
    pub fn marker_column(&self, marker: &str, field: MarkerField) -> Result<&[f64], MissingColumn> {
        self.require_column(&field.column(marker))
    }

    /// The x, y, z columns of marker `marker` (m); the first absent one is the error.
    pub fn marker_xyz(&self, marker: &str) -> Result<[&[f64]; 3], MissingColumn> {
        self.require_columns(MarkerField::ALL.map(|f| f.column(marker)))
    }

    /// The columns of marker `marker`'s block that the trial has, with their names.
    pub fn marker_columns_present(&self, marker: &str) -> Vec<(String, &[f64])> {
        self.columns_present(MarkerField::ALL.map(|f| f.column(marker)))
    }

    /// The columns `names` that the trial has, with their names, in that order.
    fn columns_present<const N: usize>(&self, names: [String; N]) -> Vec<(String, &[f64])> {
        names
            .into_iter()
            .filter_map(|name| self.column(&name).map(|c| (name, c)))
            .collect()
    }

    /// Ground-truth column `field` of joint `joint` (`<joint>.q`, `.qd`, `.tau`, `.qdd`).
    pub fn joint_column(&self, joint: &str, field: JointField) -> Result<&[f64], MissingColumn> {
        self.require_column(&field.column(joint))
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
        let names = fields.map(|f| column_name(prefix, f));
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
            return Err(TrialError::new(
                ErrorKind::PartialBlock,
                &self.err_path(),
                format!(
                    "{what} {prefix:?} is incomplete: missing column{} {}",
                    if missing.len() > 1 { "s" } else { "" },
                    missing.join(", ")
                ),
            )
            .naming_column(first));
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
        let name = self.name_ref(name, ImuField::GyrX.name());
        Ok(Some(ImuColumns {
            name,
            gyr: [c[0], c[1], c[2]],
            acc: [c[3], c[4], c[5]],
        }))
    }

    /// The borrowed prefix of the existing column `<prefix>.<field>`.
    fn name_ref(&self, prefix: &str, field: &str) -> &str {
        let full = column_name(prefix, field);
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
                    let col = ImuField::GyrX.column(name);
                    return Err(TrialError::new(
                        ErrorKind::MissingColumn,
                        &self.err_path(),
                        format!(
                            "IMU {name:?} required but column {col:?} (and the rest of its block) is missing; the file has IMUs [{}]",
                            self.imu_names().join(", ")
                        ),
                    )
                    .naming_column(&col));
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
            name: self.name_ref(name, MarkerField::X.name()),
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
            name: self.name_ref(name, JointField::Q.name()),
            q,
            qd,
            tau,
            qdd: self.joint_column(name, JointField::Qdd).ok(),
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
                return Err(TrialError::at_cell(
                    ErrorKind::NotAFlag,
                    &self.err_path(),
                    (self.row_lines[k], self.file_cols[i]),
                    name,
                    format!(
                        "column {} {name:?}: flag value {v:?} is neither 0 nor 1",
                        self.file_cols[i]
                    ),
                ));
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
mod tests;

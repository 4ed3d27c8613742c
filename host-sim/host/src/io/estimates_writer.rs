//! The estimates CSV written row by row, in bounded memory, in the layout of
//! [`super::EstimatesTable::write_csv`] (`t`, per joint the fields of [`JOINT_SUFFIXES`],
//! then the diagnostics columns): for streams of any length (`dynamocap decode`).

use std::io::Write;
use std::path::{Path, PathBuf};

use super::csv::{check_column_name, push_exact};
use super::error::{ErrorKind, TrialError};
use super::estimates::JOINT_SUFFIXES;

/// An estimates CSV being written one row at a time.
pub struct EstimatesWriter {
    w: std::io::BufWriter<std::fs::File>,
    path: PathBuf,
    joints: usize,
    diagnostics: usize,
    line: String,
    rows: u64,
}

impl EstimatesWriter {
    /// Creates `path` and writes the header for `joints` and the `diagnostics` columns
    /// (names checked as [`super::EstimatesTable::validate`] does).
    pub fn create(
        path: &Path,
        joints: &[String],
        diagnostics: &[&str],
    ) -> Result<Self, TrialError> {
        let mut names = vec!["t".to_string()];
        for j in joints {
            check_column_name(j).map_err(|m| {
                TrialError::new(ErrorKind::InvalidTable, path, format!("joint name: {m}"))
            })?;
            names.extend(JOINT_SUFFIXES.iter().map(|s| format!("{j}.{s}")));
        }
        names.extend(diagnostics.iter().map(|d| d.to_string()));
        let mut sorted = names.clone();
        sorted.sort();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return Err(TrialError::new(
                ErrorKind::InvalidTable,
                path,
                format!("duplicate column name {:?}", w[0]),
            ));
        }
        let file =
            std::fs::File::create(path).map_err(|e| TrialError::io(path, "cannot create", &e))?;
        let mut w = EstimatesWriter {
            w: std::io::BufWriter::with_capacity(1 << 16, file),
            path: path.to_path_buf(),
            joints: joints.len(),
            diagnostics: diagnostics.len(),
            line: names.join(","),
            rows: 0,
        };
        w.line.push('\n');
        w.flush_line()?;
        Ok(w)
    }

    fn flush_line(&mut self) -> Result<(), TrialError> {
        self.w
            .write_all(self.line.as_bytes())
            .map_err(|e| TrialError::io(&self.path, "cannot write", &e))
    }

    /// Writes one row: the finite time `t`, per joint the six fields (`values[field][joint]`,
    /// missing values NaN) and the diagnostics (as many as the header has).
    pub fn row(
        &mut self,
        t: f64,
        values: [&[f64]; 6],
        diagnostics: &[f64],
    ) -> Result<(), TrialError> {
        if !t.is_finite() {
            return Err(TrialError::new(
                ErrorKind::NonFiniteTime,
                &self.path,
                format!("time {t} is not finite"),
            ));
        }
        self.line.clear();
        push_exact(&mut self.line, t);
        for j in 0..self.joints {
            for field in &values {
                self.line.push(',');
                push_exact(&mut self.line, field.get(j).copied().unwrap_or(f64::NAN));
            }
        }
        for k in 0..self.diagnostics {
            self.line.push(',');
            push_exact(
                &mut self.line,
                diagnostics.get(k).copied().unwrap_or(f64::NAN),
            );
        }
        self.line.push('\n');
        self.flush_line()?;
        self.rows += 1;
        Ok(())
    }

    /// Rows written.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flushes the file; the rows written.
    pub fn finish(mut self) -> Result<u64, TrialError> {
        self.w
            .flush()
            .map_err(|e| TrialError::io(&self.path, "cannot write", &e))?;
        Ok(self.rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::EstimatesTable;

    #[test]
    fn rows_written_one_by_one_read_back_as_the_table_would_write_them() {
        let d = tempfile::tempdir().unwrap();
        let joints = vec!["a".to_string(), "b".to_string()];
        let mut t = EstimatesTable::with_joints(joints.clone(), 2);
        let nan = [f64::NAN; 2];
        t.push_sample(
            0.0,
            [&[0.1, 0.2], &[1.0, 2.0], &[-1.5, 3.0], &nan, &nan, &nan],
        );
        t.push_sample(
            0.01,
            [
                &[0.3, f64::NAN],
                &[1.0, 2.0],
                &[-1.5, 3.0],
                &nan,
                &nan,
                &nan,
            ],
        );
        t.diagnostics = vec![("seq".into(), vec![4.0, 5.0])];
        let whole = d.path().join("whole.csv");
        t.write_csv(&whole).unwrap();
        let rows = d.path().join("rows.csv");
        let mut w = EstimatesWriter::create(&rows, &joints, &["seq"]).unwrap();
        for i in 0..2 {
            let f = |v: &Vec<Vec<f64>>| [v[0][i], v[1][i]];
            let (q, qd, tau) = (f(&t.q), f(&t.qd), f(&t.tau));
            w.row(
                t.t[i],
                [&q, &qd, &tau, &nan, &nan, &nan],
                &[t.diagnostics[0].1[i]],
            )
            .unwrap();
        }
        assert!(w.row(f64::NAN, [&[]; 6], &[]).is_err());
        assert_eq!(w.finish().unwrap(), 2);
        assert_eq!(
            std::fs::read_to_string(&whole).unwrap(),
            std::fs::read_to_string(&rows).unwrap()
        );
        assert!(EstimatesWriter::create(&rows, &joints, &["a.q"]).is_err());
    }
}

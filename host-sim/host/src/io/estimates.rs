//! Per-sample estimates CSV (output of `dynamocap run`).
//!
//! Header: `t`, then for each joint, in order, `<joint>.q,<joint>.qd,<joint>.tau,<joint>.q_std,
//! <joint>.qd_std,<joint>.tau_std` (rad, rad/s, N m, and their standard deviations), then the
//! diagnostics columns given by the caller (e.g. `iterations`, `cost_before`, `cost_after`,
//! `blocks_used`, `blocks_skipped`, `blocks_rejected`, `health`). Same CSV dialect as trials
//! (see [`crate::io`]); values are written in shortest round-trip form, so
//! [`EstimatesTable::read_csv`] gives back bit-identical values. NaN is allowed everywhere but in
//! `t` (e.g. a sample the filter skipped), and so are infinities (e.g. an infinite cost).

use std::path::Path;

use super::csv::{check_column_name, read_csv_table, write_csv_table};
use super::error::{memory_path, ErrorKind, TrialError};

/// Column suffixes of one joint, in file order.
pub const JOINT_SUFFIXES: [&str; 6] = ["q", "qd", "tau", "q_std", "qd_std", "tau_std"];

/// Estimates of every joint at every sample, plus diagnostics columns.
///
/// Per-joint fields are indexed `[joint][sample]`, in the order of `joint_names`; every vector
/// has `t.len()` values (checked by [`EstimatesTable::validate`] and the writer).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EstimatesTable {
    /// Sample times, s (finite).
    pub t: Vec<f64>,
    /// Joint names, the `<joint>` prefix of the columns.
    pub joint_names: Vec<String>,
    /// Joint angles, rad.
    pub q: Vec<Vec<f64>>,
    /// Joint velocities, rad/s.
    pub qd: Vec<Vec<f64>>,
    /// Joint torques (generalized forces), N m.
    pub tau: Vec<Vec<f64>>,
    /// Standard deviation of `q`, rad.
    pub q_std: Vec<Vec<f64>>,
    /// Standard deviation of `qd`, rad/s.
    pub qd_std: Vec<Vec<f64>>,
    /// Standard deviation of `tau`, N m.
    pub tau_std: Vec<Vec<f64>>,
    /// Extra columns `(name, values)`, written after the joints in this order.
    pub diagnostics: Vec<(String, Vec<f64>)>,
}

impl EstimatesTable {
    /// An empty table for `joint_names` with room for `capacity` samples, to be filled with
    /// [`EstimatesTable::push_sample`].
    pub fn with_joints(joint_names: Vec<String>, capacity: usize) -> Self {
        let n = joint_names.len();
        let per = || vec![Vec::with_capacity(capacity); n];
        EstimatesTable {
            t: Vec::with_capacity(capacity),
            joint_names,
            q: per(),
            qd: per(),
            tau: per(),
            q_std: per(),
            qd_std: per(),
            tau_std: per(),
            diagnostics: Vec::new(),
        }
    }

    /// Appends one sample: `t` and the per-joint values of `q, qd, tau, q_std, qd_std, tau_std`
    /// (the order of [`JOINT_SUFFIXES`]), each a slice with one value per joint. Values beyond
    /// the number of joints are ignored; missing ones are NaN.
    pub fn push_sample(&mut self, t: f64, values: [&[f64]; 6]) {
        self.t.push(t);
        let fields = [
            &mut self.q,
            &mut self.qd,
            &mut self.tau,
            &mut self.q_std,
            &mut self.qd_std,
            &mut self.tau_std,
        ];
        for (cols, vals) in fields.into_iter().zip(values) {
            for (j, col) in cols.iter_mut().enumerate() {
                col.push(vals.get(j).copied().unwrap_or(f64::NAN));
            }
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Index of joint `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joint_names.iter().position(|j| j == name)
    }

    /// The values of diagnostics column `name`.
    pub fn diagnostic(&self, name: &str) -> Option<&[f64]> {
        self.diagnostics
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }

    fn per_joint_fields(&self) -> [(&'static str, &Vec<Vec<f64>>); 6] {
        [
            ("q", &self.q),
            ("qd", &self.qd),
            ("tau", &self.tau),
            ("q_std", &self.q_std),
            ("qd_std", &self.qd_std),
            ("tau_std", &self.tau_std),
        ]
    }

    /// Checks the shape: one vector per joint in every per-joint field, every vector as long as
    /// `t`, finite times, valid unique names (no diagnostics name `t` or ending in a joint suffix
    /// such as `.q`, which would be read back as a joint). Errors are
    /// [`ErrorKind::InvalidTable`] (or [`ErrorKind::NonFiniteTime`]).
    pub fn validate(&self) -> Result<(), TrialError> {
        let path = memory_path();
        let invalid = |msg: String| Err(TrialError::new(ErrorKind::InvalidTable, &path, msg));
        let n = self.t.len();
        if let Some(k) = self.t.iter().position(|v| !v.is_finite()) {
            return Err(TrialError::new(
                ErrorKind::NonFiniteTime,
                &path,
                format!("t[{k}] = {:?} is not finite", self.t[k]),
            ));
        }
        let mut names: Vec<String> = vec!["t".into()];
        for j in &self.joint_names {
            if let Err(msg) = check_column_name(j) {
                return invalid(format!("joint name: {msg}"));
            }
            for s in JOINT_SUFFIXES {
                names.push(format!("{j}.{s}"));
            }
        }
        for (field, cols) in self.per_joint_fields() {
            if cols.len() != self.joint_names.len() {
                return invalid(format!(
                    "{field} has {} joints, joint_names has {}",
                    cols.len(),
                    self.joint_names.len()
                ));
            }
            for (j, c) in cols.iter().enumerate() {
                if c.len() != n {
                    return invalid(format!(
                        "{}.{field} has {} values, t has {n}",
                        self.joint_names[j],
                        c.len()
                    ));
                }
            }
        }
        for (name, v) in &self.diagnostics {
            if let Err(msg) = check_column_name(name) {
                return invalid(format!("diagnostics: {msg}"));
            }
            if let Some((_, suffix)) = name.rsplit_once('.') {
                if JOINT_SUFFIXES.contains(&suffix) {
                    return invalid(format!(
                        "diagnostics column {name:?} ends in a joint suffix (.{suffix})"
                    ));
                }
            }
            if v.len() != n {
                return invalid(format!(
                    "diagnostics column {name:?} has {} values, t has {n}",
                    v.len()
                ));
            }
            names.push(name.clone());
        }
        let mut sorted = names.clone();
        sorted.sort();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return invalid(format!("duplicate column name {:?}", w[0]));
        }
        Ok(())
    }

    /// Writes the table as CSV (after [`EstimatesTable::validate`]).
    pub fn write_csv(&self, path: impl AsRef<Path>) -> Result<(), TrialError> {
        let path = path.as_ref();
        self.validate().map_err(|e| TrialError {
            path: path.to_path_buf(),
            ..e
        })?;
        let mut names: Vec<String> = vec!["t".into()];
        let mut cols: Vec<&[f64]> = vec![&self.t];
        let fields = self.per_joint_fields();
        for (j, name) in self.joint_names.iter().enumerate() {
            for (suffix, field) in fields {
                names.push(format!("{name}.{suffix}"));
                cols.push(&field[j]);
            }
        }
        for (name, v) in &self.diagnostics {
            names.push(name.clone());
            cols.push(v);
        }
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        write_csv_table(path, &names, &cols)
    }

    /// Reads an estimates CSV. Joints are the prefixes of the `<joint>.q` columns, in file
    /// order; each needs all six columns ([`ErrorKind::MissingColumn`] names the first one
    /// missing, also for a `<joint>.qd`-like column without its `<joint>.q`). All other columns
    /// except `t` are diagnostics, in file order. Layout errors are those of the trial reader.
    pub fn read_csv(path: impl AsRef<Path>) -> Result<Self, TrialError> {
        let path = path.as_ref();
        let mut table = read_csv_table(path, true)?;
        let find = |name: &str| table.columns.iter().position(|c| c == name);
        let mut joint_names: Vec<String> = Vec::new();
        let mut joint_cols: Vec<[usize; 6]> = Vec::new();
        for c in &table.columns {
            if let Some(j) = c.strip_suffix(".q") {
                let mut idx = [0usize; 6];
                for (k, s) in JOINT_SUFFIXES.iter().enumerate() {
                    let name = format!("{j}.{s}");
                    idx[k] = find(&name).ok_or_else(|| {
                        TrialError {
                            column_name: Some(name.clone()),
                            ..TrialError::new(
                                ErrorKind::MissingColumn,
                                path,
                                format!("joint {j:?}: column {name:?} is missing"),
                            )
                        }
                        .at_line(1)
                    })?;
                }
                joint_names.push(j.to_string());
                joint_cols.push(idx);
            }
        }
        let mut used = vec![false; table.columns.len()];
        used[table.t_index] = true;
        for idx in &joint_cols {
            for &i in idx {
                used[i] = true;
            }
        }
        for (i, c) in table.columns.iter().enumerate() {
            if used[i] {
                continue;
            }
            if let Some((j, s)) = c.rsplit_once('.') {
                if JOINT_SUFFIXES.contains(&s) {
                    let q = format!("{j}.q");
                    return Err(TrialError {
                        column_name: Some(q.clone()),
                        ..TrialError::new(
                            ErrorKind::MissingColumn,
                            path,
                            format!("column {} {c:?} without its joint column {q:?}", i + 1),
                        )
                        .at_line(1)
                    });
                }
            }
        }
        let mut take = |i: usize| std::mem::take(&mut table.data[i]);
        let t = take(table.t_index);
        let mut out = EstimatesTable {
            t,
            joint_names,
            ..Default::default()
        };
        for idx in &joint_cols {
            out.q.push(take(idx[0]));
            out.qd.push(take(idx[1]));
            out.tau.push(take(idx[2]));
            out.q_std.push(take(idx[3]));
            out.qd_std.push(take(idx[4]));
            out.tau_std.push(take(idx[5]));
        }
        for (i, c) in table.columns.iter().enumerate() {
            if !used[i] {
                out.diagnostics.push((c.clone(), take(i)));
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::testing::write;

    pub(crate) fn sample_table(n: usize) -> EstimatesTable {
        let joints = vec!["joint_1".to_string(), "j2".to_string()];
        let mut tab = EstimatesTable::with_joints(joints, n);
        for k in 0..n {
            let t = k as f64 * 0.01;
            let q = [(t * 1.3).sin(), 0.3 * (t * 0.7).cos()];
            let qd = [1.3 * (t * 1.3).cos(), -0.21 * (t * 0.7).sin()];
            let tau = [5.0 * (t * 1.3).sin() + 0.1, -2.0];
            let s = [0.01 + 1e-4 * k as f64, 0.02];
            tab.push_sample(t, [&q, &qd, &tau, &s, &s, &[0.5, f64::NAN]]);
        }
        tab.diagnostics.push((
            "iterations".into(),
            (0..n).map(|k| (k % 3) as f64).collect(),
        ));
        tab.diagnostics.push((
            "cost_before".into(),
            (0..n)
                .map(|k| {
                    if k == 1 {
                        f64::INFINITY
                    } else {
                        1.0 / (k as f64 + 3.0)
                    }
                })
                .collect(),
        ));
        tab.diagnostics.push(("health".into(), vec![1.0; n]));
        tab
    }

    #[test]
    fn round_trip_bit_exact() {
        let tab = sample_table(50);
        tab.validate().unwrap();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("est.csv");
        tab.write_csv(&p).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with(
            "t,joint_1.q,joint_1.qd,joint_1.tau,joint_1.q_std,joint_1.qd_std,joint_1.tau_std,j2.q,j2.qd,j2.tau,j2.q_std,j2.qd_std,j2.tau_std,iterations,cost_before,health\n"
        ));
        let back = EstimatesTable::read_csv(&p).unwrap();
        assert_eq!(back.joint_names, tab.joint_names);
        assert_eq!(back.diagnostics.len(), 3);
        // PartialEq fails on NaN, so compare bit patterns with NaN canonicalised.
        let bits = |v: &[f64]| -> Vec<u64> {
            v.iter()
                .map(|x| if x.is_nan() { 1 } else { x.to_bits() })
                .collect()
        };
        assert_eq!(bits(&back.t), bits(&tab.t));
        for (a, b) in [
            (&back.q, &tab.q),
            (&back.qd, &tab.qd),
            (&back.tau, &tab.tau),
            (&back.q_std, &tab.q_std),
            (&back.qd_std, &tab.qd_std),
            (&back.tau_std, &tab.tau_std),
        ] {
            for (x, y) in a.iter().zip(b.iter()) {
                assert_eq!(bits(x), bits(y));
            }
        }
        for ((na, a), (nb, b)) in back.diagnostics.iter().zip(&tab.diagnostics) {
            assert_eq!(na, nb);
            assert_eq!(bits(a), bits(b));
        }
        assert_eq!(back.diagnostic("cost_before").unwrap()[1], f64::INFINITY);
    }

    #[test]
    fn validate_errors() {
        let mut tab = sample_table(5);
        tab.q[1].pop();
        assert_eq!(tab.validate().unwrap_err().kind, ErrorKind::InvalidTable);
        let mut tab = sample_table(5);
        tab.tau_std.pop();
        assert_eq!(tab.validate().unwrap_err().kind, ErrorKind::InvalidTable);
        let mut tab = sample_table(5);
        tab.diagnostics.push(("x.q".into(), vec![0.0; 5]));
        assert_eq!(tab.validate().unwrap_err().kind, ErrorKind::InvalidTable);
        let mut tab = sample_table(5);
        tab.diagnostics.push(("health".into(), vec![0.0; 5]));
        let e = tab.validate().unwrap_err();
        assert!(e.message.contains("duplicate"), "{e}");
        let mut tab = sample_table(5);
        tab.t[2] = f64::NAN;
        assert_eq!(tab.validate().unwrap_err().kind, ErrorKind::NonFiniteTime);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.csv");
        let e = tab.write_csv(&p).unwrap_err();
        assert_eq!(e.path, p);
        assert!(!p.exists());
    }

    #[test]
    fn read_errors() {
        let dir = tempfile::tempdir().unwrap();
        // (file, text, error kind, column named, the message's end)
        let cases = [
            (
                "a.csv",
                "t,a.q,a.qd,a.tau,a.q_std,a.qd_std\n0,1,2,3,4,5\n",
                ErrorKind::MissingColumn,
                Some("a.tau_std"),
                None,
            ),
            (
                "b.csv",
                "t,b.qd,health\n0,1,2\n",
                ErrorKind::MissingColumn,
                Some("b.q"),
                None,
            ),
            (
                "c.csv",
                "t,health\n0,1\n0.1\n",
                ErrorKind::TruncatedRow,
                None,
                None,
            ),
            (
                "d.csv",
                "t,health\n0,ok\n",
                ErrorKind::NonNumeric,
                None,
                Some("d.csv:2:2: column 2 \"health\": non-numeric cell \"ok\""),
            ),
        ];
        for (name, text, kind, column, message_end) in cases {
            let p = write(dir.path(), name, text);
            let e = EstimatesTable::read_csv(&p).unwrap_err();
            assert_eq!(e.kind, kind, "{e}");
            if column.is_some() {
                assert_eq!(e.column_name.as_deref(), column, "{e}");
            }
            if let Some(end) = message_end {
                assert!(e.to_string().ends_with(end), "{e}");
            }
        }
        let p = write(dir.path(), "e.csv", "t,health\n0,1\n");
        let tab = EstimatesTable::read_csv(&p).unwrap();
        assert!(tab.joint_names.is_empty());
        assert_eq!(tab.diagnostic("health"), Some(&[1.0][..]));
    }
}

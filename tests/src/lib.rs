//! Shared helpers of the integration tests: locating `../shared` and reading the
//! reference fixtures.
#![warn(missing_docs)]

use dynamocap_codegen::DerivativeBuffers;
use dynamocap_estimator::{Derivatives, DynamicsError, DynamicsModel};
use std::path::PathBuf;

/// The read-only `../shared` folder beside the repository, if present.
///
/// When it is missing: under `CI=true` this panics (tests that need it must fail loudly),
/// otherwise it prints a visible skip line and returns `None`.
pub fn shared_dir(test: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared");
    if p.join("data").is_dir() {
        return Some(p);
    }
    if std::env::var("CI").map(|v| v == "true").unwrap_or(false) {
        panic!(
            "{test}: ../shared (expected at {}) is missing, and CI=true",
            p.display()
        );
    }
    eprintln!("SKIPPED {test}: ../shared not found at {}", p.display());
    None
}

/// Reads a JSON file.
pub fn read_json(path: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A JSON array of numbers as a vector.
pub fn vec_f64(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// A JSON matrix (array of rows) flattened row-major.
pub fn mat_f64(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .flat_map(vec_f64)
        .collect()
}

/// Asserts `a` equals `b` within `rel` times the largest magnitude of `b` (at least 1).
pub fn close_rel(what: &str, a: &[f64], b: &[f64], rel: f64) {
    assert_eq!(a.len(), b.len(), "{what}: length");
    let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= rel * scale,
            "{what}[{i}]: {x} vs reference {y} (scale {scale})"
        );
    }
}

/// Asserts `a` equals `b` within `tol` absolute.
pub fn close_abs(what: &str, a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len(), "{what}: length");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol, "{what}[{i}]: {x} vs reference {y}");
    }
}

/// A model's `forward_dynamics_derivatives` as a plain function (for generated models).
pub type FdOnly =
    fn(&[f64], &[f64], &[f64], &mut Derivatives<'_, f64>) -> Result<(), DynamicsError>;

/// Checks `dm` against `../shared/reference/<ref_name>`: joint order, M, bias, RNEA, qdd and
/// sensor readings to 1e-10 relative, all Jacobians to 1e-7 absolute, `L L^T = M`, and
/// (when given) the forward-dynamics-only derivatives.
pub fn check_reference<M: DynamicsModel<f64>>(
    dm: &mut M,
    joint_names: &[&str],
    shared: &std::path::Path,
    ref_name: &str,
    fd_only: Option<FdOnly>,
) {
    let r = read_json(&shared.join("reference").join(ref_name));
    let names: Vec<&str> = r["meta"]["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(joint_names, names.as_slice(), "joint order");
    let n = dm.dof();
    let ny = dm.sensor_len();
    assert_eq!(ny as u64, r["meta"]["ny"].as_u64().unwrap());
    let mut buf = DerivativeBuffers::<f64>::new(n, ny);
    for (k, s) in r["samples"].as_array().unwrap().iter().enumerate() {
        let q = vec_f64(&s["q"]);
        let qd = vec_f64(&s["qd"]);
        let tau = vec_f64(&s["tau"]);
        let mut m = vec![0.0; n * n];
        dm.mass_matrix(&q, &mut m).unwrap();
        close_rel(&format!("sample {k} M"), &m, &mat_f64(&s["M"]), 1e-10);
        let mut b = vec![0.0; n];
        dm.inverse_dynamics(&q, &qd, &vec![0.0; n], &mut b).unwrap();
        close_rel(&format!("sample {k} bias"), &b, &vec_f64(&s["bias"]), 1e-10);
        let mut t2 = vec![0.0; n];
        dm.inverse_dynamics(&q, &qd, &vec_f64(&s["qdd_given"]), &mut t2)
            .unwrap();
        close_rel(
            &format!("sample {k} rnea"),
            &t2,
            &vec_f64(&s["rnea_tau"]),
            1e-10,
        );
        let mut qdd = vec![0.0; n];
        dm.forward_dynamics(&q, &qd, &tau, &mut qdd).unwrap();
        close_rel(&format!("sample {k} qdd"), &qdd, &vec_f64(&s["qdd"]), 1e-10);
        let mut y = vec![0.0; ny];
        dm.sensors(&q, &qd, &qdd, &mut y).unwrap();
        close_rel(
            &format!("sample {k} y"),
            &y,
            &vec_f64(&s["sensor_y"]),
            1e-10,
        );
        if let Some(f) = fd_only {
            let mut b2 = DerivativeBuffers::<f64>::new(n, 0);
            f(&q, &qd, &tau, &mut b2.view()).unwrap();
            close_rel(
                &format!("sample {k} fd-only qdd"),
                &b2.qdd,
                &vec_f64(&s["qdd"]),
                1e-10,
            );
            for (what, got) in [
                ("dqdd_dq", &b2.dqdd_dq),
                ("dqdd_dqd", &b2.dqdd_dqd),
                ("dqdd_dtau", &b2.dqdd_dtau),
            ] {
                close_abs(
                    &format!("sample {k} fd-only {what}"),
                    got,
                    &mat_f64(&s[what]),
                    1e-7,
                );
            }
        }
        dm.derivatives(&q, &qd, &tau, &mut buf.view()).unwrap();
        close_rel(
            &format!("sample {k} d.qdd"),
            &buf.qdd,
            &vec_f64(&s["qdd"]),
            1e-10,
        );
        close_rel(
            &format!("sample {k} d.y"),
            &buf.y,
            &vec_f64(&s["sensor_y"]),
            1e-10,
        );
        for (what, got) in [
            ("dqdd_dq", &buf.dqdd_dq),
            ("dqdd_dqd", &buf.dqdd_dqd),
            ("dqdd_dtau", &buf.dqdd_dtau),
            ("dy_dq", &buf.dy_dq),
            ("dy_dqd", &buf.dy_dqd),
            ("dy_dtau", &buf.dy_dtau),
        ] {
            close_abs(&format!("sample {k} {what}"), got, &mat_f64(&s[what]), 1e-7);
        }
        // the factor is the one of M
        let l = &buf.mass_chol;
        let mref = mat_f64(&s["M"]);
        let mut llt = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                llt[i * n + j] = (0..n).map(|c| l[i * n + c] * l[j * n + c]).sum();
            }
        }
        close_rel(&format!("sample {k} L L^T"), &llt, &mref, 1e-10);
    }
}

//! Shared helpers of the integration tests: locating `../shared` and reading the
//! reference fixtures.
#![warn(missing_docs)]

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

//! Helpers for the workspace's tests (the estimator itself uses none of it): computed numbers
//! against reference values, the one comparison the estimator's, the code generator's and
//! the cross-crate tests share.

/// Asserts that `a` equals `b` element by element to within `tol` times the largest magnitude
/// in `b` (at least 1), naming `what` and the index of the first mismatch.
#[track_caller]
pub fn assert_close(what: &str, a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len(), "{what}: length");
    let scale = b.iter().fold(1.0f64, |s, x| s.max(x.abs()));
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * scale,
            "{what}[{i}]: {x} vs {y} (tol {tol}, scale {scale})"
        );
    }
}

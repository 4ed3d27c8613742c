//! Dense in-place kernels on row-major slices: Cholesky factorization and solves.
//!
//! Written for small `n` (up to a few dozen) without heap or temporaries.

use crate::scalar::Real;

/// Why a factorization failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FactorError {
    /// The matrix is not (numerically) positive definite at this pivot.
    NotPositiveDefinite {
        /// Pivot index.
        pivot: usize,
    },
    /// A non-finite value was found.
    NotFinite,
}

/// In-place Cholesky `A = L L^T` of the `n x n` row-major matrix `a`; the lower triangle
/// receives `L`, the strict upper triangle is zeroed. Fails on a pivot `<= tol * max|diag|`.
pub fn cholesky_in_place<R: Real>(a: &mut [R], n: usize) -> Result<(), FactorError> {
    let zero = R::from_f64(0.0);
    let mut dmax = zero;
    for i in 0..n {
        let d = a[i * n + i];
        if !d.is_finite() {
            return Err(FactorError::NotFinite);
        }
        if d.abs() > dmax {
            dmax = d.abs();
        }
    }
    let tol = dmax * R::EPSILON * R::from_f64(n as f64);
    for j in 0..n {
        let mut d = a[j * n + j];
        for v in &a[j * n..j * n + j] {
            d -= *v * *v;
        }
        if !(d > tol) {
            return Err(if d.is_finite() {
                FactorError::NotPositiveDefinite { pivot: j }
            } else {
                FactorError::NotFinite
            });
        }
        let ljj = d.sqrt();
        a[j * n + j] = ljj;
        let inv = R::from_f64(1.0) / ljj;
        for i in j + 1..n {
            // rows j and i (i > j) without bounds checks in the inner loop
            let (top, bottom) = a.split_at_mut(i * n);
            let row_j = &top[j * n..j * n + j];
            let row_i = &mut bottom[..n];
            let mut s = row_i[j];
            for (x, y) in row_i[..j].iter().zip(row_j) {
                s -= *x * *y;
            }
            row_i[j] = s * inv;
        }
        for k in j + 1..n {
            a[j * n + k] = zero;
        }
    }
    Ok(())
}

/// Solves `L L^T x = b` in place (`b` becomes `x`) with the factor of [`cholesky_in_place`].
pub fn cholesky_solve<R: Real>(l: &[R], n: usize, b: &mut [R]) {
    for i in 0..n {
        let mut s = b[i];
        for (lv, bv) in l[i * n..i * n + i].iter().zip(&b[..i]) {
            s -= *lv * *bv;
        }
        b[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// Solves `L L^T X = B` for the `n x m` row-major `B` in place, column by column, using
/// `col` (length `>= n`) as scratch.
pub fn cholesky_solve_columns<R: Real>(l: &[R], n: usize, b: &mut [R], m: usize, col: &mut [R]) {
    for c in 0..m {
        for i in 0..n {
            col[i] = b[i * m + c];
        }
        cholesky_solve(l, n, &mut col[..n]);
        for i in 0..n {
            b[i * m + c] = col[i];
        }
    }
}

/// Writes `(L L^T)^-1` into `inv` (`n x n`), using `col` (length `>= n`) as scratch.
pub fn cholesky_inverse<R: Real>(l: &[R], n: usize, inv: &mut [R], col: &mut [R]) {
    // Column c of the inverse solves L L^T x = e_c. Only rows >= c are computed (the rest is
    // mirrored): the forward pass starts at row c, since the rows above are exactly zero, and
    // the backward pass stops at row c, since rows >= c depend only on rows below them.
    let zero = R::from_f64(0.0);
    for c in 0..n {
        for i in c..n {
            let mut s = if i == c { R::from_f64(1.0) } else { zero };
            let row = &l[i * n + c..i * n + i];
            for (lv, cv) in row.iter().zip(&col[c..i]) {
                s -= *lv * *cv;
            }
            col[i] = s / l[i * n + i];
        }
        for i in (c..n).rev() {
            let mut s = col[i];
            for k in i + 1..n {
                s -= l[k * n + i] * col[k];
            }
            col[i] = s / l[i * n + i];
        }
        for i in c..n {
            inv[i * n + c] = col[i];
            inv[c * n + i] = col[i];
        }
    }
}

/// `A = (A + A^T) / 2` in place.
pub fn symmetrize<R: Real>(a: &mut [R], n: usize) {
    let half = R::from_f64(0.5);
    for i in 0..n {
        for j in i + 1..n {
            let v = (a[i * n + j] + a[j * n + i]) * half;
            a[i * n + j] = v;
            a[j * n + i] = v;
        }
    }
}

/// A symmetric positive-definite system factored with diagonal equilibration:
/// `A = D^-1 (L L^T) D^-1` with `D = diag(1/sqrt(A_ii))`. The scaling keeps `f32`
/// factorizations of badly scaled covariances (rad^2 next to (N m)^2) accurate.
pub fn factor_equilibrated<R: Real>(
    a: &mut [R],
    n: usize,
    scale: &mut [R],
) -> Result<(), FactorError> {
    for i in 0..n {
        let d = a[i * n + i];
        if !(d > R::from_f64(0.0)) || !d.is_finite() {
            return Err(if d.is_finite() {
                FactorError::NotPositiveDefinite { pivot: i }
            } else {
                FactorError::NotFinite
            });
        }
        scale[i] = R::from_f64(1.0) / d.sqrt();
    }
    for i in 0..n {
        for j in 0..n {
            a[i * n + j] = a[i * n + j] * scale[i] * scale[j];
        }
    }
    cholesky_in_place(a, n)
}

/// Solves `A x = b` in place with the factor of [`factor_equilibrated`].
pub fn solve_equilibrated<R: Real>(l: &[R], n: usize, scale: &[R], b: &mut [R]) {
    for i in 0..n {
        b[i] *= scale[i];
    }
    cholesky_solve(l, n, b);
    for i in 0..n {
        b[i] *= scale[i];
    }
}

/// Writes `A^-1` into `inv` with the factor of [`factor_equilibrated`]; `col` is scratch.
pub fn inverse_equilibrated<R: Real>(l: &[R], n: usize, scale: &[R], inv: &mut [R], col: &mut [R]) {
    cholesky_inverse(l, n, inv, col);
    for i in 0..n {
        for j in 0..n {
            inv[i * n + j] = inv[i * n + j] * scale[i] * scale[j];
        }
    }
}

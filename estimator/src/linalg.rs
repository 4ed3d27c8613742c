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

/// `sum a_i b_i` over two equally long slices, with four partial sums (shorter dependency
/// chains, and the chunked loop runs without bounds checks).
#[inline]
pub fn dot<R: Real>(a: &[R], b: &[R]) -> R {
    let zero = R::from_f64(0.0);
    let (mut s0, mut s1, mut s2, mut s3) = (zero, zero, zero, zero);
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        s0 += x[0] * y[0];
        s1 += x[1] * y[1];
        s2 += x[2] * y[2];
        s3 += x[3] * y[3];
    }
    for (x, y) in ra.iter().zip(rb) {
        s0 += *x * *y;
    }
    (s0 + s1) + (s2 + s3)
}

/// `(x . z, y . z)` over three equally long slices, reading `z` once.
#[inline]
pub fn dot2<R: Real>(x: &[R], y: &[R], z: &[R]) -> (R, R) {
    let zero = R::from_f64(0.0);
    let (mut a0, mut a1, mut b0, mut b1) = (zero, zero, zero, zero);
    let cx = x.chunks_exact(2);
    let cy = y.chunks_exact(2);
    let cz = z.chunks_exact(2);
    let (rx, ry, rz) = (cx.remainder(), cy.remainder(), cz.remainder());
    for ((u, v), w) in cx.zip(cy).zip(cz) {
        a0 += u[0] * w[0];
        a1 += u[1] * w[1];
        b0 += v[0] * w[0];
        b1 += v[1] * w[1];
    }
    for ((u, v), w) in rx.iter().zip(ry).zip(rz) {
        a0 += *u * *w;
        b0 += *v * *w;
    }
    (a0 + a1, b0 + b1)
}

/// The square root of a Cholesky pivot `d`, or why it is unusable.
#[inline]
fn pivot<R: Real>(d: R, tol: R, at: usize) -> Result<R, FactorError> {
    if d > tol {
        Ok(d.sqrt())
    } else if d.is_finite() {
        Err(FactorError::NotPositiveDefinite { pivot: at })
    } else {
        Err(FactorError::NotFinite)
    }
}

/// `y += a x + b z` over three equally long slices (one pass over `y`).
#[inline]
pub fn axpy2<R: Real>(y: &mut [R], a: R, x: &[R], b: R, z: &[R]) {
    for ((yv, xv), zv) in y.iter_mut().zip(x).zip(z) {
        *yv += a * *xv + b * *zv;
    }
}

/// `y += a x` over two equally long slices.
#[inline]
pub fn axpy<R: Real>(y: &mut [R], a: R, x: &[R]) {
    for (yv, xv) in y.iter_mut().zip(x) {
        *yv += a * *xv;
    }
}

/// `out = a b` for `n x n` row-major matrices (sums in index order, from zero).
pub fn mul<R: Real>(a: &[R], b: &[R], out: &mut [R], n: usize) {
    mul_by(a, |k, j| b[k * n + j], out, n);
}

/// `out = a b^T` for `n x n` row-major matrices (sums in index order, from zero).
pub fn mul_transposed<R: Real>(a: &[R], b: &[R], out: &mut [R], n: usize) {
    mul_by(a, |k, j| b[j * n + k], out, n);
}

/// `out = a B` with `B[k][j] = b(k, j)`, `n x n` (sums in index order, from zero).
#[inline(always)]
fn mul_by<R: Real>(a: &[R], b: impl Fn(usize, usize) -> R, out: &mut [R], n: usize) {
    for i in 0..n {
        for j in 0..n {
            let mut s = R::from_f64(0.0);
            for k in 0..n {
                s += a[i * n + k] * b(k, j);
            }
            out[i * n + j] = s;
        }
    }
}

/// In-place Cholesky `A = L L^T` of the `n x n` row-major matrix `a`; the lower triangle
/// receives `L`, the strict upper triangle is zeroed. Fails on a pivot `<= tol * max|diag|`.
/// Only the lower triangle of `a` is read.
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
    // Row by row (every inner loop is a contiguous dot product), two rows at a time so that
    // each earlier row is read once for both. The reciprocal of the pivot L_jj is parked in
    // the (still unused) upper-triangle cell (j, j+1) until the end.
    let mut i = 0;
    while i < n {
        let pair = i + 1 < n;
        let (top, bottom) = a.split_at_mut(i * n);
        let (row_i, row_k) = bottom.split_at_mut(n);
        let row_k: &mut [R] = if pair { &mut row_k[..n] } else { &mut [] };
        for j in 0..i {
            let row_j = &top[j * n..(j + 1) * n];
            let rinv = row_j[j + 1];
            if pair {
                let (si, sk) = dot2(&row_i[..j], &row_k[..j], &row_j[..j]);
                row_i[j] = (row_i[j] - si) * rinv;
                row_k[j] = (row_k[j] - sk) * rinv;
            } else {
                row_i[j] = (row_i[j] - dot(&row_i[..j], &row_j[..j])) * rinv;
            }
        }
        let lii = pivot(row_i[i] - dot(&row_i[..i], &row_i[..i]), tol, i)?;
        row_i[i] = lii;
        if pair {
            let rinv = R::from_f64(1.0) / lii;
            row_i[i + 1] = rinv;
            row_k[i] = (row_k[i] - dot(&row_k[..i], &row_i[..i])) * rinv;
            let lkk = pivot(
                row_k[i + 1] - dot(&row_k[..i + 1], &row_k[..i + 1]),
                tol,
                i + 1,
            )?;
            row_k[i + 1] = lkk;
            if i + 2 < n {
                row_k[i + 2] = R::from_f64(1.0) / lkk;
            }
        }
        i += 2;
    }
    for j in 0..n {
        a[j * n + j + 1..(j + 1) * n].fill(zero);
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
    cholesky_inverse_upper(l, n, inv, col);
    mirror_upper(inv, n);
}

/// Copies the upper triangle of the `n x n` matrix `a` onto its lower triangle.
pub fn mirror_upper<R: Real>(a: &mut [R], n: usize) {
    for i in 0..n {
        for j in 0..i {
            a[i * n + j] = a[j * n + i];
        }
    }
}

/// [`cholesky_inverse`] up to its upper triangle (with the diagonal); the strict lower
/// triangle of `inv` is left as scratch.
fn cholesky_inverse_upper<R: Real>(l: &[R], n: usize, inv: &mut [R], col: &mut [R]) {
    // 1. W = L^-1, row by row: W_i = -(1/L_ii) sum_{k<i} L_ik W_k, as contiguous axpys of
    //    earlier rows, two at a time. Its strict lower triangle lives in `inv`, its diagonal
    //    in `col`.
    let zero = R::from_f64(0.0);
    for i in 0..n {
        let rinv = R::from_f64(1.0) / l[i * n + i];
        col[i] = rinv;
        let (top, bottom) = inv.split_at_mut(i * n);
        let row = &mut bottom[..i];
        row.fill(zero);
        let li = &l[i * n..i * n + i];
        let mut k = 0;
        while k + 1 < i {
            // rows k and k+1 of W: W_k has entries 0..=k, W_k+1 entries 0..=k+1
            let (a, b) = (li[k], li[k + 1]);
            let wk = &top[k * n..k * n + k];
            let wk1 = &top[(k + 1) * n..(k + 1) * n + k + 1];
            axpy2(&mut row[..k], a, wk, b, &wk1[..k]);
            row[k] += a * col[k] + b * wk1[k];
            row[k + 1] += b * col[k + 1];
            k += 2;
        }
        if k < i {
            let a = li[k];
            axpy(&mut row[..k], a, &top[k * n..k * n + k]);
            row[k] += a * col[k];
        }
        for v in row.iter_mut() {
            *v = -*v * rinv;
        }
    }
    // 2. A^-1 = W^T W, accumulated into the upper triangle (with the diagonal), which W does
    //    not use: row k of W adds W_kj W_k[j..=k] to row j; rows k, k+1 go together.
    for j in 0..n {
        inv[j * n + j..(j + 1) * n].fill(zero);
    }
    let mut k = 0;
    while k + 1 < n {
        let (dk, dk1) = (col[k], col[k + 1]);
        let (top, bottom) = inv.split_at_mut(k * n);
        let (row_k, rest) = bottom.split_at_mut(n);
        let row_k1 = &rest[..n];
        for j in 0..k {
            let (a, b) = (row_k[j], row_k1[j]);
            axpy2(
                &mut top[j * n + j..j * n + k],
                a,
                &row_k[j..k],
                b,
                &row_k1[j..k],
            );
            top[j * n + k] += a * dk + b * row_k1[k];
            top[j * n + k + 1] += b * dk1;
        }
        // rows k and k+1 of the result (their W entries in columns k, k+1)
        let w = row_k1[k];
        row_k[k] += dk * dk + w * w;
        row_k[k + 1] += w * dk1;
        rest[k + 1] += dk1 * dk1;
        k += 2;
    }
    if k < n {
        let dk = col[k];
        let (top, bottom) = inv.split_at_mut(k * n);
        for j in 0..k {
            let a = bottom[j];
            axpy(&mut top[j * n + j..j * n + k], a, &bottom[j..k]);
            top[j * n + k] += a * dk;
        }
        bottom[k] += dk * dk;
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
    // only the lower triangle is read by the factorization
    for (i, row) in a.chunks_exact_mut(n).enumerate().take(n) {
        let si = scale[i];
        for (v, sj) in row[..=i].iter_mut().zip(&scale[..=i]) {
            *v = *v * si * *sj;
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
    cholesky_inverse_upper(l, n, inv, col);
    // scale the upper triangle and mirror it, so that the result is exactly symmetric
    for (i, row) in inv.chunks_exact_mut(n).enumerate().take(n) {
        let si = scale[i];
        for (v, sj) in row[i..].iter_mut().zip(&scale[i..n]) {
            *v = *v * si * *sj;
        }
    }
    mirror_upper(inv, n);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic SPD matrix with entries of very different scales (as a covariance of
    /// angles next to torques).
    fn spd(n: usize, seed: u64) -> [f64; 1600] {
        let mut s = seed | 1;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut b = [0.0; 1600];
        for v in b[..n * n].iter_mut() {
            *v = next();
        }
        let mut a = [0.0; 1600];
        for i in 0..n {
            for j in 0..n {
                let mut v = if i == j { 0.1 } else { 0.0 };
                for k in 0..n {
                    v += b[i * n + k] * b[j * n + k];
                }
                let si = if i % 3 == 0 { 100.0 } else { 0.01 };
                let sj = if j % 3 == 0 { 100.0 } else { 0.01 };
                a[i * n + j] = v * si * sj;
            }
        }
        a
    }

    #[test]
    fn factor_solve_and_inverse_reproduce_the_identity() {
        for n in [1, 2, 3, 5, 8, 18, 36, 40] {
            let a = spd(n, 7 + n as u64);
            let mut l = a;
            let mut scale = [0.0; 40];
            factor_equilibrated(&mut l[..n * n], n, &mut scale[..n]).expect("SPD");
            for i in 0..n {
                for j in i + 1..n {
                    assert_eq!(l[i * n + j], 0.0, "upper triangle of L zeroed");
                }
            }
            let mut inv = [0.0; 1600];
            let mut col = [0.0; 40];
            inverse_equilibrated(&l[..n * n], n, &scale[..n], &mut inv[..n * n], &mut col);
            for i in 0..n {
                for j in 0..n {
                    let mut v = 0.0;
                    for k in 0..n {
                        v += a[i * n + k] * inv[k * n + j];
                    }
                    let want = if i == j { 1.0 } else { 0.0 };
                    assert!((v - want).abs() < 1e-8, "n {n}: (A A^-1)[{i}][{j}] = {v}");
                    assert_eq!(inv[i * n + j], inv[j * n + i], "inverse symmetric");
                }
            }
            let mut x = [0.0; 40];
            for (i, v) in x[..n].iter_mut().enumerate() {
                *v = 1.0 + i as f64;
            }
            let b = x;
            solve_equilibrated(&l[..n * n], n, &scale[..n], &mut x[..n]);
            for i in 0..n {
                let mut v = 0.0;
                for k in 0..n {
                    v += a[i * n + k] * x[k];
                }
                assert!(
                    (v - b[i]).abs() < 1e-8 * b[i].abs().max(1.0),
                    "n {n}: solve row {i}"
                );
            }
        }
    }

    #[test]
    fn indefinite_and_non_finite_matrices_are_reported() {
        let mut a = [1.0, 2.0, 2.0, 1.0];
        assert_eq!(
            cholesky_in_place(&mut a, 2),
            Err(FactorError::NotPositiveDefinite { pivot: 1 })
        );
        let mut a = [1.0, 0.0, 0.0, f64::NAN];
        assert_eq!(cholesky_in_place(&mut a, 2), Err(FactorError::NotFinite));
    }

    #[test]
    fn dot_handles_every_remainder_length() {
        for n in 0..11 {
            let a: [f64; 10] = core::array::from_fn(|i| i as f64 + 1.0);
            let want: f64 = (1..=n).map(|i| (i * i) as f64).sum();
            assert_eq!(dot(&a[..n], &a[..n]), want);
        }
    }
}

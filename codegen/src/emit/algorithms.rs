//! The symbolic linear algebra of the forward dynamics: the mass matrix from the generic
//! core's unit-acceleration RNEA columns, an unrolled Cholesky factor, its solves and inverse.

// The symbolic linear algebra mirrors the numeric kernels index for index.
#![allow(clippy::needless_range_loop)]

use super::symbolic::{cst, Sym};
use dynamocap_estimator::dynamics::kinematics::{self, LinkState};
use dynamocap_estimator::dynamics::rnea;
use dynamocap_estimator::{Multibody, Scalar};

/// Lower triangle of `M(q)` (`m[i][j]`, `i >= j`), from unit-acceleration RNEA columns.
pub(super) fn sym_mass_matrix(
    model: &Multibody<'_, f64>,
    q: &[Sym],
    links: &mut [LinkState<Sym>],
) -> Vec<Vec<Sym>> {
    let n = q.len();
    kinematics::positions(model, q, links);
    let mut m = vec![vec![cst(0.0); n]; n];
    let mut tau = vec![cst(0.0); n];
    for c in 0..n {
        let qdd: Vec<Sym> = (0..n)
            .map(|i| cst(if i == c { 1.0 } else { 0.0 }))
            .collect();
        kinematics::motion(model, None, &qdd, false, links);
        rnea::backward(model, links, &mut tau);
        for i in c..n {
            m[i][c] = tau[i];
            m[c][i] = tau[i];
        }
    }
    m
}

/// A Cholesky factor `M = L L^T`.
pub(super) struct Factor {
    /// Lower factor, full n x n (upper entries zero).
    pub(super) l: Vec<Vec<Sym>>,
    /// `1 / L[i][i]`.
    pub(super) inv_diag: Vec<Sym>,
    /// The pivots `L[i][i]^2` before the square root.
    pub(super) pivots: Vec<Sym>,
}

/// The factor of the symmetric `m` (both triangles given).
pub(super) fn sym_cholesky(m: &[Vec<Sym>]) -> Factor {
    let n = m.len();
    let mut l = vec![vec![cst(0.0); n]; n];
    let mut inv_diag = Vec::with_capacity(n);
    let mut pivots = Vec::with_capacity(n);
    for j in 0..n {
        let mut d = m[j][j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        pivots.push(d);
        let ljj = d.sqrt();
        l[j][j] = ljj;
        let inv = cst(1.0) / ljj;
        inv_diag.push(inv);
        for i in j + 1..n {
            let mut s = m[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s * inv;
        }
    }
    Factor {
        l,
        inv_diag,
        pivots,
    }
}

/// `M^-1 b` by the two triangular solves.
pub(super) fn sym_solve(f: &Factor, b: &[Sym]) -> Vec<Sym> {
    let n = b.len();
    let mut x = b.to_vec();
    for i in 0..n {
        let mut s = x[i];
        for k in 0..i {
            s -= f.l[i][k] * x[k];
        }
        x[i] = s * f.inv_diag[i];
    }
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in i + 1..n {
            s -= f.l[k][i] * x[k];
        }
        x[i] = s * f.inv_diag[i];
    }
    x
}

/// `M^-1 = L^-T L^-1` (symmetric, both triangles).
pub(super) fn sym_inverse(f: &Factor) -> Vec<Vec<Sym>> {
    let n = f.l.len();
    // X = L^-1, lower triangular, column by column
    let mut x = vec![vec![cst(0.0); n]; n];
    for c in 0..n {
        for i in c..n {
            let mut s = cst(if i == c { 1.0 } else { 0.0 });
            for k in c..i {
                s -= f.l[i][k] * x[k][c];
            }
            x[i][c] = s * f.inv_diag[i];
        }
    }
    let mut inv = vec![vec![cst(0.0); n]; n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = cst(0.0);
            for row in x.iter().skip(i) {
                s += row[i] * row[j];
            }
            inv[i][j] = s;
            inv[j][i] = s;
        }
    }
    inv
}

/// The forward dynamics of `(q, qd, tau)`: factor and `qdd`.
pub(super) fn sym_forward(
    model: &Multibody<'_, f64>,
    q: &[Sym],
    qd: &[Sym],
    tau: &[Sym],
    links: &mut [LinkState<Sym>],
) -> (Vec<Vec<Sym>>, Factor, Vec<Sym>) {
    let n = q.len();
    let m = sym_mass_matrix(model, q, links);
    let f = sym_cholesky(&m);
    let zero: Vec<Sym> = (0..n).map(|_| cst(0.0)).collect();
    kinematics::motion(model, Some(qd), &zero, true, links);
    let mut b = zero.clone();
    rnea::backward(model, links, &mut b);
    let rhs: Vec<Sym> = (0..n).map(|i| tau[i] - b[i]).collect();
    let qdd = sym_solve(&f, &rhs);
    (m, f, qdd)
}

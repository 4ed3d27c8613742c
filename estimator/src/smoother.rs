//! Fixed-interval Rauch-Tung-Striebel smoother over a filter's recorded steps (offline
//! analysis: every estimate then uses the whole record), without heap: the record and the
//! scratch are caller-provided slices and the backward pass works in place.
//!
//! Per step `k` of `steps`, with `nx` states, the record holds the filtered (posterior)
//! state `x_k` and covariance `P_k`, the prior of that step `xp_k`, `Pp_k` (before its
//! update) and the first `rows` rows of the transition `F_k` into that step (the rest of
//! `F_k` is identity: [`crate::Iekf::transition`] with `rows = 2n`). Backwards from the last
//! step,
//!
//! `C = P_k F_{k+1}^T Pp_{k+1}^-1`, `x_k += C (xs_{k+1} - xp_{k+1})`,
//! `P_k += C (Ps_{k+1} - Pp_{k+1}) C^T` (then symmetrized),
//!
//! where `xs`, `Ps` are the smoothed values of the next step. A step whose next prior does
//! not factor keeps its filtered estimate. Step `k` reads only its own record and step
//! `k + 1`'s, so a stretch of the record whose last step already holds the smoothed values
//! smooths to the same bits as the whole record would: the host smooths segment by
//! segment that way, in bounded memory.

use crate::dynamics::{check_len, DynamicsError};
use crate::linalg::{factor_equilibrated, solve_equilibrated, symmetrize};
use crate::scalar::Real;

/// A filter's record of `steps` steps over `nx` states, flat and row-major, step after
/// step: what [`rts_smooth`] smooths.
#[derive(Debug)]
pub struct FilterRecord<'a, R> {
    /// Number of states.
    pub nx: usize,
    /// Rows of each transition that are recorded (the rest is identity), `<= nx`.
    pub rows: usize,
    /// Filtered states, `steps x nx`; smoothed in place.
    pub x: &'a mut [R],
    /// Filtered covariances, `steps x nx x nx`; smoothed in place.
    pub p: &'a mut [R],
    /// Prior states, `steps x nx`.
    pub x_prior: &'a [R],
    /// Prior covariances, `steps x nx x nx`.
    pub p_prior: &'a [R],
    /// First `rows` rows of the transition into each step, `steps x rows x nx` (the first
    /// step's is not read).
    pub transition: &'a [R],
}

/// Length of the scratch [`rts_smooth`] needs for `nx` states: `3 nx^2 + 2 nx`.
pub const fn scratch_len(nx: usize) -> usize {
    3 * nx * nx + 2 * nx
}

/// `sum` of the terms in order, starting from `-0.0` (the neutral element of float
/// addition, and what `Iterator::sum` starts from, so the bits equal those of a sum
/// written that way).
fn sum<R: Real>(terms: impl Iterator<Item = R>) -> R {
    terms.fold(R::from_f64(-0.0), |a, b| a + b)
}

/// Smooths `rec` in place (the backward pass of the Rauch-Tung-Striebel smoother, see the
/// module documentation); `scratch` needs [`scratch_len`]`(nx)` elements. Fewer than two
/// steps leave the record as it is. Slices that do not fit the number of steps in `x`, or
/// `rows > nx`, are a [`DynamicsError::Dimension`]; a short scratch is
/// [`DynamicsError::Scratch`].
pub fn rts_smooth<R: Real>(
    rec: FilterRecord<'_, R>,
    scratch: &mut [R],
) -> Result<(), DynamicsError> {
    let (nx, rows) = (rec.nx, rec.rows);
    let steps = rec.x.len().checked_div(nx).unwrap_or(0);
    check_len("x", rec.x, steps * nx)?;
    check_len("p", rec.p, steps * nx * nx)?;
    check_len("x_prior", rec.x_prior, steps * nx)?;
    check_len("p_prior", rec.p_prior, steps * nx * nx)?;
    if rows > nx {
        return Err(DynamicsError::Dimension {
            what: "rows",
            expected: nx,
            actual: rows,
        });
    }
    check_len("transition", rec.transition, steps * rows * nx)?;
    if scratch.len() < scratch_len(nx) {
        return Err(DynamicsError::Scratch);
    }
    if steps < 2 {
        return Ok(());
    }
    let nn = nx * nx;
    // `fp` then `dp` share one buffer, the prior's factor then `tmp` another
    let (c, rest) = scratch.split_at_mut(nn);
    let (fp, rest) = rest.split_at_mut(nn);
    let (lf, rest) = rest.split_at_mut(nn);
    let (col, rest) = rest.split_at_mut(nx);
    let scale = &mut rest[..nx];
    for k in (0..steps - 1).rev() {
        let tr = &rec.transition[(k + 1) * rows * nx..(k + 2) * rows * nx];
        let (p_head, p_tail) = rec.p.split_at_mut((k + 1) * nn);
        let pk = &mut p_head[k * nn..];
        let ps_next = &p_tail[..nn];
        let pp_next = &rec.p_prior[(k + 1) * nn..(k + 2) * nn];
        // F P_k: the recorded rows, the rest identity
        for r in 0..nx {
            for j in 0..nx {
                fp[r * nx + j] = if r < rows {
                    sum((0..nx).map(|m| tr[r * nx + m] * pk[m * nx + j]))
                } else {
                    pk[r * nx + j]
                };
            }
        }
        lf.copy_from_slice(pp_next);
        if factor_equilibrated(lf, nx, scale).is_err() {
            continue; // keep the filtered estimate at this step
        }
        // Pp C^T = F P_k, solved column by column
        for j in 0..nx {
            for i in 0..nx {
                col[i] = fp[i * nx + j];
            }
            solve_equilibrated(lf, nx, scale, col);
            for i in 0..nx {
                c[j * nx + i] = col[i];
            }
        }
        let (x_head, x_tail) = rec.x.split_at_mut((k + 1) * nx);
        let xk = &mut x_head[k * nx..];
        let xs_next = &x_tail[..nx];
        let xp_next = &rec.x_prior[(k + 1) * nx..(k + 2) * nx];
        for i in 0..nx {
            xk[i] += sum((0..nx).map(|j| c[i * nx + j] * (xs_next[j] - xp_next[j])));
        }
        let dp = &mut *fp;
        for i in 0..nn {
            dp[i] = ps_next[i] - pp_next[i];
        }
        let tmp = &mut *lf;
        for i in 0..nx {
            for j in 0..nx {
                tmp[i * nx + j] = sum((0..nx).map(|m| c[i * nx + m] * dp[m * nx + j]));
            }
        }
        for i in 0..nx {
            for j in 0..nx {
                pk[i * nx + j] += sum((0..nx).map(|m| tmp[i * nx + m] * c[j * nx + m]));
            }
        }
        symmetrize(pk, nx);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::{cholesky_in_place, cholesky_inverse, cholesky_solve};

    const STEPS: usize = 6;
    const NX: usize = 2;
    const NB: usize = STEPS * NX;

    /// A constant-velocity model `x = [position, velocity]`, `F = [1 h; 0 1]`, with process
    /// noise `Q = diag(q0, q1)`, position measurements of variance `r` at every step and a
    /// Gaussian prior on the first state: the filter's record, and the smoothed means and
    /// covariances from the batch least-squares problem over all the states at once (the
    /// exact answer the smoother must reproduce).
    struct Case {
        x: [f64; NB],
        p: [f64; STEPS * NX * NX],
        x_prior: [f64; NB],
        p_prior: [f64; STEPS * NX * NX],
        transition: [f64; STEPS * NX],
        batch_x: [f64; NB],
        batch_p: [f64; STEPS * NX * NX],
    }

    fn case() -> Case {
        let h = 0.1;
        let (q0, q1, r) = (1e-3, 0.2, 0.05);
        let (m0, p0) = ([0.3, -1.0], [0.5, 2.0]);
        let y: [f64; STEPS] =
            core::array::from_fn(|k| 0.3 - 0.08 * k as f64 + 0.05 * libm::sin(3.0 * k as f64));
        let mut c = Case {
            x: [0.0; NB],
            p: [0.0; STEPS * NX * NX],
            x_prior: [0.0; NB],
            p_prior: [0.0; STEPS * NX * NX],
            transition: [0.0; STEPS * NX],
            batch_x: [0.0; NB],
            batch_p: [0.0; STEPS * NX * NX],
        };
        // the Kalman filter
        let (mut x, mut p) = (m0, [[p0[0], 0.0], [0.0, p0[1]]]);
        for k in 0..STEPS {
            if k > 0 {
                x = [x[0] + h * x[1], x[1]];
                let fp = [[p[0][0] + h * p[1][0], p[0][1] + h * p[1][1]], p[1]];
                p = [
                    [fp[0][0] + h * fp[0][1] + q0, fp[0][1]],
                    [fp[1][0] + h * fp[1][1], fp[1][1] + q1],
                ];
            }
            c.x_prior[k * NX..(k + 1) * NX].copy_from_slice(&x);
            c.p_prior[k * 4..(k + 1) * 4].copy_from_slice(&[p[0][0], p[0][1], p[1][0], p[1][1]]);
            c.transition[k * NX..(k + 1) * NX].copy_from_slice(&[1.0, h]);
            let s = p[0][0] + r;
            let gain = [p[0][0] / s, p[1][0] / s];
            let e = y[k] - x[0];
            x = [x[0] + gain[0] * e, x[1] + gain[1] * e];
            let row = p[0];
            for i in 0..2 {
                for j in 0..2 {
                    p[i][j] -= gain[i] * row[j];
                }
            }
            c.x[k * NX..(k + 1) * NX].copy_from_slice(&x);
            c.p[k * 4..(k + 1) * 4].copy_from_slice(&[p[0][0], p[0][1], p[1][0], p[1][1]]);
        }
        // the batch problem: information matrix and right-hand side over all the states
        let mut lam = [0.0; NB * NB];
        let mut rhs = [0.0; NB];
        let mut add = |i: usize, j: usize, v: f64| lam[i * NB + j] += v;
        add(0, 0, 1.0 / p0[0]);
        add(1, 1, 1.0 / p0[1]);
        rhs[0] += m0[0] / p0[0];
        rhs[1] += m0[1] / p0[1];
        for k in 0..STEPS {
            add(NX * k, NX * k, 1.0 / r);
            rhs[NX * k] += y[k] / r;
        }
        let f = [[1.0, h], [0.0, 1.0]];
        let qi = [1.0 / q0, 1.0 / q1];
        for k in 0..STEPS - 1 {
            // |x_{k+1} - F x_k|^2_{Q^-1}: the residual is D z with D = [-F, I] on (k, k+1)
            let (a, b) = (NX * k, NX * (k + 1));
            for i in 0..2 {
                for j in 0..2 {
                    let ftf: f64 = (0..2).map(|m| f[m][i] * qi[m] * f[m][j]).sum();
                    add(a + i, a + j, ftf);
                    add(a + i, b + j, -f[j][i] * qi[j]);
                    add(b + i, a + j, -qi[i] * f[i][j]);
                }
                add(b + i, b + i, qi[i]);
            }
        }
        cholesky_in_place(&mut lam, NB).unwrap();
        c.batch_x = rhs;
        cholesky_solve(&lam, NB, &mut c.batch_x);
        let mut inv = [0.0; NB * NB];
        let mut col = [0.0; NB];
        cholesky_inverse(&lam, NB, &mut inv, &mut col);
        for k in 0..STEPS {
            for i in 0..2 {
                for j in 0..2 {
                    c.batch_p[k * 4 + 2 * i + j] = inv[(NX * k + i) * NB + NX * k + j];
                }
            }
        }
        c
    }

    /// The record of `c` for the smoother, with the first `x_prior` prior states.
    fn record(c: &mut Case, x_prior: usize) -> FilterRecord<'_, f64> {
        FilterRecord {
            nx: NX,
            rows: 1,
            x: &mut c.x,
            p: &mut c.p,
            x_prior: &c.x_prior[..x_prior],
            p_prior: &c.p_prior,
            transition: &c.transition,
        }
    }

    #[test]
    fn smoothing_a_constant_velocity_track_gives_the_batch_solution() {
        let mut c = case();
        // the filter alone agrees with the batch solution only at the last step
        let last = (STEPS - 1) * NX;
        assert!((c.x[last] - c.batch_x[last]).abs() < 1e-12);
        assert!(
            (c.x[0] - c.batch_x[0]).abs() > 1e-4,
            "the test must need the smoother"
        );
        let mut scratch = [0.0; scratch_len(NX)];
        let rec = record(&mut c, NB);
        rts_smooth(rec, &mut scratch).unwrap();
        for (s, b) in c.x.iter().zip(&c.batch_x) {
            assert!((s - b).abs() < 1e-12, "state {s} vs batch {b}");
        }
        for (s, b) in c.p.iter().zip(&c.batch_p) {
            assert!((s - b).abs() < 1e-12, "covariance {s} vs batch {b}");
        }
    }

    #[test]
    fn mismatched_slices_and_short_scratch_are_errors() {
        let mut c = case();
        let mut scratch = [0.0; scratch_len(NX) - 1];
        let rec = record(&mut c, NB);
        assert!(matches!(
            rts_smooth(rec, &mut scratch),
            Err(DynamicsError::Scratch)
        ));
        let mut scratch = [0.0; scratch_len(NX)];
        let rec = record(&mut c, NB - 1);
        assert!(matches!(
            rts_smooth(rec, &mut scratch),
            Err(DynamicsError::Dimension {
                what: "x_prior",
                ..
            })
        ));
    }
}

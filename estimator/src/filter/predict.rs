//! Prediction: the forward dynamics integrated over the interval in sub-steps, with the
//! covariance propagated through the exact Jacobian of each discrete step, and (with
//! `record_transition`) the Jacobian of the whole interval kept for a smoother.

use super::{health, Iekf, StepDiagnostics, XSel};
use crate::dynamics::{DynamicsError, DynamicsModel};
use crate::linalg::{axpy, symmetrize};
use crate::scalar::Real;

impl<R: Real, M: DynamicsModel<R>> Iekf<'_, R, M> {
    /// Predicts over `dt` (s) in sub-steps of at most `max_substep`.
    pub(super) fn predict(&mut self, dt: f64, diag: &mut StepDiagnostics<R>) {
        let max_sub = self.cfg.max_substep.to_f64();
        let mut nsub = if max_sub > 0.0 {
            libm::ceil(dt / max_sub) as usize
        } else {
            1
        };
        if nsub == 0 {
            nsub = 1;
        }
        if nsub > self.cfg.max_substeps.max(1) {
            nsub = self.cfg.max_substeps.max(1);
            diag.health |= health::LONG_GAP;
        }
        let h = R::from_f64(dt / nsub as f64);
        for _ in 0..nsub {
            if self.predict_once(h).is_err() {
                diag.health |= health::DYNAMICS_FAILED;
                // hold the state, grow the uncertainty as if the interval had passed
                self.add_process_noise(h);
            }
        }
    }

    /// One step of length `h` with covariance propagation: the constant-acceleration step,
    /// or with `jerk_step` the step that also carries the jerk.
    fn predict_once(&mut self, h: R) -> Result<(), DynamicsError> {
        self.derivatives_with(XSel::X, false)?;
        if self.b.qdd.iter().any(|v| !v.is_finite()) {
            return Err(DynamicsError::SingularMassMatrix(
                crate::linalg::FactorError::NotFinite,
            ));
        }
        let jerk = self.cfg.jerk_step;
        let h2h = h * h * R::from_f64(0.5);
        let h3s = h * h * h / R::from_f64(6.0);
        if jerk {
            self.jerk_into_tmpx();
            self.build_jerk_step_rows(h, h2h, h3s);
            self.propagate_built_rows();
        } else {
            self.propagate_constant_acceleration_rows(h, h2h);
        }
        self.complete_propagation(h);
        let n = self.dims.dof;
        let b = &mut self.b;
        for i in 0..n {
            let qd_old = b.x[n + i];
            if jerk {
                let j = b.tmpx[i];
                b.x[i] += h * qd_old + h2h * b.qdd[i] + h3s * j;
                b.x[n + i] = qd_old + h * b.qdd[i] + h2h * j;
            } else {
                b.x[i] += h * qd_old + h2h * b.qdd[i];
                b.x[n + i] = qd_old + h * b.qdd[i];
            }
        }
        self.add_process_noise(h);
        self.add_torque_noise(h);
        if self.cfg.record_transition {
            if !jerk {
                self.build_constant_acceleration_rows(h, h2h);
            }
            self.accumulate_built_transition();
        }
        Ok(())
    }

    /// The first `2n` rows of `P+ = A P A^T` for the constant-acceleration step into `pbar`,
    /// with `A` the first 2n rows of its Jacobian (the rest of `F` is identity):
    ///   `q+  = q + h qd + h^2/2 qdd -> [I + h^2/2 Aq, h I + h^2/2 Aqd, h^2/2 Minv, 0]`
    ///   `qd+ = qd + h qdd           -> [h Aq, I + h Aqd, h Minv, 0]`.
    /// `ap = A P` is computed row by row without forming `A`, as sums of scaled rows of `P`
    /// (contiguous, so the inner loops run without bounds checks).
    fn propagate_constant_acceleration_rows(&mut self, h: R, h2h: R) {
        let n = self.dims.dof;
        let nx = self.dims.state_len();
        let zero = R::from_f64(0.0);
        let b = &mut self.b;
        for r in 0..2 * n {
            let (i, c) = if r < n { (r, h2h) } else { (r - n, h) };
            let row = &mut b.ap[r * nx..(r + 1) * nx];
            if r < n {
                row.copy_from_slice(&b.p[i * nx..(i + 1) * nx]);
                axpy(row, h, &b.p[(n + i) * nx..(n + i + 1) * nx]);
            } else {
                row.copy_from_slice(&b.p[(n + i) * nx..(n + i + 1) * nx]);
            }
            for k in 0..n {
                axpy(row, c * b.dqdd_dq[i * n + k], &b.p[k * nx..(k + 1) * nx]);
                axpy(
                    row,
                    c * b.dqdd_dqd[i * n + k],
                    &b.p[(n + k) * nx..(n + k + 1) * nx],
                );
                axpy(
                    row,
                    c * b.dqdd_dtau[i * n + k],
                    &b.p[(2 * n + k) * nx..(2 * n + k + 1) * nx],
                );
            }
        }
        // P+ = [A P A^T, A P_rest; ., P_rest,rest]
        for r in 0..2 * n {
            // (A P) A^T row r: columns c < 2n
            for cc in 0..2 * n {
                let (i, c) = if cc < n { (cc, h2h) } else { (cc - n, h) };
                let row = &b.ap[r * nx..(r + 1) * nx];
                let mut s = zero;
                for k in 0..n {
                    s += (row[k] * b.dqdd_dq[i * n + k]
                        + row[n + k] * b.dqdd_dqd[i * n + k]
                        + row[2 * n + k] * b.dqdd_dtau[i * n + k])
                        * c;
                }
                if cc < n {
                    s += row[i] + h * row[n + i];
                } else {
                    s += row[n + i];
                }
                b.pbar[r * nx + cc] = s;
            }
            for cc in 2 * n..nx {
                b.pbar[r * nx + cc] = b.ap[r * nx + cc];
            }
        }
    }

    /// The jerk `j = Aq qd + Aqd qdd (+ Minv taudot)` into `tmpx[..n]`.
    fn jerk_into_tmpx(&mut self) {
        let n = self.dims.dof;
        let rate = self.dims.torque_rate;
        let ro = self.dims.rate_offset();
        let b = &mut self.b;
        for i in 0..n {
            let mut s = R::from_f64(0.0);
            for k in 0..n {
                s += b.dqdd_dq[i * n + k] * b.x[n + k] + b.dqdd_dqd[i * n + k] * b.qdd[k];
                if rate {
                    s += b.dqdd_dtau[i * n + k] * b.x[ro + k];
                }
            }
            b.tmpx[i] = s;
        }
    }

    /// The first `2n` rows of the jerk step's Jacobian into `fsub` (identity included). With
    /// `dj/dx` (first order) `= [Aqd Aq, Aq + Aqd Aqd, Aqd Minv, Minv]`, row i:
    ///   `q+:  e_i + h e_{n+i} + h^2/2 [Aq, Aqd, Minv, 0] + h^3/6 dj/dx`
    ///   `qd+: e_{n+i} + h [Aq, Aqd, Minv, 0] + h^2/2 dj/dx`.
    fn build_jerk_step_rows(&mut self, h: R, h2h: R, h3s: R) {
        let n = self.dims.dof;
        let nx = self.dims.state_len();
        let rate = self.dims.torque_rate;
        let ro = self.dims.rate_offset();
        let zero = R::from_f64(0.0);
        let one = R::from_f64(1.0);
        let b = &mut self.b;
        b.fsub.fill(zero);
        for i in 0..n {
            for k in 0..n {
                let (mut jq, mut jqd, mut jt) = (zero, b.dqdd_dq[i * n + k], zero);
                for m in 0..n {
                    let a = b.dqdd_dqd[i * n + m];
                    jq += a * b.dqdd_dq[m * n + k];
                    jqd += a * b.dqdd_dqd[m * n + k];
                    jt += a * b.dqdd_dtau[m * n + k];
                }
                let (aq, aqd, at) = (
                    b.dqdd_dq[i * n + k],
                    b.dqdd_dqd[i * n + k],
                    b.dqdd_dtau[i * n + k],
                );
                let (rq, rqd) = (i * nx, (n + i) * nx);
                b.fsub[rq + k] = h2h * aq + h3s * jq;
                b.fsub[rq + n + k] = h2h * aqd + h3s * jqd;
                b.fsub[rq + 2 * n + k] = h2h * at + h3s * jt;
                b.fsub[rqd + k] = h * aq + h2h * jq;
                b.fsub[rqd + n + k] = h * aqd + h2h * jqd;
                b.fsub[rqd + 2 * n + k] = h * at + h2h * jt;
                if rate {
                    b.fsub[rq + ro + k] = h3s * at;
                    b.fsub[rqd + ro + k] = h2h * at;
                }
            }
            b.fsub[i * nx + i] += one;
            b.fsub[i * nx + n + i] += h;
            b.fsub[(n + i) * nx + n + i] += one;
        }
    }

    /// The first `2n` rows of `P+ = F P F^T` into `pbar`, with the rows of `F` in `fsub`, over
    /// the columns they touch (`q, qd, tau` and the torque rates).
    fn propagate_built_rows(&mut self) {
        let n = self.dims.dof;
        let nx = self.dims.state_len();
        let ro = self.dims.rate_offset();
        let zero = R::from_f64(0.0);
        let cols_end = 3 * n;
        let rate_cols = if self.dims.torque_rate {
            ro..ro + n
        } else {
            0..0
        };
        let b = &mut self.b;
        // ap = F[:2n] P over the nonzero columns of F
        for r in 0..2 * n {
            let row = &mut b.ap[r * nx..(r + 1) * nx];
            row.fill(zero);
            for k in (0..cols_end).chain(rate_cols.clone()) {
                let a = b.fsub[r * nx + k];
                if a != zero {
                    axpy(row, a, &b.p[k * nx..(k + 1) * nx]);
                }
            }
        }
        for r in 0..2 * n {
            for cc in 0..2 * n {
                let mut s = zero;
                for k in (0..cols_end).chain(rate_cols.clone()) {
                    s += b.ap[r * nx + k] * b.fsub[cc * nx + k];
                }
                b.pbar[r * nx + cc] = s;
            }
            for cc in 2 * n..nx {
                b.pbar[r * nx + cc] = b.ap[r * nx + cc];
            }
        }
    }

    /// Completes `P+ = F P F^T` once `pbar` holds its first `2n` rows (the rest of `F` is
    /// identity), then applies the torque-rate step `tau+ = tau + h taudot` (`P <- T P T^T`, `T
    /// = I + h E`, rows then columns; the dynamics held tau over the interval) to the
    /// covariance and the state, and symmetrizes.
    fn complete_propagation(&mut self, h: R) {
        let n = self.dims.dof;
        let nx = self.dims.state_len();
        let b = &mut self.b;
        for r in 2 * n..nx {
            for cc in 0..2 * n {
                b.pbar[r * nx + cc] = b.pbar[cc * nx + r];
            }
            for cc in 2 * n..nx {
                b.pbar[r * nx + cc] = b.p[r * nx + cc];
            }
        }
        b.p.copy_from_slice(b.pbar);
        if self.dims.torque_rate {
            let ro = self.dims.rate_offset();
            for i in 0..n {
                let (t, r) = (2 * n + i, ro + i);
                for c in 0..nx {
                    let v = b.p[r * nx + c];
                    b.p[t * nx + c] += h * v;
                }
                for rr in 0..nx {
                    let v = b.p[rr * nx + r];
                    b.p[rr * nx + t] += h * v;
                }
                b.x[t] += h * b.x[r];
            }
        }
        symmetrize(b.p, nx);
    }

    /// `trans = [I_2n | 0]`: the first 2n rows of an identity transition.
    pub(super) fn reset_transition(&mut self) {
        let n = self.dims.dof;
        let nx = self.dims.state_len();
        self.b.trans.fill(R::from_f64(0.0));
        for r in 0..2 * n {
            self.b.trans[r * nx + r] = R::from_f64(1.0);
        }
    }

    /// The first `2n` rows of the constant-acceleration step's Jacobian into `fsub` (the
    /// matrix `A` of [`Self::propagate_constant_acceleration_rows`], formed).
    fn build_constant_acceleration_rows(&mut self, h: R, h2h: R) {
        let n = self.dims.dof;
        let nx = self.dims.state_len();
        let zero = R::from_f64(0.0);
        let one = R::from_f64(1.0);
        let b = &mut self.b;
        for r in 0..2 * n {
            let (i, c) = if r < n { (r, h2h) } else { (r - n, h) };
            for k in 0..n {
                b.fsub[r * nx + k] = c * b.dqdd_dq[i * n + k];
                b.fsub[r * nx + n + k] = c * b.dqdd_dqd[i * n + k];
                b.fsub[r * nx + 2 * n + k] = c * b.dqdd_dtau[i * n + k];
            }
            for k in 3 * n..nx {
                b.fsub[r * nx + k] = zero;
            }
            if r < n {
                b.fsub[r * nx + i] += one;
                b.fsub[r * nx + n + i] += h;
            } else {
                b.fsub[r * nx + n + i] += one;
            }
        }
    }

    /// `trans <- F_sub trans` with the sub-step's rows already in `fsub`: `new = fsub[:, :2n]
    /// trans + [0 | fsub[:, 2n:]]`.
    fn accumulate_built_transition(&mut self) {
        let n = self.dims.dof;
        let nx = self.dims.state_len();
        let zero = R::from_f64(0.0);
        let b = &mut self.b;
        for r in 0..2 * n {
            for c in 0..nx {
                let mut v = if c >= 2 * n { b.fsub[r * nx + c] } else { zero };
                for k in 0..2 * n {
                    v += b.fsub[r * nx + k] * b.trans[k * nx + c];
                }
                b.ap[r * nx + c] = v;
            }
        }
        b.trans.copy_from_slice(&b.ap[..2 * n * nx]);
    }

    /// The first `2n` rows of the Jacobian of the last prediction (the rest is identity,
    /// except with torque-rate states: not supported by this accessor), `2n x nx` row-major;
    /// `[I | 0]` when no prediction was made. Needs `record_transition`.
    pub fn transition(&self) -> &[R] {
        self.b.trans
    }

    /// The prior (predicted) state and covariance of the last step.
    pub fn prior(&self) -> (&[R], &[R]) {
        (self.b.xbar, self.b.pbar)
    }
}

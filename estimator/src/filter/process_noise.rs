//! Process noise: the random walks of every state group over an interval, with their
//! exact discretization where a walk moves other states within the interval (velocity
//! noise on the angles, torque noise on the motion, torque-rate noise on the torque).

use super::Iekf;
use crate::dynamics::DynamicsModel;
use crate::linalg::{mul, mul_transposed};
use crate::scalar::Real;

impl<R: Real, M: DynamicsModel<R>> Iekf<'_, R, M> {
    /// Adds the process noise of an interval `h`. The velocity noise is a white acceleration
    /// of intensity `qd^2`, discretized exactly: it also moves the angle within the interval,
    /// `Q = qd^2 [h^3/3, h^2/2; h^2/2, h]` per joint (leaving out the angle terms made the
    /// angles overconfident: NEES about 2 on the simulated trials).
    pub(super) fn add_process_noise(&mut self, h: R) {
        let nx = self.dims.state_len();
        let n = self.dims.dof;
        let pn = self.cfg.process;
        let groups = pn.by_group();
        for i in 0..nx {
            let s = self.dims.group_value(i, &groups);
            self.b.p[i * nx + i] += s * s * h;
        }
        add_integrated_noise(self.b.p, nx, n, 0, n, pn.qd, h);
        // the torque-rate walk moves the torque within the interval the same way
        if self.dims.torque_rate {
            add_integrated_noise(
                self.b.p,
                nx,
                n,
                2 * n,
                self.dims.rate_offset(),
                pn.torque_rate,
                h,
            );
        }
    }

    /// The torque noise of an interval `h`. Its spectral density on the torque block is
    /// `S = sigma_tau^2 I + sigma_a^2 M M^T + sigma_p^2 K K^T` (isotropic, inertia-shaped and
    /// pose-shaped walks; `M = L L^T` and `K = -M dqdd/dq`, the inverse dynamics' sensitivity to
    /// the angles, from the last forward dynamics). The shaped parts are added to the torque
    /// block here (the isotropic one with the other diagonal noise), and the walk's effect on
    /// the motion within the interval, discretized exactly like the velocity noise: with `A =
    /// M^-1 S` and `B = A M^-T`, `P_qd,tau += A h^2/2`, `P_qd,qd += B h^3/3`, `P_q,tau += A
    /// h^3/6`, `P_q,qd += B h^4/8`, `P_q,q += B h^5/20` (leaving it out made the velocities
    /// overconfident on data from the filter's own model). With torque-rate states the rate
    /// block gets `h (sigma_j^2 M M^T + sigma_pr^2 K K^T)`; the rate walk's own effect on the
    /// torque within the interval is in [`add_integrated_noise`], its effect on the motion
    /// (order `h^4` in the velocity) is left out.
    pub(super) fn add_torque_noise(&mut self, h: R) {
        let pn = self.cfg.process;
        let zero = R::from_f64(0.0);
        let (sj, spr) = if self.dims.torque_rate {
            (pn.tau_jerk, pn.tau_pose_rate)
        } else {
            (zero, zero)
        };
        let on = |s: R| s > zero;
        let inertia = on(pn.tau_accel) || on(sj);
        let pose = on(pn.tau_pose) || on(spr);
        if !inertia && !pose && !on(pn.tau) {
            return;
        }
        let ro = self.dims.rate_offset();
        let n = self.dims.dof;
        let nn = n * n;
        let nx = self.dims.state_len();
        let b = &mut self.b;
        // scratch in `ap` (2n x nx >= 6 n^2): M, K, S, S_rate, A, B
        let (m, rest) = b.ap.split_at_mut(nn);
        let (k_pose, rest) = rest.split_at_mut(nn);
        let (s_tau, rest) = rest.split_at_mut(nn);
        let (s_rate, rest) = rest.split_at_mut(nn);
        let (a_m, rest) = rest.split_at_mut(nn);
        let b_m = &mut rest[..nn];
        let l = &*b.mass_chol;
        let minv = &*b.dqdd_dtau;
        if inertia || pose {
            for i in 0..n {
                for j in 0..n {
                    let mut s = zero;
                    for k in 0..=i.min(j) {
                        s += l[i * n + k] * l[j * n + k];
                    }
                    m[i * n + j] = s;
                }
            }
        }
        if pose {
            mul(m, b.dqdd_dq, k_pose, n);
            for v in k_pose.iter_mut() {
                *v = -*v;
            }
        }
        let var = |s: R| if on(s) { s * s } else { zero };
        let (va, vj, vp, vpr, vt) = (
            var(pn.tau_accel),
            var(sj),
            var(pn.tau_pose),
            var(spr),
            var(pn.tau),
        );
        // M M^T and K K^T in the scratch that A and B take over below
        if inertia {
            mul_transposed(m, m, a_m, n);
        }
        if pose {
            mul_transposed(k_pose, k_pose, b_m, n);
        }
        for ij in 0..nn {
            let (mut st, mut sr) = (zero, zero);
            if inertia {
                st += va * a_m[ij];
                sr += vj * a_m[ij];
            }
            if pose {
                st += vp * b_m[ij];
                sr += vpr * b_m[ij];
            }
            s_tau[ij] = st;
            s_rate[ij] = sr;
        }
        for i in 0..n {
            for j in 0..n {
                b.p[(2 * n + i) * nx + 2 * n + j] += h * s_tau[i * n + j];
                if self.dims.torque_rate {
                    b.p[(ro + i) * nx + ro + j] += h * s_rate[i * n + j];
                }
            }
            // the isotropic walk joins S for the coupling (its diagonal is already in P)
            s_tau[i * n + i] += vt;
        }
        // A = M^-1 S, B = A M^-T
        mul(minv, s_tau, a_m, n);
        mul_transposed(a_m, minv, b_m, n);
        let h2 = h * h;
        let h3 = h2 * h;
        let c_qd_tau = h2 * R::from_f64(0.5);
        let c_qd_qd = h3 / R::from_f64(3.0);
        let c_q_tau = h3 / R::from_f64(6.0);
        let c_q_qd = h3 * h / R::from_f64(8.0);
        let c_q_q = h3 * h2 / R::from_f64(20.0);
        for i in 0..n {
            for j in 0..n {
                let (a, bb) = (a_m[i * n + j], b_m[i * n + j]);
                let (qi, qdi) = (i, n + i);
                let (qj, qdj, tj) = (j, n + j, 2 * n + j);
                // cross blocks on both sides (A is not symmetric; B is)
                b.p[qdi * nx + tj] += c_qd_tau * a;
                b.p[tj * nx + qdi] += c_qd_tau * a;
                b.p[qi * nx + tj] += c_q_tau * a;
                b.p[tj * nx + qi] += c_q_tau * a;
                b.p[qdi * nx + qdj] += c_qd_qd * bb;
                b.p[qi * nx + qdj] += c_q_qd * bb;
                b.p[qdj * nx + qi] += c_q_qd * bb;
                b.p[qi * nx + qj] += c_q_q * bb;
            }
        }
    }
}

/// The part of a white noise of intensity `sigma^2` on the rates `x[rate..rate + n]` that
/// integrates into the values `x[value..value + n]` over an interval `h` (exact
/// discretization: `sigma^2 h^3/3` on each value, `sigma^2 h^2/2` between it and its rate;
/// the `sigma^2 h` on the rate itself is the plain random walk).
fn add_integrated_noise<R: Real>(
    p: &mut [R],
    nx: usize,
    n: usize,
    value: usize,
    rate: usize,
    sigma: R,
    h: R,
) {
    let a = sigma * sigma;
    if !(a > R::from_f64(0.0)) {
        return;
    }
    let h2 = h * h;
    let vv = a * h2 * h * R::from_f64(1.0 / 3.0);
    let vr = a * h2 * R::from_f64(0.5);
    for i in 0..n {
        let (v, r) = (value + i, rate + i);
        p[v * nx + v] += vv;
        p[v * nx + r] += vr;
        p[r * nx + v] += vr;
    }
}

//! The health monitor ([`super::MonitorConfig`]): when the motion is lost (a blackout, a
//! gap in time, a divergence) and how it is re-acquired, the plausibility checks of the
//! state and covariance, the windowed block statistics, and the stuck-sensor detector.

use super::blocks::Block;
use super::{health, BlockStatus, Iekf, StepDiagnostics};
use crate::dynamics::DynamicsModel;
use crate::linalg::dot;
use crate::scalar::Real;

impl<R: Real, M: DynamicsModel<R>> Iekf<'_, R, M> {
    /// Sets the position limits of joint `joint` (rad or m, `lo <= hi`); beyond them by more
    /// than `monitor.limit_margin` the filter counts as diverged. Joints start without
    /// limits. Returns false (and changes nothing) for a joint the model does not have or
    /// limits that are NaN or reversed.
    #[allow(clippy::eq_op)] // `lo != lo`: the NaN test (`Real` has no `is_nan`)
    pub fn set_joint_limits(&mut self, joint: usize, lo: R, hi: R) -> bool {
        // NaN fails the comparison
        if joint >= self.dims.dof || !(lo <= hi) {
            return false;
        }
        self.b.limits[2 * joint] = lo;
        self.b.limits[2 * joint + 1] = hi;
        true
    }

    /// Whether joint `j`'s angle is undetermined: a stuck or dead accelerometer's gravity
    /// direction was what determined it (see [`health::ANGLE_UNDETERMINED`]).
    pub fn angle_undetermined(&self, j: usize) -> bool {
        j < self.dims.dof && self.b.unobserved[j] > R::from_f64(0.0)
    }

    /// Whether the motion is lost and held, waiting for measurements to re-acquire it.
    pub fn motion_lost(&self) -> bool {
        self.lost
    }

    /// Windowed mean of block `b`'s normalized innovation squared (an exponential window of
    /// `monitor.window` steps over the steps where it was computed; NaN before the first).
    pub fn block_nis_mean(&self, b: usize) -> R {
        self.b
            .nis_ema
            .get(b)
            .copied()
            .unwrap_or(R::from_f64(f64::NAN))
    }

    /// Windowed fraction of the read IMU blocks that the gate rejected.
    pub fn rejected_fraction(&self) -> R {
        self.reject_ema
    }

    /// Clears the monitor's memory (at a reset of the filter).
    pub(super) fn reset_monitor(&mut self) {
        let nan = R::from_f64(f64::NAN);
        self.b.stuck_last.fill(nan);
        self.b.stuck_pred.fill(nan);
        self.b.stuck_count.fill(R::from_f64(0.0));
        self.b.stuck_moved.fill(R::from_f64(0.0));
        self.b.stuck_pred_prev.fill(nan);
        self.b.stuck_dy2.fill(nan);
        self.b.stuck_noisy.fill(R::from_f64(0.0));
        self.b.nis_ema.fill(nan);
        self.b.imu_reject_ema.fill(R::from_f64(0.0));
        self.b.unobserved.fill(R::from_f64(0.0));
        self.b.acc_stuck.fill(R::from_f64(0.0));
        self.blind = 0.0;
        self.lost = false;
        self.reacquire_left = 0;
        self.reject_ema = R::from_f64(0.0);
        self.diverged = false;
    }

    /// Whether an interval `dt` (s) after a blind time of `self.blind` must not be
    /// integrated: it would take the blind time, or it is itself, longer than `hold`.
    pub(super) fn loses_motion_over(&self, dt: f64) -> bool {
        let hold = self.cfg.monitor.hold.to_f64();
        hold > 0.0 && (dt > hold || self.blind + dt > hold)
    }

    /// Loses the motion: holds `q` and `tau` (not integrated until measurements come back),
    /// raises the torques' standard deviations to at least `lost_tau_std` and clears the
    /// motion states' cross-covariances (registrations and biases keep theirs). The angles'
    /// and velocities' uncertainty is raised when the measurements return
    /// ([`Iekf::inflate_lost_motion`]), by how far the joints can have moved in the blind time;
    /// `diverged`: the state itself is wrong, every motion state gets the `lost_*` values.
    pub(super) fn lose_motion(&mut self, diverged: bool, diag: &mut StepDiagnostics<R>) {
        let d = self.dims;
        let (n, nx) = (d.dof, d.state_len());
        let m = self.cfg.monitor;
        let zero = R::from_f64(0.0);
        let b = &mut self.b;
        for i in 0..3 * n {
            let keep = b.p[i * nx + i];
            for c in 0..nx {
                b.p[i * nx + c] = zero;
                b.p[c * nx + i] = zero;
            }
            let s = match i / n {
                0 if !diverged => zero,
                0 => m.lost_q_std,
                1 if !diverged => zero,
                1 => m.lost_qd_std,
                _ => m.lost_tau_std,
            };
            b.p[i * nx + i] = if keep > s * s && keep.is_finite() {
                keep
            } else {
                s * s
            };
            if !b.x[i].is_finite() || (diverged && i >= n && i < 2 * n) {
                b.x[i] = zero;
            }
        }
        if d.torque_rate {
            let ro = d.rate_offset();
            for i in ro..ro + n {
                b.x[i] = zero;
            }
        }
        diag.health |= health::MOTION_LOST;
        if !self.lost {
            self.counters.motion_lost += 1;
        }
        self.lost = true;
        self.reject_ema = zero;
        self.b.imu_reject_ema.fill(zero);
    }

    /// Before the update that re-acquires a lost motion (blind for `blind` s): each angle's
    /// standard deviation is raised to how far the joint can have moved, `|qd| T +
    /// lost_accel T^2 / 2` (at most `lost_q_std`), and the velocities are unknown (zero,
    /// `lost_qd_std`).
    pub(super) fn inflate_lost_motion(&mut self, blind: f64) {
        let d = self.dims;
        let (n, nx) = (d.dof, d.state_len());
        let m = self.cfg.monitor;
        let t = R::from_f64(blind);
        let b = &mut self.b;
        for j in 0..n {
            let mut s = b.x[n + j].abs() * t + m.lost_accel * t * t * R::from_f64(0.5);
            if !(s < m.lost_q_std) {
                s = m.lost_q_std;
            }
            let v = &mut b.p[j * nx + j];
            if !(*v >= s * s) {
                *v = s * s;
            }
            let vd = &mut b.p[(n + j) * nx + n + j];
            if !(*vd >= m.lost_qd_std * m.lost_qd_std) {
                *vd = m.lost_qd_std * m.lost_qd_std;
            }
            b.x[n + j] = R::from_f64(0.0);
        }
    }

    /// Whether this update re-acquires the motion (the gate is off and the iterations are
    /// raised).
    pub(super) fn reacquiring(&self) -> bool {
        self.lost || self.reacquire_left > 0
    }

    /// After an update: the blind time, the end of a loss (a re-acquisition), the windowed
    /// statistics and the plausibility checks ([`Iekf::check_plausible`]).
    pub(super) fn monitor_after_update(&mut self, dt: f64, diag: &mut StepDiagnostics<R>) {
        let d = self.dims;
        let one = R::from_f64(1.0);
        let mut motion_used = false;
        let (mut imu_read, mut imu_rejected) = (0u32, 0u32);
        let a = one / R::from_f64(self.cfg.monitor.window.max(1) as f64);
        let reacquiring = self.reacquiring();
        for blk in d.blocks() {
            let st = self.b.status[blk.id];
            if st == BlockStatus::Used && blk.is_gated() {
                motion_used = true;
            }
            if blk.is_imu() && matches!(st, BlockStatus::Used | BlockStatus::Rejected) {
                imu_read += 1;
                imu_rejected += (st == BlockStatus::Rejected) as u32;
            }
            // the statistics of the used blocks only (outliers must not loosen the gate),
            // and not while re-acquiring (the held state is far from the readings)
            let nis = self.b.nis[blk.id];
            if st == BlockStatus::Used && nis.is_finite() && !reacquiring {
                let e = &mut self.b.nis_ema[blk.id];
                *e = if !e.is_finite() {
                    nis
                } else {
                    *e + a * (nis - *e)
                };
            }
        }
        if self.watch_unobserved() {
            diag.health |= health::ANGLE_UNDETERMINED;
            self.counters.undetermined_steps += 1;
        }
        if motion_used {
            self.blind = 0.0;
            if self.lost {
                self.lost = false;
                self.reacquire_left = self.cfg.monitor.reacquire_steps;
                self.counters.reacquisitions += 1;
                diag.health |= health::REACQUIRED;
            } else if self.reacquire_left > 0 {
                self.reacquire_left -= 1;
            }
        } else {
            self.blind += dt;
        }
        if self.lost {
            diag.health |= health::MOTION_LOST;
            return;
        }
        if imu_read > 0 {
            let f = R::from_f64(imu_rejected as f64 / imu_read as f64);
            self.reject_ema += a * (f - self.reject_ema);
        }
        // per IMU: both its blocks rejected says the state is wrong where it looks (a faulty
        // sensor shows in one block, or agrees in the other)
        for k in 0..d.imus {
            let (g, ac) = (self.b.status[2 * k], self.b.status[2 * k + 1]);
            let read = |s: BlockStatus| matches!(s, BlockStatus::Used | BlockStatus::Rejected);
            if read(g) && read(ac) {
                let both = (g == BlockStatus::Rejected && ac == BlockStatus::Rejected) as u8;
                let e = &mut self.b.imu_reject_ema[k];
                *e += a * (R::from_f64(both as f64) - *e);
            }
        }
        self.check_plausible(diag, motion_used);
    }

    /// The plausibility checks after an update. A non-finite state, a covariance with a
    /// non-positive or non-finite variance, or a windowed rejection above
    /// `diverged_rejection` (over all IMU blocks, or of both blocks of one IMU): the filter
    /// has diverged and loses the motion. A joint speed beyond `max_speed`: that velocity is
    /// reset to zero with `lost_qd_std`. An angle beyond its limits by more than
    /// `limit_margin`: a joint whose range is a full turn is wrapped by a turn (the same
    /// pose), any other is put back on its limit with `lost_q_std`. Each counts as a
    /// divergence episode (the wrap does not).
    fn check_plausible(&mut self, diag: &mut StepDiagnostics<R>, motion_used: bool) {
        let d = self.dims;
        let (n, nx) = (d.dof, d.state_len());
        let m = self.cfg.monitor;
        let zero = R::from_f64(0.0);
        let mut lost = false;
        for i in 0..nx {
            let v = self.b.p[i * nx + i];
            if !self.b.x[i].is_finite() || !v.is_finite() || v <= zero {
                lost = true;
            }
        }
        if m.diverged_rejection > zero {
            lost |= self.reject_ema > m.diverged_rejection;
            lost |= self
                .b
                .imu_reject_ema
                .iter()
                .any(|e| *e > m.diverged_rejection);
        }
        let mut repaired = false;
        if !lost {
            let turn = R::from_f64(2.0 * core::f64::consts::PI);
            for j in 0..n {
                let b = &mut self.b;
                if m.max_speed > zero && b.x[n + j].abs() > m.max_speed {
                    b.x[n + j] = zero;
                    clear_row(b.p, nx, n + j, m.lost_qd_std * m.lost_qd_std);
                    repaired = true;
                }
                let (lo, hi) = (b.limits[2 * j], b.limits[2 * j + 1]);
                let q = b.x[j];
                if q >= lo - m.limit_margin && q <= hi + m.limit_margin {
                    continue;
                }
                if hi - lo >= turn * R::from_f64(1.0 - 1e-9) {
                    b.x[j] = if q > hi { q - turn } else { q + turn };
                } else {
                    b.x[j] = if q > hi { hi } else { lo };
                    clear_row(b.p, nx, j, m.lost_q_std * m.lost_q_std);
                    repaired = true;
                }
            }
        }
        if lost || repaired {
            diag.health |= health::DIVERGED;
            if !self.diverged {
                self.counters.divergences += 1;
            }
            self.diverged = true;
            if lost {
                self.lose_motion(true, diag);
            }
        } else if motion_used {
            self.diverged = false;
        }
    }

    /// The stuck detector's look at a usable IMU block's reading `ym` in `select_blocks`:
    /// counts bit-identical repeats; true when the block is stuck (skip it).
    pub(super) fn reading_stuck(&mut self, blk: &Block, ym: &[R; 3]) -> bool {
        let ns = self.cfg.monitor.stuck_samples;
        if ns == 0 || !blk.is_imu() {
            return false;
        }
        let id = blk.id;
        let last = &mut self.b.stuck_last[3 * id..3 * id + 3];
        let same = last.iter().zip(ym).all(|(a, b)| a == b);
        let mut dy2 = R::from_f64(0.0);
        for (a, b) in last.iter().zip(ym) {
            dy2 += (*a - *b) * (*a - *b);
        }
        // kept for watch_prediction's noise test (NaN before the first reading: no test)
        self.b.stuck_dy2[id] = if same { R::from_f64(0.0) } else { dy2 };
        if same {
            self.b.stuck_count[id] += R::from_f64(1.0);
        } else {
            last.copy_from_slice(ym);
            self.b.stuck_count[id] = R::from_f64(0.0);
            self.b.stuck_moved[id] = R::from_f64(0.0);
            self.b.stuck_pred[3 * id] = R::from_f64(f64::NAN);
        }
        // a dead sensor reads zero; a working accelerometer never does (gravity), a still
        // gyroscope of a noiseless simulation does: only the accelerometer counts as dead
        let zero = R::from_f64(0.0);
        let dead = blk.kind == super::BlockKind::Acc && ym.iter().all(|v| *v == zero);
        let stuck = self.b.stuck_count[id] >= R::from_f64(ns as f64)
            && (dead || self.b.stuck_moved[id] > zero || self.b.stuck_noisy[id] > zero);
        if stuck && !self.stuck_now(id) {
            self.counters.stuck_episodes += 1;
        }
        stuck
    }

    /// Whether block `id` was stuck in the previous step.
    fn stuck_now(&self, id: usize) -> bool {
        self.b.status[id] == BlockStatus::Stuck
    }

    /// The stuck detector's look at a used IMU block's prediction `yp` (weight `w`): the
    /// prediction when the reading started to repeat is kept; the block has moved when the
    /// prediction since differs by more than `stuck_sigma` standard deviations, and so has
    /// the other block of the same IMU (a sensor that resets or dies freezes both; a slow
    /// rotation shows in the gyroscope long before the accelerometer).
    pub(super) fn watch_prediction(&mut self, blk: &Block, yp: &[R; 3], w: R) {
        if self.cfg.monitor.stuck_samples == 0 || !blk.is_imu() {
            return;
        }
        let id = blk.id;
        // a noisy sensor: its reading changed by far more than its prediction did (noise,
        // not motion); a noisy sensor that repeats bit for bit is stuck even at rest, a
        // noiseless simulation's still sensor never counts as noisy
        let prev = &mut self.b.stuck_pred_prev[3 * id..3 * id + 3];
        let mut dp2 = R::from_f64(0.0);
        for (a, b) in prev.iter().zip(yp) {
            dp2 += (*a - *b) * (*a - *b);
        }
        let dy2 = self.b.stuck_dy2[id];
        if dy2.is_finite()
            && dp2.is_finite()
            && dy2 > R::from_f64(9.0) * dp2
            && dy2 > R::from_f64(0.0)
        {
            self.b.stuck_noisy[id] = R::from_f64(1.0);
        }
        prev.copy_from_slice(yp);
        let p0 = &mut self.b.stuck_pred[3 * id..3 * id + 3];
        if !p0[0].is_finite() {
            p0.copy_from_slice(yp);
            return;
        }
        let mut d2 = R::from_f64(0.0);
        for (a, b) in p0.iter().zip(yp) {
            d2 += (*a - *b) * (*a - *b);
        }
        // in the block's own innovation scale: a filter whose noise is set far above the
        // sensor's (windowed NIS << size) sees a stuck sensor as soon as it departs
        let s = self.cfg.monitor.stuck_sigma;
        let ema = self.b.nis_ema[id];
        let scale = if ema.is_finite() && ema < R::from_f64(3.0) {
            let f = ema / R::from_f64(3.0);
            if f > R::from_f64(1e-4) {
                f
            } else {
                R::from_f64(1e-4)
            }
        } else {
            R::from_f64(1.0)
        };
        if d2 * w > s * s * scale {
            self.b.stuck_moved[id] = R::from_f64(1.0);
            self.b.stuck_moved[id ^ 1] = R::from_f64(1.0);
        }
    }
}

impl<R: Real, M: DynamicsModel<R>> Iekf<'_, R, M> {
    /// When the set of stuck accelerometers changes: which joints' angles the gravity
    /// directions of all the model's accelerometers determine and those still reading do
    /// not (in a planar chain whose middle sensor died, the split of the two angles around
    /// it): [`Iekf::angle_undetermined`]. Only the motion terms of the other
    /// accelerometers then tell those angles apart, through the model, and the covariance
    /// believes them (its deviation stays under a degree where the angle is off by 2 to 90);
    /// [`Iekf::std`] reports such an angle with `lost_q_std` at least. Returns whether some
    /// angle is undetermined. Uses the derivative buffers as scratch (every step refills
    /// them before use).
    fn watch_unobserved(&mut self) -> bool {
        let d = self.dims;
        let (one, zero) = (R::from_f64(1.0), R::from_f64(0.0));
        let mut changed = false;
        for k in 0..d.imus {
            let s = if self.b.status[2 * k + 1] == BlockStatus::Stuck {
                one
            } else {
                zero
            };
            changed |= s != self.b.acc_stuck[k];
            self.b.acc_stuck[k] = s;
        }
        if !changed {
            return self.b.unobserved.iter().any(|u| *u > zero);
        }
        self.b.unobserved.fill(zero);
        if self.b.acc_stuck.iter().all(|s| *s == zero) {
            return false;
        }
        let n = d.dof;
        // a sensor model that fails leaves every angle as it was (determined)
        if self.tilt_jacobian().is_none() {
            return false;
        }
        // the tilt information J^T J of all accelerometers in dqdd_dq, of the reading ones
        // in dqdd_dqd
        let b = &mut self.b;
        tilt_information(b.dy_dqd, b.acc_stuck, false, b.dqdd_dq, n);
        tilt_information(b.dy_dqd, b.acc_stuck, true, b.dqdd_dqd, n);
        let all = tilt_determined(b.dqdd_dq, b.mass_chol, b.qdd_eval, n);
        let live = tilt_determined(b.dqdd_dqd, b.mass_chol, b.qdd_eval, n);
        let mut any = false;
        for j in 0..n.min(64) {
            if all & (1 << j) != 0 && live & (1 << j) == 0 {
                b.unobserved[j] = one;
                any = true;
            }
        }
        any
    }

    /// The Jacobian of every accelerometer's gravity direction (its reading at rest, unit
    /// length) with respect to the angles at the current state, by forward differences, into
    /// `dy_dqd` (`3 imus x n`, row `3 k + r` for IMU `k`); the rows of a reading of zero
    /// length are zero. `None` when the sensor model fails.
    fn tilt_jacobian(&mut self) -> Option<()> {
        let d = self.dims;
        let n = d.dof;
        let zero = R::from_f64(0.0);
        let h = R::from_f64(TILT_STEP);
        let b = &mut self.b;
        b.step[..n].fill(zero);
        b.tmpx[..n].copy_from_slice(&b.x[..n]);
        self.model
            .sensors(&b.tmpx[..n], &b.step[..n], &b.step[..n], b.y)
            .ok()?;
        for j in 0..n {
            b.tmpx[j] = b.x[j] + h;
            self.model
                .sensors(&b.tmpx[..n], &b.step[..n], &b.step[..n], b.y_eval)
                .ok()?;
            b.tmpx[j] = b.x[j];
            for k in 0..d.imus {
                let off = 6 * k + 3;
                let (a0, a1) = (&b.y[off..off + 3], &b.y_eval[off..off + 3]);
                let (n0, n1) = (dot(a0, a0).sqrt(), dot(a1, a1).sqrt());
                let used = n0 > zero && n1 > zero;
                for r in 0..3 {
                    b.dy_dqd[(3 * k + r) * n + j] = if used {
                        (a1[r] / n1 - a0[r] / n0) / h
                    } else {
                        zero
                    };
                }
            }
        }
        Some(())
    }
}

/// The regularized information `J^T J + TILT_EPS I` (`n x n`, into `info`) of the tilt
/// Jacobian `jac` ([`Iekf::tilt_jacobian`], `3 x stuck.len()` rows), over every IMU's rows
/// or (`live_only`) over those whose `stuck` flag is zero.
fn tilt_information<R: Real>(jac: &[R], stuck: &[R], live_only: bool, info: &mut [R], n: usize) {
    let zero = R::from_f64(0.0);
    for i in 0..n {
        for c in 0..n {
            let mut s = zero;
            for (k, st) in stuck.iter().enumerate() {
                if live_only && *st != zero {
                    continue;
                }
                for r in 3 * k..3 * k + 3 {
                    s += jac[r * n + i] * jac[r * n + c];
                }
            }
            info[i * n + c] = s;
        }
        info[i * n + i] += R::from_f64(TILT_EPS);
    }
}

/// Finite-difference step of the tilt Jacobian, rad (f32 keeps four digits of it).
const TILT_STEP: f64 = 1e-3;
/// Regularization of the tilt information (per unit tilt per radian, squared): a direction
/// no tilt sees has a variance of about its inverse.
const TILT_EPS: f64 = 1e-4;

/// The joints (bit mask) whose marginal variance from the regularized tilt information
/// `info` (`n x n`, overwritten by its factor) is small: under 100 (a determined angle has
/// about 1 per unit tilt per radian, a null direction `1 / TILT_EPS`). `inv` (`n x n`) and
/// `col` (`n`) are scratch.
fn tilt_determined<R: Real>(info: &mut [R], inv: &mut [R], col: &mut [R], n: usize) -> u64 {
    if crate::linalg::cholesky_in_place(&mut info[..n * n], n).is_err() {
        return 0;
    }
    crate::linalg::cholesky_inverse(&info[..n * n], n, &mut inv[..n * n], &mut col[..n]);
    let mut mask = 0u64;
    for j in 0..n.min(64) {
        if inv[j * n + j] < R::from_f64(1e2) {
            mask |= 1 << j;
        }
    }
    mask
}

/// Clears row and column `i` of the `nx x nx` covariance `p` and sets its variance to `v`.
fn clear_row<R: Real>(p: &mut [R], nx: usize, i: usize, v: R) {
    for c in 0..nx {
        p[i * nx + c] = R::from_f64(0.0);
        p[c * nx + i] = R::from_f64(0.0);
    }
    p[i * nx + i] = v;
}

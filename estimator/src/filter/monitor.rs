//! The health monitor ([`super::MonitorConfig`]): when the motion is lost (a blackout, a
//! gap in time, a divergence) and how it is re-acquired, the plausibility checks of the
//! state and covariance, the windowed block statistics, and the stuck-sensor detector.

use super::blocks::Block;
use super::{health, BlockStatus, Iekf, StepDiagnostics};
use crate::dynamics::DynamicsModel;
use crate::scalar::Real;

impl<R: Real, M: DynamicsModel<R>> Iekf<'_, R, M> {
    /// Sets the position limits of joint `joint` (rad or m, `lo <= hi`); beyond them by more
    /// than `monitor.limit_margin` the filter counts as diverged. Joints start without
    /// limits. Returns false (and changes nothing) for a joint the model does not have or
    /// limits that are NaN or reversed.
    pub fn set_joint_limits(&mut self, joint: usize, lo: R, hi: R) -> bool {
        if joint >= self.dims.dof || lo != lo || hi != hi || lo > hi {
            return false;
        }
        self.b.limits[2 * joint] = lo;
        self.b.limits[2 * joint + 1] = hi;
        true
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
        self.b.nis_ema.fill(nan);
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

    /// Loses the motion: holds `q` and `tau`, zeroes `qd`, raises the standard deviations of
    /// the motion states to at least the `lost_*` values and clears their cross-covariances
    /// (the registrations and biases keep theirs).
    pub(super) fn lose_motion(&mut self, diag: &mut StepDiagnostics<R>) {
        let d = self.dims;
        let (n, nx) = (d.dof, d.state_len());
        let m = self.cfg.monitor;
        let zero = R::from_f64(0.0);
        let b = &mut self.b;
        for i in 0..3 * n {
            let s = match i / n {
                0 => m.lost_q_std,
                1 => m.lost_qd_std,
                _ => m.lost_tau_std,
            };
            let keep = b.p[i * nx + i];
            for c in 0..nx {
                b.p[i * nx + c] = zero;
                b.p[c * nx + i] = zero;
            }
            b.p[i * nx + i] = if keep > s * s && keep.is_finite() {
                keep
            } else {
                s * s
            };
            if (n..2 * n).contains(&i) || !b.x[i].is_finite() {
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
    }

    /// Whether this update re-acquires the motion (the gate is off and the iterations are
    /// raised).
    pub(super) fn reacquiring(&self) -> bool {
        self.lost || self.reacquire_left > 0
    }

    /// After an update: the blind time, the end of a loss (a re-acquisition), the windowed
    /// statistics and the plausibility checks; an implausible state loses the motion.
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
        if self.implausible() {
            diag.health |= health::DIVERGED;
            if !self.diverged {
                self.counters.divergences += 1;
            }
            self.diverged = true;
            self.lose_motion(diag);
        } else if motion_used {
            self.diverged = false;
        }
    }

    /// The plausibility checks: a non-finite state, a covariance with a non-positive or
    /// non-finite variance, a joint speed beyond `max_speed`, an angle beyond its limits by
    /// more than `limit_margin`, or a windowed rejected fraction above `diverged_rejection`.
    fn implausible(&self) -> bool {
        let d = self.dims;
        let (n, nx) = (d.dof, d.state_len());
        let m = self.cfg.monitor;
        let zero = R::from_f64(0.0);
        let b = &self.b;
        for i in 0..nx {
            let v = b.p[i * nx + i];
            if !b.x[i].is_finite() || !v.is_finite() || v <= zero {
                return true;
            }
        }
        for j in 0..n {
            let (q, qd) = (b.x[j], b.x[n + j]);
            if m.max_speed > zero && qd.abs() > m.max_speed {
                return true;
            }
            let (lo, hi) = (b.limits[2 * j], b.limits[2 * j + 1]);
            if q < lo - m.limit_margin || q > hi + m.limit_margin {
                return true;
            }
        }
        m.diverged_rejection > zero && self.reject_ema > m.diverged_rejection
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
        if same {
            self.b.stuck_count[id] += R::from_f64(1.0);
        } else {
            last.copy_from_slice(ym);
            self.b.stuck_count[id] = R::from_f64(0.0);
            self.b.stuck_moved[id] = R::from_f64(0.0);
            self.b.stuck_pred[3 * id] = R::from_f64(f64::NAN);
        }
        // a dead sensor reads zero; a working accelerometer never does, a still gyroscope
        // in a noiseless simulation may, and dropping a still gyroscope costs nothing
        let zero = R::from_f64(0.0);
        let dead = ym.iter().all(|v| *v == zero);
        let stuck = self.b.stuck_count[id] >= R::from_f64(ns as f64)
            && (dead || self.b.stuck_moved[id] > zero);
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
        let p0 = &mut self.b.stuck_pred[3 * id..3 * id + 3];
        if !p0[0].is_finite() {
            p0.copy_from_slice(yp);
            return;
        }
        let mut d2 = R::from_f64(0.0);
        for (a, b) in p0.iter().zip(yp) {
            d2 += (*a - *b) * (*a - *b);
        }
        let s = self.cfg.monitor.stuck_sigma;
        if d2 * w > s * s {
            self.b.stuck_moved[id] = R::from_f64(1.0);
            self.b.stuck_moved[id ^ 1] = R::from_f64(1.0);
        }
    }
}

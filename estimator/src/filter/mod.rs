//! The tightly coupled iterated extended Kalman filter.
//!
//! State `x = [q, qd, tau, b_1..b_K, d_1..d_K, taudot]`: joint angles, velocities and
//! torques, and optionally a gyroscope bias `b_k` and a small rotation `d_k` of each IMU's
//! registration (sensor frame; the filter folds it into its registration after every step
//! and resets it), and the torque rates (the torque then is an integrated random walk:
//! smooth torques need far less noise per step than a plain random walk that can follow
//! them, so the innovations are consistent with their predicted covariance).
//!
//! - **Prediction**: the forward dynamics integrated over the sample interval with the
//!   acceleration held constant, `q+ = q + dt qd + dt^2/2 qdd`, `qd+ = qd + dt qdd`
//!   (second-order Taylor), with the exact Jacobian of that discrete step. It costs one
//!   forward-dynamics evaluation with derivatives, and is exact for constant acceleration.
//!   Semi-implicit Euler (`q+ = q + dt qd+`) is cheaper by nothing and biases the angles by
//!   `qdd dt^2 / 2` per step, which at 100 Hz showed as a steady angle error of the order of
//!   the velocity times `dt / 2` in development runs on the simulated KUKA trial. Optionally
//!   ([`FilterConfig::jerk_step`]) the step also carries the jerk `j = dqdd/dx x'` that the
//!   same derivatives give for free, `q+ += dt^3/6 j`, `qd+ += dt^2/2 j`: the velocity error
//!   per step drops from `dt^2` to `dt^3` (22x smaller on the pendulum at 100 Hz), which is
//!   what makes the filter consistent at the IMU rate on data from its own model (without it
//!   the velocities are overconfident unless `process.qd` covers `j dt^2/2`); its Jacobian
//!   keeps the first derivatives of the jerk (`dqdd/dx dx'/dx`) and leaves out the second
//!   derivatives of the dynamics. Long intervals are split into sub-steps of at most
//!   `max_substep`. The torque, biases and registration errors are random walks; the torque
//!   walk's effect on the motion within the interval is discretized exactly (the torque
//!   changes during the interval too, so `qd` and `q` gain `M^-1 S M^-T h^3/3`, `h^5/20`
//!   and the cross terms, `S` the torque noise's spectral density).
//! - **Update**: Gauss-Newton iterations on `J(x) = |x - xbar|^2_{Pbar^-1} + sum_b |y_b -
//!   h_b(x)|^2_{R_b^-1}` in information form (only `nx x nx` factorizations, whatever the
//!   number of measurements), with a backtracking step length so that no iteration increases
//!   `J`, stopping on convergence or after `max_iterations`.
//! - **Blocks**: gyroscope (3) and accelerometer (3) per IMU, marker (3), joint encoder (1)
//!   and zero-torque pseudo-measurement (1) per joint. A block with a NaN, an out-of-range
//!   (saturated) value or that is absent is skipped and counted; one whose normalized
//!   innovation fails the chi-square gate is rejected and counted.
//! - **Numerics**: equilibrated Cholesky factorizations, symmetrized covariances, a floor
//!   on the variances, and recovery (flagged) instead of NaN.
//!
//! Storage is caller-provided: one scalar slice ([`FilterDims::buffer_len`] elements) and
//! one block-status slice ([`FilterDims::block_count`] entries), so the filter runs without
//! heap on the MCU (static arrays) and for any model on the host.
//!
//! Layout: [`config`] (sizes and settings), [`blocks`] (the measurement-block table and
//! what each kind measures), `predict` and `process_noise` (the prediction), `update`,
//! `jacobian`, `gate` and `adaptive` (the update, the block Jacobians and their
//! accumulation, the chi-square gate, the adaptive IMU noise), `registration` and
//! `sensor_frame` (the IMU registrations, the registered sensor frame), `checkpoint` (a
//! copy of the filter to restart from), [`diagnostics`] (flags, counters, errors). `Iekf` is defined here and its methods live in the
//! concern's module; the modules this one re-exports from ([`blocks`], [`config`],
//! [`diagnostics`]) never name `Iekf`, so no module imports another in a circle.

pub mod blocks;
pub mod config;
pub mod diagnostics;

mod adaptive;
mod checkpoint;
mod gate;
mod jacobian;
mod monitor;
mod predict;
mod process_noise;
mod registration;
mod sensor_frame;
mod update;

pub use blocks::{reading_usable, Block, BlockKind, Measurements};
pub use config::{
    FilterConfig, FilterDims, InitialStd, MonitorConfig, ProcessNoise, GATE_CHI2_1, GATE_CHI2_3,
};
pub use diagnostics::{health, BlockStatus, FilterCounters, FilterError, StepDiagnostics};

use crate::dynamics::{Derivatives, DynamicsError, DynamicsModel};
use crate::linalg::symmetrize;
use crate::scalar::Real;
use crate::spatial::Mat3;

struct Bufs<'a, R> {
    x: &'a mut [R],
    xbar: &'a mut [R],
    xtrial: &'a mut [R],
    step: &'a mut [R],
    grad: &'a mut [R],
    tmpx: &'a mut [R],
    scale: &'a mut [R],
    colx: &'a mut [R],
    p: &'a mut [R],
    pbar: &'a mut [R],
    pinv: &'a mut [R],
    lam: &'a mut [R],
    lam_f: &'a mut [R],
    ap: &'a mut [R],
    qdd: &'a mut [R],
    mass_chol: &'a mut [R],
    dqdd_dq: &'a mut [R],
    dqdd_dqd: &'a mut [R],
    dqdd_dtau: &'a mut [R],
    y: &'a mut [R],
    dy_dq: &'a mut [R],
    dy_dqd: &'a mut [R],
    dy_dtau: &'a mut [R],
    y_eval: &'a mut [R],
    qdd_eval: &'a mut [R],
    hb: &'a mut [R],
    trans: &'a mut [R],
    fsub: &'a mut [R],
    rb: &'a mut [R],
    reg: &'a mut [R],
    rot_prior: &'a mut [R],
    noise_imu: &'a mut [R],
    noise_floor: &'a mut [R],
    nis: &'a mut [R],
    s_det: &'a mut [R],
    stuck_last: &'a mut [R],
    stuck_pred: &'a mut [R],
    stuck_count: &'a mut [R],
    stuck_moved: &'a mut [R],
    stuck_pred_prev: &'a mut [R],
    stuck_dy2: &'a mut [R],
    stuck_noisy: &'a mut [R],
    nis_ema: &'a mut [R],
    imu_reject_ema: &'a mut [R],
    limits: &'a mut [R],
    unobserved: &'a mut [R],
    acc_stuck: &'a mut [R],
    status: &'a mut [BlockStatus],
}

fn carve<'a, R>(buf: &mut &'a mut [R], len: usize) -> &'a mut [R] {
    let b = core::mem::take(buf);
    let (head, tail) = b.split_at_mut(len);
    *buf = tail;
    head
}

/// What an [`Iekf`] carries from one step to the next besides its storage slices, so that
/// with a copy of those ([`Iekf::save`]) the filter restarts at that point and repeats its
/// steps bit for bit ([`Iekf::restore`]); for offline passes that revisit a stretch of a
/// run (the checkpointed smoother).
#[derive(Clone, Copy, Debug)]
pub struct FilterResume<R> {
    cfg: FilterConfig<R>,
    t_prev: Option<f64>,
    counters: FilterCounters,
    last: StepDiagnostics<R>,
    blind: f64,
    lost: bool,
    reacquire_left: usize,
    reject_ema: R,
    diverged: bool,
}

impl<R> FilterResume<R> {
    /// The filter's totals at the copy.
    pub fn counters(&self) -> FilterCounters {
        self.counters
    }
}

/// The iterated EKF over a [`DynamicsModel`].
pub struct Iekf<'a, R: Real, M: DynamicsModel<R>> {
    model: M,
    dims: FilterDims,
    cfg: FilterConfig<R>,
    b: Bufs<'a, R>,
    t_prev: Option<f64>,
    counters: FilterCounters,
    last: StepDiagnostics<R>,
    /// Time since a motion measurement was last used, s.
    blind: f64,
    /// The motion is lost and held ([`MonitorConfig`]).
    lost: bool,
    /// Steps after a re-acquisition that still run as one.
    reacquire_left: usize,
    /// Windowed fraction of the read IMU blocks that the gate rejected.
    reject_ema: R,
    /// In a divergence episode (counted once).
    diverged: bool,
}

impl<'a, R: Real, M: DynamicsModel<R>> Iekf<'a, R, M> {
    /// Builds a filter over `model` with scalar storage `buf` (at least `dims.buffer_len()`)
    /// and block-status storage `blocks` (at least `dims.block_count()`), initial state
    /// `x0 = [q0, qd0, tau0]` (length 3n; optional states start at zero) and the configured
    /// initial covariance.
    pub fn new(
        model: M,
        dims: FilterDims,
        cfg: FilterConfig<R>,
        buf: &'a mut [R],
        blocks: &'a mut [BlockStatus],
        x0: &[R],
    ) -> Result<Self, FilterError> {
        cfg.validate().map_err(FilterError::BadConfig)?;
        if model.dof() != dims.dof
            || model.imu_count() != dims.imus
            || model.marker_count() != dims.markers
        {
            return Err(FilterError::ModelMismatch);
        }
        let needed = dims.buffer_len();
        if buf.len() < needed {
            return Err(FilterError::Storage {
                needed,
                given: buf.len(),
            });
        }
        let nb = dims.block_count();
        if blocks.len() < nb {
            return Err(FilterError::BlockStorage {
                needed: nb,
                given: blocks.len(),
            });
        }
        let nx = dims.state_len();
        let n = dims.dof;
        let ny = dims.sensor_len();
        let mut rest: &mut [R] = buf;
        let b = Bufs {
            x: carve(&mut rest, nx),
            xbar: carve(&mut rest, nx),
            xtrial: carve(&mut rest, nx),
            step: carve(&mut rest, nx),
            grad: carve(&mut rest, nx),
            tmpx: carve(&mut rest, nx),
            scale: carve(&mut rest, nx),
            colx: carve(&mut rest, nx),
            p: carve(&mut rest, nx * nx),
            pbar: carve(&mut rest, nx * nx),
            pinv: carve(&mut rest, nx * nx),
            lam: carve(&mut rest, nx * nx),
            lam_f: carve(&mut rest, nx * nx),
            ap: carve(&mut rest, 2 * n * nx),
            qdd: carve(&mut rest, n),
            mass_chol: carve(&mut rest, n * n),
            dqdd_dq: carve(&mut rest, n * n),
            dqdd_dqd: carve(&mut rest, n * n),
            dqdd_dtau: carve(&mut rest, n * n),
            y: carve(&mut rest, ny),
            dy_dq: carve(&mut rest, ny * n),
            dy_dqd: carve(&mut rest, ny * n),
            dy_dtau: carve(&mut rest, ny * n),
            y_eval: carve(&mut rest, ny),
            qdd_eval: carve(&mut rest, n),
            hb: carve(&mut rest, 3 * nx),
            trans: carve(&mut rest, 2 * n * nx),
            fsub: carve(&mut rest, 2 * n * nx),
            rb: carve(&mut rest, 3),
            reg: carve(&mut rest, 9 * dims.imus),
            rot_prior: carve(&mut rest, if dims.imu_rotation { 9 * dims.imus } else { 0 }),
            noise_imu: carve(&mut rest, 2 * dims.imus),
            noise_floor: carve(&mut rest, 2 * dims.imus),
            nis: carve(&mut rest, nb),
            s_det: carve(&mut rest, nb),
            stuck_last: carve(&mut rest, 6 * dims.imus),
            stuck_pred: carve(&mut rest, 6 * dims.imus),
            stuck_count: carve(&mut rest, 2 * dims.imus),
            stuck_moved: carve(&mut rest, 2 * dims.imus),
            stuck_pred_prev: carve(&mut rest, 6 * dims.imus),
            stuck_dy2: carve(&mut rest, 2 * dims.imus),
            stuck_noisy: carve(&mut rest, 2 * dims.imus),
            nis_ema: carve(&mut rest, nb),
            imu_reject_ema: carve(&mut rest, dims.imus),
            limits: carve(&mut rest, 2 * n),
            unobserved: carve(&mut rest, n),
            acc_stuck: carve(&mut rest, dims.imus),
            status: &mut blocks[..nb],
        };
        let mut f = Iekf {
            model,
            dims,
            cfg,
            b,
            t_prev: None,
            counters: FilterCounters::default(),
            last: StepDiagnostics::default(),
            blind: 0.0,
            lost: false,
            reacquire_left: 0,
            reject_ema: R::from_f64(0.0),
            diverged: false,
        };
        for l in f.b.limits.chunks_exact_mut(2) {
            l[0] = R::from_f64(f64::NEG_INFINITY);
            l[1] = R::from_f64(f64::INFINITY);
        }
        // registration priors: initial.imu_rotation^2 I per IMU until set otherwise
        let s2 = cfg.initial.imu_rotation * cfg.initial.imu_rotation;
        f.b.rot_prior.fill(R::from_f64(0.0));
        for block in f.b.rot_prior.chunks_exact_mut(9) {
            for d in 0..3 {
                block[4 * d] = s2;
            }
        }
        for k in 0..dims.imus {
            f.set_imu_registration(k, &Mat3::identity());
            f.set_imu_noise(k, cfg.gyro_std, cfg.acc_std);
        }
        f.reset(x0)?;
        Ok(f)
    }

    /// Restarts from `x0 = [q, qd, tau]` with the configured initial covariance (optional
    /// states: zero mean; registrations are kept).
    pub fn reset(&mut self, x0: &[R]) -> Result<(), FilterError> {
        let n = self.dims.dof;
        if x0.len() != 3 * n || x0.iter().any(|v| !v.is_finite()) {
            return Err(FilterError::BadInitialState);
        }
        let zero = R::from_f64(0.0);
        self.b.x.fill(zero);
        self.b.x[..3 * n].copy_from_slice(x0);
        self.reset_covariance();
        self.t_prev = None;
        self.counters = FilterCounters::default();
        self.b.status.fill(BlockStatus::Absent);
        self.reset_monitor();
        Ok(())
    }

    /// The state estimate.
    pub fn state(&self) -> &[R] {
        self.b.x
    }

    /// The state covariance, `nx x nx` row-major.
    pub fn covariance(&self) -> &[R] {
        self.b.p
    }

    /// Overwrites the covariance (e.g. to restore a saved filter); it is symmetrized.
    pub fn set_covariance(&mut self, p: &[R]) -> Result<(), FilterError> {
        let nx = self.dims.state_len();
        if p.len() != nx * nx || p.iter().any(|v| !v.is_finite()) {
            return Err(FilterError::Dimension {
                what: "covariance",
                expected: nx * nx,
                actual: p.len(),
            });
        }
        self.b.p.copy_from_slice(p);
        symmetrize(self.b.p, nx);
        Ok(())
    }

    /// Standard deviation of state `i`, from the covariance; an angle that a stuck
    /// accelerometer left undetermined ([`Iekf::angle_undetermined`]) is reported with
    /// `monitor.lost_q_std` at least (the covariance's own, believing the model's motion
    /// terms, says less than a degree where the angle is off by several; the covariance
    /// itself is left alone: flooring it let the estimates wander, 33 deg after a 1.5 s
    /// stuck sensor on the pendulum).
    pub fn std(&self, i: usize) -> R {
        let nx = self.dims.state_len();
        if i >= nx {
            return R::from_f64(0.0);
        }
        let s = self.b.p[i * nx + i].sqrt();
        let lost = self.cfg.monitor.lost_q_std;
        if self.angle_undetermined(i) && !(s >= lost) {
            lost
        } else {
            s
        }
    }

    /// The filter's dimensions.
    pub fn dims(&self) -> FilterDims {
        self.dims
    }

    /// The configuration.
    pub fn config(&self) -> &FilterConfig<R> {
        &self.cfg
    }

    /// Changes the configuration (takes effect at the next step); a configuration out of
    /// range ([`FilterConfig::validate`]) is refused and the old one kept.
    pub fn set_config(&mut self, cfg: FilterConfig<R>) -> Result<(), FilterError> {
        cfg.validate().map_err(FilterError::BadConfig)?;
        self.cfg = cfg;
        Ok(())
    }

    /// Totals so far.
    pub fn counters(&self) -> FilterCounters {
        self.counters
    }

    /// Diagnostics of the last step.
    pub fn last_diagnostics(&self) -> StepDiagnostics<R> {
        self.last
    }

    /// The model.
    pub fn model_mut(&mut self) -> &mut M {
        &mut self.model
    }

    /// Determinant of block `b`'s innovation covariance `S` (at the prior) in the last step,
    /// when its NIS was computed (else NaN): with the NIS it gives the block's Gaussian
    /// log-likelihood `-(nis + ln det S + size ln 2 pi) / 2`, for tuning noise by maximum
    /// likelihood.
    pub fn block_innovation_det(&self, b: usize) -> R {
        self.b
            .s_det
            .get(b)
            .copied()
            .unwrap_or(R::from_f64(f64::NAN))
    }

    /// Predicted value of measurement block `b` at the current state (after the last step's
    /// update), written to `out`; returns the block size, or `None` for a block the filter
    /// does not have or a state whose dynamics fail. For held-out validation: the reading of
    /// a sensor the filter was not given, predicted from the state the other sensors
    /// estimated. Uses the derivative buffers as scratch; every step refills them before use.
    pub fn predicted_block(&mut self, b: usize, out: &mut [R; 3]) -> Option<usize> {
        let blk = self.dims.block(b)?;
        let n = self.dims.dof;
        let bb = &mut self.b;
        let (q, qd, tau) = (&bb.x[..n], &bb.x[n..2 * n], &bb.x[2 * n..3 * n]);
        self.model.forward_dynamics(q, qd, tau, bb.qdd).ok()?;
        self.model.sensors(q, qd, bb.qdd, bb.y).ok()?;
        blk.predict(&self.dims, bb.reg, bb.x, bb.y, out);
        let size = blk.size;
        out[..size].iter().all(|v| v.is_finite()).then_some(size)
    }

    /// Status and normalized innovation squared (at the prior) of block `b` in the last step.
    pub fn block_status(&self, b: usize) -> (BlockStatus, R) {
        match (self.b.status.get(b), self.b.nis.get(b)) {
            (Some(st), Some(nis)) => (*st, *nis),
            _ => (BlockStatus::Absent, R::from_f64(0.0)),
        }
    }

    fn check_measurements(&self, m: &Measurements<'_, R>) -> Result<(), FilterError> {
        let d = self.dims;
        let chk = |what: &'static str, len: usize, exp: usize| {
            if len == 0 || len == exp {
                Ok(())
            } else {
                Err(FilterError::Dimension {
                    what,
                    expected: exp,
                    actual: len,
                })
            }
        };
        chk("gyro", m.gyro.len(), d.imus)?;
        chk("acc", m.acc.len(), d.imus)?;
        chk("markers", m.markers.len(), d.markers)?;
        chk("encoders", m.encoders.len(), d.dof)?;
        chk("zero_torque", m.zero_torque.len(), d.dof)
    }

    /// One filter step: predict from the previous sample time to `t` (s), then update with
    /// the measurements. The first step only updates. Data problems never fail a step;
    /// they are skipped, counted and flagged in the returned diagnostics.
    pub fn step(
        &mut self,
        t: f64,
        meas: &Measurements<'_, R>,
    ) -> Result<StepDiagnostics<R>, FilterError> {
        self.check_measurements(meas)?;
        let mut diag = StepDiagnostics::default();
        // the transition of this step starts as identity; each prediction sub-step multiplies in
        if self.cfg.record_transition {
            self.reset_transition();
        }
        let dt = match self.t_prev {
            None => 0.0,
            Some(tp) => t - tp,
        };
        if !(t.is_finite()) || (self.t_prev.is_some() && !(dt > 0.0)) {
            diag.health |= health::TIME_NOT_INCREASING;
            self.counters.time_anomalies += 1;
        } else {
            self.t_prev = Some(t);
            if dt > 0.0 {
                diag.dt = R::from_f64(dt);
                if self.lost {
                    // held: nothing to integrate until measurements re-acquire the motion
                } else if self.loses_motion_over(dt) {
                    let hold = self.cfg.monitor.hold.to_f64();
                    if dt > hold {
                        diag.health |= health::TIME_GAP;
                        self.counters.time_gaps += 1;
                    }
                    // the dynamics carry the motion as far into the interval as they would
                    // over a blind stretch (NaN readings) of `hold`; the rest is held
                    let ahead = hold - self.blind;
                    if ahead > 0.0 {
                        self.predict(ahead, &mut diag);
                    }
                    self.lose_motion(false, &mut diag);
                } else {
                    self.predict(dt, &mut diag);
                }
            }
        }
        if self.t_prev.is_none() && t.is_finite() {
            self.t_prev = Some(t);
        }
        self.update(meas, &mut diag);
        self.monitor_after_update(diag.dt.to_f64(), &mut diag);
        self.counters.steps += 1;
        self.counters.stuck_blocks += diag.blocks_stuck as u64;
        self.counters.skipped_blocks += diag.blocks_skipped as u64;
        self.counters.rejected_blocks += diag.blocks_rejected as u64;
        let rec = health::PRIOR_REPAIRED
            | health::UPDATE_FAILED
            | health::DYNAMICS_FAILED
            | health::STATE_RESTORED;
        if diag.health & rec != 0 {
            self.counters.recoveries += 1;
        }
        self.last = diag;
        Ok(diag)
    }

    /// Model derivatives at `x`; without sensors only the forward-dynamics part is filled.
    fn derivatives_with(&mut self, x: XSel, with_sensors: bool) -> Result<(), DynamicsError> {
        let n = self.dims.dof;
        let b = &mut self.b;
        let xs: &[R] = match x {
            XSel::X => b.x,
            XSel::Trial => b.xtrial,
        };
        let mut out = Derivatives {
            qdd: b.qdd,
            mass_chol: b.mass_chol,
            dqdd_dq: b.dqdd_dq,
            dqdd_dqd: b.dqdd_dqd,
            dqdd_dtau: b.dqdd_dtau,
            y: b.y,
            dy_dq: b.dy_dq,
            dy_dqd: b.dy_dqd,
            dy_dtau: b.dy_dtau,
        };
        let (q, qd, tau) = (&xs[..n], &xs[n..2 * n], &xs[2 * n..3 * n]);
        if with_sensors {
            self.model.derivatives(q, qd, tau, &mut out)
        } else {
            self.model
                .forward_dynamics_derivatives(q, qd, tau, &mut out)
        }
    }

    /// The initial covariance: the configured standard deviations on the diagonal, and each
    /// IMU's registration prior ([`Iekf::set_registration_prior`]) on its rotation block.
    fn reset_covariance(&mut self) {
        let nx = self.dims.state_len();
        let ini = self.cfg.initial;
        self.b.p.fill(R::from_f64(0.0));
        let groups = ini.by_group();
        for i in 0..nx {
            let s = self.dims.group_value(i, &groups);
            self.b.p[i * nx + i] = s * s;
        }
        if self.dims.imu_rotation {
            for k in 0..self.dims.imus {
                let ro = self.dims.rotation_offset() + 3 * k;
                for i in 0..3 {
                    for j in 0..3 {
                        self.b.p[(ro + i) * nx + ro + j] = self.b.rot_prior[9 * k + 3 * i + j];
                    }
                }
            }
        }
    }
}

/// Which iterate a computation reads: the state `x` or the line search's trial `xtrial`.
#[derive(Clone, Copy)]
enum XSel {
    X,
    Trial,
}

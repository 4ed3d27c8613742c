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
//! All storage is one caller-provided slice ([`FilterDims::buffer_len`] elements), so the
//! filter runs without heap on the MCU (a static array) and for any model on the host.

use crate::dynamics::{Derivatives, DynamicsError, DynamicsModel};
use crate::linalg::{
    factor_equilibrated, inverse_equilibrated, mul, mul_transposed, solve_equilibrated, symmetrize,
};
use crate::scalar::Real;
use crate::spatial::{Mat3, Vec3};

/// Sizes of a filter: model dimensions and which optional states are estimated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FilterDims {
    /// Degrees of freedom.
    pub dof: usize,
    /// Number of IMUs.
    pub imus: usize,
    /// Number of markers.
    pub markers: usize,
    /// Estimate a gyroscope bias per IMU (3 states each).
    pub gyro_bias: bool,
    /// Estimate a registration rotation error per IMU (3 states each).
    pub imu_rotation: bool,
    /// Estimate the torque rate per joint (n states): the torque becomes an integrated
    /// random walk, `tau+ = tau + h taudot`, with the random walk on `taudot`.
    pub torque_rate: bool,
    /// Estimate an accelerometer bias per IMU (3 states each, sensor frame, after the
    /// torque rates): the accelerometer reads `R^T (a - g) + b`.
    pub acc_bias: bool,
}

impl FilterDims {
    /// Length of the state vector.
    pub const fn state_len(&self) -> usize {
        3 * self.dof
            + if self.gyro_bias { 3 * self.imus } else { 0 }
            + if self.imu_rotation { 3 * self.imus } else { 0 }
            + if self.torque_rate { self.dof } else { 0 }
            + if self.acc_bias { 3 * self.imus } else { 0 }
    }
    /// Length of the model's sensor vector.
    pub const fn sensor_len(&self) -> usize {
        6 * self.imus + 3 * self.markers
    }
    /// Number of measurement blocks.
    pub const fn block_count(&self) -> usize {
        2 * self.imus + self.markers + 2 * self.dof
    }
    /// Index of IMU `imu`'s gyroscope block, or with `accelerometer` its accelerometer block
    /// (the inverse of [`Iekf::block_info`] for IMU blocks).
    pub const fn imu_block(&self, imu: usize, accelerometer: bool) -> usize {
        2 * imu + accelerometer as usize
    }
    /// Index of the first gyro-bias state.
    pub const fn bias_offset(&self) -> usize {
        3 * self.dof
    }
    /// Index of the first registration state.
    pub const fn rotation_offset(&self) -> usize {
        3 * self.dof + if self.gyro_bias { 3 * self.imus } else { 0 }
    }
    /// Index of the first torque-rate state.
    pub const fn rate_offset(&self) -> usize {
        self.rotation_offset() + if self.imu_rotation { 3 * self.imus } else { 0 }
    }
    /// Index of the first accelerometer-bias state.
    pub const fn acc_bias_offset(&self) -> usize {
        self.rate_offset() + if self.torque_rate { self.dof } else { 0 }
    }
    /// Index of the first of IMU `imu`'s three bias states of its gyroscope, or with
    /// `accelerometer` of its accelerometer, when that bias is estimated.
    pub const fn imu_bias_offset(&self, imu: usize, accelerometer: bool) -> Option<usize> {
        if accelerometer && self.acc_bias {
            Some(self.acc_bias_offset() + 3 * imu)
        } else if !accelerometer && self.gyro_bias {
            Some(self.bias_offset() + 3 * imu)
        } else {
            None
        }
    }
    /// Number of scalars of the storage the filter needs.
    pub const fn buffer_len(&self) -> usize {
        let nx = self.state_len();
        let n = self.dof;
        let ny = self.sensor_len();
        let nb = self.block_count();
        8 * nx
            + 5 * nx * nx
            + 2 * n * nx
            + (2 * n + 4 * n * n + 2 * ny + 3 * ny * n)
            + 3 * nx
            + 3
            + 9 * self.imus
            + if self.imu_rotation { 9 * self.imus } else { 0 }
            + 4 * self.imus
            + 4 * n * nx
            + 3 * nb
    }
}

/// Process noise, as standard deviations of white noise per square root of a second
/// (the variance added over an interval `dt` is `std^2 dt`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProcessNoise<R> {
    /// On joint angles, rad/sqrt(s).
    pub q: R,
    /// On joint velocities, rad/s/sqrt(s): a white unmodelled acceleration of this
    /// intensity, discretized exactly (it also adds `qd^2 h^3/3` to the angle variance and
    /// `qd^2 h^2/2` to the angle-velocity covariance of each joint per interval `h`).
    pub qd: R,
    /// On torques (the random walk), N m/sqrt(s).
    pub tau: R,
    /// On gyroscope biases, rad/s/sqrt(s).
    pub gyro_bias: R,
    /// On registration errors, rad/sqrt(s).
    pub imu_rotation: R,
    /// On torque rates (when estimated), N m/s/sqrt(s): a white torque acceleration of this
    /// intensity, discretized exactly (it also adds `h^3/3` and `h^2/2` of its variance to
    /// the torque and the torque-rate covariance).
    pub torque_rate: R,
    /// On accelerometer biases (when estimated), m/s^2/sqrt(s).
    pub acc_bias: R,
    /// Inertia-shaped torque random walk, rad/s^2/sqrt(s): adds `h sigma^2 M M^T` to the
    /// torque block, i.e. the torque changes that an acceleration random walk of this
    /// intensity needs. Light distal joints get small torque noise, heavy proximal ones
    /// large, without tuning per joint. 0 disables.
    pub tau_accel: R,
    /// Inertia-shaped torque-rate random walk (with torque-rate states), rad/s^3/sqrt(s):
    /// adds `h sigma^2 M M^T` to the torque-rate block, the torque-rate changes that a jerk
    /// random walk of this intensity needs (the same acceleration-space shaping as
    /// `tau_accel`, one derivative up). 0 disables.
    pub tau_jerk: R,
    /// Pose-shaped torque random walk, rad/s/sqrt(s): adds `h sigma^2 K K^T` to the torque
    /// block, with `K = dID/dq = -M dqdd/dq` the torque change per unit angle change at the
    /// current motion: the torque changes that a velocity random walk of this intensity
    /// needs when the motion is held (a robot tracking a path: gravity, mostly).
    /// `tau_accel` shapes changes of the acceleration, this one changes of the pose. 0
    /// disables.
    pub tau_pose: R,
    /// Pose-shaped torque-rate random walk (with torque-rate states), rad/s^2/sqrt(s): adds
    /// `h sigma^2 K K^T` to the torque-rate block (`tau_pose`, one derivative up). 0
    /// disables.
    pub tau_pose_rate: R,
}

/// Initial standard deviations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InitialStd<R> {
    /// Joint angles, rad.
    pub q: R,
    /// Joint velocities, rad/s.
    pub qd: R,
    /// Torques, N m.
    pub tau: R,
    /// Gyroscope biases, rad/s.
    pub gyro_bias: R,
    /// Registration errors, rad.
    pub imu_rotation: R,
    /// Torque rates, N m/s.
    pub torque_rate: R,
    /// Accelerometer biases, m/s^2.
    pub acc_bias: R,
}

/// Filter settings. Per-IMU noise overrides are set with [`Iekf::set_imu_noise`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilterConfig<R> {
    /// Maximum Gauss-Newton iterations per update (the paper uses 2-3).
    pub max_iterations: usize,
    /// Convergence: stop when the step's squared information norm is below this.
    pub convergence: R,
    /// Gyroscope noise std, rad/s (default for all IMUs).
    pub gyro_std: R,
    /// Accelerometer noise std, m/s^2 (default for all IMUs).
    pub acc_std: R,
    /// Marker noise std, m.
    pub marker_std: R,
    /// Encoder noise std, rad (or m).
    pub encoder_std: R,
    /// Zero-torque pseudo-measurement std, N m.
    pub zero_torque_std: R,
    /// Process noise.
    pub process: ProcessNoise<R>,
    /// Initial standard deviations.
    pub initial: InitialStd<R>,
    /// Chi-square gate for 3-dimensional blocks (gyro, acc, marker); `<= 0` disables.
    pub gate_chi2_3: R,
    /// Chi-square gate for 1-dimensional blocks (encoder); `<= 0` disables.
    pub gate_chi2_1: R,
    /// Gyroscope range, rad/s: a reading at or beyond it is treated as saturated (skipped).
    pub gyro_range: R,
    /// Accelerometer range, m/s^2 (same treatment).
    pub acc_range: R,
    /// Longest integration sub-step, s.
    pub max_substep: R,
    /// Most sub-steps in one interval; longer gaps are integrated with this many and flagged.
    pub max_substeps: usize,
    /// Floor on every variance of the posterior.
    pub variance_floor: R,
    /// Adaptive IMU noise: forgetting factor per step of a covariance-matching estimate of
    /// each IMU block's noise variance, `s2 = (1 - a) s2 + a max(floor^2, (|r|^2 - tr(H Pbar
    /// H^T)) / 3)` from the prior innovation `r`, with the configured noise as the floor and
    /// 100 times it as the ceiling. It absorbs what the model cannot explain (wobble,
    /// impacts, registration errors) without tuning per system. 0 disables.
    pub adaptive_noise: R,
    /// Include the jerk in the prediction step: `q+ = q + h qd + h^2/2 qdd + h^3/6 j`, `qd+ =
    /// qd + h qdd + h^2/2 j`, with `j = dqdd/dq qd + dqdd/dqd qdd (+ M^-1 taudot)` the change of
    /// the acceleration along the motion, from the derivatives the step computes anyway (and
    /// the torque rate, when estimated). The constant-acceleration step misses `j h^2/2` of
    /// velocity per interval, which the velocity process noise must then cover; with the jerk
    /// the step's error is of order `h^3`. The covariance uses the step's Jacobian with the
    /// jerk's first-order terms (`dj/dx = dqdd/dx dx'/dx`; the second derivatives of the
    /// dynamics, which would multiply `h^2/2`, are left out).
    pub jerk_step: bool,
    /// Keep the Jacobian of the last prediction ([`Iekf::transition`]) for a smoother.
    /// Costs about `(2n)^2 nx` multiply-adds per sub-step.
    pub record_transition: bool,
    /// Compute the normalized innovation squared of every block at every step (a
    /// diagnostic; costs about `nx^2` multiply-adds per measurement row). Gating and adaptive
    /// noise compute it regardless; off, [`Iekf::block_status`] reports NaN.
    pub block_nis: bool,
}

impl<R: Real> FilterConfig<R> {
    /// A reasonable starting point for an IMU-only system at 100 Hz.
    pub fn default_imu() -> Self {
        let f = R::from_f64;
        FilterConfig {
            max_iterations: 2,
            convergence: f(1e-6),
            gyro_std: f(0.01),
            acc_std: f(0.1),
            marker_std: f(0.002),
            encoder_std: f(0.001),
            zero_torque_std: f(0.1),
            process: ProcessNoise {
                q: f(0.0),
                qd: f(0.05),
                tau: f(5.0),
                gyro_bias: f(1e-4),
                imu_rotation: f(0.0),
                torque_rate: f(0.0),
                acc_bias: f(1e-3),
                tau_accel: f(0.0),
                tau_jerk: f(0.0),
                tau_pose: f(0.0),
                tau_pose_rate: f(0.0),
            },
            initial: InitialStd {
                q: f(0.05),
                qd: f(0.5),
                tau: f(10.0),
                gyro_bias: f(0.02),
                imu_rotation: f(0.3),
                torque_rate: f(5.0),
                acc_bias: f(0.1),
            },
            gate_chi2_3: f(0.0),
            gate_chi2_1: f(0.0),
            gyro_range: f(34.9),
            acc_range: f(156.9),
            max_substep: f(0.011),
            max_substeps: 50,
            variance_floor: f(1e-12),
            adaptive_noise: f(0.0),
            jerk_step: false,
            record_transition: false,
            block_nis: true,
        }
    }
}

/// The measurements of one sample. An empty slice means the sensor type is absent;
/// a NaN anywhere in a block means that block is missing.
#[derive(Clone, Copy, Debug)]
pub struct Measurements<'a, R> {
    /// Gyroscope readings per IMU (sensor frame, rad/s): empty or one per IMU.
    pub gyro: &'a [[R; 3]],
    /// Accelerometer readings per IMU (sensor frame, m/s^2): empty or one per IMU.
    pub acc: &'a [[R; 3]],
    /// Marker positions (world frame, m): empty or one per marker.
    pub markers: &'a [[R; 3]],
    /// Joint encoder readings: empty or one per joint.
    pub encoders: &'a [R],
    /// Joints on which to apply the zero-torque pseudo-measurement: empty or one per joint.
    pub zero_torque: &'a [bool],
}

impl<R> Measurements<'_, R> {
    /// No measurements at all (prediction only).
    pub fn none() -> Self {
        Measurements {
            gyro: &[],
            acc: &[],
            markers: &[],
            encoders: &[],
            zero_torque: &[],
        }
    }
}

/// Health flags of a step (bit set).
pub mod health {
    /// The prior covariance needed a diagonal boost to factor.
    pub const PRIOR_REPAIRED: u16 = 1 << 0;
    /// The information matrix failed to factor; the update was abandoned (prior kept).
    pub const UPDATE_FAILED: u16 = 1 << 1;
    /// The dynamics failed (singular mass matrix or non-finite state); prediction held.
    pub const DYNAMICS_FAILED: u16 = 1 << 2;
    /// The timestamp did not increase; no prediction was made.
    pub const TIME_NOT_INCREASING: u16 = 1 << 3;
    /// The interval exceeded `max_substeps * max_substep`.
    pub const LONG_GAP: u16 = 1 << 4;
    /// The state went non-finite and was restored from the prior.
    pub const STATE_RESTORED: u16 = 1 << 5;
    /// The line search could not decrease the cost; the last good iterate was kept.
    pub const LINE_SEARCH_STALLED: u16 = 1 << 6;
    /// At least one block was rejected by the gate.
    pub const BLOCK_REJECTED: u16 = 1 << 7;
}

/// What happened in one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepDiagnostics<R> {
    /// Gauss-Newton iterations used.
    pub iterations: u8,
    /// Cost `J` at the prior.
    pub cost_before: R,
    /// Cost `J` at the posterior.
    pub cost_after: R,
    /// Blocks used in the update.
    pub blocks_used: u16,
    /// Blocks skipped (absent, NaN, saturated).
    pub blocks_skipped: u16,
    /// Blocks rejected by the gate.
    pub blocks_rejected: u16,
    /// Health flags ([`health`]).
    pub health: u16,
    /// The interval integrated, s.
    pub dt: R,
}

/// Totals over the filter's life.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FilterCounters {
    /// Steps taken.
    pub steps: u64,
    /// Blocks skipped.
    pub skipped_blocks: u64,
    /// Blocks rejected by the gate.
    pub rejected_blocks: u64,
    /// Steps whose time did not increase.
    pub time_anomalies: u64,
    /// Steps with any recovery flag (repaired prior, failed update, failed dynamics, restored state).
    pub recoveries: u64,
}

/// Kind of a measurement block.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BlockKind {
    /// Gyroscope of an IMU.
    Gyro,
    /// Accelerometer of an IMU.
    Acc,
    /// Marker position.
    Marker,
    /// Joint encoder.
    Encoder,
    /// Zero-torque pseudo-measurement.
    ZeroTorque,
}

/// State of a block in the last step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BlockStatus {
    /// Used.
    Used,
    /// Not given this step.
    Absent,
    /// NaN or saturated: skipped.
    Skipped,
    /// Failed the gate.
    Rejected,
}

/// Errors of filter construction and stepping (dimension problems; data problems are
/// never errors, they are skipped and counted).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FilterError {
    /// The storage slice is too short: needed, given.
    Storage {
        /// Needed length.
        needed: usize,
        /// Given length.
        given: usize,
    },
    /// The dims do not match the model.
    ModelMismatch,
    /// A measurement slice has the wrong length.
    Dimension {
        /// Which argument.
        what: &'static str,
        /// Expected length (or 0 for absent).
        expected: usize,
        /// Given length.
        actual: usize,
    },
    /// An initial state that is not finite or has the wrong length.
    BadInitialState,
}

impl core::fmt::Display for FilterError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FilterError::Storage { needed, given } => {
                write!(f, "filter storage too small: need {needed}, got {given}")
            }
            FilterError::ModelMismatch => write!(f, "filter dimensions do not match the model"),
            FilterError::Dimension {
                what,
                expected,
                actual,
            } => {
                write!(f, "{what}: expected 0 or {expected} entries, got {actual}")
            }
            FilterError::BadInitialState => {
                write!(f, "initial state has the wrong length or is not finite")
            }
        }
    }
}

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
    status: &'a mut [R],
}

fn carve<'a, R>(buf: &mut &'a mut [R], len: usize) -> &'a mut [R] {
    let b = core::mem::take(buf);
    let (head, tail) = b.split_at_mut(len);
    *buf = tail;
    head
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
}

const STATUS_USED: f64 = 0.0;
const STATUS_ABSENT: f64 = 1.0;
const STATUS_SKIPPED: f64 = 2.0;
const STATUS_REJECTED: f64 = 3.0;

impl<'a, R: Real, M: DynamicsModel<R>> Iekf<'a, R, M> {
    /// Builds a filter over `model` with storage `buf` (at least `dims.buffer_len()`),
    /// initial state `x0 = [q0, qd0, tau0]` (length 3n; optional states start at zero) and
    /// the configured initial covariance.
    pub fn new(
        model: M,
        dims: FilterDims,
        cfg: FilterConfig<R>,
        buf: &'a mut [R],
        x0: &[R],
    ) -> Result<Self, FilterError> {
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
        let nx = dims.state_len();
        let n = dims.dof;
        let ny = dims.sensor_len();
        let nb = dims.block_count();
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
            status: carve(&mut rest, nb),
        };
        let mut f = Iekf {
            model,
            dims,
            cfg,
            b,
            t_prev: None,
            counters: FilterCounters::default(),
            last: StepDiagnostics::default(),
        };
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
            f.b.noise_imu[2 * k] = cfg.gyro_std;
            f.b.noise_imu[2 * k + 1] = cfg.acc_std;
            f.b.noise_floor[2 * k] = cfg.gyro_std;
            f.b.noise_floor[2 * k + 1] = cfg.acc_std;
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
        for s in self.b.status.iter_mut() {
            *s = R::from_f64(STATUS_ABSENT);
        }
        Ok(())
    }

    #[allow(clippy::too_many_arguments)]
    fn group_value(&self, i: usize, q: R, qd: R, tau: R, bias: R, rot: R, rate: R, abias: R) -> R {
        let n = self.dims.dof;
        if i < n {
            q
        } else if i < 2 * n {
            qd
        } else if i < 3 * n {
            tau
        } else if i < self.dims.rotation_offset() {
            bias
        } else if i < self.dims.rate_offset() {
            rot
        } else if i < self.dims.acc_bias_offset() {
            rate
        } else {
            abias
        }
    }

    /// Sets the noise of one IMU (rad/s, m/s^2), overriding the configured defaults.
    pub fn set_imu_noise(&mut self, imu: usize, gyro_std: R, acc_std: R) {
        if imu < self.dims.imus {
            self.b.noise_imu[2 * imu] = gyro_std;
            self.b.noise_imu[2 * imu + 1] = acc_std;
            self.b.noise_floor[2 * imu] = gyro_std;
            self.b.noise_floor[2 * imu + 1] = acc_std;
        }
    }

    /// Sets the registration correction of an IMU: the filter predicts its readings as if
    /// its rotation on the link were `R_link_sensor(model) * corr`.
    pub fn set_imu_registration(&mut self, imu: usize, corr: &Mat3<R>) {
        if imu < self.dims.imus {
            for i in 0..3 {
                for j in 0..3 {
                    self.b.reg[9 * imu + 3 * i + j] = corr.0[i][j];
                }
            }
        }
    }

    /// The registration correction of an IMU (identity unless set or estimated).
    pub fn imu_registration(&self, imu: usize) -> Mat3<R> {
        let mut m = Mat3::identity();
        if imu < self.dims.imus {
            for i in 0..3 {
                for j in 0..3 {
                    m.0[i][j] = self.b.reg[9 * imu + 3 * i + j];
                }
            }
        }
        m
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

    /// Standard deviation of state `i`.
    pub fn std(&self, i: usize) -> R {
        let nx = self.dims.state_len();
        if i < nx {
            self.b.p[i * nx + i].sqrt()
        } else {
            R::from_f64(0.0)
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

    /// Changes the configuration (takes effect at the next step).
    pub fn set_config(&mut self, cfg: FilterConfig<R>) {
        self.cfg = cfg;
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

    /// Kind and sensor/joint index of block `b`.
    pub fn block_info(&self, b: usize) -> (BlockKind, usize) {
        let d = self.dims;
        if b < 2 * d.imus {
            (
                if b.is_multiple_of(2) {
                    BlockKind::Gyro
                } else {
                    BlockKind::Acc
                },
                b / 2,
            )
        } else if b < 2 * d.imus + d.markers {
            (BlockKind::Marker, b - 2 * d.imus)
        } else if b < 2 * d.imus + d.markers + d.dof {
            (BlockKind::Encoder, b - 2 * d.imus - d.markers)
        } else {
            (BlockKind::ZeroTorque, b - 2 * d.imus - d.markers - d.dof)
        }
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
        if b >= self.dims.block_count() {
            return None;
        }
        let n = self.dims.dof;
        let bb = &mut self.b;
        let (q, qd, tau) = (&bb.x[..n], &bb.x[n..2 * n], &bb.x[2 * n..3 * n]);
        self.model.forward_dynamics(q, qd, tau, bb.qdd).ok()?;
        self.model.sensors(q, qd, bb.qdd, bb.y).ok()?;
        let size = Self::predict_block(&self.dims, bb.reg, bb.x, bb.y, b, out);
        out[..size].iter().all(|v| v.is_finite()).then_some(size)
    }

    /// Status and normalized innovation squared (at the prior) of block `b` in the last step.
    pub fn block_status(&self, b: usize) -> (BlockStatus, R) {
        if b >= self.dims.block_count() {
            return (BlockStatus::Absent, R::from_f64(0.0));
        }
        let s = self.b.status[b].to_f64();
        let st = if s == STATUS_USED {
            BlockStatus::Used
        } else if s == STATUS_SKIPPED {
            BlockStatus::Skipped
        } else if s == STATUS_REJECTED {
            BlockStatus::Rejected
        } else {
            BlockStatus::Absent
        };
        (st, self.b.nis[b])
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
                self.predict(dt, &mut diag);
            }
        }
        if self.t_prev.is_none() && t.is_finite() {
            self.t_prev = Some(t);
        }
        self.update(meas, &mut diag);
        self.counters.steps += 1;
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

    fn derivatives_at(&mut self, x: XSel) -> Result<(), DynamicsError> {
        self.derivatives_with(x, true)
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

    fn predict(&mut self, dt: f64, diag: &mut StepDiagnostics<R>) {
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

    /// Adds the process noise of an interval `h`. The velocity noise is a white acceleration
    /// of intensity `qd^2`, discretized exactly: it also moves the angle within the interval,
    /// `Q = qd^2 [h^3/3, h^2/2; h^2/2, h]` per joint (leaving out the angle terms made the
    /// angles overconfident: NEES about 2 on the simulated trials).
    fn add_process_noise(&mut self, h: R) {
        let nx = self.dims.state_len();
        let n = self.dims.dof;
        let pn = self.cfg.process;
        for i in 0..nx {
            let s = self.group_value(
                i,
                pn.q,
                pn.qd,
                pn.tau,
                pn.gyro_bias,
                pn.imu_rotation,
                pn.torque_rate,
                pn.acc_bias,
            );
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

    /// One constant-acceleration step of length `h` with covariance propagation (or, with
    /// `jerk_step`, [`Self::predict_once_with_jerk`]).
    fn predict_once(&mut self, h: R) -> Result<(), DynamicsError> {
        let n = self.dims.dof;
        let nx = self.dims.state_len();
        self.derivatives_with(XSel::X, false)?;
        let b = &mut self.b;
        if b.qdd.iter().any(|v| !v.is_finite()) {
            return Err(DynamicsError::SingularMassMatrix(
                crate::linalg::FactorError::NotFinite,
            ));
        }
        if self.cfg.jerk_step {
            return self.predict_once_with_jerk(h);
        }
        let h2 = h * h;
        let h2h = h2 * R::from_f64(0.5);
        let zero = R::from_f64(0.0);
        // A: the first 2n rows of the discrete-step Jacobian F (the rest of F is identity).
        //   q+  = q + h qd + h^2/2 qdd -> [I + h^2/2 Aq, h I + h^2/2 Aqd, h^2/2 Minv, 0]
        //   qd+ = qd + h qdd           -> [h Aq, I + h Aqd, h Minv, 0]
        // ap = A P computed row by row without forming A, as sums of scaled rows of P
        // (contiguous, so the inner loops run without bounds checks).
        use crate::linalg::axpy;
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
        self.complete_propagation(h);
        let b = &mut self.b;
        // state
        let half = R::from_f64(0.5);
        for i in 0..n {
            let qd_old = b.x[n + i];
            b.x[i] += h * qd_old + half * h2 * b.qdd[i];
            b.x[n + i] = qd_old + h * b.qdd[i];
        }
        self.add_process_noise(h);
        self.add_torque_noise(h);
        if self.cfg.record_transition {
            self.accumulate_transition(h, h2h);
        }
        Ok(())
    }

    /// The step with the jerk (`FilterConfig::jerk_step`): the first `2n` rows of its
    /// Jacobian are built explicitly in `fsub` (identity included), then `P+ = F P F^T` over
    /// the columns they touch (`q, qd, tau` and the torque rates).
    fn predict_once_with_jerk(&mut self, h: R) -> Result<(), DynamicsError> {
        let n = self.dims.dof;
        let nx = self.dims.state_len();
        let rate = self.dims.torque_rate;
        let ro = self.dims.rate_offset();
        let zero = R::from_f64(0.0);
        let one = R::from_f64(1.0);
        let half = R::from_f64(0.5);
        let h2h = h * h * half;
        let h3s = h * h * h / R::from_f64(6.0);
        let b = &mut self.b;
        // jerk j = Aq qd + Aqd qdd (+ Minv taudot), into tmpx[..n]
        for i in 0..n {
            let mut s = zero;
            for k in 0..n {
                s += b.dqdd_dq[i * n + k] * b.x[n + k] + b.dqdd_dqd[i * n + k] * b.qdd[k];
                if rate {
                    s += b.dqdd_dtau[i * n + k] * b.x[ro + k];
                }
            }
            b.tmpx[i] = s;
        }
        // dj/dx (first order): [Aqd Aq, Aq + Aqd Aqd, Aqd Minv, Minv], row i; the rows of F:
        //   q+:  e_i + h e_{n+i} + h^2/2 [Aq, Aqd, Minv, 0] + h^3/6 dj/dx
        //   qd+: e_{n+i} + h [Aq, Aqd, Minv, 0] + h^2/2 dj/dx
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
        let cols_end = 3 * n;
        let rate_cols = if rate { ro..ro + n } else { 0..0 };
        // ap = F[:2n] P over the nonzero columns of F
        use crate::linalg::axpy;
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
        self.complete_propagation(h);
        let b = &mut self.b;
        for i in 0..n {
            let (qd_old, j) = (b.x[n + i], b.tmpx[i]);
            b.x[i] += h * qd_old + h2h * b.qdd[i] + h3s * j;
            b.x[n + i] = qd_old + h * b.qdd[i] + h2h * j;
        }
        self.add_process_noise(h);
        self.add_torque_noise(h);
        if self.cfg.record_transition {
            self.accumulate_built_transition();
        }
        Ok(())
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
    fn reset_transition(&mut self) {
        let n = self.dims.dof;
        let nx = self.dims.state_len();
        self.b.trans.fill(R::from_f64(0.0));
        for r in 0..2 * n {
            self.b.trans[r * nx + r] = R::from_f64(1.0);
        }
    }

    /// `trans <- A_sub F_total` for the sub-step just taken (F = [trans; 0 I]).
    fn accumulate_transition(&mut self, h: R, h2h: R) {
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
        self.accumulate_built_transition();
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
    fn add_torque_noise(&mut self, h: R) {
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

    /// Predicted measurement of block `blk` at the state in `xs` given model output `y`,
    /// written to `out` (length = block size). Returns the block size.
    fn predict_block(
        dims: &FilterDims,
        reg: &[R],
        xs: &[R],
        y: &[R],
        blk: usize,
        out: &mut [R],
    ) -> usize {
        let d = dims;
        let n = d.dof;
        if blk < 2 * d.imus {
            let k = blk / 2;
            let is_acc = blk % 2 == 1;
            let off = 6 * k + if is_acc { 3 } else { 0 };
            let v = Vec3([y[off], y[off + 1], y[off + 2]]);
            let v = rotated(reg, k, xs, d, &v);
            let mut v = v.0;
            if let Some(bo) = d.imu_bias_offset(k, is_acc) {
                for i in 0..3 {
                    v[i] += xs[bo + i];
                }
            }
            out[..3].copy_from_slice(&v);
            3
        } else if blk < 2 * d.imus + d.markers {
            let m = blk - 2 * d.imus;
            let off = 6 * d.imus + 3 * m;
            out[..3].copy_from_slice(&y[off..off + 3]);
            3
        } else if blk < 2 * d.imus + d.markers + n {
            out[0] = xs[blk - 2 * d.imus - d.markers];
            1
        } else {
            out[0] = xs[2 * n + blk - 2 * d.imus - d.markers - n];
            1
        }
    }

    /// The measured values of block `blk`, or `None` if absent; `Some(false)`-like
    /// validity is returned separately: (size, valid).
    fn measured_block(
        &self,
        meas: &Measurements<'_, R>,
        blk: usize,
        out: &mut [R; 3],
    ) -> Option<bool> {
        let d = self.dims;
        let n = d.dof;
        if blk < 2 * d.imus {
            let k = blk / 2;
            let (src, range) = if blk.is_multiple_of(2) {
                (meas.gyro, self.cfg.gyro_range)
            } else {
                (meas.acc, self.cfg.acc_range)
            };
            if src.is_empty() {
                return None;
            }
            *out = src[k];
            Some(reading_usable(out, range))
        } else if blk < 2 * d.imus + d.markers {
            if meas.markers.is_empty() {
                return None;
            }
            *out = meas.markers[blk - 2 * d.imus];
            Some(reading_usable(out, R::from_f64(0.0)))
        } else if blk < 2 * d.imus + d.markers + n {
            if meas.encoders.is_empty() {
                return None;
            }
            out[0] = meas.encoders[blk - 2 * d.imus - d.markers];
            Some(out[0].is_finite())
        } else {
            let j = blk - 2 * d.imus - d.markers - n;
            if meas.zero_torque.is_empty() || !meas.zero_torque[j] {
                return None;
            }
            out[0] = R::from_f64(0.0);
            Some(true)
        }
    }

    fn block_std(&self, blk: usize) -> R {
        let d = self.dims;
        if blk < 2 * d.imus {
            self.b.noise_imu[blk]
        } else if blk < 2 * d.imus + d.markers {
            self.cfg.marker_std
        } else if blk < 2 * d.imus + d.markers + d.dof {
            self.cfg.encoder_std
        } else {
            self.cfg.zero_torque_std
        }
    }

    /// Jacobian rows of block `blk` at the linearization in the derivative buffers,
    /// written into `hb` (size x nx).
    fn block_jacobian(&mut self, blk: usize, xs_is_x: bool) -> usize {
        let d = self.dims;
        let n = d.dof;
        let nx = d.state_len();
        let b = &mut self.b;
        let xs: &[R] = if xs_is_x { b.x } else { b.xtrial };
        let zero = R::from_f64(0.0);
        b.hb.fill(zero);
        if blk < 2 * d.imus + d.markers {
            let (off, k) = if blk < 2 * d.imus {
                (6 * (blk / 2) + 3 * (blk % 2), Some(blk / 2))
            } else {
                (6 * d.imus + 3 * (blk - 2 * d.imus), None)
            };
            // model rows
            for r in 0..3 {
                for c in 0..n {
                    b.hb[r * nx + c] = b.dy_dq[(off + r) * n + c];
                    b.hb[r * nx + n + c] = b.dy_dqd[(off + r) * n + c];
                    b.hb[r * nx + 2 * n + c] = b.dy_dtau[(off + r) * n + c];
                }
            }
            if let Some(k) = k {
                // rotate the model rows into the registered sensor frame: rows' = G^T rows
                let g = registration_total(b.reg, k, xs, &d);
                for c in 0..3 * n {
                    let col = [b.hb[c], b.hb[nx + c], b.hb[2 * nx + c]];
                    for r in 0..3 {
                        b.hb[r * nx + c] =
                            g.0[0][r] * col[0] + g.0[1][r] * col[1] + g.0[2][r] * col[2];
                    }
                }
                if let Some(bo) = d.imu_bias_offset(k, !blk.is_multiple_of(2)) {
                    for r in 0..3 {
                        b.hb[r * nx + bo + r] = R::from_f64(1.0);
                    }
                }
                if d.imu_rotation {
                    // h = Exp(d)^T C^T y  ->  dh/dd ~ [h]x (first order about the current d)
                    let v = Vec3([b.y[off], b.y[off + 1], b.y[off + 2]]);
                    let hv = rotated(b.reg, k, xs, &d, &v).0;
                    let ro = d.rotation_offset() + 3 * k;
                    // [h]x
                    b.hb[ro + 1] = -hv[2];
                    b.hb[ro + 2] = hv[1];
                    b.hb[nx + ro] = hv[2];
                    b.hb[nx + ro + 2] = -hv[0];
                    b.hb[2 * nx + ro] = -hv[1];
                    b.hb[2 * nx + ro + 1] = hv[0];
                }
            }
            3
        } else if blk < 2 * d.imus + d.markers + n {
            b.hb[blk - 2 * d.imus - d.markers] = R::from_f64(1.0);
            1
        } else {
            b.hb[2 * n + blk - 2 * d.imus - d.markers - n] = R::from_f64(1.0);
            1
        }
    }

    /// Cheap evaluation of the cost at `xtrial` (forward dynamics + sensors).
    fn cost_at_trial(&mut self, meas: &Measurements<'_, R>) -> Option<R> {
        let n = self.dims.dof;
        let nx = self.dims.state_len();
        {
            let b = &mut self.b;
            let xs = &b.xtrial;
            if self
                .model
                .forward_dynamics(&xs[..n], &xs[n..2 * n], &xs[2 * n..3 * n], b.qdd_eval)
                .is_err()
            {
                return None;
            }
            if self
                .model
                .sensors(&xs[..n], &xs[n..2 * n], b.qdd_eval, b.y_eval)
                .is_err()
            {
                return None;
            }
        }
        let mut cost = R::from_f64(0.0);
        // prior term
        for i in 0..nx {
            self.b.tmpx[i] = self.b.xtrial[i] - self.b.xbar[i];
        }
        for i in 0..nx {
            let mut s = R::from_f64(0.0);
            for (p, t) in self.b.pinv[i * nx..(i + 1) * nx]
                .iter()
                .zip(self.b.tmpx.iter())
            {
                s += *p * *t;
            }
            cost += s * self.b.tmpx[i];
        }
        let mut ym = [R::from_f64(0.0); 3];
        let mut yp = [R::from_f64(0.0); 3];
        for blk in 0..self.dims.block_count() {
            if self.b.status[blk].to_f64() != STATUS_USED {
                continue;
            }
            let _ = self.measured_block(meas, blk, &mut ym);
            let sz = Self::predict_block(
                &self.dims,
                self.b.reg,
                self.b.xtrial,
                self.b.y_eval,
                blk,
                &mut yp,
            );
            let s = self.block_std(blk);
            let w = R::from_f64(1.0) / (s * s);
            for r in 0..sz {
                let e = ym[r] - yp[r];
                cost += e * e * w;
            }
        }
        if cost.is_finite() {
            Some(cost)
        } else {
            None
        }
    }

    fn update(&mut self, meas: &Measurements<'_, R>, diag: &mut StepDiagnostics<R>) {
        let nx = self.dims.state_len();
        let nb = self.dims.block_count();
        let zero = R::from_f64(0.0);
        // prior
        self.b.xbar.copy_from_slice(self.b.x);
        self.b.pbar.copy_from_slice(self.b.p);
        // Pbar^-1 (guarded: boost the diagonal until it factors)
        let mut ok = false;
        for attempt in 0..4 {
            self.b.lam_f.copy_from_slice(self.b.pbar);
            if attempt > 0 {
                diag.health |= health::PRIOR_REPAIRED;
                let boost = R::from_f64(libm::pow(10.0, attempt as f64 * 3.0 - 12.0));
                for i in 0..nx {
                    let v = self.b.pbar[i * nx + i].abs();
                    let fl = self.cfg.variance_floor;
                    self.b.pbar[i * nx + i] =
                        (if v > fl { v } else { fl }) * (R::from_f64(1.0) + boost);
                }
                self.b.lam_f.copy_from_slice(self.b.pbar);
            }
            if factor_equilibrated(self.b.lam_f, nx, self.b.scale).is_ok() {
                ok = true;
                break;
            }
        }
        if !ok {
            // unusable prior: reset the covariance to the initial one, keep the state
            diag.health |= health::UPDATE_FAILED;
            self.reset_covariance();
            return;
        }
        inverse_equilibrated(self.b.lam_f, nx, self.b.scale, self.b.pinv, self.b.colx);

        // block selection (absent / skipped), measured values stay in `meas`
        let mut ym = [zero; 3];
        let mut any = false;
        for blk in 0..nb {
            self.b.nis[blk] = zero;
            self.b.s_det[blk] = R::from_f64(f64::NAN);
            self.b.status[blk] = R::from_f64(match self.measured_block(meas, blk, &mut ym) {
                None => STATUS_ABSENT,
                Some(false) => {
                    diag.blocks_skipped += 1;
                    STATUS_SKIPPED
                }
                Some(true) => {
                    any = true;
                    STATUS_USED
                }
            });
        }
        if !any {
            return;
        }

        let mut xi_is_x = true; // the current iterate lives in x (true) or xtrial (false)
        let mut cost_i = zero;
        let max_it = self.cfg.max_iterations.max(1);
        let mut it = 0;
        while it < max_it {
            // linearize at the current iterate
            let lin = if xi_is_x {
                self.derivatives_at(XSel::X)
            } else {
                self.derivatives_at(XSel::Trial)
            };
            if lin.is_err() || self.b.y.iter().any(|v| !v.is_finite()) {
                diag.health |= health::DYNAMICS_FAILED;
                break;
            }
            if !xi_is_x {
                self.b.x.copy_from_slice(self.b.xtrial);
                xi_is_x = true;
            }
            // information matrix and gradient: lam = Pinv + sum H^T W H,
            // grad = sum H^T W r - Pinv (x_i - xbar)
            self.b.lam.copy_from_slice(self.b.pinv);
            for i in 0..nx {
                self.b.tmpx[i] = self.b.x[i] - self.b.xbar[i];
            }
            let mut prior_cost = zero;
            for i in 0..nx {
                let mut s = zero;
                for (p, t) in self.b.pinv[i * nx..(i + 1) * nx]
                    .iter()
                    .zip(self.b.tmpx.iter())
                {
                    s += *p * *t;
                }
                self.b.grad[i] = -s;
                prior_cost += s * self.b.tmpx[i];
            }
            let mut meas_cost = zero;
            for blk in 0..nb {
                if self.b.status[blk].to_f64() != STATUS_USED {
                    continue;
                }
                let _ = self.measured_block(meas, blk, &mut ym);
                let mut yp = [zero; 3];
                let sz =
                    Self::predict_block(&self.dims, self.b.reg, self.b.x, self.b.y, blk, &mut yp);
                let _ = self.block_jacobian(blk, true);
                let cols = block_columns(self.b.hb, nx, 3 * self.dims.dof, sz);
                let s = self.block_std(blk);
                let w = R::from_f64(1.0) / (s * s);
                for r in 0..sz {
                    self.b.rb[r] = ym[r] - yp[r];
                }
                let needs_s = self.cfg.block_nis
                    || self.cfg.adaptive_noise > zero
                    || (if sz == 3 {
                        self.cfg.gate_chi2_3
                    } else {
                        self.cfg.gate_chi2_1
                    }) > zero;
                if it == 0 && !needs_s {
                    self.b.nis[blk] = R::from_f64(f64::NAN);
                }
                if it == 0 && needs_s && self.gate(blk, sz, w, cols) {
                    self.b.status[blk] = R::from_f64(STATUS_REJECTED);
                    diag.blocks_rejected += 1;
                    diag.health |= health::BLOCK_REJECTED;
                    continue;
                }
                for r in 0..sz {
                    meas_cost += self.b.rb[r] * self.b.rb[r] * w;
                }
                self.accumulate_block(sz, w, cols);
            }
            crate::linalg::mirror_upper(self.b.lam, nx);
            cost_i = prior_cost + meas_cost;
            if it == 0 {
                diag.cost_before = cost_i;
            }
            self.b.lam_f.copy_from_slice(self.b.lam);
            if factor_equilibrated(self.b.lam_f, nx, self.b.scale).is_err() {
                diag.health |= health::UPDATE_FAILED;
                break;
            }
            self.b.step.copy_from_slice(self.b.grad);
            solve_equilibrated(self.b.lam_f, nx, self.b.scale, self.b.step);
            it += 1;
            // step length: halve until the cost does not increase
            let mut alpha = R::from_f64(1.0);
            let mut accepted = false;
            for _ in 0..4 {
                for i in 0..nx {
                    self.b.xtrial[i] = self.b.x[i] + alpha * self.b.step[i];
                }
                if let Some(c) = self.cost_at_trial(meas) {
                    if c <= cost_i {
                        cost_i = c;
                        accepted = true;
                        break;
                    }
                }
                alpha *= R::from_f64(0.5);
            }
            if !accepted {
                diag.health |= health::LINE_SEARCH_STALLED;
                break;
            }
            // convergence on the step's information norm
            let mut dn = zero;
            for i in 0..nx {
                let mut s = zero;
                for (l, d) in self.b.lam[i * nx..(i + 1) * nx]
                    .iter()
                    .zip(self.b.step.iter())
                {
                    s += *l * *d;
                }
                dn += s * self.b.step[i] * alpha * alpha;
            }
            xi_is_x = false;
            if dn < self.cfg.convergence {
                break;
            }
        }
        if !xi_is_x {
            self.b.x.copy_from_slice(self.b.xtrial);
        }
        diag.iterations = it as u8;
        diag.cost_after = cost_i;
        for blk in 0..nb {
            if self.b.status[blk].to_f64() == STATUS_USED {
                diag.blocks_used += 1;
            }
        }
        if diag.health & health::UPDATE_FAILED != 0 || it == 0 {
            // keep the prior
            self.b.x.copy_from_slice(self.b.xbar);
            self.b.p.copy_from_slice(self.b.pbar);
            return;
        }
        // posterior covariance: the inverse of the last information matrix
        inverse_equilibrated(self.b.lam_f, nx, self.b.scale, self.b.p, self.b.colx);
        let fl = self.cfg.variance_floor;
        let mut finite = true;
        for i in 0..nx {
            if self.b.p[i * nx + i] < fl {
                self.b.p[i * nx + i] = fl;
            }
            if !self.b.x[i].is_finite() {
                finite = false;
            }
        }
        if !finite || self.b.p.iter().any(|v| !v.is_finite()) {
            diag.health |= health::STATE_RESTORED;
            self.b.x.copy_from_slice(self.b.xbar);
            self.b.p.copy_from_slice(self.b.pbar);
        }
        self.fold_registration();
    }

    /// Adds block `hb` (rows `sz`, weight `w`, residual `rb`, columns from [`block_columns`])
    /// to the information matrix (upper triangle) and the gradient. The rows are dense over
    /// `(q, qd, tau)` and have a few entries among the optional states (a bias, a rotation),
    /// so the work is the dense `3n x 3n` part plus those columns, not `nx^2` per row.
    #[inline(never)]
    fn accumulate_block(&mut self, sz: usize, w: R, (d3, ex, nex): BlockColumns) {
        let nx = self.dims.state_len();
        let zero = R::from_f64(0.0);
        let b = &mut self.b;
        for r in sz..3 {
            b.rb[r] = zero; // the unused rows of hb are zero: keep 0 * residual finite
        }
        let (h0, rest) = b.hb.split_at(nx);
        let (h1, h2) = rest.split_at(nx);
        let (r0, r1, r2) = (b.rb[0], b.rb[1], b.rb[2]);
        let cols = (0..d3).chain(ex[..nex].iter().copied());
        for (pos, i) in cols.enumerate() {
            let (a0, a1, a2) = (w * h0[i], w * h1[i], w * h2[i]);
            if a0 == zero && a1 == zero && a2 == zero {
                continue;
            }
            b.grad[i] += a0 * r0 + a1 * r1 + a2 * r2;
            let lam_row = &mut b.lam[i * nx..(i + 1) * nx];
            if i < d3 {
                for (((lv, x0), x1), x2) in lam_row[i..d3]
                    .iter_mut()
                    .zip(&h0[i..d3])
                    .zip(&h1[i..d3])
                    .zip(&h2[i..d3])
                {
                    *lv += a0 * *x0 + a1 * *x1 + a2 * *x2;
                }
            }
            let first_ex = pos.saturating_sub(d3);
            for &e in &ex[first_ex..nex] {
                lam_row[e] += a0 * h0[e] + a1 * h1[e] + a2 * h2[e];
            }
        }
    }

    /// Chi-square gate on the innovation in `rb` of a block with Jacobian `hb`: true = reject.
    fn gate(&mut self, blk: usize, sz: usize, w: R, (d3, ex, nex): BlockColumns) -> bool {
        let thr = if sz == 3 {
            self.cfg.gate_chi2_3
        } else {
            self.cfg.gate_chi2_1
        };
        let (kind, _) = self.block_info(blk);
        let nx = self.dims.state_len();
        let zero = R::from_f64(0.0);
        let b = &mut self.b;
        // S = H Pbar H^T + R over the block's columns only (see `block_columns`)
        let mut s = [[zero; 3]; 3];
        for r in 0..sz {
            let h = &b.hb[r * nx..(r + 1) * nx];
            let u = &mut b.colx[..nx];
            u.fill(zero);
            for i in (0..d3).chain(ex[..nex].iter().copied()) {
                let hi = h[i];
                if hi == zero {
                    continue;
                }
                let prow = &b.pbar[i * nx..(i + 1) * nx];
                crate::linalg::axpy(&mut u[..d3], hi, &prow[..d3]);
                for &e in &ex[..nex] {
                    u[e] += hi * prow[e];
                }
            }
            for (c, srow) in s.iter_mut().enumerate().take(sz) {
                let hc = &b.hb[c * nx..(c + 1) * nx];
                let mut v = crate::linalg::dot(&hc[..d3], &u[..d3]);
                for &e in &ex[..nex] {
                    v += hc[e] * u[e];
                }
                srow[r] = v;
            }
            s[r][r] += R::from_f64(1.0) / w;
        }
        let mut sm = [zero; 9];
        for i in 0..sz {
            for j in 0..sz {
                sm[i * sz + j] = s[i][j];
            }
        }
        let mut rr = [zero; 3];
        rr[..sz].copy_from_slice(&b.rb[..sz]);
        let (nis, det) = if crate::linalg::cholesky_in_place(&mut sm[..sz * sz], sz).is_ok() {
            let mut v = rr;
            crate::linalg::cholesky_solve(&sm[..sz * sz], sz, &mut v[..sz]);
            let mut q = zero;
            let mut det = R::from_f64(1.0);
            for i in 0..sz {
                q += v[i] * rr[i];
                det *= sm[i * sz + i] * sm[i * sz + i];
            }
            (q, det)
        } else {
            (R::from_f64(f64::INFINITY), R::from_f64(f64::INFINITY))
        };
        b.nis[blk] = nis;
        b.s_det[blk] = det;
        let gated = matches!(
            kind,
            BlockKind::Gyro | BlockKind::Acc | BlockKind::Marker | BlockKind::Encoder
        );
        let reject = gated && thr > zero && !(nis <= thr);
        let alpha = self.cfg.adaptive_noise;
        if !reject
            && alpha > zero
            && matches!(kind, BlockKind::Gyro | BlockKind::Acc)
            && nis.is_finite()
        {
            let r_var = R::from_f64(1.0) / w;
            let mut tr_hph = zero;
            let mut r2 = zero;
            for i in 0..sz {
                tr_hph += s[i][i] - r_var;
                r2 += rr[i] * rr[i];
            }
            let floor = b.noise_floor[blk];
            let fl2 = floor * floor;
            let ceil2 = fl2 * R::from_f64(1e4);
            let mut sample = (r2 - tr_hph) / R::from_f64(sz as f64);
            if sample < fl2 {
                sample = fl2;
            }
            let mut v = (R::from_f64(1.0) - alpha) * r_var + alpha * sample;
            if v > ceil2 {
                v = ceil2;
            }
            if v < fl2 {
                v = fl2;
            }
            b.noise_imu[blk] = v.sqrt();
        }
        reject
    }

    /// The current noise std of IMU block `blk` (gyro `2k`, acc `2k + 1`), which adaptive
    /// noise changes over time.
    pub fn imu_noise(&self, blk: usize) -> R {
        if blk < 2 * self.dims.imus {
            self.b.noise_imu[blk]
        } else {
            R::from_f64(0.0)
        }
    }

    /// The initial covariance: the configured standard deviations on the diagonal, and each
    /// IMU's registration prior ([`Iekf::set_registration_prior`]) on its rotation block.
    fn reset_covariance(&mut self) {
        let nx = self.dims.state_len();
        let ini = self.cfg.initial;
        self.b.p.fill(R::from_f64(0.0));
        for i in 0..nx {
            let s = self.group_value(
                i,
                ini.q,
                ini.qd,
                ini.tau,
                ini.gyro_bias,
                ini.imu_rotation,
                ini.torque_rate,
                ini.acc_bias,
            );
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

    /// Sets the prior covariance (rad^2, sensor frame) of IMU `imu`'s registration error,
    /// replacing `initial.imu_rotation^2 I`: e.g. a small variance along a direction the
    /// data cannot determine (it would otherwise trade with a joint angle offset). Takes
    /// effect on the covariance now (the block's cross-covariances are cleared) and at
    /// every reset. Call it before the first step. The matrix must be symmetric positive
    /// definite (the update works in information form); `Err(BadInitialState)` otherwise,
    /// or when the filter has no registration states.
    pub fn set_registration_prior(&mut self, imu: usize, cov: &Mat3<R>) -> Result<(), FilterError> {
        if !self.dims.imu_rotation || imu >= self.dims.imus {
            return Err(FilterError::BadInitialState);
        }
        let c = &cov.0;
        let zero = R::from_f64(0.0);
        // symmetric and positive definite: leading minors > 0
        let m1 = c[0][0];
        let m2 = c[0][0] * c[1][1] - c[0][1] * c[1][0];
        let m3 = c[0][0] * (c[1][1] * c[2][2] - c[1][2] * c[2][1])
            - c[0][1] * (c[1][0] * c[2][2] - c[1][2] * c[2][0])
            + c[0][2] * (c[1][0] * c[2][1] - c[1][1] * c[2][0]);
        let finite = c.iter().flatten().all(|v| v.is_finite());
        let symmetric = (0..3).all(|i| (0..3).all(|j| c[i][j] == c[j][i]));
        if !(finite && symmetric && m1 > zero && m2 > zero && m3 > zero) {
            return Err(FilterError::BadInitialState);
        }
        let nx = self.dims.state_len();
        let ro = self.dims.rotation_offset() + 3 * imu;
        for i in 0..3 {
            for j in 0..3 {
                self.b.rot_prior[9 * imu + 3 * i + j] = c[i][j];
            }
            for col in 0..nx {
                self.b.p[(ro + i) * nx + col] = zero;
                self.b.p[col * nx + ro + i] = zero;
            }
        }
        for i in 0..3 {
            for j in 0..3 {
                self.b.p[(ro + i) * nx + ro + j] = c[i][j];
            }
        }
        Ok(())
    }

    /// Folds the estimated registration errors into the registrations and zeroes them.
    fn fold_registration(&mut self) {
        let d = self.dims;
        if !d.imu_rotation {
            return;
        }
        for k in 0..d.imus {
            let ro = d.rotation_offset() + 3 * k;
            let dv = Vec3([self.b.x[ro], self.b.x[ro + 1], self.b.x[ro + 2]]);
            let e = Mat3::from_rotation_vector(&dv);
            let c = self.imu_registration(k).mul_mat(&e);
            self.set_imu_registration(k, &orthonormalize(&c));
            for i in 0..3 {
                self.b.x[ro + i] = R::from_f64(0.0);
            }
        }
    }
}

#[derive(Clone, Copy)]
enum XSel {
    X,
    Trial,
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

/// The columns that block rows `hb[..sz]` can touch: `(d, ex, nex)` = a dense range `0..d`
/// (the `d3 = 3n` columns of `(q, qd, tau)`) plus the sorted optional-state columns
/// `ex[..nex]` that any row touches (a bias, a rotation: at most 6). With more than 9 such
/// columns (a layout this filter does not have yet) everything is treated as dense:
/// `(nx, _, 0)`.
fn block_columns<R: Real>(hb: &[R], nx: usize, d3: usize, sz: usize) -> BlockColumns {
    let zero = R::from_f64(0.0);
    let mut ex = [0usize; 9];
    let mut nex = 0;
    for c in d3..nx {
        if (0..sz).any(|r| hb[r * nx + c] != zero) {
            if nex == ex.len() {
                return (nx, ex, 0);
            }
            ex[nex] = c;
            nex += 1;
        }
    }
    (d3, ex, nex)
}

/// `(dense end, extra columns, count of extra columns)` of a block: see [`block_columns`].
type BlockColumns = (usize, [usize; 9], usize);

/// `G = C Exp(d)`: the full registration of IMU `k` at state `xs`.
fn registration_total<R: Real>(reg: &[R], k: usize, xs: &[R], d: &FilterDims) -> Mat3<R> {
    let mut c = Mat3::identity();
    for i in 0..3 {
        for j in 0..3 {
            c.0[i][j] = reg[9 * k + 3 * i + j];
        }
    }
    if d.imu_rotation {
        let ro = d.rotation_offset() + 3 * k;
        let e = Mat3::from_rotation_vector(&Vec3([xs[ro], xs[ro + 1], xs[ro + 2]]));
        c = c.mul_mat(&e);
    }
    c
}

/// Whether a sensor reading is usable: every component finite and, with a full-scale `range`
/// above zero, below it in magnitude (a reading at full scale is saturated).
pub fn reading_usable<R: Real>(v: &[R], range: R) -> bool {
    v.iter()
        .all(|x| x.is_finite() && (range <= R::from_f64(0.0) || x.abs() < range))
}

/// A model reading `v` (in the model's sensor frame) expressed in the registered sensor
/// frame: `G^T v`.
fn rotated<R: Real>(reg: &[R], k: usize, xs: &[R], d: &FilterDims, v: &Vec3<R>) -> Vec3<R> {
    registration_total(reg, k, xs, d).tr_mul_vec(v)
}

/// Nearest rotation by one Gram-Schmidt pass (keeps a folded registration orthonormal).
fn orthonormalize<R: Real>(m: &Mat3<R>) -> Mat3<R> {
    let c0 = Vec3([m.0[0][0], m.0[1][0], m.0[2][0]]);
    let c1 = Vec3([m.0[0][1], m.0[1][1], m.0[2][1]]);
    let x = c0.scale(R::from_f64(1.0) / c0.norm());
    let y = c1 - x.scale(x.dot(&c1));
    let y = y.scale(R::from_f64(1.0) / y.norm());
    let z = x.cross(&y);
    Mat3([
        [x.0[0], y.0[0], z.0[0]],
        [x.0[1], y.0[1], z.0[1]],
        [x.0[2], y.0[2], z.0[2]],
    ])
}

//! Filter configuration: the sizes and state layout ([`FilterDims`]), the noise settings
//! and every other setting of a step ([`FilterConfig`]).

use crate::scalar::Real;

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
    /// (the inverse of [`super::Iekf::block_info`] for IMU blocks).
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
    /// Number of scalars of the storage the filter needs (the block statuses are stored
    /// apart, [`FilterDims::block_count`] of them).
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
            + 2 * nb
            + self.monitor_len()
    }

    /// Scalars of the health monitor's storage: per IMU block the last reading, the
    /// prediction when it started to repeat and at the last step, the repeat count, the last
    /// change and the moved and noisy flags (13 x 2 per IMU), the windowed NIS of every
    /// block, the windowed both-rejected rate per IMU, the joint limits (2 per joint), the
    /// joints whose angle a stuck accelerometer left undetermined (1 per joint) and the
    /// stuck accelerometers they were found for (1 per IMU).
    pub const fn monitor_len(&self) -> usize {
        29 * self.imus + self.block_count() + 3 * self.dof
    }

    /// The value of state `i`'s group out of `values` = `[q, qd, tau, gyro bias,
    /// registration, torque rate, accelerometer bias]` (see [`ProcessNoise::by_group`]).
    pub(super) fn group_value<R: Copy>(&self, i: usize, values: &[R; 7]) -> R {
        let n = self.dof;
        let group = if i < n {
            0
        } else if i < 2 * n {
            1
        } else if i < 3 * n {
            2
        } else if i < self.rotation_offset() {
            3
        } else if i < self.rate_offset() {
            4
        } else if i < self.acc_bias_offset() {
            5
        } else {
            6
        };
        values[group]
    }
}

/// The per-state-group fields of a setting, in the state layout's order: `[q, qd, tau,
/// gyro_bias, imu_rotation, torque_rate, acc_bias]` (process noise and initial standard
/// deviations name their groups alike).
macro_rules! by_group {
    ($s:expr) => {
        [
            $s.q,
            $s.qd,
            $s.tau,
            $s.gyro_bias,
            $s.imu_rotation,
            $s.torque_rate,
            $s.acc_bias,
        ]
    };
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

impl<R: Copy> ProcessNoise<R> {
    /// The plain random walks per state group, in the order of [`FilterDims::state_len`]'s
    /// layout: `[q, qd, tau, gyro bias, registration, torque rate, accelerometer bias]`.
    pub(super) fn by_group(&self) -> [R; 7] {
        by_group!(self)
    }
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

impl<R: Copy> InitialStd<R> {
    /// The standard deviations per state group, in the order of
    /// [`ProcessNoise::by_group`].
    pub(super) fn by_group(&self) -> [R; 7] {
        by_group!(self)
    }
}

/// Filter settings. Per-IMU noise overrides are set with [`super::Iekf::set_imu_noise`].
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
    /// Keep the Jacobian of the last prediction ([`super::Iekf::transition`]) for a smoother.
    /// Costs about `(2n)^2 nx` multiply-adds per sub-step.
    pub record_transition: bool,
    /// Compute the normalized innovation squared of every block at every step (a
    /// diagnostic; costs about `nx^2` multiply-adds per measurement row). Gating and adaptive
    /// noise compute it regardless; off, [`super::Iekf::block_status`] reports NaN.
    pub block_nis: bool,
    /// The health monitor: gaps, loss and re-acquisition of the motion, divergence, stuck
    /// sensors.
    pub monitor: MonitorConfig<R>,
}

/// The default chi-square gate of a 3-row block: the 0.99 quantile of chi-square with 3
/// degrees of freedom. A block is rejected only when its NIS also exceeds
/// [`MonitorConfig::gate_ratio`] times its windowed NIS, so a consistent filter (windowed NIS
/// near 3) rejects beyond about 150; a filter whose noise is set well above the sensors'
/// (windowed NIS far below 3) rejects from this value on.
pub const GATE_CHI2_3: f64 = 11.34;
/// The default chi-square gate of a 1-row block (the 0.99 quantile, 1 degree of freedom).
pub const GATE_CHI2_1: f64 = 6.63;

/// Settings of the health monitor ([`FilterConfig::monitor`]).
///
/// The motion `(q, qd, tau)` is *lost* when no motion measurement (an IMU, marker or
/// encoder block) has been used for longer than `hold` (a blackout), when one sample
/// interval is longer than `hold` (a gap in time), or when the monitor finds the filter
/// diverged. The filter then stops integrating the dynamics (open-loop integration over a
/// long blind interval diverges), holds `q` and `tau`, sets `qd` to zero, raises their
/// standard deviations to at least the `lost_*` values (cross-covariances cleared; biases
/// and registrations are kept: a blackout does not change them) and waits. The first step
/// with motion measurements re-acquires the pose from them: up to `reacquire_iterations`
/// Gauss-Newton iterations from the held state, without the gate, for that step and the
/// `reacquire_steps` after it. What the measurements cannot give back (the heading about a
/// vertical first joint at a fixed base) keeps its raised standard deviation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MonitorConfig<R> {
    /// Longest blind time or sample interval over which the motion is predicted, s; `<= 0`
    /// never loses the motion (every interval is integrated, in at most `max_substeps`).
    pub hold: R,
    /// Largest standard deviation of the joint angles when the motion is lost, rad: over a
    /// blind time `T` an angle's deviation becomes `|qd| T + lost_accel T^2 / 2`, at most
    /// this (and this after a divergence).
    pub lost_q_std: R,
    /// The acceleration that bounds how far a joint moves in a blind time, rad/s^2.
    pub lost_accel: R,
    /// Standard deviation of the joint velocities when the motion is lost, rad/s.
    pub lost_qd_std: R,
    /// Standard deviation of the torques when the motion is lost, N m.
    pub lost_tau_std: R,
    /// Gauss-Newton iterations of a re-acquisition step.
    pub reacquire_iterations: usize,
    /// Steps after the re-acquisition that still run without the gate and with
    /// `reacquire_iterations`.
    pub reacquire_steps: usize,
    /// A sensor block whose reading repeats bit for bit for this many samples while its
    /// prediction moved by more than `stuck_sigma` noise standard deviations is stuck (or
    /// dead): skipped until the reading changes. 0 disables. A still sensor on a still
    /// link, or a noiseless simulation, is not flagged: its prediction does not move.
    pub stuck_samples: usize,
    /// See `stuck_samples`, in noise standard deviations of the block.
    pub stuck_sigma: R,
    /// The gate rejects a block only when its NIS also exceeds this many times the block's
    /// windowed NIS over the used steps (`window`); `<= 0`: the chi-square gate alone.
    pub gate_ratio: R,
    /// Steps of the exponential window of the block statistics (the windowed NIS per block
    /// and the rejected fraction of the IMU blocks).
    pub window: usize,
    /// Windowed fraction of the read IMU blocks that the gate rejected above which the
    /// filter counts as diverged (it is the state, not the sensors, that is wrong); `<= 0`
    /// disables.
    pub diverged_rejection: R,
    /// Largest plausible joint speed, rad/s (or m/s); beyond it the filter counts as
    /// diverged. `<= 0` disables.
    pub max_speed: R,
    /// How far a joint angle may go beyond its limits ([`super::Iekf::set_joint_limits`])
    /// before the filter counts as diverged, rad (or m).
    pub limit_margin: R,
}

impl<R: Real> MonitorConfig<R> {
    /// The defaults: hold 0.2 s; lost at most 1 rad (10 rad/s^2 over the blind time), 3 rad/s,
    /// 20 N m; 10 iterations for the
    /// re-acquisition and 10 steps after it; stuck after 10 repeats with the prediction 5
    /// standard deviations away; the gate at 50 times the windowed NIS at least; a 25-step
    /// window; diverged at 60 % rejected, 50 rad/s or
    /// 0.5 rad beyond a limit.
    pub fn standard() -> Self {
        let f = R::from_f64;
        MonitorConfig {
            hold: f(0.2),
            lost_q_std: f(1.0),
            lost_accel: f(10.0),
            lost_qd_std: f(3.0),
            lost_tau_std: f(20.0),
            reacquire_iterations: 10,
            reacquire_steps: 10,
            stuck_samples: 10,
            stuck_sigma: f(5.0),
            gate_ratio: f(50.0),
            window: 25,
            diverged_rejection: f(0.6),
            max_speed: f(50.0),
            limit_margin: f(0.5),
        }
    }

    /// Every check off: the filter integrates every interval and never resets (the
    /// behaviour before the monitor existed).
    pub fn off() -> Self {
        let f = R::from_f64;
        MonitorConfig {
            hold: f(0.0),
            stuck_samples: 0,
            diverged_rejection: f(0.0),
            max_speed: f(0.0),
            limit_margin: f(f64::INFINITY),
            ..Self::standard()
        }
    }
}

impl<R: Real> FilterConfig<R> {
    /// Checks every value's range (NaN is refused everywhere); the name of the first field
    /// out of range. [`super::Iekf::new`] refuses such a configuration.
    pub fn validate(&self) -> Result<(), &'static str> {
        let zero = R::from_f64(0.0);
        let pos = |v: R| v.is_finite() && v > zero;
        let nonneg = |v: R| v.is_finite() && v >= zero;
        // a "full scale" or margin of +inf means "none"; NaN is never allowed
        let nonneg_or_inf = |v: R| v >= zero;
        let p = &self.process;
        let i = &self.initial;
        let m = &self.monitor;
        let checks: [(bool, &'static str); 44] = [
            ((1..=50).contains(&self.max_iterations), "max_iterations"),
            (nonneg(self.convergence), "convergence"),
            (pos(self.gyro_std), "gyro_std"),
            (pos(self.acc_std), "acc_std"),
            (pos(self.marker_std), "marker_std"),
            (pos(self.encoder_std), "encoder_std"),
            (pos(self.zero_torque_std), "zero_torque_std"),
            (nonneg(p.q), "process.q"),
            (nonneg(p.qd), "process.qd"),
            (nonneg(p.tau), "process.tau"),
            (nonneg(p.gyro_bias), "process.gyro_bias"),
            (nonneg(p.imu_rotation), "process.imu_rotation"),
            (nonneg(p.torque_rate), "process.torque_rate"),
            (nonneg(p.acc_bias), "process.acc_bias"),
            (nonneg(p.tau_accel), "process.tau_accel"),
            (nonneg(p.tau_jerk), "process.tau_jerk"),
            (nonneg(p.tau_pose), "process.tau_pose"),
            (nonneg(p.tau_pose_rate), "process.tau_pose_rate"),
            (pos(i.q), "initial.q"),
            (pos(i.qd), "initial.qd"),
            (pos(i.tau), "initial.tau"),
            (pos(i.gyro_bias), "initial.gyro_bias"),
            (pos(i.imu_rotation), "initial.imu_rotation"),
            (pos(i.torque_rate), "initial.torque_rate"),
            (pos(i.acc_bias), "initial.acc_bias"),
            (nonneg(self.gate_chi2_3), "gate_chi2_3"),
            (nonneg(self.gate_chi2_1), "gate_chi2_1"),
            (nonneg_or_inf(self.gyro_range), "gyro_range"),
            (nonneg_or_inf(self.acc_range), "acc_range"),
            (pos(self.max_substep), "max_substep"),
            ((1..=1000).contains(&self.max_substeps), "max_substeps"),
            (nonneg(self.variance_floor), "variance_floor"),
            (
                nonneg(self.adaptive_noise) && self.adaptive_noise <= R::from_f64(1.0),
                "adaptive_noise",
            ),
            (nonneg(m.hold), "monitor.hold"),
            (pos(m.lost_q_std), "monitor.lost_q_std"),
            (nonneg(m.lost_accel), "monitor.lost_accel"),
            (pos(m.lost_qd_std), "monitor.lost_qd_std"),
            (pos(m.lost_tau_std), "monitor.lost_tau_std"),
            (
                (1..=50).contains(&m.reacquire_iterations),
                "monitor.reacquire_iterations",
            ),
            (
                nonneg(m.stuck_sigma) && nonneg(m.gate_ratio),
                "monitor.stuck_sigma/gate_ratio",
            ),
            (m.window >= 1, "monitor.window"),
            (
                nonneg(m.diverged_rejection) && m.diverged_rejection <= R::from_f64(1.0),
                "monitor.diverged_rejection",
            ),
            (nonneg(m.max_speed), "monitor.max_speed"),
            (nonneg_or_inf(m.limit_margin), "monitor.limit_margin"),
        ];
        match checks.iter().find(|(ok, _)| !ok) {
            Some((_, name)) => Err(name),
            None => Ok(()),
        }
    }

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
            gate_chi2_3: f(GATE_CHI2_3),
            gate_chi2_1: f(GATE_CHI2_1),
            gyro_range: f(34.9),
            acc_range: f(156.9),
            max_substep: f(0.011),
            max_substeps: 50,
            variance_floor: f(1e-12),
            adaptive_noise: f(0.0),
            jerk_step: false,
            record_transition: false,
            block_nis: true,
            monitor: MonitorConfig::standard(),
        }
    }
}

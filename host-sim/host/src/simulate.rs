//! Our own trial simulator: `dynamocap simulate`.
//!
//! Makes a trial in the CSV format of `../shared/data/README.md` from a model directory, on
//! the project's own dynamics ([`HostModel`], the same [`DynamicsModel`] the filter uses):
//!
//! * **motion** ([`Motion`]): `sines` (prescribed joint motion, analytic `q, qd, qdd`, torque by
//!   inverse dynamics: exact truth, no integration), `track` (computed-torque tracking of the same
//!   kind of reference, integrated with fixed-step RK4 at the simulation rate, torque held per
//!   step) or `release` (a pose held still, then passive motion under gravity, RK4);
//! * **sensors**: the noise-free readings of [`DynamicsModel::sensors`] at the true
//!   `(q, qd, qdd)` of each sample, then a sensor error model a hardware engineer expects
//!   ([`NoiseModel`]): per-triad scale error and axis misalignment (fixed per sensor), constant
//!   and random-walk bias, white noise, quantization, saturation, dropped samples, timestamp
//!   jitter; optical markers get white noise;
//! * **truth**: `<joint>.q/.qd/.qdd/.tau` columns (and `free_swing` for `release`, `t_true`
//!   when timestamps are jittered), and a [`SimReport`] with everything that was drawn (biases,
//!   scale factors, misalignment matrices, reference motion) and the internal checks (energy
//!   drift of a passive motion, clean readings re-predicted from the truth columns).
//!
//! Reproducible: the same model, options and seed give a bit-identical trial. All randomness
//! comes from one small, fully specified generator (xoshiro256** seeded through SplitMix64,
//! normals by Box-Muller) written here instead of the `rand` crates: their generators
//! (`StdRng`) and sampling algorithms (`rand_distr::Normal`) are documented as free to change
//! between releases, which would silently change every simulated trial on a dependency update.
//! Independent streams are derived from the seed per purpose (motion, per-IMU parameters,
//! per-IMU noise, drops, markers, time stamps), and every stream draws the same numbers whatever
//! the noise levels are, so e.g. turning drops on does not change the noise of the other samples,
//! and the motion of a seed does not depend on the noise options.
//!
//! Conventions: `tau` is the actuator torque (generalized force on the joint). The optional
//! joint damping (`--damping`, N m s/rad) acts as an extra generalized force `-d qd` that is
//! NOT part of `tau` (like `../shared/sim`): in `sines` and `track` the actuator compensates
//! it, in `release` the truth `tau` is 0 while the joints are damped.
//!
//! ```no_run
//! use crate::simulate::{simulate_full, Motion, SimOptions};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let model = dynamocap_codegen::load_model_dir("../shared/data/pendulum3".as_ref(), Default::default())?;
//! let opts = SimOptions { motion: Motion::Release, duration: 10.0, rate: 128.0, ..SimOptions::default() };
//! let out = simulate_full(&model, &opts)?;
//! out.trial.write_csv("release.csv")?;
//! std::fs::write("release.json", out.report.to_json())?;
//! # Ok(()) }
//! ```

use std::fmt;

use dynamocap_codegen::{HostModel, LoadedModel};
use dynamocap_estimator::dynamics::kinematics::{positions, LinkState};
use dynamocap_estimator::{DynamicsError, DynamicsModel, JointKind, Multibody};
use serde::{Deserialize, Serialize};

use crate::io::{Trial, TrialError};

// ---------------------------------------------------------------------------------------------
// Defaults
// ---------------------------------------------------------------------------------------------

/// Default white gyroscope noise, rad/s (standard deviation per sample).
pub const DEFAULT_GYRO_NOISE: f64 = 0.005;
/// Default white accelerometer noise, m/s^2 (standard deviation per sample).
pub const DEFAULT_ACC_NOISE: f64 = 0.05;
/// Default standard deviation of the constant (turn-on) gyroscope bias per axis, rad/s
/// (0.57 deg/s, a consumer MEMS gyroscope after a factory trim).
pub const DEFAULT_GYRO_BIAS: f64 = 0.01;
/// Default gyroscope bias random walk, rad/s/sqrt(s).
pub const DEFAULT_GYRO_BIAS_WALK: f64 = 1e-4;
/// Default standard deviation of the constant accelerometer bias per axis, m/s^2 (about 5 mg).
pub const DEFAULT_ACC_BIAS: f64 = 0.05;
/// Default accelerometer bias random walk, m/s^2/sqrt(s).
pub const DEFAULT_ACC_BIAS_WALK: f64 = 1e-3;
/// Default standard deviation of the scale error per axis (fraction; 0.5 %).
pub const DEFAULT_SCALE_ERROR: f64 = 0.005;
/// Default standard deviation of each axis-misalignment (cross-axis) term, rad (0.3 deg).
pub const DEFAULT_MISALIGNMENT: f64 = 0.005;
/// Default gyroscope full scale, rad/s (+-2000 deg/s).
pub const DEFAULT_GYRO_RANGE: f64 = 2000.0 * std::f64::consts::PI / 180.0;
/// Default accelerometer full scale, m/s^2 (+-16 g).
pub const DEFAULT_ACC_RANGE: f64 = 16.0 * 9.80665;
/// Default gyroscope quantization step, rad/s (16-bit over +-2000 deg/s).
pub const DEFAULT_GYRO_LSB: f64 = DEFAULT_GYRO_RANGE / 32768.0;
/// Default accelerometer quantization step, m/s^2 (16-bit over +-16 g).
pub const DEFAULT_ACC_LSB: f64 = DEFAULT_ACC_RANGE / 32768.0;
/// Default marker noise, m (per coordinate).
pub const DEFAULT_MARKER_NOISE: f64 = 0.0005;
/// Default integration rate, Hz (used as the smallest integer multiple of the IMU rate at or
/// above it).
pub const DEFAULT_SIM_RATE: f64 = 1000.0;
/// Largest number of output samples a simulation may make.
pub const MAX_SAMPLES: usize = 20_000_000;
/// Relative energy drift of an undamped `release` above which the report warns.
pub const ENERGY_DRIFT_WARN: f64 = 1e-4;

// ---------------------------------------------------------------------------------------------
// Options
// ---------------------------------------------------------------------------------------------

/// The kind of motion to simulate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Motion {
    /// Prescribed sums of sines per joint, analytic derivatives, torque by inverse dynamics.
    Sines,
    /// Computed-torque tracking of sums of sines, integrated with RK4.
    Track,
    /// Static hold, then passive swing under gravity (RK4), with a `free_swing` column.
    Release,
    /// The filter's own process model: from rest at a pose, the torque follows a random walk
    /// (isotropic `--torque-walk`, inertia-shaped `--torque-walk-accel`) around the torque
    /// that holds that pose (RK4). For testing the filter's consistency: the truth then is
    /// what the filter assumes.
    Walk,
}

impl Motion {
    /// Every motion, in the order the command line lists them.
    pub const ALL: [Motion; 4] = [Motion::Sines, Motion::Track, Motion::Release, Motion::Walk];
}

impl std::str::FromStr for Motion {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Motion::ALL
            .into_iter()
            .find(|m| m.to_string() == s)
            .ok_or_else(|| format!("unknown motion '{s}' (sines, track, release, walk)"))
    }
}

impl fmt::Display for Motion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Motion::Sines => "sines",
            Motion::Track => "track",
            Motion::Release => "release",
            Motion::Walk => "walk",
        })
    }
}

/// The sensor error model. Every value is a standard deviation or a step; 0 turns that error
/// off. Readings are formed per IMU triad (gyroscope, accelerometer) as
/// `y = sat(quant(K y_true + b_const + b_walk(t) + w))`, with `K = diag(1 + s) (I + N)`
/// (`s` scale errors, `N` off-diagonal misalignment terms) fixed per triad.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NoiseModel {
    /// White gyroscope noise, rad/s per sample.
    pub gyro_noise: f64,
    /// White accelerometer noise, m/s^2 per sample.
    pub acc_noise: f64,
    /// Std of the constant gyroscope bias per axis, rad/s.
    pub gyro_bias: f64,
    /// Gyroscope bias random walk, rad/s/sqrt(s) (starts at 0 at t = 0).
    pub gyro_bias_walk: f64,
    /// Std of the constant accelerometer bias per axis, m/s^2.
    pub acc_bias: f64,
    /// Accelerometer bias random walk, m/s^2/sqrt(s).
    pub acc_bias_walk: f64,
    /// Std of the scale error per axis (fraction).
    pub scale_error: f64,
    /// Std of each off-diagonal misalignment term, rad.
    pub misalignment: f64,
    /// Gyroscope quantization step, rad/s (0 = off).
    pub gyro_lsb: f64,
    /// Accelerometer quantization step, m/s^2 (0 = off).
    pub acc_lsb: f64,
    /// Gyroscope saturation, rad/s (0 = off).
    pub gyro_range: f64,
    /// Accelerometer saturation, m/s^2 (0 = off).
    pub acc_range: f64,
    /// Probability that an IMU sample is lost (NaN block).
    pub drop_rate: f64,
    /// Timestamp jitter std, s (truncated at +-0.45 sample periods).
    pub jitter: f64,
    /// Marker noise per coordinate, m.
    pub marker_noise: f64,
}

impl NoiseModel {
    /// Every error off: the readings are exactly [`DynamicsModel::sensors`] of the truth.
    pub fn none() -> Self {
        NoiseModel {
            gyro_noise: 0.0,
            acc_noise: 0.0,
            gyro_bias: 0.0,
            gyro_bias_walk: 0.0,
            acc_bias: 0.0,
            acc_bias_walk: 0.0,
            scale_error: 0.0,
            misalignment: 0.0,
            gyro_lsb: 0.0,
            acc_lsb: 0.0,
            gyro_range: 0.0,
            acc_range: 0.0,
            drop_rate: 0.0,
            jitter: 0.0,
            marker_noise: 0.0,
        }
    }

    /// Only white noise (gyro, accelerometer, markers), as in `../shared/sim`.
    pub fn white(gyro: f64, acc: f64, marker: f64) -> Self {
        NoiseModel {
            gyro_noise: gyro,
            acc_noise: acc,
            marker_noise: marker,
            ..NoiseModel::none()
        }
    }

    fn check(&self) -> Result<(), SimError> {
        let fields: [(&'static str, f64); 15] = [
            ("gyro-noise", self.gyro_noise),
            ("acc-noise", self.acc_noise),
            ("gyro-bias", self.gyro_bias),
            ("gyro-bias-walk", self.gyro_bias_walk),
            ("acc-bias", self.acc_bias),
            ("acc-bias-walk", self.acc_bias_walk),
            ("scale-error", self.scale_error),
            ("misalignment", self.misalignment),
            ("gyro-lsb", self.gyro_lsb),
            ("acc-lsb", self.acc_lsb),
            ("gyro-range", self.gyro_range),
            ("acc-range", self.acc_range),
            ("drop-rate", self.drop_rate),
            ("jitter", self.jitter),
            ("marker-noise", self.marker_noise),
        ];
        for (name, v) in fields {
            if !v.is_finite() || v < 0.0 {
                return Err(SimError::InvalidOption {
                    name,
                    detail: format!("must be a finite number >= 0, got {v}"),
                });
            }
        }
        if self.drop_rate > 1.0 {
            return Err(SimError::InvalidOption {
                name: "drop-rate",
                detail: format!("is a probability in [0, 1], got {}", self.drop_rate),
            });
        }
        if self.scale_error >= 0.2 {
            return Err(SimError::InvalidOption {
                name: "scale-error",
                detail: format!(
                    "std {} is not a small fraction (use < 0.2)",
                    self.scale_error
                ),
            });
        }
        if self.misalignment >= 0.2 {
            return Err(SimError::InvalidOption {
                name: "misalignment",
                detail: format!("std {} rad is not small (use < 0.2)", self.misalignment),
            });
        }
        Ok(())
    }
}

impl Default for NoiseModel {
    /// Close to a consumer MEMS IMU (see the `DEFAULT_*` constants); no drops, no jitter.
    fn default() -> Self {
        NoiseModel {
            gyro_noise: DEFAULT_GYRO_NOISE,
            acc_noise: DEFAULT_ACC_NOISE,
            gyro_bias: DEFAULT_GYRO_BIAS,
            gyro_bias_walk: DEFAULT_GYRO_BIAS_WALK,
            acc_bias: DEFAULT_ACC_BIAS,
            acc_bias_walk: DEFAULT_ACC_BIAS_WALK,
            scale_error: DEFAULT_SCALE_ERROR,
            misalignment: DEFAULT_MISALIGNMENT,
            gyro_lsb: DEFAULT_GYRO_LSB,
            acc_lsb: DEFAULT_ACC_LSB,
            gyro_range: DEFAULT_GYRO_RANGE,
            acc_range: DEFAULT_ACC_RANGE,
            drop_rate: 0.0,
            jitter: 0.0,
            marker_noise: DEFAULT_MARKER_NOISE,
        }
    }
}

/// Everything [`simulate`] needs besides the model. `Default` equals the command-line defaults
/// (sines, 20 s at 100 Hz, seed 0, consumer-MEMS errors).
#[derive(Clone, Debug, PartialEq)]
pub struct SimOptions {
    /// Kind of motion.
    pub motion: Motion,
    /// Trial length, s; samples at `k / rate` for `k = 0..=floor(duration * rate)`.
    pub duration: f64,
    /// Output (IMU) rate, Hz.
    pub rate: f64,
    /// Integration rate, Hz, an integer multiple of `rate`; `None`: the smallest multiple of
    /// `rate` at or above [`DEFAULT_SIM_RATE`].
    pub sim_rate: Option<f64>,
    /// Seed of all random draws.
    pub seed: u64,
    /// Sensor errors.
    pub noise: NoiseModel,
    /// sines/track: the joint reference to use instead of drawing one from the seed (e.g. to
    /// reproduce a trial from its report); one row per joint. Not a command-line flag.
    pub reference: Option<SinesReference>,
    /// sines/track: peak excursion from the centre, rad (m for prismatic joints).
    pub amplitude: f64,
    /// sines/track: lowest frequency, Hz.
    pub freq_min: f64,
    /// sines/track: highest frequency, Hz.
    pub freq_max: f64,
    /// sines/track: sines per joint (>= 1).
    pub components: usize,
    /// track: closed-loop bandwidth, Hz.
    pub track_bandwidth: f64,
    /// release/walk: the held (walk: start) pose (one value per joint); `None`: drawn from
    /// the seed.
    pub release_pose: Option<Vec<f64>>,
    /// release: hold time before the release, s (rounded to the integration step).
    pub hold: f64,
    /// Viscous joint damping, N m s/rad (not in `tau`).
    pub damping: f64,
    /// walk: torque random-walk intensity, N m/sqrt(s) per joint.
    pub torque_walk: f64,
    /// walk: inertia-shaped torque random-walk intensity, rad/s^2/sqrt(s).
    pub torque_walk_accel: f64,
}

impl SimOptions {
    /// The filter's own process model at 100 Hz (`Motion::Walk`): from rest, an inertia-shaped
    /// torque walk of `torque_walk_accel` rad/s^2/sqrt(s) and nothing else, white sensor noise
    /// only (gyro rad/s, acc m/s^2): data on which a filter told these values is exact.
    pub fn own_model_walk(
        duration: f64,
        seed: u64,
        gyro_std: f64,
        acc_std: f64,
        torque_walk_accel: f64,
    ) -> Self {
        SimOptions {
            motion: Motion::Walk,
            duration,
            rate: 100.0,
            seed,
            noise: NoiseModel::white(gyro_std, acc_std, 0.0),
            torque_walk: 0.0,
            torque_walk_accel,
            ..SimOptions::default()
        }
    }

    /// The filter configuration that is exact for [`Self::own_model_walk`] data: its sensor
    /// noise, its torque walks as the only process noise, and the jerk in the prediction step
    /// (without it the constant-acceleration step's error, `j h^2/2` of velocity per interval,
    /// makes the velocities overconfident at the IMU rate).
    pub fn own_model_config(&self) -> crate::config::RunConfig {
        let mut cfg = crate::config::RunConfig::default();
        cfg.noise.gyro = self.noise.gyro_noise;
        cfg.noise.acc = self.noise.acc_noise;
        cfg.process.q = 0.0;
        cfg.process.qd = 0.0;
        cfg.process.tau = self.torque_walk;
        cfg.process.tau_accel = self.torque_walk_accel;
        cfg.filter.jerk_step = true;
        cfg
    }
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            motion: Motion::Sines,
            duration: 20.0,
            rate: 100.0,
            sim_rate: None,
            seed: 0,
            noise: NoiseModel::default(),
            reference: None,
            amplitude: 1.0,
            freq_min: 0.15,
            freq_max: 0.8,
            components: 3,
            track_bandwidth: 2.0,
            release_pose: None,
            hold: 1.0,
            damping: 0.0,
            torque_walk: 0.0,
            torque_walk_accel: 0.5,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// Why a simulation could not be made.
#[derive(Debug, Clone)]
pub enum SimError {
    /// An option is out of range: its flag name and why.
    InvalidOption {
        /// Flag name without dashes' prefix (e.g. `duration`).
        name: &'static str,
        /// What is wrong.
        detail: String,
    },
    /// The integration rate is not an integer multiple of the output rate.
    SimRateNotMultiple {
        /// Output rate, Hz.
        rate: f64,
        /// Integration rate, Hz.
        sim_rate: f64,
    },
    /// The model has no IMU to simulate.
    NoImus {
        /// Model name.
        model: String,
    },
    /// The model has no moving joint.
    NoJoints {
        /// Model name.
        model: String,
    },
    /// The release pose has the wrong length, is not finite or is outside a joint's limits.
    ReleasePose(String),
    /// More samples than [`MAX_SAMPLES`].
    TooManySamples {
        /// Samples requested.
        samples: f64,
    },
    /// A dynamics evaluation failed at time `t`.
    Dynamics {
        /// Simulation time, s.
        t: f64,
        /// The failure.
        error: DynamicsError,
    },
    /// The integrated state became non-finite (unstable motion or step too large).
    Diverged {
        /// Simulation time, s.
        t: f64,
        /// Joint whose state is not finite.
        joint: String,
    },
    /// Building the trial table failed (should not happen; names come from a validated model).
    Trial(TrialError),
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::InvalidOption { name, detail } => write!(f, "--{name}: {detail}"),
            SimError::SimRateNotMultiple { rate, sim_rate } => write!(
                f,
                "--sim-rate {sim_rate} Hz is not an integer multiple of --rate {rate} Hz \
                 (the IMU samples must fall on integration steps; e.g. --sim-rate {})",
                suggested_sim_rate(*rate)
            ),
            SimError::NoImus { model } => write!(
                f,
                "model \"{model}\" has no IMU ([[imu]] in model.toml): nothing to simulate"
            ),
            SimError::NoJoints { model } => {
                write!(
                    f,
                    "model \"{model}\" has no moving joint: nothing to simulate"
                )
            }
            SimError::ReleasePose(d) => write!(f, "--release-pose: {d}"),
            SimError::TooManySamples { samples } => write!(
                f,
                "--duration x --rate gives {samples:.0} samples, more than the limit {MAX_SAMPLES}"
            ),
            SimError::Dynamics { t, error } => {
                write!(f, "dynamics evaluation failed at t = {t} s: {error}")
            }
            SimError::Diverged { t, joint } => write!(
                f,
                "the simulation diverged at t = {t} s (joint \"{joint}\" not finite); \
                 lower --track-bandwidth or raise --sim-rate"
            ),
            SimError::Trial(e) => write!(f, "building the trial: {e}"),
        }
    }
}

impl std::error::Error for SimError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SimError::Trial(e) => Some(e),
            _ => None,
        }
    }
}

fn dyn_err(t: f64) -> impl Fn(DynamicsError) -> SimError {
    move |error| SimError::Dynamics { t, error }
}

/// The default integration rate for an output rate: the smallest integer multiple of `rate`
/// at or above [`DEFAULT_SIM_RATE`] (`rate` itself if it is faster).
pub fn suggested_sim_rate(rate: f64) -> f64 {
    if !(rate.is_finite() && rate > 0.0) {
        return DEFAULT_SIM_RATE;
    }
    let m = (DEFAULT_SIM_RATE / rate - 1e-9).ceil().max(1.0);
    m * rate
}

// ---------------------------------------------------------------------------------------------
// Report
// ---------------------------------------------------------------------------------------------

/// The sums of sines used as the joint reference (sines, track):
/// `q_i(t) = center_i + sum_k amp[i][k] sin(2 pi freq_hz[i][k] t + phase[i][k])`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SinesReference {
    /// Centre per joint.
    pub center: Vec<f64>,
    /// Amplitudes, rad (m), per joint and component.
    pub amp: Vec<Vec<f64>>,
    /// Frequencies, Hz.
    pub freq_hz: Vec<Vec<f64>>,
    /// Phases, rad.
    pub phase: Vec<Vec<f64>>,
}

impl SinesReference {
    fn check(&self, n: usize) -> Result<(), SimError> {
        let bad = |detail: String| {
            Err(SimError::InvalidOption {
                name: "reference",
                detail,
            })
        };
        if self.center.len() != n
            || self.amp.len() != n
            || self.freq_hz.len() != n
            || self.phase.len() != n
        {
            return bad(format!("needs one row per joint ({n})"));
        }
        for i in 0..n {
            let k = self.amp[i].len();
            if self.freq_hz[i].len() != k || self.phase[i].len() != k {
                return bad(format!(
                    "joint {i}: amp, freq_hz and phase differ in length"
                ));
            }
            let vals = std::iter::once(&self.center[i])
                .chain(&self.amp[i])
                .chain(&self.freq_hz[i])
                .chain(&self.phase[i]);
            if vals.into_iter().any(|v| !v.is_finite()) {
                return bad(format!("joint {i}: values must be finite"));
            }
        }
        Ok(())
    }

    /// Reference position, velocity and acceleration of every joint at `t`.
    pub fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        for i in 0..self.center.len() {
            let (mut p, mut v, mut a) = (self.center[i], 0.0, 0.0);
            for k in 0..self.amp[i].len() {
                let w = 2.0 * std::f64::consts::PI * self.freq_hz[i][k];
                let (s, c) = (w * t + self.phase[i][k]).sin_cos();
                let am = self.amp[i][k];
                p += am * s;
                v += am * w * c;
                a -= am * w * w * s;
            }
            q[i] = p;
            qd[i] = v;
            qdd[i] = a;
        }
    }
}

/// The error parameters drawn for one IMU, and what happened to it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ImuErrorReport {
    /// IMU name.
    pub name: String,
    /// Constant gyroscope bias, rad/s, sensor axes.
    pub gyro_bias: [f64; 3],
    /// Constant accelerometer bias, m/s^2.
    pub acc_bias: [f64; 3],
    /// Gyroscope scale error per axis (fraction).
    pub gyro_scale: [f64; 3],
    /// Accelerometer scale error per axis (fraction).
    pub acc_scale: [f64; 3],
    /// Gyroscope error matrix `K = diag(1 + s) (I + N)`, row-major: `y = K y_true + ...`.
    pub gyro_matrix: [[f64; 3]; 3],
    /// Accelerometer error matrix.
    pub acc_matrix: [[f64; 3]; 3],
    /// Total gyroscope bias (constant + random walk) at the last sample.
    pub gyro_bias_final: [f64; 3],
    /// Total accelerometer bias at the last sample.
    pub acc_bias_final: [f64; 3],
    /// Samples lost (NaN blocks).
    pub dropped: usize,
    /// Gyroscope readings clipped at the range (axis-samples).
    pub gyro_saturated: usize,
    /// Accelerometer readings clipped at the range (axis-samples).
    pub acc_saturated: usize,
}

/// Energy bookkeeping of the passive phase of `release`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EnergyCheck {
    /// Total energy (kinetic + gravitational potential) at the release, J.
    pub initial: f64,
    /// Total energy at the last sample, J.
    pub last: f64,
    /// Largest `|E(t) - E(release)|`, J.
    pub max_abs_drift: f64,
    /// Largest kinetic energy during the swing, J.
    pub max_kinetic: f64,
    /// `max_abs_drift / max_kinetic`: the integrator check when there is no damping.
    pub rel_drift: f64,
}

/// What was simulated and drawn: enough to reproduce and to score estimates (e.g. gyro biases).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SimReport {
    /// Generator name and version.
    pub generator: String,
    /// Model name.
    pub model: String,
    /// Motion kind.
    pub motion: Motion,
    /// Seed.
    pub seed: u64,
    /// Duration actually covered, s (last nominal sample time).
    pub duration: f64,
    /// Output rate, Hz.
    pub rate: f64,
    /// Integration rate, Hz.
    pub sim_rate: f64,
    /// Number of rows.
    pub samples: usize,
    /// Integrator.
    pub integrator: String,
    /// Joint names (tool order).
    pub joint_names: Vec<String>,
    /// IMU names.
    pub imu_names: Vec<String>,
    /// Marker names.
    pub marker_names: Vec<String>,
    /// Gravity, m/s^2, world frame.
    pub gravity: [f64; 3],
    /// Viscous damping, N m s/rad (extra force `-d qd`, not in `tau`).
    pub damping: f64,
    /// The joint reference (sines, track).
    pub reference: Option<SinesReference>,
    /// Tracking gains `(Kp, Kd)` (track).
    pub gains: Option<(f64, f64)>,
    /// Largest `|q - q_ref|` per joint over the trial (track).
    pub tracking_error_max: Option<Vec<f64>>,
    /// Held pose (release) or start pose (walk).
    pub release_pose: Option<Vec<f64>>,
    /// Torque random-walk intensities (walk): isotropic, N m/sqrt(s), and inertia-shaped,
    /// rad/s^2/sqrt(s).
    pub torque_walk: Option<(f64, f64)>,
    /// Time of the release, s (release).
    pub release_time: Option<f64>,
    /// Initial state `(q0, qd0)`.
    pub q0: Vec<f64>,
    /// Initial velocity.
    pub qd0: Vec<f64>,
    /// Per-joint minimum of q.
    pub q_min: Vec<f64>,
    /// Per-joint maximum of q.
    pub q_max: Vec<f64>,
    /// Per-joint maximum of |qd|.
    pub qd_absmax: Vec<f64>,
    /// Per-joint maximum of |tau|.
    pub tau_absmax: Vec<f64>,
    /// The sensor error model used.
    pub noise: NoiseModel,
    /// Per-IMU drawn parameters.
    pub imus: Vec<ImuErrorReport>,
    /// Energy of the passive phase (release).
    pub energy: Option<EnergyCheck>,
    /// Largest difference between the clean readings and `sensors()` re-evaluated from the
    /// truth columns as stored (0 unless something is inconsistent).
    pub clean_check_max_err: f64,
    /// Non-fatal problems (energy drift, joint limits exceeded, saturation).
    pub warnings: Vec<String>,
}

impl SimReport {
    /// Pretty-printed JSON (for a `.meta.json` next to the trial).
    pub fn to_json(&self) -> String {
        // Serialization of plain numbers, strings and vectors cannot fail; NaN/inf become null.
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}

/// A simulation's results.
#[derive(Clone, Debug)]
pub struct SimOutput {
    /// The trial with sensor errors (what a recording would give) and truth columns.
    pub trial: Trial,
    /// The same trial with noise-free readings (nominal time stamps, no drops).
    pub clean: Trial,
    /// Drawn parameters and checks.
    pub report: SimReport,
}

// ---------------------------------------------------------------------------------------------
// Random numbers
// ---------------------------------------------------------------------------------------------

/// xoshiro256** (Blackman & Vigna), seeded by SplitMix64; normals by Box-Muller.
#[derive(Clone, Debug)]
struct Rng {
    s: [u64; 4],
    spare: Option<f64>,
}

fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Stream purposes (combined with the seed and an index into an independent generator).
#[derive(Clone, Copy)]
enum Stream {
    Motion = 1,
    ImuParams = 2,
    ImuNoise = 3,
    Drop = 4,
    Marker = 5,
    Time = 6,
}

impl Rng {
    fn new(seed: u64, stream: Stream, index: u64) -> Self {
        let mut x = seed
            ^ (stream as u64).wrapping_mul(0xD1B5_4A32_D192_ED03)
            ^ index.wrapping_mul(0x8CB9_2BA7_2F3D_8DD7);
        // decorrelate nearby seeds before filling the state
        let _ = splitmix64(&mut x);
        let s = [
            splitmix64(&mut x),
            splitmix64(&mut x),
            splitmix64(&mut x),
            splitmix64(&mut x),
        ];
        Rng { s, spare: None }
    }

    fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in (0, 1].
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in (lo, hi].
    fn uniform_in(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal.
    fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1 = self.uniform();
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

// ---------------------------------------------------------------------------------------------
// Simulation
// ---------------------------------------------------------------------------------------------

/// Simulates a trial; see [`simulate_full`] for the clean trial and the report.
pub fn simulate(model: &LoadedModel, opts: &SimOptions) -> Result<Trial, SimError> {
    simulate_full(model, opts).map(|o| o.trial)
}

/// Validated timing.
struct Timing {
    samples: usize,
    /// Integration steps per sample.
    substeps: usize,
    sim_rate: f64,
}

fn check_options(model: &LoadedModel, opts: &SimOptions) -> Result<Timing, SimError> {
    let bad = |name: &'static str, detail: String| Err(SimError::InvalidOption { name, detail });
    if model.dof() == 0 {
        return Err(SimError::NoJoints {
            model: model.name.clone(),
        });
    }
    if model.imus.is_empty() {
        return Err(SimError::NoImus {
            model: model.name.clone(),
        });
    }
    if !(opts.duration.is_finite() && opts.duration > 0.0) {
        return bad(
            "duration",
            format!(
                "must be a positive number of seconds, got {}",
                opts.duration
            ),
        );
    }
    if !(opts.rate.is_finite() && opts.rate > 0.0) {
        return bad(
            "rate",
            format!("must be a positive rate in Hz, got {}", opts.rate),
        );
    }
    let samples_f = (opts.duration * opts.rate + 1e-9).floor() + 1.0;
    if samples_f > MAX_SAMPLES as f64 {
        return Err(SimError::TooManySamples { samples: samples_f });
    }
    let samples = samples_f as usize;
    if samples < 2 {
        return bad(
            "duration",
            format!(
                "{} s at {} Hz gives a single sample; make it at least one sample period",
                opts.duration, opts.rate
            ),
        );
    }
    let sim_rate = match opts.sim_rate {
        None => suggested_sim_rate(opts.rate),
        Some(r) => {
            if !(r.is_finite() && r > 0.0) {
                return bad(
                    "sim-rate",
                    format!("must be a positive rate in Hz, got {r}"),
                );
            }
            r
        }
    };
    let ratio = sim_rate / opts.rate;
    let substeps = ratio.round();
    if substeps < 1.0 || (ratio - substeps).abs() > 1e-9 * ratio.max(1.0) {
        return Err(SimError::SimRateNotMultiple {
            rate: opts.rate,
            sim_rate,
        });
    }
    if substeps * samples_f > 1e10 {
        return Err(SimError::TooManySamples {
            samples: substeps * samples_f,
        });
    }
    opts.noise.check()?;
    if !(opts.damping.is_finite() && opts.damping >= 0.0) {
        return bad(
            "damping",
            format!("must be a finite number >= 0, got {}", opts.damping),
        );
    }
    match opts.motion {
        Motion::Sines | Motion::Track => {
            if !(opts.amplitude.is_finite() && opts.amplitude >= 0.0) {
                return bad(
                    "amplitude",
                    format!("must be a finite number >= 0, got {}", opts.amplitude),
                );
            }
            if !(opts.freq_min.is_finite() && opts.freq_min > 0.0) {
                return bad(
                    "freq-min",
                    format!("must be a positive frequency, got {}", opts.freq_min),
                );
            }
            if !(opts.freq_max.is_finite() && opts.freq_max >= opts.freq_min) {
                return bad(
                    "freq-max",
                    format!(
                        "must be a frequency >= --freq-min {}, got {}",
                        opts.freq_min, opts.freq_max
                    ),
                );
            }
            if opts.freq_max >= 0.5 * opts.rate {
                return bad(
                    "freq-max",
                    format!(
                        "{} Hz is not below the Nyquist frequency of --rate {} Hz",
                        opts.freq_max, opts.rate
                    ),
                );
            }
            if let Some(r) = &opts.reference {
                r.check(model.dof())?;
            }
            if opts.components == 0 || opts.components > 64 {
                return bad(
                    "components",
                    format!("must be 1..=64, got {}", opts.components),
                );
            }
            if opts.motion == Motion::Track {
                let bw = opts.track_bandwidth;
                if !(bw.is_finite() && bw > 0.0) {
                    return bad(
                        "track-bandwidth",
                        format!("must be a positive frequency, got {bw}"),
                    );
                }
                // RK4 on the closed loop is stable for omega h < ~2.5; keep a wide margin.
                if 2.0 * std::f64::consts::PI * bw / sim_rate > 0.5 {
                    return bad(
                        "track-bandwidth",
                        format!(
                            "{bw} Hz is too high for --sim-rate {sim_rate} Hz (keep 2 pi f / sim_rate <= 0.5)"
                        ),
                    );
                }
            }
        }
        Motion::Release | Motion::Walk => {
            if opts.motion == Motion::Walk {
                for (name, v) in [
                    ("torque-walk", opts.torque_walk),
                    ("torque-walk-accel", opts.torque_walk_accel),
                ] {
                    if !(v.is_finite() && v >= 0.0) {
                        return bad(name, format!("must be a finite number >= 0, got {v}"));
                    }
                }
            }
            if !(opts.hold.is_finite() && opts.hold >= 0.0) {
                return bad(
                    "hold",
                    format!("must be a finite number of seconds >= 0, got {}", opts.hold),
                );
            }
            if let Some(p) = &opts.release_pose {
                let n = model.dof();
                if p.len() != n {
                    return Err(SimError::ReleasePose(format!(
                        "{} values given, the model has {n} joints ({})",
                        p.len(),
                        model.joint_names().join(", ")
                    )));
                }
                for (v, j) in p.iter().zip(&model.joint_info) {
                    if !v.is_finite() {
                        return Err(SimError::ReleasePose(format!(
                            "joint \"{}\": {v} is not finite",
                            j.name
                        )));
                    }
                    if let Some((lo, hi)) = j.limits {
                        if *v < lo || *v > hi {
                            return Err(SimError::ReleasePose(format!(
                                "joint \"{}\": {v} is outside its limits [{lo}, {hi}]",
                                j.name
                            )));
                        }
                    }
                }
            }
        }
    }
    Ok(Timing {
        samples,
        substeps: substeps as usize,
        sim_rate,
    })
}

/// Draws the sums-of-sines reference (motion stream).
fn draw_reference(model: &LoadedModel, opts: &SimOptions, rng: &mut Rng) -> SinesReference {
    let n = model.dof();
    let k = opts.components;
    let mut r = SinesReference {
        center: vec![0.0; n],
        amp: vec![vec![0.0; k]; n],
        freq_hz: vec![vec![0.0; k]; n],
        phase: vec![vec![0.0; k]; n],
    };
    let ln_ratio = (opts.freq_max / opts.freq_min).ln();
    for (i, j) in model.joint_info.iter().enumerate() {
        let prismatic = model.joints[i].kind == JointKind::Prismatic;
        let mut a = opts.amplitude * if prismatic { 0.1 } else { 1.0 };
        if let Some((lo, hi)) = j.limits {
            r.center[i] = 0.5 * (lo + hi);
            a = a.min(0.9 * 0.5 * (hi - lo));
        }
        // log-uniform frequencies, sorted; equal amplitudes, so the peak excursion from the
        // centre is at most `a`.
        let mut f: Vec<f64> = (0..k)
            .map(|_| opts.freq_min * (ln_ratio * rng.uniform()).exp())
            .collect();
        f.sort_by(f64::total_cmp);
        for (c, fc) in f.into_iter().enumerate() {
            r.freq_hz[i][c] = fc;
            r.phase[i][c] = rng.uniform_in(0.0, 2.0 * std::f64::consts::PI);
            r.amp[i][c] = a / k as f64;
        }
    }
    r
}

/// Draws a release pose (motion stream): within `+-span` rad (revolute joints; prismatic
/// `+-0.05` m) and the inner 80 % of the joint limits.
fn draw_release_pose(model: &LoadedModel, rng: &mut Rng, span: f64) -> Vec<f64> {
    model
        .joint_info
        .iter()
        .enumerate()
        .map(|(i, j)| {
            let prismatic = model.joints[i].kind == JointKind::Prismatic;
            let span = if prismatic { 0.05 } else { span };
            let mut v = rng.uniform_in(-span, span);
            if let Some((lo, hi)) = j.limits {
                let m = 0.1 * (hi - lo);
                v = v.clamp(lo + m, hi - m);
            }
            v
        })
        .collect()
}

/// Time series of the true motion, sample-major.
struct Truth {
    q: Vec<Vec<f64>>,
    qd: Vec<Vec<f64>>,
    qdd: Vec<Vec<f64>>,
    tau: Vec<Vec<f64>>,
    free_swing: Option<Vec<f64>>,
}

impl Truth {
    fn with_capacity(samples: usize) -> Self {
        Truth {
            q: Vec::with_capacity(samples),
            qd: Vec::with_capacity(samples),
            qdd: Vec::with_capacity(samples),
            tau: Vec::with_capacity(samples),
            free_swing: None,
        }
    }
    fn push(&mut self, q: &[f64], qd: &[f64], qdd: &[f64], tau: &[f64]) {
        self.q.push(q.to_vec());
        self.qd.push(qd.to_vec());
        self.qdd.push(qdd.to_vec());
        self.tau.push(tau.to_vec());
    }
}

/// Buffers of one RK4 step.
struct Rk4 {
    k_q: [Vec<f64>; 4],
    k_qd: [Vec<f64>; 4],
    q: Vec<f64>,
    qd: Vec<f64>,
    force: Vec<f64>,
}

impl Rk4 {
    fn new(n: usize) -> Self {
        let z = || vec![0.0; n];
        Rk4 {
            k_q: [z(), z(), z(), z()],
            k_qd: [z(), z(), z(), z()],
            q: z(),
            qd: z(),
            force: z(),
        }
    }

    /// Accelerations under actuator torque `tau` plus damping `-d qd`.
    fn accel(
        host: &mut HostModel<f64>,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        damping: f64,
        force: &mut [f64],
        qdd: &mut [f64],
    ) -> Result<(), DynamicsError> {
        for i in 0..force.len() {
            force[i] = tau[i] - damping * qd[i];
        }
        host.forward_dynamics(q, qd, force, qdd)
    }

    /// One step of length `h` with `tau` held; `qdd0` is the acceleration at the start (the
    /// first stage, already evaluated by the caller). Updates `q`, `qd` in place.
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        host: &mut HostModel<f64>,
        q: &mut [f64],
        qd: &mut [f64],
        qdd0: &[f64],
        tau: &[f64],
        damping: f64,
        h: f64,
    ) -> Result<(), DynamicsError> {
        let n = q.len();
        self.k_q[0].copy_from_slice(qd);
        self.k_qd[0].copy_from_slice(qdd0);
        for s in 1..4 {
            let c = if s == 3 { h } else { 0.5 * h };
            for i in 0..n {
                self.q[i] = q[i] + c * self.k_q[s - 1][i];
                self.qd[i] = qd[i] + c * self.k_qd[s - 1][i];
            }
            self.k_q[s].copy_from_slice(&self.qd);
            Self::accel(
                host,
                &self.q,
                &self.qd,
                tau,
                damping,
                &mut self.force,
                &mut self.k_qd[s],
            )?;
        }
        for i in 0..n {
            q[i] += h / 6.0
                * (self.k_q[0][i] + 2.0 * self.k_q[1][i] + 2.0 * self.k_q[2][i] + self.k_q[3][i]);
            qd[i] += h / 6.0
                * (self.k_qd[0][i]
                    + 2.0 * self.k_qd[1][i]
                    + 2.0 * self.k_qd[2][i]
                    + self.k_qd[3][i]);
        }
        Ok(())
    }
}

fn check_finite(model: &LoadedModel, t: f64, q: &[f64], qd: &[f64]) -> Result<(), SimError> {
    for i in 0..q.len() {
        if !(q[i].is_finite() && qd[i].is_finite()) {
            return Err(SimError::Diverged {
                t,
                joint: model.joint_info[i].name.clone(),
            });
        }
    }
    Ok(())
}

/// Prescribed motion: exact truth.
fn run_sines(
    host: &mut HostModel<f64>,
    reference: &SinesReference,
    opts: &SimOptions,
    samples: usize,
) -> Result<Truth, SimError> {
    let n = reference.center.len();
    let (mut q, mut qd, mut qdd, mut tau) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut truth = Truth::with_capacity(samples);
    for k in 0..samples {
        let t = k as f64 / opts.rate;
        reference.eval(t, &mut q, &mut qd, &mut qdd);
        host.inverse_dynamics(&q, &qd, &qdd, &mut tau)
            .map_err(dyn_err(t))?;
        for i in 0..n {
            tau[i] += opts.damping * qd[i];
        }
        truth.push(&q, &qd, &qdd, &tau);
    }
    Ok(truth)
}

/// RK4 under the torque that `torque(j, t, host, q, qd, tau)` sets at integration step `j`
/// (time `t`, state `q`, `qd`), held over that step; the truth recorded at every sample.
fn integrate_under_torque(
    model: &LoadedModel,
    host: &mut HostModel<f64>,
    (q0, qd0): (&[f64], &[f64]),
    opts: &SimOptions,
    timing: &Timing,
    mut torque: impl FnMut(
        usize,
        f64,
        &mut HostModel<f64>,
        &[f64],
        &[f64],
        &mut [f64],
    ) -> Result<(), SimError>,
) -> Result<Truth, SimError> {
    let n = model.dof();
    let h = 1.0 / timing.sim_rate;
    let (mut q, mut qd) = (q0.to_vec(), qd0.to_vec());
    let (mut tau, mut qdd, mut force) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut rk = Rk4::new(n);
    let mut truth = Truth::with_capacity(timing.samples);
    let steps = (timing.samples - 1) * timing.substeps;
    for j in 0..=steps {
        let t = j as f64 / timing.sim_rate;
        torque(j, t, host, &q, &qd, &mut tau)?;
        Rk4::accel(host, &q, &qd, &tau, opts.damping, &mut force, &mut qdd).map_err(dyn_err(t))?;
        if j % timing.substeps == 0 {
            truth.push(&q, &qd, &qdd, &tau);
        }
        if j == steps {
            break;
        }
        rk.step(host, &mut q, &mut qd, &qdd, &tau, opts.damping, h)
            .map_err(dyn_err(t))?;
        check_finite(model, t + h, &q, &qd)?;
    }
    Ok(truth)
}

/// Computed-torque tracking, RK4, torque held per integration step. Returns the truth and the
/// largest tracking error per joint.
fn run_track(
    model: &LoadedModel,
    host: &mut HostModel<f64>,
    reference: &SinesReference,
    opts: &SimOptions,
    timing: &Timing,
    gains: (f64, f64),
) -> Result<(Truth, Vec<f64>), SimError> {
    let n = model.dof();
    let (kp, kd) = gains;
    let (mut qr, mut qdr, mut qddr) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    reference.eval(0.0, &mut qr, &mut qdr, &mut qddr);
    let (q0, qd0) = (qr.clone(), qdr.clone());
    let mut v = vec![0.0; n];
    let mut err_max = vec![0.0f64; n];
    let truth = integrate_under_torque(
        model,
        host,
        (&q0, &qd0),
        opts,
        timing,
        |_, t, host, q, qd, tau| {
            reference.eval(t, &mut qr, &mut qdr, &mut qddr);
            for i in 0..n {
                let e = qr[i] - q[i];
                err_max[i] = err_max[i].max(e.abs());
                v[i] = qddr[i] + kp * e + kd * (qdr[i] - qd[i]);
            }
            host.inverse_dynamics(q, qd, &v, tau).map_err(dyn_err(t))?;
            for i in 0..n {
                tau[i] += opts.damping * qd[i];
            }
            Ok(())
        },
    )?;
    Ok((truth, err_max))
}

/// Static hold at `pose` until step `release_step`, then passive RK4.
fn run_release(
    model: &LoadedModel,
    host: &mut HostModel<f64>,
    pose: &[f64],
    opts: &SimOptions,
    timing: &Timing,
    release_step: usize,
) -> Result<Truth, SimError> {
    let n = model.dof();
    let h = 1.0 / timing.sim_rate;
    let zero = vec![0.0; n];
    let mut hold_tau = vec![0.0; n];
    host.inverse_dynamics(pose, &zero, &zero, &mut hold_tau)
        .map_err(dyn_err(0.0))?;
    let (mut q, mut qd) = (pose.to_vec(), zero.clone());
    let (mut qdd, mut force) = (vec![0.0; n], vec![0.0; n]);
    let mut rk = Rk4::new(n);
    let mut truth = Truth::with_capacity(timing.samples);
    let mut free = Vec::with_capacity(timing.samples);
    let steps = (timing.samples - 1) * timing.substeps;
    for j in 0..=steps {
        let t = j as f64 / timing.sim_rate;
        let passive = j >= release_step;
        if passive {
            Rk4::accel(host, &q, &qd, &zero, opts.damping, &mut force, &mut qdd)
                .map_err(dyn_err(t))?;
        }
        if j % timing.substeps == 0 {
            if passive {
                truth.push(&q, &qd, &qdd, &zero);
            } else {
                truth.push(&q, &zero, &zero, &hold_tau);
            }
            free.push(if passive { 1.0 } else { 0.0 });
        }
        if j == steps {
            break;
        }
        if passive {
            rk.step(host, &mut q, &mut qd, &qdd, &zero, opts.damping, h)
                .map_err(dyn_err(t))?;
            check_finite(model, t + h, &q, &qd)?;
        }
    }
    truth.free_swing = Some(free);
    Ok(truth)
}

/// From rest at `pose`, the torque a random walk around the holding torque (increments
/// `sqrt(h) (sigma xi_1 + sigma_a M(q) xi_2)` per integration step of length `h`, `xi`
/// standard normal per joint, drawn from `rng`), RK4.
fn run_walk(
    model: &LoadedModel,
    host: &mut HostModel<f64>,
    pose: &[f64],
    opts: &SimOptions,
    timing: &Timing,
    rng: &mut Rng,
) -> Result<Truth, SimError> {
    let n = model.dof();
    let h = 1.0 / timing.sim_rate;
    let zero = vec![0.0; n];
    let step = opts.torque_walk * h.sqrt();
    let step_a = opts.torque_walk_accel * h.sqrt();
    let (mut mass, mut xi) = (vec![0.0; n * n], vec![0.0; n]);
    integrate_under_torque(
        model,
        host,
        (pose, &zero),
        opts,
        timing,
        |j, t, host, q, _, tau| {
            if j == 0 {
                return host
                    .inverse_dynamics(pose, &zero, &zero, tau)
                    .map_err(dyn_err(0.0));
            }
            if step_a > 0.0 {
                host.mass_matrix(q, &mut mass).map_err(dyn_err(t))?;
            }
            for x in &mut xi {
                *x = rng.normal();
            }
            for i in 0..n {
                let mut d = step * rng.normal();
                if step_a > 0.0 {
                    d += step_a * (0..n).map(|c| mass[i * n + c] * xi[c]).sum::<f64>();
                }
                tau[i] += d;
            }
            Ok(())
        },
    )
}

/// Kinetic and gravitational potential energy at `(q, qd)`.
fn energy(
    model: &LoadedModel,
    host: &mut HostModel<f64>,
    links: &mut [LinkState<f64>],
    mass: &mut [f64],
    q: &[f64],
    qd: &[f64],
) -> Result<(f64, f64), DynamicsError> {
    let n = q.len();
    host.mass_matrix(q, mass)?;
    let mut kin = 0.0;
    for r in 0..n {
        for c in 0..n {
            kin += 0.5 * qd[r] * mass[r * n + c] * qd[c];
        }
    }
    let mb: Multibody<'_, f64> = model.multibody();
    positions(&mb, q, links);
    let g = model.gravity;
    let mut pot = 0.0;
    for (j, l) in model.joints.iter().zip(links.iter()) {
        let rc = l.rot_world.0;
        let c = j.com.0;
        let mut p = l.p_world.0;
        for (a, pa) in p.iter_mut().enumerate() {
            *pa += rc[a][0] * c[0] + rc[a][1] * c[1] + rc[a][2] * c[2];
        }
        pot -= j.mass * (g[0] * p[0] + g[1] * p[1] + g[2] * p[2]);
    }
    Ok((kin, pot))
}

/// Per-triad fixed errors.
struct TriadParams {
    bias: [f64; 3],
    scale: [f64; 3],
    matrix: [[f64; 3]; 3],
}

fn draw_triad(rng: &mut Rng, bias_std: f64, scale_std: f64, mis_std: f64) -> TriadParams {
    let mut bias = [0.0; 3];
    let mut scale = [0.0; 3];
    let mut mis = [[0.0; 3]; 3];
    for b in &mut bias {
        *b = bias_std * rng.normal();
    }
    for s in &mut scale {
        *s = scale_std * rng.normal();
    }
    for (r, row) in mis.iter_mut().enumerate() {
        for (c, m) in row.iter_mut().enumerate() {
            let z = rng.normal();
            if r != c {
                *m = mis_std * z;
            }
        }
    }
    let mut matrix = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            let ident = if r == c { 1.0 } else { 0.0 };
            matrix[r][c] = (1.0 + scale[r]) * (ident + mis[r][c]);
        }
    }
    TriadParams {
        bias,
        scale,
        matrix,
    }
}

fn apply_matrix(m: &[[f64; 3]; 3], v: &[f64]) -> [f64; 3] {
    let mut o = [0.0; 3];
    for r in 0..3 {
        o[r] = m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2];
    }
    o
}

/// Quantization then saturation (so clipped values are exactly `+-range`).
fn digitize(x: f64, lsb: f64, range: f64, saturated: &mut usize) -> f64 {
    let mut y = if lsb > 0.0 {
        (x / lsb).round() * lsb
    } else {
        x
    };
    if range > 0.0 && y.abs() > range {
        *saturated += 1;
        y = range.copysign(y);
    }
    y
}

/// Simulates a trial and returns it with its noise-free twin and the report.
///
/// Errors (never panics): invalid options ([`SimError::InvalidOption`],
/// [`SimError::SimRateNotMultiple`], [`SimError::ReleasePose`], [`SimError::TooManySamples`]),
/// a model without IMUs or joints, a failing dynamics evaluation or a diverging integration.
pub fn simulate_full(model: &LoadedModel, opts: &SimOptions) -> Result<SimOutput, SimError> {
    let timing = check_options(model, opts)?;
    let n = model.dof();
    let n_imu = model.imus.len();
    let n_mk = model.markers.len();
    let ny = 6 * n_imu + 3 * n_mk;
    let samples = timing.samples;
    let mut host = HostModel::<f64>::from_loaded(model);
    let mut warnings = Vec::new();

    // ---- motion
    let mut motion_rng = Rng::new(opts.seed, Stream::Motion, 0);
    let mut reference = None;
    let mut gains = None;
    let mut tracking_error_max = None;
    let mut release_pose = None;
    let mut release_time = None;
    let truth = match opts.motion {
        Motion::Sines => {
            let drawn = draw_reference(model, opts, &mut motion_rng);
            let r = opts.reference.clone().unwrap_or(drawn);
            let tr = run_sines(&mut host, &r, opts, samples)?;
            reference = Some(r);
            tr
        }
        Motion::Track => {
            let drawn = draw_reference(model, opts, &mut motion_rng);
            let r = opts.reference.clone().unwrap_or(drawn);
            let w = 2.0 * std::f64::consts::PI * opts.track_bandwidth;
            let g = (w * w, 2.0 * w);
            let (tr, emax) = run_track(model, &mut host, &r, opts, &timing, g)?;
            reference = Some(r);
            gains = Some(g);
            tracking_error_max = Some(emax);
            tr
        }
        Motion::Release => {
            let drawn = draw_release_pose(model, &mut motion_rng, 0.9);
            let pose = opts.release_pose.clone().unwrap_or(drawn);
            let release_step = (opts.hold * timing.sim_rate).round() as usize;
            let tr = run_release(model, &mut host, &pose, opts, &timing, release_step)?;
            release_time = Some(release_step as f64 / timing.sim_rate);
            if release_step >= (timing.samples - 1) * timing.substeps {
                warnings.push(format!(
                    "release: --hold {} s is not shorter than the trial: no passive phase",
                    opts.hold
                ));
            }
            release_pose = Some(pose);
            tr
        }
        Motion::Walk => {
            // near the zero pose: a hanging chain held by constant torques far from it can be
            // unstable (it then spins up under the walk)
            let drawn = draw_release_pose(model, &mut motion_rng, 0.2);
            let pose = opts.release_pose.clone().unwrap_or(drawn);
            let tr = run_walk(model, &mut host, &pose, opts, &timing, &mut motion_rng)?;
            release_pose = Some(pose);
            tr
        }
    };

    // ---- clean readings
    let mut clean = vec![vec![0.0; ny]; samples];
    for (k, y) in clean.iter_mut().enumerate() {
        let t = k as f64 / opts.rate;
        host.sensors(&truth.q[k], &truth.qd[k], &truth.qdd[k], y)
            .map_err(dyn_err(t))?;
    }

    // ---- sensor errors
    let nm = &opts.noise;
    let dt = 1.0 / opts.rate;
    let mut noisy = clean.clone();
    let mut imu_reports = Vec::with_capacity(n_imu);
    for (s, info) in model.imu_info.iter().enumerate() {
        let mut prng = Rng::new(opts.seed, Stream::ImuParams, s as u64);
        let gp = draw_triad(&mut prng, nm.gyro_bias, nm.scale_error, nm.misalignment);
        let ap = draw_triad(&mut prng, nm.acc_bias, nm.scale_error, nm.misalignment);
        let mut nrng = Rng::new(opts.seed, Stream::ImuNoise, s as u64);
        let mut drng = Rng::new(opts.seed, Stream::Drop, s as u64);
        let (mut gw, mut aw) = ([0.0f64; 3], [0.0f64; 3]);
        let (mut dropped, mut gsat, mut asat) = (0usize, 0usize, 0usize);
        let gstep = nm.gyro_bias_walk * dt.sqrt();
        let astep = nm.acc_bias_walk * dt.sqrt();
        for (k, row) in noisy.iter_mut().enumerate() {
            let block = &mut row[6 * s..6 * s + 6];
            // the random walk is at its k-th value at sample k (0 at t = 0)
            if k > 0 {
                for w in &mut gw {
                    *w += gstep * nrng.normal();
                }
                for w in &mut aw {
                    *w += astep * nrng.normal();
                }
            }
            let g = apply_matrix(&gp.matrix, &block[0..3]);
            let f = apply_matrix(&ap.matrix, &block[3..6]);
            let mut wn = [0.0; 6];
            for w in &mut wn {
                *w = nrng.normal();
            }
            for a in 0..3 {
                let gv = g[a] + gp.bias[a] + gw[a] + nm.gyro_noise * wn[a];
                let av = f[a] + ap.bias[a] + aw[a] + nm.acc_noise * wn[3 + a];
                block[a] = digitize(gv, nm.gyro_lsb, nm.gyro_range, &mut gsat);
                block[3 + a] = digitize(av, nm.acc_lsb, nm.acc_range, &mut asat);
            }
            if drng.uniform() <= nm.drop_rate && nm.drop_rate > 0.0 {
                block.fill(f64::NAN);
                dropped += 1;
            }
        }
        if gsat > 0 || asat > 0 {
            warnings.push(format!(
                "imu \"{}\": {gsat} gyroscope and {asat} accelerometer axis-samples saturated",
                info.name
            ));
        }
        let add = |a: [f64; 3], b: [f64; 3]| [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
        imu_reports.push(ImuErrorReport {
            name: info.name.clone(),
            gyro_bias: gp.bias,
            acc_bias: ap.bias,
            gyro_scale: gp.scale,
            acc_scale: ap.scale,
            gyro_matrix: gp.matrix,
            acc_matrix: ap.matrix,
            gyro_bias_final: add(gp.bias, gw),
            acc_bias_final: add(ap.bias, aw),
            dropped,
            gyro_saturated: gsat,
            acc_saturated: asat,
        });
    }
    for m in 0..n_mk {
        let mut mrng = Rng::new(opts.seed, Stream::Marker, m as u64);
        let off = 6 * n_imu + 3 * m;
        for row in noisy.iter_mut() {
            for v in &mut row[off..off + 3] {
                *v += nm.marker_noise * mrng.normal();
            }
        }
    }

    // ---- time stamps
    let t_true: Vec<f64> = (0..samples).map(|k| k as f64 / opts.rate).collect();
    let t_meas: Vec<f64> = if nm.jitter > 0.0 {
        let mut trng = Rng::new(opts.seed, Stream::Time, 0);
        let lim = 0.45 * dt;
        t_true
            .iter()
            .map(|t| t + (nm.jitter * trng.normal()).clamp(-lim, lim))
            .collect()
    } else {
        t_true.clone()
    };

    // ---- checks
    let mut clean_check_max_err = 0.0f64;
    {
        let mut y = vec![0.0; ny];
        for k in 0..samples {
            host.sensors(&truth.q[k], &truth.qd[k], &truth.qdd[k], &mut y)
                .map_err(dyn_err(t_true[k]))?;
            for (a, b) in y.iter().zip(&clean[k]) {
                clean_check_max_err = clean_check_max_err.max((a - b).abs());
            }
        }
    }
    let mut energy_check = None;
    if let Some(free) = &truth.free_swing {
        let mut links = vec![LinkState::<f64>::new(); n];
        let mut mass = vec![0.0; n * n];
        let mut e0 = None;
        let (mut max_drift, mut max_kin, mut last) = (0.0f64, 0.0f64, 0.0);
        for k in 0..samples {
            if free[k] == 0.0 {
                continue;
            }
            let (kin, pot) = energy(
                model,
                &mut host,
                &mut links,
                &mut mass,
                &truth.q[k],
                &truth.qd[k],
            )
            .map_err(dyn_err(t_true[k]))?;
            let e = kin + pot;
            let e0v = *e0.get_or_insert(e);
            max_drift = max_drift.max((e - e0v).abs());
            max_kin = max_kin.max(kin);
            last = e;
        }
        if let Some(e0v) = e0 {
            let rel = if max_kin > 0.0 {
                max_drift / max_kin
            } else {
                0.0
            };
            if opts.damping == 0.0 && rel > ENERGY_DRIFT_WARN {
                warnings.push(format!(
                    "release: relative energy drift {rel:.2e} without damping (integration \
                     too coarse? raise --sim-rate)"
                ));
            }
            energy_check = Some(EnergyCheck {
                initial: e0v,
                last,
                max_abs_drift: max_drift,
                max_kinetic: max_kin,
                rel_drift: rel,
            });
        }
    }

    // ---- statistics
    let mut q_min = vec![f64::INFINITY; n];
    let mut q_max = vec![f64::NEG_INFINITY; n];
    let mut qd_absmax = vec![0.0f64; n];
    let mut tau_absmax = vec![0.0f64; n];
    for k in 0..samples {
        for i in 0..n {
            q_min[i] = q_min[i].min(truth.q[k][i]);
            q_max[i] = q_max[i].max(truth.q[k][i]);
            qd_absmax[i] = qd_absmax[i].max(truth.qd[k][i].abs());
            tau_absmax[i] = tau_absmax[i].max(truth.tau[k][i].abs());
        }
    }
    for (i, j) in model.joint_info.iter().enumerate() {
        if let Some((lo, hi)) = j.limits {
            if q_min[i] < lo || q_max[i] > hi {
                warnings.push(format!(
                    "joint \"{}\" leaves its limits [{lo}, {hi}]: q in [{:.4}, {:.4}] \
                     (limits are not enforced by the simulator)",
                    j.name, q_min[i], q_max[i]
                ));
            }
        }
    }

    // ---- tables
    let build = |readings: &[Vec<f64>], t: Vec<f64>, extra_t: bool| -> Result<Trial, SimError> {
        let mut cols: Vec<(String, Vec<f64>)> = Vec::with_capacity(ny + 4 * n + 2);
        let col = |idx: usize| readings.iter().map(|r| r[idx]).collect::<Vec<f64>>();
        for (s, info) in model.imu_info.iter().enumerate() {
            for (f, field) in crate::io::trial::IMU_FIELDS.iter().enumerate() {
                cols.push((format!("{}.{field}", info.name), col(6 * s + f)));
            }
        }
        for (m, info) in model.marker_info.iter().enumerate() {
            for (f, field) in crate::io::trial::MARKER_FIELDS.iter().enumerate() {
                cols.push((format!("{}.{field}", info.name), col(6 * n_imu + 3 * m + f)));
            }
        }
        let series = [
            ("q", &truth.q),
            ("qd", &truth.qd),
            ("qdd", &truth.qdd),
            ("tau", &truth.tau),
        ];
        for (field, data) in series {
            for (i, j) in model.joint_info.iter().enumerate() {
                cols.push((
                    format!("{}.{field}", j.name),
                    data.iter().map(|r| r[i]).collect(),
                ));
            }
        }
        if let Some(f) = &truth.free_swing {
            cols.push(("free_swing".to_string(), f.clone()));
        }
        if extra_t {
            cols.push(("t_true".to_string(), t_true.clone()));
        }
        Trial::from_columns(t, cols).map_err(SimError::Trial)
    };
    let trial = build(&noisy, t_meas, nm.jitter > 0.0)?;
    let clean_trial = build(&clean, t_true.clone(), false)?;

    let report = SimReport {
        generator: format!("dynamocap simulate {}", env!("CARGO_PKG_VERSION")),
        model: model.name.clone(),
        motion: opts.motion,
        seed: opts.seed,
        duration: t_true[samples - 1],
        rate: opts.rate,
        sim_rate: timing.sim_rate,
        samples,
        integrator: match opts.motion {
            Motion::Sines => "none (analytic prescribed motion, inverse dynamics)".to_string(),
            _ => "RK4, fixed step, torque held per step".to_string(),
        },
        joint_names: model.joint_names(),
        imu_names: model.imu_names(),
        marker_names: model.marker_names(),
        gravity: model.gravity,
        damping: opts.damping,
        reference,
        gains,
        tracking_error_max,
        release_pose,
        release_time,
        torque_walk: (opts.motion == Motion::Walk)
            .then_some((opts.torque_walk, opts.torque_walk_accel)),
        q0: truth.q[0].clone(),
        qd0: truth.qd[0].clone(),
        q_min,
        q_max,
        qd_absmax,
        tau_absmax,
        noise: opts.noise.clone(),
        imus: imu_reports,
        energy: energy_check,
        clean_check_max_err,
        warnings,
    };
    Ok(SimOutput {
        trial,
        clean: clean_trial,
        report,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rng_is_deterministic_and_normal() {
        let mut a = Rng::new(7, Stream::ImuNoise, 3);
        let mut b = Rng::new(7, Stream::ImuNoise, 3);
        let mut c = Rng::new(7, Stream::ImuNoise, 4);
        let xs: Vec<f64> = (0..20000).map(|_| a.normal()).collect();
        let ys: Vec<f64> = (0..20000).map(|_| b.normal()).collect();
        assert_eq!(xs, ys);
        assert_ne!(xs[0], c.normal());
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.03, "var {var}");
    }

    #[test]
    fn uniform_in_open_closed_unit_interval() {
        let mut r = Rng::new(0, Stream::Drop, 0);
        for _ in 0..10000 {
            let u = r.uniform();
            assert!(u > 0.0 && u <= 1.0);
        }
    }

    #[test]
    fn sim_rate_default_is_a_multiple() {
        assert_eq!(suggested_sim_rate(100.0), 1000.0);
        assert_eq!(suggested_sim_rate(128.0), 1024.0);
        assert_eq!(suggested_sim_rate(300.0), 1200.0);
        assert_eq!(suggested_sim_rate(2000.0), 2000.0);
    }

    #[test]
    fn digitize_quantizes_then_clips() {
        let mut sat = 0;
        assert_eq!(digitize(0.26, 0.1, 0.0, &mut sat), 0.30000000000000004);
        assert_eq!(digitize(5.0, 0.1, 1.0, &mut sat), 1.0);
        assert_eq!(digitize(-5.0, 0.0, 1.0, &mut sat), -1.0);
        assert_eq!(sat, 2);
    }

    #[test]
    fn sines_reference_derivatives_are_consistent() {
        let r = SinesReference {
            center: vec![0.1],
            amp: vec![vec![0.3, 0.2]],
            freq_hz: vec![vec![0.2, 0.7]],
            phase: vec![vec![0.4, 1.1]],
        };
        let (mut q, mut qd, mut qdd) = ([0.0], [0.0], [0.0]);
        let (mut q2, mut qd2, mut qdd2) = ([0.0], [0.0], [0.0]);
        let h = 1e-5;
        r.eval(1.3, &mut q, &mut qd, &mut qdd);
        r.eval(1.3 + h, &mut q2, &mut qd2, &mut qdd2);
        assert!(((q2[0] - q[0]) / h - qd[0]).abs() < 1e-4);
        assert!(((qd2[0] - qd[0]) / h - qdd[0]).abs() < 1e-4);
    }
}

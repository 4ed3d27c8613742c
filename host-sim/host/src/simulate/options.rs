//! What to simulate: the motion kind, the sensor error model and the options, with the
//! command line's defaults.

use std::fmt;

use serde::Serialize;

use super::reference::SinesReference;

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
    /// The seated person's arm (`dynamocap model human-arm`) reaching to three targets:
    /// minimum-jerk moves between key poses, torque by inverse dynamics (prescribed, exact).
    Reach,
    /// The person's arm drinking from a cup (as [`Motion::Reach`]).
    Drink,
    /// The person's arm combing the hair (as [`Motion::Reach`]).
    Comb,
    /// A shoulder range-of-motion test of the person's arm, passing 2 deg from the shoulder
    /// sequence's singular configuration (abduction 88 deg; as [`Motion::Reach`]).
    Rom,
}

impl Motion {
    /// Every motion, in the order the command line lists them.
    pub const ALL: [Motion; 8] = [
        Motion::Sines,
        Motion::Track,
        Motion::Release,
        Motion::Walk,
        Motion::Reach,
        Motion::Drink,
        Motion::Comb,
        Motion::Rom,
    ];

    /// A daily task of the person's arm (key poses by the human-arm model's joint names).
    pub fn is_task(self) -> bool {
        matches!(
            self,
            Motion::Reach | Motion::Drink | Motion::Comb | Motion::Rom
        )
    }
}

impl std::str::FromStr for Motion {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Motion::ALL
            .into_iter()
            .find(|m| m.to_string() == s)
            .ok_or_else(|| {
                let names: Vec<String> = Motion::ALL.iter().map(|m| m.to_string()).collect();
                format!("unknown motion '{s}' ({})", names.join(", "))
            })
    }
}

impl fmt::Display for Motion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Motion::Sines => "sines",
            Motion::Track => "track",
            Motion::Release => "release",
            Motion::Walk => "walk",
            Motion::Reach => "reach",
            Motion::Drink => "drink",
            Motion::Comb => "comb",
            Motion::Rom => "rom",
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

/// The sensor error model behind the readings.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SensorModel {
    /// [`SimOptions::noise`] as given (the command line's error flags).
    #[default]
    Flags,
    /// [`NoiseModel::icm42688`] at the trial's rate (replaces [`SimOptions::noise`], which
    /// must then be left at its default).
    Icm42688,
}

/// What `--skin` turns on; `Default`: nothing (the trial is bit-identical to one without).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct SkinOptions {
    /// The soft-tissue artefact of the IMUs with an `[imu.soft_tissue]` table.
    pub soft_tissue: bool,
    /// Each IMU mounted off its model.toml placement by a random rotation and offset.
    pub random_mount: bool,
    /// The sensor error model.
    pub sensor_model: SensorModel,
}

/// Parses `--skin`: a comma-separated list of `soft-tissue`, `random-mount`, `icm42688`, or
/// `none`.
pub fn parse_skin(s: &str) -> Result<SkinOptions, String> {
    let mut o = SkinOptions::default();
    for item in s.split(',').map(str::trim) {
        match item {
            "none" | "" => {}
            "soft-tissue" => o.soft_tissue = true,
            "random-mount" => o.random_mount = true,
            "icm42688" => o.sensor_model = SensorModel::Icm42688,
            _ => {
                return Err(format!(
                    "unknown item '{item}' (soft-tissue, random-mount, icm42688, none)"
                ))
            }
        }
    }
    Ok(o)
}

/// Everything [`simulate`](crate::simulate::simulate) needs besides the model. `Default` equals the command-line defaults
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
    /// Sensors on a person's skin: soft-tissue artefact, random mounting, sensor preset
    /// (default: none of them).
    pub skin: SkinOptions,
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
            skin: SkinOptions::default(),
        }
    }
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
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_rate_default_is_a_multiple() {
        assert_eq!(suggested_sim_rate(100.0), 1000.0);
        assert_eq!(suggested_sim_rate(128.0), 1024.0);
        assert_eq!(suggested_sim_rate(300.0), 1200.0);
        assert_eq!(suggested_sim_rate(2000.0), 2000.0);
    }
}

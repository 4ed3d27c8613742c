//! The filter configuration file (TOML): noise per sensor type or per sensor, process
//! noise, initial covariance and pose, iterations, gating, which measurements to use and
//! when, and which optional states to estimate. Every key has a default.

use dynamocap_estimator::filter::{InitialStd, ProcessNoise, GATE_CHI2_1, GATE_CHI2_3};
use dynamocap_estimator::FilterConfig;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

pub mod derive;
mod monitor;
pub use monitor::MonitorSection;

/// The whole configuration file.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Iterations, convergence, gating, integration.
    pub filter: FilterSection,
    /// Measurement noise.
    pub noise: NoiseSection,
    /// Process noise.
    pub process: ProcessSection,
    /// Initial state and covariance.
    pub initial: InitialSection,
    /// Which measurements to use.
    pub measurements: MeasurementSection,
    /// Optional states.
    pub estimate: EstimateSection,
    /// The health monitor: blackouts, gaps, divergence, stuck sensors.
    pub monitor: MonitorSection,
}

/// `[filter]`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct FilterSection {
    /// Maximum Gauss-Newton iterations per update.
    pub iterations: usize,
    /// Convergence threshold on the squared information norm of a step.
    pub convergence: f64,
    /// Chi-square gate for 3-D blocks (gyro, acc, marker); 0 disables.
    pub gate_chi2_3: f64,
    /// Chi-square gate for 1-D blocks (encoders); 0 disables.
    pub gate_chi2_1: f64,
    /// Longest integration sub-step, s.
    pub max_substep: f64,
    /// Most sub-steps per interval.
    pub max_substeps: usize,
    /// Gyroscope full-scale range, rad/s (readings at or beyond it are skipped).
    pub gyro_range: f64,
    /// Accelerometer full-scale range, m/s^2.
    pub acc_range: f64,
    /// Adaptive IMU noise forgetting factor per step (0 disables); the `[noise]` values are
    /// then the floors (the sensor noise from a static interval).
    pub adaptive_noise: f64,
    /// Include the jerk in the prediction step (`h^2/2 j` of velocity, `h^3/6 j` of angle,
    /// `j` from the dynamics' derivatives and the torque rate): a step error of order `h^3`
    /// instead of `h^2`.
    pub jerk_step: bool,
    /// Compute the per-block normalized innovation squared (a diagnostic; the firmware turns
    /// it off to save about `nx^2` multiply-adds per measurement row).
    pub block_nis: bool,
}

impl Default for FilterSection {
    fn default() -> Self {
        FilterSection {
            iterations: 2,
            convergence: 1e-6,
            gate_chi2_3: GATE_CHI2_3,
            gate_chi2_1: GATE_CHI2_1,
            max_substep: 0.011,
            max_substeps: 50,
            gyro_range: 34.9,
            acc_range: 156.9,
            adaptive_noise: 0.0,
            jerk_step: false,
            block_nis: true,
        }
    }
}

/// `[noise]`: standard deviations.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseSection {
    /// Gyroscope, rad/s.
    pub gyro: f64,
    /// Accelerometer, m/s^2.
    pub acc: f64,
    /// Marker, m.
    pub marker: f64,
    /// Encoder, rad.
    pub encoder: f64,
    /// Zero-torque pseudo-measurement, N m.
    pub zero_torque: f64,
    /// Per-IMU overrides by name.
    pub imu: BTreeMap<String, ImuNoise>,
}

impl Default for NoiseSection {
    fn default() -> Self {
        NoiseSection {
            gyro: 0.01,
            acc: 0.1,
            marker: 0.002,
            encoder: 0.001,
            zero_torque: 0.1,
            imu: BTreeMap::new(),
        }
    }
}

/// `[noise.imu.<name>]`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ImuNoise {
    /// Gyroscope, rad/s.
    pub gyro: Option<f64>,
    /// Accelerometer, m/s^2.
    pub acc: Option<f64>,
}

/// `[process]`: white-noise std per sqrt(s).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ProcessSection {
    /// Joint angles, rad/sqrt(s).
    pub q: f64,
    /// Joint velocities, rad/s/sqrt(s).
    pub qd: f64,
    /// Torque random walk, N m/sqrt(s).
    pub tau: f64,
    /// Gyro bias random walk, rad/s/sqrt(s).
    pub gyro_bias: f64,
    /// Registration random walk, rad/sqrt(s).
    pub imu_rotation: f64,
    /// Torque-rate random walk, N m/s/sqrt(s) (when `estimate.torque_rate`).
    pub torque_rate: f64,
    /// Accelerometer bias random walk, m/s^2/sqrt(s) (when `estimate.acc_bias`).
    pub acc_bias: f64,
    /// Inertia-shaped torque random walk, rad/s^2/sqrt(s) (adds `dt sigma^2 M M^T` to the
    /// torque covariance: the torque changes an acceleration random walk needs).
    pub tau_accel: f64,
    /// Inertia-shaped torque-rate random walk, rad/s^3/sqrt(s) (with `estimate.torque_rate`:
    /// adds `dt sigma^2 M M^T` to the torque-rate covariance).
    pub tau_jerk: f64,
    /// Pose-shaped torque random walk, rad/s/sqrt(s) (adds `dt sigma^2 K K^T` to the torque
    /// covariance, `K = dID/dq`: the torque changes a velocity random walk needs when the
    /// motion is held, e.g. gravity along a path).
    pub tau_pose: f64,
    /// Pose-shaped torque-rate random walk, rad/s^2/sqrt(s) (with `estimate.torque_rate`:
    /// adds `dt sigma^2 K K^T` to the torque-rate covariance).
    pub tau_pose_rate: f64,
}

impl Default for ProcessSection {
    fn default() -> Self {
        ProcessSection {
            q: 0.0,
            qd: 0.05,
            tau: 5.0,
            gyro_bias: 1e-4,
            imu_rotation: 0.0,
            torque_rate: 0.0,
            acc_bias: 1e-3,
            tau_accel: 0.0,
            tau_jerk: 0.0,
            tau_pose: 0.0,
            tau_pose_rate: 0.0,
        }
    }
}

/// A value that the file writes as text: read through its `parse`, written through its
/// `Display` (serde's `try_from = "String", into = "String"`).
macro_rules! written_as_text {
    ($t:ty) => {
        impl TryFrom<String> for $t {
            type Error = ConfigError;
            fn try_from(s: String) -> Result<Self, ConfigError> {
                <$t>::parse(&s)
            }
        }

        impl From<$t> for String {
            fn from(v: $t) -> String {
                v.to_string()
            }
        }
    };
}

/// How the initial pose is chosen (`initial.pose`: a name or a list of joint values).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(try_from = "PoseValue", into = "PoseValue")]
pub enum InitialPose {
    /// `"first_sample"`: the trial's `<joint>.q` at its first row, as the paper does.
    FirstSample,
    /// `"zero"`: every joint at 0.
    Zero,
    /// `"static"`: fit to the accelerometers of the first samples.
    Static,
    /// Explicit joint values, rad, tool joint order.
    Values(Vec<f64>),
}

/// `initial.pose` as written in the file (a name or a list), before it is checked.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(untagged)]
enum PoseValue {
    Named(String),
    Values(Vec<f64>),
}

impl TryFrom<PoseValue> for InitialPose {
    type Error = ConfigError;
    fn try_from(v: PoseValue) -> Result<Self, ConfigError> {
        match v {
            PoseValue::Values(v) => Ok(InitialPose::Values(v)),
            PoseValue::Named(s) => match s.as_str() {
                "first_sample" => Ok(InitialPose::FirstSample),
                "zero" => Ok(InitialPose::Zero),
                "static" => Ok(InitialPose::Static),
                _ => Err(ConfigError(format!(
                    "initial.pose must be \"first_sample\", \"zero\", \"static\" or a list of joint values, got \"{s}\""
                ))),
            },
        }
    }
}

impl From<InitialPose> for PoseValue {
    fn from(p: InitialPose) -> Self {
        match p {
            InitialPose::Values(v) => PoseValue::Values(v),
            named => PoseValue::Named(named.name().unwrap_or_default().into()),
        }
    }
}

impl InitialPose {
    /// The name as written in the file (`"first_sample"`, `"zero"`, `"static"`); `None` for
    /// explicit values.
    pub fn name(&self) -> Option<&'static str> {
        match self {
            InitialPose::FirstSample => Some("first_sample"),
            InitialPose::Zero => Some("zero"),
            InitialPose::Static => Some("static"),
            InitialPose::Values(_) => None,
        }
    }

    /// The value as TOML text: a quoted name, or the joint values as a list (shortest
    /// round-trip form).
    pub fn toml_value(&self) -> String {
        match self {
            InitialPose::Values(v) => format!(
                "[{}]",
                v.iter()
                    .map(|x| format!("{x:?}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            named => format!("\"{}\"", named.name().unwrap_or_default()),
        }
    }
}

/// How the initial joint velocities are chosen (`initial.velocity`).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(try_from = "String", into = "String")]
pub enum InitialVelocity {
    /// `"gyros"`: least squares on the first sample's gyroscopes, for a trial that starts in
    /// motion (at rest when they do not determine every joint).
    Gyros,
    /// `"zero"`: at rest.
    Zero,
}

impl InitialVelocity {
    /// Parses the name as written in the file.
    pub fn parse(s: &str) -> Result<Self, ConfigError> {
        match s {
            "gyros" => Ok(InitialVelocity::Gyros),
            "zero" => Ok(InitialVelocity::Zero),
            _ => Err(ConfigError(format!(
                "initial.velocity must be \"gyros\" or \"zero\", got \"{s}\""
            ))),
        }
    }
}

written_as_text!(InitialVelocity);

impl std::fmt::Display for InitialVelocity {
    /// The name as written in the file.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            InitialVelocity::Gyros => "gyros",
            InitialVelocity::Zero => "zero",
        })
    }
}

/// `[initial]`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct InitialSection {
    /// The pose.
    pub pose: InitialPose,
    /// The joint velocities.
    pub velocity: InitialVelocity,
    /// Std of q, rad.
    pub q_std: f64,
    /// Std of qd, rad/s.
    pub qd_std: f64,
    /// Std of tau, N m.
    pub tau_std: f64,
    /// Std of the gyro biases, rad/s.
    pub gyro_bias_std: f64,
    /// Start the gyro-bias states (`estimate.gyro_bias`) at each IMU's mean reading over the
    /// trial's still intervals (every axis of every IMU within its noise, as `dynamocap
    /// config` finds them) instead of zero; a trial without one is an error. Host runs only.
    pub static_gyro_bias: bool,
    /// Std of the registration errors, rad.
    pub imu_rotation_std: f64,
    /// Std of the torque rates, N m/s (when `estimate.torque_rate`).
    pub torque_rate_std: f64,
    /// Std of the accelerometer biases, m/s^2 (when `estimate.acc_bias`).
    pub acc_bias_std: f64,
    /// Std of a known start pose (`--q0`, or the first sample of a trial), rad: encoders
    /// give about 0.002; marker-based poses about 0.02. Registration directions that only
    /// the start pose determines are taken from it when this is at most 0.005 rad, and kept
    /// from model.toml otherwise.
    pub known_pose_std: f64,
}

impl Default for InitialSection {
    fn default() -> Self {
        InitialSection {
            pose: InitialPose::FirstSample,
            velocity: InitialVelocity::Gyros,
            q_std: 0.03,
            qd_std: 0.3,
            tau_std: 10.0,
            gyro_bias_std: 0.02,
            static_gyro_bias: false,
            imu_rotation_std: 0.3,
            torque_rate_std: 5.0,
            acc_bias_std: 0.1,
            known_pose_std: 0.002,
        }
    }
}

/// `[measurements]`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MeasurementSection {
    /// Use gyroscopes.
    pub gyro: bool,
    /// Use accelerometers.
    pub acc: bool,
    /// Use markers (when the trial has them).
    pub markers: bool,
    /// Use encoders (`<joint>.q` columns as encoder readings).
    pub encoders: bool,
    /// Zero-torque pseudo-measurements: `"none"`, `"always"`, `"flag:<column>"` (where the
    /// 0/1 column is 1), or `"window:<from>:<to>"` in seconds.
    pub zero_torque: ZeroTorqueMode,
}

impl Default for MeasurementSection {
    fn default() -> Self {
        MeasurementSection {
            gyro: true,
            acc: true,
            markers: false,
            encoders: false,
            zero_torque: ZeroTorqueMode::None,
        }
    }
}

/// `[estimate]`: optional states.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct EstimateSection {
    /// A gyroscope bias per IMU.
    pub gyro_bias: bool,
    /// A registration rotation per IMU.
    pub imu_rotation: bool,
    /// The torque rate per joint (the torque as an integrated random walk).
    pub torque_rate: bool,
    /// An accelerometer bias per IMU (sensor frame).
    pub acc_bias: bool,
    /// `dynamocap calibrate` also estimates the gravity direction in the root frame (the
    /// base's tilt), by maximum likelihood over the calibration pass's innovations. Not a
    /// filter state: `run` uses the gravity that model.toml gives (calibrate writes it).
    pub gravity_tilt: bool,
}

message_error!(
    /// A configuration problem.
    ConfigError
);

/// The range of `filter.max_substep`, s: 10 us (100 sub-steps of a 1 kHz sample) to 1 s.
pub const MAX_SUBSTEP_RANGE: (f64, f64) = (1e-5, 1.0);
/// The most `filter.max_substeps` (sub-steps of one sample interval).
pub const MAX_SUBSTEPS: usize = 1000;

/// Largest filter configuration file: 16 MiB.
pub const CONFIG_LIMIT: u64 = 16 << 20;

impl RunConfig {
    /// Reads a configuration file: a regular file (or a pipe) of at most [`CONFIG_LIMIT`]
    /// bytes.
    pub fn read(path: &Path) -> Result<Self, ConfigError> {
        let text = dynamocap_codegen::files::read_text_capped(path, CONFIG_LIMIT, "configuration")
            .map_err(|e| ConfigError(format!("{}: {e}", path.display())))?;
        Self::parse(&text).map_err(|e| ConfigError(format!("{}: {}", path.display(), e.0)))
    }

    /// Parses configuration text and checks its values.
    pub fn parse(text: &str) -> Result<Self, ConfigError> {
        let c: RunConfig = toml::from_str(text).map_err(|e| ConfigError(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every value's range, naming the key: finite numbers only (NaN nowhere),
    /// positive noise, standard deviations and sensor ranges, non-negative process noise and
    /// gates, 1..=20 iterations, `max_substep` within [`MAX_SUBSTEP_RANGE`] and
    /// `max_substeps` at most [`MAX_SUBSTEPS`] (so one sample never costs an absurd number of
    /// sub-steps), a forgetting factor 0..=1 (the named values, e.g. the zero-torque mode,
    /// are checked when read).
    pub fn validate(&self) -> Result<(), ConfigError> {
        // (key, value, strictly positive; else non-negative): NaN and infinities never pass
        let numbers = [
            ("noise.gyro", self.noise.gyro, true),
            ("noise.acc", self.noise.acc, true),
            ("noise.marker", self.noise.marker, true),
            ("noise.encoder", self.noise.encoder, true),
            ("noise.zero_torque", self.noise.zero_torque, true),
            ("filter.max_substep", self.filter.max_substep, true),
            ("initial.q_std", self.initial.q_std, true),
            ("initial.qd_std", self.initial.qd_std, true),
            ("initial.tau_std", self.initial.tau_std, true),
            ("initial.gyro_bias_std", self.initial.gyro_bias_std, true),
            ("initial.acc_bias_std", self.initial.acc_bias_std, true),
            (
                "initial.imu_rotation_std",
                self.initial.imu_rotation_std,
                true,
            ),
            (
                "initial.torque_rate_std",
                self.initial.torque_rate_std,
                true,
            ),
            ("initial.known_pose_std", self.initial.known_pose_std, true),
            ("monitor.lost_q_std", self.monitor.lost_q_std, true),
            ("monitor.lost_qd_std", self.monitor.lost_qd_std, true),
            ("monitor.lost_tau_std", self.monitor.lost_tau_std, true),
            ("process.q", self.process.q, false),
            ("process.qd", self.process.qd, false),
            ("process.tau", self.process.tau, false),
            ("process.gyro_bias", self.process.gyro_bias, false),
            ("process.acc_bias", self.process.acc_bias, false),
            ("process.imu_rotation", self.process.imu_rotation, false),
            ("process.torque_rate", self.process.torque_rate, false),
            ("process.tau_accel", self.process.tau_accel, false),
            ("process.tau_jerk", self.process.tau_jerk, false),
            ("process.tau_pose", self.process.tau_pose, false),
            ("process.tau_pose_rate", self.process.tau_pose_rate, false),
            ("filter.gate_chi2_3", self.filter.gate_chi2_3, false),
            ("filter.gate_chi2_1", self.filter.gate_chi2_1, false),
            ("filter.adaptive_noise", self.filter.adaptive_noise, false),
            ("monitor.hold", self.monitor.hold, false),
            ("monitor.lost_accel", self.monitor.lost_accel, false),
            ("monitor.stuck_sigma", self.monitor.stuck_sigma, false),
            ("monitor.gate_ratio", self.monitor.gate_ratio, false),
            ("monitor.max_speed", self.monitor.max_speed, false),
            ("monitor.limit_margin", self.monitor.limit_margin, false),
            ("filter.convergence", self.filter.convergence, false),
        ];
        for (k, v, strictly) in numbers {
            if !(v.is_finite() && (v > 0.0 || !strictly && v == 0.0)) {
                let what = if strictly { "positive" } else { "non-negative" };
                return Err(ConfigError(format!("{k} must be a {what} number, got {v}")));
            }
        }
        for (k, v) in [
            ("filter.gyro_range", self.filter.gyro_range),
            ("filter.acc_range", self.filter.acc_range),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(ConfigError(format!(
                    "{k} must be a positive number (the sensor's full-scale range; readings at \
                     or beyond it are skipped), got {v}"
                )));
            }
        }
        if self.filter.adaptive_noise > 1.0 {
            return Err(ConfigError(format!(
                "filter.adaptive_noise is a forgetting factor per step, 0..=1, got {}",
                self.filter.adaptive_noise
            )));
        }
        let (lo, hi) = MAX_SUBSTEP_RANGE;
        if !(lo..=hi).contains(&self.filter.max_substep) {
            return Err(ConfigError(format!(
                "filter.max_substep must be {lo}..={hi} s, got {} (a 100 Hz sample would take \
                 {:.0} sub-steps)",
                self.filter.max_substep,
                (0.01 / self.filter.max_substep).ceil()
            )));
        }
        if self.filter.max_substeps == 0 || self.filter.max_substeps > MAX_SUBSTEPS {
            return Err(ConfigError(format!(
                "filter.max_substeps must be 1..={MAX_SUBSTEPS}, got {}",
                self.filter.max_substeps
            )));
        }
        if let InitialPose::Values(v) = &self.initial.pose {
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(ConfigError(format!(
                    "initial.pose: joint values must be finite numbers, got {x}"
                )));
            }
        }
        if self.filter.iterations == 0 || self.filter.iterations > 20 {
            return Err(ConfigError(format!(
                "filter.iterations must be 1..=20, got {}",
                self.filter.iterations
            )));
        }
        for (name, n) in &self.noise.imu {
            for v in [n.gyro, n.acc].into_iter().flatten() {
                if !(v > 0.0 && v.is_finite()) {
                    return Err(ConfigError(format!(
                        "noise.imu.{name}: noise must be positive, got {v}"
                    )));
                }
            }
        }
        Ok(())
    }

    /// The estimator's configuration.
    pub fn filter_config(&self) -> FilterConfig<f64> {
        FilterConfig {
            max_iterations: self.filter.iterations,
            convergence: self.filter.convergence,
            gyro_std: self.noise.gyro,
            acc_std: self.noise.acc,
            marker_std: self.noise.marker,
            encoder_std: self.noise.encoder,
            zero_torque_std: self.noise.zero_torque,
            process: ProcessNoise {
                q: self.process.q,
                qd: self.process.qd,
                tau: self.process.tau,
                gyro_bias: self.process.gyro_bias,
                imu_rotation: self.process.imu_rotation,
                torque_rate: self.process.torque_rate,
                acc_bias: self.process.acc_bias,
                tau_accel: self.process.tau_accel,
                tau_jerk: self.process.tau_jerk,
                tau_pose: self.process.tau_pose,
                tau_pose_rate: self.process.tau_pose_rate,
            },
            initial: InitialStd {
                q: self.initial.q_std,
                qd: self.initial.qd_std,
                tau: self.initial.tau_std,
                gyro_bias: self.initial.gyro_bias_std,
                imu_rotation: self.initial.imu_rotation_std,
                torque_rate: self.initial.torque_rate_std,
                acc_bias: self.initial.acc_bias_std,
            },
            gate_chi2_3: self.filter.gate_chi2_3,
            gate_chi2_1: self.filter.gate_chi2_1,
            gyro_range: self.filter.gyro_range,
            acc_range: self.filter.acc_range,
            max_substep: self.filter.max_substep,
            max_substeps: self.filter.max_substeps,
            variance_floor: 1e-14,
            adaptive_noise: self.filter.adaptive_noise,
            jerk_step: self.filter.jerk_step,
            record_transition: false,
            block_nis: self.filter.block_nis,
            monitor: self.monitor.monitor_config(),
        }
    }

    /// The configuration as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }
}

/// When to apply the zero-torque pseudo-measurements (`measurements.zero_torque`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(try_from = "String", into = "String")]
pub enum ZeroTorqueMode {
    /// Never.
    None,
    /// At every sample.
    Always,
    /// Where the named 0/1 column of the trial is 1.
    Flag(String),
    /// Within `[from, to]` seconds.
    Window(f64, f64),
}

impl ZeroTorqueMode {
    /// Parses `none`, `always`, `flag:<column>`, `window:<from>:<to>`.
    pub fn parse(s: &str) -> Result<Self, ConfigError> {
        let bad = || {
            ConfigError(format!(
                "measurements.zero_torque must be \"none\", \"always\", \"flag:<column>\" or \"window:<from>:<to>\", got \"{s}\""
            ))
        };
        if s == "none" {
            return Ok(ZeroTorqueMode::None);
        }
        if s == "always" {
            return Ok(ZeroTorqueMode::Always);
        }
        if let Some(c) = s.strip_prefix("flag:") {
            if c.is_empty() {
                return Err(bad());
            }
            return Ok(ZeroTorqueMode::Flag(c.to_string()));
        }
        if let Some(w) = s.strip_prefix("window:") {
            let mut it = w.split(':');
            let a = it
                .next()
                .and_then(|v| v.parse::<f64>().ok())
                .ok_or_else(bad)?;
            let b = it
                .next()
                .and_then(|v| v.parse::<f64>().ok())
                .ok_or_else(bad)?;
            if it.next().is_some() || !a.is_finite() || b.is_nan() || b < a {
                return Err(bad());
            }
            return Ok(ZeroTorqueMode::Window(a, b));
        }
        Err(bad())
    }
}

written_as_text!(ZeroTorqueMode);

impl std::fmt::Display for ZeroTorqueMode {
    /// The mode as written in the file (`window:<from>:<to>` in shortest form).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ZeroTorqueMode::None => f.write_str("none"),
            ZeroTorqueMode::Always => f.write_str("always"),
            ZeroTorqueMode::Flag(c) => write!(f, "flag:{c}"),
            ZeroTorqueMode::Window(a, b) => write!(f, "window:{a}:{b}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_values_are_errors_that_name_the_key() {
        for (text, key) in [
            ("[initial]\nvelocity = \"fast\"\n", "initial.velocity"),
            ("[initial]\npose = \"upright\"\n", "initial.pose"),
            ("[filter]\niterations = 0\n", "filter.iterations"),
            ("[filter]\ngyro_range = nan\n", "filter.gyro_range"),
            ("[filter]\nacc_range = 0.0\n", "filter.acc_range"),
            ("[filter]\nmax_substep = 1e-9\n", "filter.max_substep"),
            ("[filter]\nmax_substep = nan\n", "filter.max_substep"),
            (
                "[filter]\nmax_substeps = 100000000\n",
                "filter.max_substeps",
            ),
            ("[filter]\nmax_substeps = 0\n", "filter.max_substeps"),
            ("[filter]\nconvergence = nan\n", "filter.convergence"),
            ("[filter]\nadaptive_noise = 1.5\n", "filter.adaptive_noise"),
            ("[filter]\ngate_chi2_3 = nan\n", "filter.gate_chi2_3"),
            ("[noise]\ngyro = nan\n", "noise.gyro"),
            ("[noise]\nacc = -1.0\n", "noise.acc"),
            ("[noise.imu.a]\ngyro = nan\n", "noise.imu.a"),
            ("[process]\ntau = inf\n", "process.tau"),
            ("[process]\nqd = nan\n", "process.qd"),
            ("[initial]\nq_std = nan\n", "initial.q_std"),
            ("[initial]\npose = [0.0, nan]\n", "initial.pose"),
            (
                "[measurements]\nzero_torque = \"window:nan:3\"\n",
                "measurements.zero_torque",
            ),
            (
                "[measurements]\nzero_torque = \"window:1:nan\"\n",
                "measurements.zero_torque",
            ),
        ] {
            let e = RunConfig::parse(text).expect_err(text).to_string();
            assert!(e.contains(key), "{text}: {e}");
        }
        let ok = RunConfig::parse("[initial]\nvelocity = \"zero\"\n").unwrap();
        assert_eq!(ok.initial.velocity, InitialVelocity::Zero);
        assert_eq!(
            RunConfig::default().initial.velocity,
            InitialVelocity::Gyros
        );
        let zt = RunConfig::parse("[measurements]\nzero_torque = \"window:1.5:3\"\n").unwrap();
        assert_eq!(
            zt.measurements.zero_torque,
            ZeroTorqueMode::Window(1.5, 3.0)
        );
        assert_eq!(RunConfig::parse(&zt.to_toml()).unwrap(), zt);
    }
}

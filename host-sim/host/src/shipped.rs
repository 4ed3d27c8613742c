//! The filter configurations shipped in `host-sim/configs/` (one per system the project has
//! tuned, and a default), and any configuration written back as fully commented TOML.

use crate::config::RunConfig;
use crate::error::{Error, Result};

/// The shipped configuration for the KUKA iiwa 7 trials (`host-sim/configs/kuka_iiwa7.toml`).
pub const KUKA_IIWA7_TOML: &str = include_str!("../../configs/kuka_iiwa7.toml");

/// The shipped configuration for the pendulum trials (`host-sim/configs/pendulum3.toml`).
pub const PENDULUM3_TOML: &str = include_str!("../../configs/pendulum3.toml");

/// The shipped configuration for any other model (`host-sim/configs/default.toml`).
pub const DEFAULT_TOML: &str = include_str!("../../configs/default.toml");

/// The shipped configuration text for a model directory name, and its file name.
pub fn shipped_config(model_dir_name: &str) -> (&'static str, &'static str) {
    match model_dir_name {
        "kuka_iiwa7" => (KUKA_IIWA7_TOML, "host-sim/configs/kuka_iiwa7.toml"),
        "pendulum3" => (PENDULUM3_TOML, "host-sim/configs/pendulum3.toml"),
        _ => (DEFAULT_TOML, "host-sim/configs/default.toml"),
    }
}

/// Parses a shipped configuration (a failure is a bug: they are tested).
pub fn parse_shipped(model_dir_name: &str) -> Result<RunConfig> {
    let (text, name) = shipped_config(model_dir_name);
    RunConfig::parse(text).map_err(|e| Error::internal(format!("{name} (built in): {e}")))
}

fn f(v: f64) -> String {
    format!("{v:?}")
}

/// `cfg` as fully commented TOML, with a `[noise.imu.<name>]` entry per IMU name (keys
/// commented out, so they follow the global noise until set).
pub fn commented_config(cfg: &RunConfig, imu_names: &[String], header: &str) -> String {
    let mut s = String::new();
    for l in header.lines() {
        s.push_str(&format!("# {l}\n").replace("# \n", "#\n"));
    }
    let fl = &cfg.filter;
    let n = &cfg.noise;
    let p = &cfg.process;
    let i = &cfg.initial;
    let m = &cfg.measurements;
    let e = &cfg.estimate;
    let pose = i.pose.toml_value();
    s.push_str(&format!(
        r#"# Every key is optional; a missing key takes its built-in default.

[filter]
# Gauss-Newton iterations per measurement update (1..=20).
iterations = {}
# Stop iterating when the squared information norm of a step is below this.
convergence = {}
# Chi-square gate for 3-D blocks (gyro, acc, marker); a block whose innovation exceeds it is
# rejected for that step when its NIS also exceeds monitor.gate_ratio times the block's windowed
# NIS (11.34 and 6.63: the 0.99 quantiles; the second bound keeps a consistent filter's gate far
# looser, a filter whose noise is set above the sensors' gets this one). 0 disables gating.
gate_chi2_3 = {}
# Chi-square gate for 1-D blocks (encoders); 0 disables.
gate_chi2_1 = {}
# Longest integration sub-step of the prediction, s.
max_substep = {}
# Most sub-steps per sample interval.
max_substeps = {}
# Gyroscope full-scale range, rad/s: readings at or beyond it are skipped as saturated.
gyro_range = {}
# Accelerometer full-scale range, m/s^2.
acc_range = {}
# Adaptive IMU noise: forgetting factor per step (0 disables); the [noise] values are then
# the floors (the sensor noise of a static interval).
adaptive_noise = {}
# Include the jerk in the prediction step (h^2/2 j of velocity, h^3/6 j of angle, with j the
# change of the acceleration along the motion, from the dynamics' derivatives and the torque
# rate): the step's error drops from order h^2 to h^3, so process.qd can be far smaller.
jerk_step = {}
# Compute the per-block normalized innovation squared (a diagnostic, about nx^2
# multiply-adds per measurement row; the firmware always turns it off).
block_nis = {}

[noise]
# Measurement noise standard deviations.
# Gyroscope, rad/s.
gyro = {}
# Accelerometer, m/s^2.
acc = {}
# Optical marker position, m (used when measurements.markers = true).
marker = {}
# Joint encoder, rad (used when measurements.encoders = true).
encoder = {}
# Zero-torque pseudo-measurement, N m (used where measurements.zero_torque applies).
zero_torque = {}
"#,
        fl.iterations,
        f(fl.convergence),
        f(fl.gate_chi2_3),
        f(fl.gate_chi2_1),
        f(fl.max_substep),
        fl.max_substeps,
        f(fl.gyro_range),
        f(fl.acc_range),
        f(fl.adaptive_noise),
        fl.jerk_step,
        fl.block_nis,
        f(n.gyro),
        f(n.acc),
        f(n.marker),
        f(n.encoder),
        f(n.zero_torque),
    ));
    if !imu_names.is_empty() {
        s.push_str("\n# Per-IMU overrides of the noise above (uncomment a key to set it for that IMU; a table naming\n# an IMU that the model does not have is an error).\n");
    }
    for name in imu_names {
        let ov = n.imu.get(name);
        let g = ov.and_then(|o| o.gyro);
        let a = ov.and_then(|o| o.acc);
        s.push_str(&format!("[noise.imu.{name}]\n"));
        match g {
            Some(v) => s.push_str(&format!("gyro = {}\n", f(v))),
            None => s.push_str(&format!("# gyro = {}\n", f(n.gyro))),
        }
        match a {
            Some(v) => s.push_str(&format!("acc = {}\n", f(v))),
            None => s.push_str(&format!("# acc = {}\n", f(n.acc))),
        }
    }
    s.push_str(&format!(
        r#"
[process]
# Process noise: white-noise standard deviations per sqrt(s).
# Joint angles, rad/sqrt(s).
q = {}
# Joint velocities, rad/s/sqrt(s).
qd = {}
# Torque random walk, N m/sqrt(s): how fast the estimated torques may change.
tau = {}
# Gyro bias random walk, rad/s/sqrt(s) (when estimate.gyro_bias = true).
gyro_bias = {}
# IMU registration random walk, rad/sqrt(s) (when estimate.imu_rotation = true).
imu_rotation = {}
# Torque-rate random walk, N m/s/sqrt(s) (when estimate.torque_rate = true): how fast the
# torque rates may change (the torque is then smooth: an integrated random walk).
torque_rate = {}
# Accelerometer bias random walk, m/s^2/sqrt(s) (when estimate.acc_bias = true).
acc_bias = {}
# Inertia-shaped torque random walk, rad/s^2/sqrt(s): adds dt sigma^2 M M^T to the torque
# covariance (the torque changes that an acceleration random walk needs). 0 disables.
tau_accel = {}
# Inertia-shaped torque-rate random walk, rad/s^3/sqrt(s) (when estimate.torque_rate = true):
# adds dt sigma^2 M M^T to the torque-rate covariance (what a jerk random walk needs). 0 disables.
tau_jerk = {}
# Pose-shaped torque random walk, rad/s/sqrt(s): adds dt sigma^2 K K^T to the torque
# covariance, K = dID/dq (the torque changes that a velocity random walk needs when the motion
# is held: gravity along a path). 0 disables.
tau_pose = {}
# Pose-shaped torque-rate random walk, rad/s^2/sqrt(s) (when estimate.torque_rate = true):
# adds dt sigma^2 K K^T to the torque-rate covariance. 0 disables.
tau_pose_rate = {}

[initial]
# Initial joint angles: "first_sample" (the trial's <joint>.q at its first row), "zero",
# "static" (fitted to the accelerometers of the first samples; an error naming the joints they
# do not determine, e.g. the wrist rolls of an upright arm), or a list of values, rad.
pose = {pose}
# Initial joint velocities: "gyros" (least squares on the first sample's gyroscopes, for a
# trial that starts in motion; at rest if they do not determine every joint) or "zero".
velocity = "{}"
# Initial standard deviations.
# Joint angles, rad.
q_std = {}
# Joint velocities, rad/s.
qd_std = {}
# Torques, N m.
tau_std = {}
# Gyro biases, rad/s.
gyro_bias_std = {}
# Start the gyro biases (estimate.gyro_bias = true) at each IMU's mean reading over the trial's
# still intervals (every IMU within its noise) instead of zero; an error without one. Host only.
static_gyro_bias = {}
# IMU registration errors, rad.
imu_rotation_std = {}
# Torque rates, N m/s (when estimate.torque_rate = true).
torque_rate_std = {}
# Accelerometer biases, m/s^2 (when estimate.acc_bias = true).
acc_bias_std = {}
# A known start pose (--q0 of calibrate, or a trial's first sample), rad: encoders give about
# 0.002, marker-based poses about 0.02. Registration directions that only the start pose
# determines are taken from it when this is at most 0.005, else kept from model.toml.
known_pose_std = {}

[measurements]
# Which measurements the filter uses.
# Gyroscopes.
gyro = {}
# Accelerometers.
acc = {}
# Optical markers (the trial needs <marker>.x/y/z columns).
markers = {}
# Encoders: the trial's <joint>.q columns as encoder readings.
encoders = {}
# Zero-torque pseudo-measurements: "none", "always", "flag:<column>" (where that 0/1 column
# is 1, e.g. "flag:free_swing"), or "window:<from>:<to>" in seconds.
zero_torque = "{}"

[estimate]
# Optional extra states.
# A gyroscope bias per IMU.
gyro_bias = {}
# A registration rotation per IMU (its orientation on the link), estimated online: prior
# initial.imu_rotation_std, or the registration's own rotation_std_deg when model.toml has one
# (calibrate writes it); the directions the model's structure leaves undetermined are pinned.
imu_rotation = {}
# The torque rate per joint: the torque becomes an integrated random walk (smooth torques
# need far less noise per step; the innovations match their predicted covariance).
torque_rate = {}
# An accelerometer bias per IMU (sensor frame): the accelerometer reads R^T (a - g) + b.
acc_bias = {}
# `dynamocap calibrate` also estimates the gravity direction (the base's tilt about the two
# horizontal axes) from the IMU data, and writes it to the calibrated model.toml (`run` uses
# the gravity model.toml gives; this key does not change the filter).
gravity_tilt = {}
"#,
        f(p.q),
        f(p.qd),
        f(p.tau),
        f(p.gyro_bias),
        f(p.imu_rotation),
        f(p.torque_rate),
        f(p.acc_bias),
        f(p.tau_accel),
        f(p.tau_jerk),
        f(p.tau_pose),
        f(p.tau_pose_rate),
        i.velocity,
        f(i.q_std),
        f(i.qd_std),
        f(i.tau_std),
        f(i.gyro_bias_std),
        i.static_gyro_bias,
        f(i.imu_rotation_std),
        f(i.torque_rate_std),
        f(i.acc_bias_std),
        f(i.known_pose_std),
        m.gyro,
        m.acc,
        m.markers,
        m.encoders,
        m.zero_torque,
        e.gyro_bias,
        e.imu_rotation,
        e.torque_rate,
        e.acc_bias,
        e.gravity_tilt,
    ));
    let mo = &cfg.monitor;
    s.push_str(&format!(
        r#"
[monitor]
# The health monitor. The motion (q, qd, tau) is lost after `hold` seconds without a usable
# IMU, marker or encoder reading, over one sample interval longer than `hold`, or when the
# filter has diverged: the filter then stops integrating the dynamics, holds q and tau, sets
# qd to zero with the standard deviations below, and re-acquires the motion from the next
# measurements (more iterations, no gate). The estimates CSV's health column and the run's
# summary say when. 0 never loses the motion (every interval is integrated).
hold = {}
# Standard deviations of the motion states when the motion is lost: rad (at most; over a blind
# time T an angle's becomes |qd| T + lost_accel T^2 / 2, lost_accel in rad/s^2), rad/s, N m.
lost_q_std = {}
lost_accel = {}
lost_qd_std = {}
lost_tau_std = {}
# Gauss-Newton iterations of a re-acquisition step, and the steps after it that still run
# without the gate and with these iterations.
reacquire_iterations = {}
reacquire_steps = {}
# A sensor whose reading repeats bit for bit for this many samples while its prediction moves
# by more than stuck_sigma noise standard deviations (or that reads exactly zero) is stuck or
# dead: skipped until its reading changes. 0 disables.
stuck_samples = {}
stuck_sigma = {}
# The gate (filter.gate_chi2_3/1) rejects a block only when its NIS also exceeds gate_ratio
# times the block's windowed NIS over its used steps: innovations heavier-tailed than the noise
# says (model mismatch in fast motion) are kept. 0: the chi-square gate alone.
gate_ratio = {}
# Steps of the window of the block statistics (windowed NIS, rejected fraction).
window = {}
# The filter counts as diverged (and re-acquires the motion) when the windowed fraction of
# IMU blocks the gate rejects exceeds diverged_rejection (0 disables), a joint speed exceeds
# max_speed rad/s (0 disables), or an angle leaves its URDF limits by more than limit_margin
# rad.
diverged_rejection = {}
max_speed = {}
limit_margin = {}
"#,
        f(mo.hold),
        f(mo.lost_q_std),
        f(mo.lost_accel),
        f(mo.lost_qd_std),
        f(mo.lost_tau_std),
        mo.reacquire_iterations,
        mo.reacquire_steps,
        mo.stuck_samples,
        f(mo.stuck_sigma),
        f(mo.gate_ratio),
        mo.window,
        f(mo.diverged_rejection),
        f(mo.max_speed),
        f(mo.limit_margin),
    ));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_configs_parse_and_regenerate() {
        for name in ["kuka_iiwa7", "pendulum3", "other"] {
            let cfg = parse_shipped(name).unwrap();
            // a [noise.imu.<name>] table would make the file unusable for other models
            assert!(cfg.noise.imu.is_empty(), "{name}");
            let text = commented_config(&cfg, &["a".into(), "b".into()], "hdr\n\nmore");
            let back = RunConfig::parse(&text).unwrap();
            assert_eq!(back.noise.imu.len(), 2);
            assert!(back.noise.imu["a"].gyro.is_none());
            let mut back = back;
            back.noise.imu.clear();
            assert_eq!(back, cfg, "{name}");
        }
        // every key of the configuration is in the template (and nothing else)
        let keys = |v: &toml::Value| -> Vec<String> {
            let mut out = Vec::new();
            for (sec, t) in v.as_table().unwrap() {
                for k in t.as_table().unwrap().keys() {
                    if k != "imu" {
                        out.push(format!("{sec}.{k}"));
                    }
                }
            }
            out.sort();
            out
        };
        let want = toml::Value::try_from(RunConfig::default()).unwrap();
        let text = commented_config(&RunConfig::default(), &[], "");
        assert_eq!(keys(&toml::from_str(&text).unwrap()), keys(&want));
        let k = parse_shipped("kuka_iiwa7").unwrap();
        // the values `dynamocap tune` chose (the file's comments give the command)
        assert_eq!(
            (
                k.noise.gyro,
                k.noise.acc,
                k.process.qd,
                k.process.tau,
                k.process.tau_accel
            ),
            (0.2, 3.0, 0.0, 5.0, 5.0)
        );
        let p = parse_shipped("pendulum3").unwrap();
        assert_eq!(
            (
                p.noise.gyro,
                p.noise.acc,
                p.process.qd,
                p.process.tau,
                p.process.tau_accel,
                p.initial.known_pose_std
            ),
            (0.05, 0.1, 0.0, 1.0, 3.0, 0.02)
        );
        assert_eq!(parse_shipped("x").unwrap(), RunConfig::default());
    }
}

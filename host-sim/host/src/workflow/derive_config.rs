//! A filter configuration derived from trials' IMU columns alone (no ground truth): the
//! procedure of [`crate::config::derive`] run on a model and its recordings, with the probe
//! run of the filter that gives the motion's joint angles and the gyroscope biases.
//! `dynamocap config --trial` prints it; `run`, `calibrate` and `evaluate` use it for a model
//! directory that has neither a `filter.toml` nor a shipped configuration.

use crate::config::derive::{
    annotate, imu_noise, median_interval, motion_spectrum, static_acc_bias, static_gyro_bias,
    ImuChannels, ImuNoise, JointMotion, Provenance, BIAS_NOISE_FRACTION, BIAS_SIGMAS, MIN_DURATION,
};
use crate::config::{InitialPose, RunConfig};
use crate::error::{Error, Result};
use crate::io::Trial;
use crate::observer::Observer;
use crate::pipeline::{run_trial, RunOptions};
use crate::shipped::commented_config;
use dynamocap_codegen::LoadedModel;
use std::path::Path;

/// A derived configuration, where each value came from, and the derivation's steps.
pub struct DerivedConfig {
    /// The configuration.
    pub cfg: RunConfig,
    /// `"<section>.<key>"` to where its value came from.
    pub notes: Provenance,
    /// The steps with their numbers, one line each.
    pub steps: Vec<String>,
}

impl DerivedConfig {
    /// The configuration as commented TOML: `header`, the steps, and a `# derived:` line
    /// above every derived key.
    pub fn commented(&self, model: &LoadedModel, header: &str) -> String {
        let mut h = header.to_string();
        h.push_str("\n\nDerived from the trials' IMU columns (no ground truth read):");
        for s in &self.steps {
            h.push_str(&format!("\n- {s}"));
        }
        annotate(
            &commented_config(&self.cfg, &model.imu_names(), &h),
            &self.notes,
        )
    }
}

/// Derives the configuration for `model` from `trials` (each named for the notes); see
/// [`crate::config::derive`] for the procedure.
pub fn derive_config(model: &LoadedModel, trials: &[(String, &Trial)]) -> Result<DerivedConfig> {
    if trials.is_empty() {
        return Err(Error::bad("no trial to derive the configuration from"));
    }
    let mut notes = Provenance::new();
    let mut steps = Vec::new();
    let mut cfg = RunConfig::default();
    // 1. sensor noise: the largest IMU's over the trials
    let mut all: Vec<(String, ImuNoise)> = Vec::new();
    let mut per_trial = Vec::new();
    for (name, trial) in trials {
        let t = trial.t();
        let span = t.last().zip(t.first()).map_or(0.0, |(b, a)| b - a);
        // a NaN span (non-finite time) is too short too
        if span.is_nan() || span < MIN_DURATION {
            return Err(Error::bad(format!(
                "{name}: {span:.2} s of data; deriving a configuration needs at least {MIN_DURATION} s"
            )));
        }
        let mut chans: Vec<ImuChannels> = Vec::new();
        for imu in &model.imu_info {
            let b = trial
                .imu_block(&imu.name)
                .map_err(|e| Error::bad(e.to_string()))?
                .ok_or_else(|| Error::bad(format!("{name}: no columns of IMU {}", imu.name)))?;
            chans.push((
                b.name,
                [b.gyr[0], b.gyr[1], b.gyr[2], b.acc[0], b.acc[1], b.acc[2]],
            ));
        }
        let noise = imu_noise(trial.t(), &chans);
        for n in &noise {
            if !(n.gyro.is_finite() && n.gyro > 0.0 && n.acc.is_finite() && n.acc > 0.0) {
                return Err(Error::bad(format!(
                    "{name}: IMU {}: no noise level can be read from its columns (too few finite samples, or constant)",
                    n.imu
                )));
            }
            all.push((name.clone(), n.clone()));
        }
        per_trial.push(noise);
    }
    let pick = |f: fn(&ImuNoise) -> f64| {
        all.iter()
            .max_by(|a, b| f(&a.1).total_cmp(&f(&b.1)))
            .expect("an IMU")
    };
    let source = |n: &ImuNoise| {
        if n.static_seconds > 0.0 {
            format!("static intervals ({:.1} s)", n.static_seconds)
        } else {
            "the residual of a local quadratic fit (no static interval of 1 s)".to_string()
        }
    };
    let (gt, g) = pick(|n| n.gyro);
    let (at, a) = pick(|n| n.acc);
    cfg.noise.gyro = round3(g.gyro);
    cfg.noise.acc = round3(a.acc);
    for (key, what, t, n) in [
        ("gyro", "gyroscope", gt, g),
        ("acc", "accelerometer", at, a),
    ] {
        notes.insert(
            format!("noise.{key}"),
            format!(
                "largest IMU's {what} noise ({} in {t}), from {}",
                n.imu,
                source(n)
            ),
        );
    }
    steps.push(format!(
        "sensor noise: gyro {:.3e} rad/s, acc {:.3e} m/s^2 (largest of {} IMU readings; smallest gyro {:.3e}, acc {:.3e})",
        g.gyro,
        a.acc,
        all.len(),
        all.iter().map(|x| x.1.gyro).fold(f64::INFINITY, f64::min),
        all.iter().map(|x| x.1.acc).fold(f64::INFINITY, f64::min)
    ));
    // the start pose: the trials' first-row joint angles when they carry them (a robot's
    // encoders), else fitted to the accelerometers at rest
    let joints = model.joint_names();
    let has_q = trials
        .iter()
        .all(|(_, t)| joints.iter().all(|j| t.has_column(&format!("{j}.q"))));
    cfg.initial.pose = if has_q {
        InitialPose::FirstSample
    } else {
        InitialPose::Static
    };
    notes.insert(
        "initial.pose".into(),
        if has_q {
            "the trials have <joint>.q columns (encoders): their first row".into()
        } else {
            "the trials have no <joint>.q columns: fitted to the accelerometers at rest".into()
        },
    );
    // 2. + 3. the probe run: the derived noise, the default process noise, bias states on
    let mut probe = cfg.clone();
    probe.estimate.gyro_bias = true;
    let h = trials
        .iter()
        .filter_map(|(_, t)| median_interval(t.t()))
        .fold(0.0, f64::max);
    let mut motion = JointMotion::default();
    let mut probe_bias = (0.0f64, String::new());
    for (name, trial) in trials {
        let out = run_trial(model, trial, &probe, &RunOptions::default())
            .map_err(|e| Error::bad(format!("{name}: the probe run of the derivation: {}", e.0)))?;
        let s = motion_spectrum(&out.estimates.t, &out.estimates.q);
        let list = |f: fn(&JointMotion) -> f64, p: usize| {
            s.joints
                .iter()
                .map(|j| format!("{:.*}", p, f(j)))
                .collect::<Vec<_>>()
                .join(" ")
        };
        steps.push(format!(
            "motion of {name} (probe run): per joint typical jerk {} rad/s^3, typical acceleration {} rad/s^2, band edge {} Hz",
            list(|j| j.jerk, 3),
            list(|j| j.accel, 3),
            list(|j| j.edge_hz, 2)
        ));
        let m = &s.max;
        motion = JointMotion {
            jerk: motion.jerk.max(m.jerk),
            omega: motion.omega.max(m.omega),
            accel: motion.accel.max(m.accel),
            omega_accel: motion.omega_accel.max(m.omega_accel),
            edge_hz: motion.edge_hz.max(m.edge_hz),
        };
        for (imu, b) in model.imu_info.iter().zip(&out.gyro_bias) {
            let m = b.iter().map(|v| v.abs()).fold(0.0, f64::max);
            if m > probe_bias.0 {
                probe_bias = (m, format!("{} in {name}", imu.name));
            }
        }
    }
    // 2. gyroscope and accelerometer bias
    let stat: Vec<ImuNoise> = per_trial.iter().flatten().cloned().collect();
    let floor = BIAS_NOISE_FRACTION * cfg.noise.gyro;
    let (gyro_bias, why) = match static_gyro_bias(&stat) {
        Some((z, b, imu)) => (
            z > BIAS_SIGMAS && b > floor,
            format!(
                "static intervals: largest mean gyroscope reading {b:.2e} rad/s ({imu}), {z:.1} standard errors (bias states when over {BIAS_SIGMAS} and {floor:.1e} rad/s)"
            ),
        ),
        None => (
            probe_bias.0 > PROBE_BIAS_NOISE * cfg.noise.gyro,
            format!(
                "no static interval: the probe run's bias states reach {:.2e} rad/s ({}) (bias states when over {PROBE_BIAS_NOISE} x the gyroscope noise)",
                probe_bias.0, probe_bias.1
            ),
        ),
    };
    cfg.estimate.gyro_bias = gyro_bias;
    notes.insert("estimate.gyro_bias".into(), why.clone());
    steps.push(format!("gyroscope bias: {why}: {}", on_off(gyro_bias)));
    let gn =
        (model.gravity[0].powi(2) + model.gravity[1].powi(2) + model.gravity[2].powi(2)).sqrt();
    let acc_why = match static_acc_bias(&stat, gn) {
        Some((z, d, imu)) => {
            cfg.estimate.acc_bias = z > BIAS_SIGMAS && d > BIAS_NOISE_FRACTION * cfg.noise.acc;
            format!(
                "static intervals: largest deviation of the accelerometer's norm from gravity {d:.2e} m/s^2 ({imu}), {z:.1} standard errors"
            )
        }
        None => "no static interval shows it (off)".into(),
    };
    notes.insert("estimate.acc_bias".into(), acc_why.clone());
    steps.push(format!(
        "accelerometer bias: {acc_why}: {}",
        on_off(cfg.estimate.acc_bias)
    ));
    // 3. process noise from the motion's spectrum
    let (jerk, omega) = (motion.jerk, motion.omega);
    if !(jerk > 0.0 && omega > 0.0 && h > 0.0) {
        return Err(Error::bad(
            "the trials show no motion to derive the process noise from (a joint-angle spectrum without a band)",
        ));
    }
    cfg.estimate.torque_rate = true;
    cfg.process.tau_jerk = round3(jerk * omega.sqrt());
    cfg.process.tau_accel = round3(jerk * h.sqrt());
    cfg.process.tau = 0.0;
    cfg.process.qd = 0.0;
    cfg.filter.jerk_step = true;
    notes.insert(
        "process.tau_jerk".into(),
        format!("typical jerk {jerk:.3} rad/s^3 x sqrt(band frequency {omega:.3} rad/s), from the probe run's joint-angle spectrum"),
    );
    notes.insert(
        "process.tau_accel".into(),
        format!("typical jerk {jerk:.3} rad/s^3 x sqrt(sample interval {h:.4} s): the acceleration's change within a sample"),
    );
    notes.insert(
        "process.tau".into(),
        "0: the torque is an integrated random walk (torque_rate states)".into(),
    );
    notes.insert(
        "process.qd".into(),
        "0: the jerk is in the prediction step (filter.jerk_step)".into(),
    );
    notes.insert(
        "filter.jerk_step".into(),
        "on: the step carries the change of the acceleration".into(),
    );
    notes.insert(
        "estimate.torque_rate".into(),
        "on: the torque-rate states carry the jerk walk".into(),
    );
    steps.push(format!(
        "process noise: typical jerk {jerk:.3} rad/s^3, band frequency {omega:.3} rad/s, interval {h:.4} s: tau_jerk {}, tau_accel {}",
        cfg.process.tau_jerk, cfg.process.tau_accel
    ));
    notes.insert(
        "filter.gate_chi2_3".into(),
        "the chi-square 0.99 quantile for 3 degrees of freedom (not from the data)".into(),
    );
    notes.insert(
        "filter.gate_chi2_1".into(),
        "the chi-square 0.99 quantile for 1 degree of freedom (not from the data)".into(),
    );
    notes.insert(
        "filter.iterations".into(),
        "the default: two Gauss-Newton iterations (not from the data)".into(),
    );
    cfg.validate()
        .map_err(|e| Error::internal(format!("derived configuration: {e}")))?;
    Ok(DerivedConfig { cfg, notes, steps })
}

/// The probe run's bias states show a bias when one exceeds this multiple of the gyroscope
/// noise: without a bias they stay at the run's estimation error of a constant over the
/// trial, far below one sample's noise.
pub const PROBE_BIAS_NOISE: f64 = 0.5;

fn on_off(b: bool) -> &'static str {
    if b {
        "on"
    } else {
        "off"
    }
}

/// `v` to three significant digits (a derived value is no more precise than that).
fn round3(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let e = 10f64.powi(2 - v.abs().log10().floor() as i32);
    (v * e).round() / e
}

/// Whether a command without `--config` derives the configuration for `model_dir`: the
/// directory has no `filter.toml` and no configuration is shipped for its name.
pub fn derives_for(model_dir: &Path) -> bool {
    let name = crate::inputs::dir_name(model_dir);
    !model_dir.join(crate::inputs::MODEL_DIR_CONFIG).is_file()
        && crate::shipped::shipped_config(&name).0 == crate::shipped::DEFAULT_TOML
}

/// The configuration derived from one trial for a command that has no other (see
/// [`derives_for`]), said in one line to `observer`; when the trial gives none (too short,
/// no motion), the shipped default, said so too.
pub fn derived_for_trial(
    model: &LoadedModel,
    trial: &Trial,
    trial_path: &Path,
    observer: &mut dyn Observer,
) -> Result<RunConfig> {
    let dir = model.dir.display();
    match derive_config(model, &[(trial_path.display().to_string(), trial)]) {
        Ok(d) => {
            observer.warning(&format!(
                "{dir} has no filter.toml and no shipped configuration: using the one derived from {}'s IMU columns (`dynamocap config --model-dir {dir} --trial {}` prints it)",
                trial_path.display(),
                trial_path.display()
            ));
            Ok(d.cfg)
        }
        Err(e) => {
            observer.warning(&format!(
                "{dir} has no filter.toml and no shipped configuration, and none can be derived from {} ({}): using host-sim/configs/default.toml",
                trial_path.display(),
                e.message()
            ));
            crate::shipped::parse_shipped("")
        }
    }
}

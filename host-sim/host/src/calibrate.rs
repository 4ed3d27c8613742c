//! Self-calibrating sensor registration: each IMU's rotation on its link, estimated from
//! the trial's IMU data and the model alone (no ground-truth, encoder or marker column).
//!
//! Method (chosen by measurement on the KUKA trials, see BENCHMARKS.md): the filter state is
//! augmented with a small rotation error per IMU (prior `initial.imu_rotation_std`, about
//! 17 deg), the trial is run once, and the estimated rotations are kept. Directions the data
//! do not determine are detected structurally and from the posterior covariance, and are
//! kept from model.toml (or taken from the start pose, when it is known), and said so.
//! Gyroscope-only hinge-axis fitting was not used: on recordings where all joints follow one
//! velocity profile it is ill-posed.
//!
//! Optionally (`estimate.gravity_tilt`) the gravity direction in the root frame is estimated
//! first, by maximum likelihood over calibration passes ([`estimate_gravity`]): a base a degree
//! off level gives a vertical first joint a gravity torque that a level model lacks, and the
//! accelerometers see the tilt. The twist about a vertical first joint stays pinned to
//! model.toml: the heading a 1 deg tilt adds is weak (measured 1.5-2.3 deg std on the KUKA,
//! the two trials' estimates 5 deg apart), so it is not taken from it.

mod eigen;
mod gravity;
mod model_file;
mod result;
mod rotations;

/// Re-exported from [`crate::registration`] (shared with the filter setup).
pub use crate::registration::{
    is_vertical_root_joint, static_start_readings, structural_twists, with_static_twist,
    StaticReadings, StructuralTwist, TwistKind, MAX_POSE_STD_FOR_REGISTRATION,
};
pub use eigen::symmetric_eigen3;
pub use gravity::{estimate_gravity, GravityCalibration, MAX_TILT_DEG, MAX_TILT_STD_DEG};
pub use model_file::{set_rotation, write_calibrated_model};
pub use result::{Calibration, ImuCalibration, Undetermined};
pub use rotations::remove_twist;

use crate::config::{InitialPose, RunConfig};
use crate::io::Trial;
use crate::pipeline::{run_trial, RunError, RunOptions};
use dynamocap_codegen::LoadedModel;

/// The least gyroscope activity (peak norm over the trial, rad/s) for a registration to be
/// observable at all.
pub const MIN_PEAK_GYRO: f64 = 0.2;
/// A posterior std above this fraction of the prior marks a direction as undetermined.
pub const UNDETERMINED_RATIO: f64 = 0.5;

/// `cfg` with only the IMU measurements on (no markers, encoders or zero-torque
/// pseudo-measurements): what calibration may read.
pub fn imu_measurements_only(cfg: &RunConfig) -> RunConfig {
    let mut c = cfg.clone();
    c.measurements.markers = false;
    c.measurements.encoders = false;
    c.measurements.zero_torque = crate::config::ZeroTorqueMode::None;
    c
}

/// A configuration for the calibration pass: only IMU measurements, registration states on.
fn calibration_config(cfg: &RunConfig, q0_known: bool) -> RunConfig {
    let mut c = imu_measurements_only(cfg);
    c.estimate.imu_rotation = true;
    if q0_known {
        // a known start pose pins the angle offsets that trade with registrations
        c.initial.q_std = c.initial.known_pose_std;
    }
    c
}

/// Estimates the IMU registration from the trial's IMU columns only.
///
/// `q0`: a known start pose (rad, tool joint order). Without it the start pose comes from
/// the configuration (explicit values, `zero`, or `static`; `first_sample` would read
/// ground truth and is replaced by `static`).
pub fn calibrate(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    q0: Option<&[f64]>,
) -> Result<Calibration, RunError> {
    if model.imus.is_empty() {
        return Err(RunError("the model has no IMUs to calibrate".into()));
    }
    // observability: the registration is seen only through motion
    let mut peak = 0.0f64;
    for s in &model.imu_info {
        let cols = trial.gyro(&s.name).map_err(|e| RunError(e.to_string()))?;
        for k in 0..trial.t().len() {
            let v = (cols[0][k].powi(2) + cols[1][k].powi(2) + cols[2][k].powi(2)).sqrt();
            if v.is_finite() {
                peak = peak.max(v);
            }
        }
    }
    if peak < MIN_PEAK_GYRO {
        return Err(RunError(format!(
            "too little motion to calibrate the registration: the gyroscopes peak at {peak:.3} rad/s (need at least {MIN_PEAK_GYRO} rad/s of rotation about several axes)"
        )));
    }
    let mut c1 = calibration_config(cfg, q0.is_some());
    if q0.is_none() && c1.initial.pose == InitialPose::FirstSample {
        c1.initial.pose = InitialPose::Static;
    }
    let q0v = crate::setup::start_pose(model, trial, &c1, q0)?;
    let gravity = if cfg.estimate.gravity_tilt {
        Some(estimate_gravity(model, trial, &c1, &q0v)?)
    } else {
        None
    };
    // the model with the estimated gravity (the registration below is relative to it)
    let mut tilted = model.clone();
    if let Some(g) = &gravity {
        tilted.gravity = g.gravity;
    }
    let model = &tilted;
    let out = run_trial(
        model,
        trial,
        &c1,
        &RunOptions {
            q0: Some(q0v.clone()),
            ..RunOptions::default()
        },
    )?;
    let prior = cfg.initial.imu_rotation_std;
    // static start: predicted (model registration, pose q0) and mean measured accelerometer
    // readings, for twists that only the start pose determines
    let statics = q0.and_then(|q| static_start_readings(model, trial, q));
    let mut imus = Vec::new();
    let mut weakly_observed = 0;
    for (k, info) in model.imu_info.iter().enumerate() {
        let mut corr = out.registration[k];
        let mut undetermined = Vec::new();
        let cov = out.rotation_cov[k];
        // structural directions, as unit axes in the sensor frame
        let mut removed: Vec<[f64; 3]> = Vec::new();
        let mut static_twist: Vec<[f64; 3]> = Vec::new();
        for tw in structural_twists(model, k) {
            match tw.kind {
                TwistKind::JointAxis => {
                    let precise = cfg.initial.known_pose_std <= MAX_POSE_STD_FOR_REGISTRATION;
                    let from_pose = q0.is_some() && (precise || statics.is_some());
                    undetermined.push(Undetermined::JointAxisTwist {
                        joint: model.coordinates()[tw.joint].name.clone(),
                        from_start_pose: from_pose,
                    });
                    if !precise {
                        // the filter's estimate leans on a start pose that is not precise
                        // enough: drop it, and (below) take the twist from the static
                        // accelerometers
                        removed.push(tw.axis_sensor);
                        if from_pose {
                            static_twist.push(tw.axis_sensor);
                        }
                    }
                }
                TwistKind::VerticalAxis => {
                    undetermined.push(Undetermined::VerticalAxisTwist {
                        joint: model.coordinates()[tw.joint].name.clone(),
                    });
                    removed.push(tw.axis_sensor);
                }
            }
        }
        // posterior covariance: directions still near the prior
        let (evals, evecs) = symmetric_eigen3(&cov);
        let mut std_det = 0.0f64;
        let mut determined = 0;
        for i in 0..3 {
            let sd = evals[i].max(0.0).sqrt();
            let u = evecs[i];
            let along_removed = removed
                .iter()
                .any(|r| (r[0] * u[0] + r[1] * u[1] + r[2] * u[2]).abs() > 0.9);
            if along_removed {
                continue;
            }
            if sd > UNDETERMINED_RATIO * prior {
                undetermined.push(Undetermined::Unobserved { axis: u });
                removed.push(u);
            } else {
                determined += 1;
                std_det = std_det.max(sd);
            }
        }
        if determined < 2 {
            weakly_observed += 1;
        }
        for r in &removed {
            corr = remove_twist(&corr, r);
        }
        if let Some((pred, meas)) = &statics {
            for u in &static_twist {
                corr = with_static_twist(&corr, &pred[k], &meas[k], u);
            }
        }
        let angle = corr.to_rotation_vector().norm();
        imus.push(ImuCalibration {
            name: info.name.clone(),
            correction: corr,
            correction_deg: angle.to_degrees(),
            std_deg: std_det.to_degrees(),
            undetermined,
        });
    }
    if weakly_observed == model.imus.len() {
        return Err(RunError(
            "too little motion to calibrate the registration: no IMU has two observed rotation directions in this trial".into(),
        ));
    }
    Ok(Calibration {
        imus,
        q0: q0v,
        gravity,
    })
}

/// The trial reduced to `t` and the IMU columns of `names`: nothing else can be read.
pub fn imu_only(trial: &Trial, names: &[String]) -> crate::error::Result<Trial> {
    let mut cols = Vec::new();
    for n in names {
        for (c, v) in trial.imu_columns_present(n) {
            cols.push((c, v.to_vec()));
        }
    }
    Trial::from_columns(trial.t().to_vec(), cols)
        .map_err(|e| crate::error::Error::internal(e.to_string()))
}

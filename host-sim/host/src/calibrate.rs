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

use crate::config::{InitialPose, RunConfig};
use crate::io::Trial;
use crate::pipeline::{run_trial, RunError, RunOptions};
use dynamocap_codegen::LoadedModel;
use dynamocap_estimator::{BodyRef, Mat3, Vec3};
use std::path::Path;

/// The least gyroscope activity (peak norm over the trial, rad/s) for a registration to be
/// observable at all.
pub const MIN_PEAK_GYRO: f64 = 0.2;
/// Predicted and mean measured static accelerometer readings per IMU.
pub type StaticReadings = (Vec<[f64; 3]>, Vec<[f64; 3]>);

/// The largest start-pose uncertainty (rad) from which registration directions are taken.
pub const MAX_POSE_STD_FOR_REGISTRATION: f64 = 0.005;
/// A posterior std above this fraction of the prior marks a direction as undetermined.
pub const UNDETERMINED_RATIO: f64 = 0.5;

/// Why a direction was not taken from the data.
#[derive(Clone, Debug, PartialEq)]
pub enum Undetermined {
    /// Rotation about the IMU's own joint axis trades one-for-one with that joint's angle
    /// offset (no sensor further out observes the joint). Taken from the start pose when
    /// known, else kept from model.toml.
    JointAxisTwist {
        /// The joint.
        joint: String,
        /// Whether the start pose fixed it.
        from_start_pose: bool,
    },
    /// Rotation about a vertical first joint at a fixed base (its absolute angle is not
    /// observed by gravity). Kept from model.toml.
    VerticalAxisTwist {
        /// The joint.
        joint: String,
    },
    /// The posterior uncertainty stayed close to the prior in this direction (sensor frame).
    Unobserved {
        /// Unit direction in the sensor frame.
        axis: [f64; 3],
    },
}

impl std::fmt::Display for Undetermined {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Undetermined::JointAxisTwist { joint, from_start_pose: true } => {
                write!(f, "rotation about the axis of {joint}: trades with {joint}'s angle offset; taken from the start pose")
            }
            Undetermined::JointAxisTwist { joint, from_start_pose: false } => write!(
                f,
                "rotation about the axis of {joint}: trades with {joint}'s angle offset; kept from model.toml (a start pose known to 0.3 deg, --q0 with initial.known_pose_std <= 0.005, would determine it)"
            ),
            Undetermined::VerticalAxisTwist { joint } => {
                write!(f, "rotation about the vertical axis of {joint}: not observed by gravity; kept from model.toml")
            }
            Undetermined::Unobserved { axis } => write!(
                f,
                "rotation about sensor axis [{:.3}, {:.3}, {:.3}]: not observed in this trial; kept from model.toml",
                axis[0], axis[1], axis[2]
            ),
        }
    }
}

/// The result for one IMU.
#[derive(Clone, Debug)]
pub struct ImuCalibration {
    /// IMU name.
    pub name: String,
    /// The correction `C` (sensor frame): the new `R_link_sensor = R_link_sensor(model.toml) * C`.
    pub correction: Mat3<f64>,
    /// Correction angle, degrees.
    pub correction_deg: f64,
    /// Posterior standard deviation (largest over the determined directions), degrees.
    pub std_deg: f64,
    /// Directions not taken from the data.
    pub undetermined: Vec<Undetermined>,
}

/// The result of [`calibrate`].
#[derive(Clone, Debug)]
pub struct Calibration {
    /// Per IMU, model.toml order.
    pub imus: Vec<ImuCalibration>,
    /// The start pose used, rad.
    pub q0: Vec<f64>,
    /// The estimated gravity direction (`estimate.gravity_tilt`), else `None`.
    pub gravity: Option<GravityCalibration>,
}

/// The largest base tilt (deg) calibrate accepts: beyond it model.toml's gravity is kept and
/// said so (a mounting that far off is a modelling error, not a calibration).
pub const MAX_TILT_DEG: f64 = 5.0;
/// A tilt direction whose standard deviation exceeds this (deg) is undetermined: kept from
/// model.toml.
pub const MAX_TILT_STD_DEG: f64 = 0.5;
/// Stencil spacing (deg) of the first tilt search step; later steps halve it down to a
/// quarter.
const TILT_GRID_DEG: f64 = 1.0;
/// Newton steps of the tilt search at most.
const TILT_SEARCH_STEPS: usize = 8;

/// The gravity direction in the root frame estimated by [`calibrate`]: the base's tilt.
#[derive(Clone, Debug)]
pub struct GravityCalibration {
    /// model.toml's gravity, m/s^2.
    pub given: [f64; 3],
    /// The estimated gravity (same magnitude), m/s^2: written to the calibrated model.toml.
    pub gravity: [f64; 3],
    /// Angle between the two, degrees.
    pub tilt_deg: f64,
    /// Standard deviations (deg) of the tilt about `axes` (root frame, perpendicular to
    /// gravity): the principal directions of its covariance.
    pub std_deg: [f64; 2],
    /// The principal directions, unit vectors in the root frame.
    pub axes: [[f64; 3]; 2],
    /// Which principal directions were determined (the others are kept from model.toml).
    pub determined: [bool; 2],
    /// Calibration passes the search ran.
    pub passes: usize,
    /// Why the estimate was not used, when it was not (the search did not converge, or the
    /// tilt exceeded [`MAX_TILT_DEG`]); model.toml's gravity is kept then.
    pub rejected: Option<String>,
}

impl Calibration {
    /// The registration uncertainty of IMU `k` (rad): the posterior std of its determined
    /// directions; `None` when no direction was determined (the registration is then the
    /// original one).
    pub fn rotation_std(&self, k: usize) -> Option<f64> {
        self.imus
            .get(k)
            .map(|c| c.std_deg)
            .filter(|s| *s > 0.0)
            .map(f64::to_radians)
    }

    /// The estimated gravity when it was accepted (`estimate.gravity_tilt` on and the
    /// estimate not rejected): what `apply` and the written model.toml use.
    pub fn accepted_gravity(&self) -> Option<&GravityCalibration> {
        self.gravity.as_ref().filter(|g| g.rejected.is_none())
    }

    /// `model` with the calibrated registration (what `write_calibrated_model` writes and
    /// loading it gives): each IMU's rotation corrected and its uncertainty set.
    pub fn apply(&self, model: &LoadedModel) -> LoadedModel {
        let mut m = model.clone();
        if let Some(g) = self.accepted_gravity() {
            m.gravity = g.gravity;
        }
        for (k, c) in self.imus.iter().enumerate() {
            if let (Some(mount), Some(info)) = (m.imus.get_mut(k), m.imu_info.get_mut(k)) {
                mount.rot_link_sensor = mount.rot_link_sensor.mul_mat(&c.correction);
                info.rotation_std = self.rotation_std(k);
            }
        }
        m
    }
}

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
    let n = model.dof();
    if model.imus.is_empty() {
        return Err(RunError("the model has no IMUs to calibrate".into()));
    }
    // observability: the registration is seen only through motion
    let mut peak = 0.0f64;
    for s in &model.imu_info {
        let cols: Vec<&[f64]> = ["gyr_x", "gyr_y", "gyr_z"]
            .iter()
            .map(|a| {
                trial
                    .column(&format!("{}.{a}", s.name))
                    .ok_or_else(|| RunError(format!("trial has no column \"{}.{a}\"", s.name)))
            })
            .collect::<Result<_, _>>()?;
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
    let q0v: Vec<f64> = match q0 {
        Some(q) => {
            if q.len() != n {
                return Err(RunError(format!(
                    "--q0 has {} values, the model has {n} joints",
                    q.len()
                )));
            }
            q.to_vec()
        }
        None => {
            if c1.initial.pose == InitialPose::FirstSample {
                c1.initial.pose = InitialPose::Static;
            }
            crate::pipeline::initial_pose(model, trial, &c1)?
        }
    };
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
                        joint: model.joint_info[tw.joint].name.clone(),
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
                        joint: model.joint_info[tw.joint].name.clone(),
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

/// Two unit vectors perpendicular to `g` and to each other (the tilt axes).
fn tilt_axes(g: &[f64; 3]) -> [Vec3<f64>; 2] {
    let z = Vec3(*g).scale(1.0 / Vec3(*g).norm());
    // the root axis least aligned with gravity seeds the first tilt axis
    let seed = if z.0[0].abs() < 0.9 {
        Vec3([1.0, 0.0, 0.0])
    } else {
        Vec3([0.0, 1.0, 0.0])
    };
    let e1 = seed - z.scale(z.dot(&seed));
    let e1 = e1.scale(1.0 / e1.norm());
    [e1, z.cross(&e1)]
}

/// A calibration pass's innovations, summed over its samples and blocks.
#[derive(Clone, Copy, Debug, Default)]
struct InnovationCost {
    /// The normalized innovations squared.
    nis: f64,
    /// Block updates summed.
    blocks: usize,
}

/// The innovations of a calibration pass with gravity `g`.
fn innovation_cost(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    q0: &[f64],
    g: [f64; 3],
) -> Result<InnovationCost, RunError> {
    let mut m = model.clone();
    m.gravity = g;
    let out = run_trial(
        &m,
        trial,
        cfg,
        &RunOptions {
            q0: Some(q0.to_vec()),
            ..RunOptions::default()
        },
    )?;
    let mut c = InnovationCost::default();
    // the first sample has no prediction: its innovation is the prior's
    for row in out.step_nis.iter().skip(1) {
        for v in row.iter().filter(|v| v.is_finite()) {
            c.nis += v;
            c.blocks += 1;
        }
    }
    Ok(c)
}

/// [`innovation_cost`] at several gravity vectors, on the machine's cores.
fn innovation_costs(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    q0: &[f64],
    gs: &[[f64; 3]],
) -> Result<Vec<InnovationCost>, RunError> {
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let results = crate::jobs::run_jobs(
        gs.len(),
        threads,
        |i| innovation_cost(model, trial, cfg, q0, gs[i]),
        &|_, _| {},
    );
    // a pass that panicked (a bug) leaves its slot empty: an error, not a crash
    results
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err(RunError("a calibration pass failed".into()))))
        .collect()
}

/// Estimates the gravity direction (the base's tilt) by maximum likelihood: the sum of the
/// calibration pass's normalized innovations squared over its blocks and samples (minus twice
/// the log-likelihood up to `ln det S`, which barely moves with a degree of tilt; the blocks
/// summed as a composite likelihood) is minimized over the two tilt angles by
/// Newton steps on quadratics through six passes each (1 deg spacing, halved each step down
/// to 0.25 deg), until a step gains less than 0.01 in the scaled log-likelihood. The
/// covariance is twice the inverse curvature, scaled by the mean NIS per degree of freedom
/// (the configured noise need not be the true one, as in least squares). Directions
/// with a standard deviation above [`MAX_TILT_STD_DEG`] keep model.toml's gravity; a search
/// that does not converge in eight steps, or a tilt beyond [`MAX_TILT_DEG`], is rejected
/// (model.toml's gravity kept) and said so.
pub fn estimate_gravity(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    q0: &[f64],
) -> Result<GravityCalibration, RunError> {
    let given = model.gravity;
    let gnorm = Vec3(given).norm();
    if !gnorm.is_finite() || gnorm <= 0.0 {
        return Err(RunError(
            "estimate.gravity_tilt: model.toml's gravity is zero; there is no direction to estimate".into(),
        ));
    }
    let mut c = cfg.clone();
    c.filter.block_nis = true;
    let axes = tilt_axes(&given);
    let gravity_at = |d: [f64; 2]| -> [f64; 3] {
        let rv = axes[0].scale(d[0]) + axes[1].scale(d[1]);
        Mat3::from_rotation_vector(&rv).mul_vec(&Vec3(given)).0
    };
    let mut center = [0.0f64; 2];
    let mut h = TILT_GRID_DEG.to_radians();
    let mut passes = 0;
    // the last fit: Hessian (rad^-2), innovation degrees of freedom, mean NIS per degree
    let mut hess = [[0.0; 2]; 2];
    let mut dof = 0usize;
    let mut nis_per_dof = 1.0;
    let mut converged = false;
    let mut last_step_deg = 0.0;
    for _ in 0..TILT_SEARCH_STEPS {
        // six passes fix a quadratic exactly: the centre, +-1 along each axis, one diagonal
        let pts: [[f64; 2]; 6] = [
            [0.0, 0.0],
            [1.0, 0.0],
            [-1.0, 0.0],
            [0.0, 1.0],
            [0.0, -1.0],
            [1.0, 1.0],
        ];
        let gs: Vec<[f64; 3]> = pts
            .iter()
            .map(|p| gravity_at([center[0] + h * p[0], center[1] + h * p[1]]))
            .collect();
        let costs = innovation_costs(model, trial, &c, q0, &gs)?;
        passes += gs.len();
        // the NIS only: ln det S barely moves with the tilt, and adding it made the two KUKA
        // trials' estimates disagree more (development runs), so it is left out
        let j: Vec<f64> = costs.iter().map(|c| c.nis).collect();
        // the calibration pass uses IMU blocks only: three degrees of freedom each
        dof = 3 * costs[0].blocks;
        nis_per_dof = costs[0].nis / dof.max(1) as f64;
        // cost ~ j0 + g.u + u^T H u / 2 in grid units
        let (g1, g2) = ((j[1] - j[2]) / 2.0, (j[3] - j[4]) / 2.0);
        let (h11, h22) = (j[1] + j[2] - 2.0 * j[0], j[3] + j[4] - 2.0 * j[0]);
        let h12 = j[5] - j[0] - g1 - g2 - 0.5 * (h11 + h22);
        let hu = [[h11, h12], [h12, h22]];
        let det = hu[0][0] * hu[1][1] - hu[0][1] * hu[1][0];
        let convex = hu[0][0] > 0.0 && det > 0.0;
        let step = if convex {
            let s = [
                -(hu[1][1] * g1 - hu[0][1] * g2) / det,
                -(-hu[1][0] * g1 + hu[0][0] * g2) / det,
            ];
            let n = (s[0] * s[0] + s[1] * s[1]).sqrt();
            // trust region: at most two grid spacings per step
            let k = if n > 2.0 { 2.0 / n } else { 1.0 };
            [s[0] * k, s[1] * k]
        } else {
            // not convex here: a grid spacing downhill
            let n = (g1 * g1 + g2 * g2).sqrt().max(1e-300);
            [-g1 / n, -g2 / n]
        };
        let pred = j[0]
            + g1 * step[0]
            + g2 * step[1]
            + 0.5
                * (hu[0][0] * step[0] * step[0]
                    + 2.0 * hu[0][1] * step[0] * step[1]
                    + hu[1][1] * step[1] * step[1]);
        hess = [
            [hu[0][0] / (h * h), hu[0][1] / (h * h)],
            [hu[1][0] / (h * h), hu[1][1] / (h * h)],
        ];
        center = [center[0] + h * step[0], center[1] + h * step[1]];
        last_step_deg = h.to_degrees() * (step[0] * step[0] + step[1] * step[1]).sqrt();
        // converged when the step gains less than a hundredth of a unit of the (scaled)
        // log-likelihood
        let gain = (j[0] - pred) / nis_per_dof.max(1e-12);
        if convex && gain < 0.01 {
            converged = true;
            break;
        }
        h = (h * 0.5).max(0.25 * TILT_GRID_DEG.to_radians());
    }
    // covariance: 2 H^-1 scaled by the mean NIS per degree of freedom
    let scale = if dof > 0 { nis_per_dof.max(1e-12) } else { 1.0 };
    let (evals, evecs) = symmetric_eigen2(&hess);
    let mut std_deg = [0.0; 2];
    let mut determined = [false; 2];
    let mut axes_out = [[0.0; 3]; 2];
    let mut kept = [0.0f64; 2];
    for i in 0..2 {
        let e = evecs[i];
        axes_out[i] = (axes[0].scale(e[0]) + axes[1].scale(e[1])).0;
        if evals[i] > 0.0 {
            std_deg[i] = (2.0 * scale / evals[i]).sqrt().to_degrees();
            determined[i] = std_deg[i] <= MAX_TILT_STD_DEG;
        } else {
            std_deg[i] = f64::INFINITY;
        }
        if determined[i] {
            let along = center[0] * e[0] + center[1] * e[1];
            kept[0] += along * e[0];
            kept[1] += along * e[1];
        }
    }
    let mut gravity = gravity_at(kept);
    let mut tilt_deg = (kept[0] * kept[0] + kept[1] * kept[1]).sqrt().to_degrees();
    let mut rejected = None;
    if !converged {
        rejected = Some(format!(
            "the tilt search did not converge in {TILT_SEARCH_STEPS} steps (at {tilt_deg:.2} deg, last step {last_step_deg:.3} deg): model.toml's gravity kept (a base this far off level, or too little motion to tell)"
        ));
    } else if tilt_deg > MAX_TILT_DEG {
        rejected = Some(format!(
            "the estimated tilt is {tilt_deg:.2} deg, beyond the {MAX_TILT_DEG} deg a base can plausibly be off: model.toml's gravity kept (check the model's base frame)"
        ));
    }
    if rejected.is_some() {
        gravity = given;
        tilt_deg = 0.0;
    }
    // keep the given magnitude exactly
    let n = Vec3(gravity).norm();
    let gravity = Vec3(gravity).scale(gnorm / n).0;
    Ok(GravityCalibration {
        given,
        gravity,
        tilt_deg,
        std_deg,
        axes: axes_out,
        determined,
        passes,
        rejected,
    })
}

/// Eigenvalues and unit eigenvectors of a symmetric 2 x 2 matrix, ascending.
fn symmetric_eigen2(a: &[[f64; 2]; 2]) -> ([f64; 2], [[f64; 2]; 2]) {
    let (p, q, r) = (a[0][0], 0.5 * (a[0][1] + a[1][0]), a[1][1]);
    let m = 0.5 * (p + r);
    let d = (0.25 * (p - r) * (p - r) + q * q).sqrt();
    let (l1, l2) = (m - d, m + d);
    let theta = 0.5 * (2.0 * q).atan2(p - r);
    // the larger eigenvalue's direction is at theta
    let v2 = [theta.cos(), theta.sin()];
    let v1 = [-v2[1], v2[0]];
    ([l1, l2], [v1, v2])
}

/// The static start of a trial: per IMU the accelerometer reading predicted at pose `q`
/// (model registration, at rest) and the mean measured one over the static samples at the
/// start; `None` unless every IMU has at least 10 static samples.
pub fn static_start_readings(
    model: &LoadedModel,
    trial: &Trial,
    q: &[f64],
) -> Option<StaticReadings> {
    let (meas, count) = crate::init::static_accelerometer_means(model, trial).ok()?;
    if count.iter().any(|&c| c < 10) || q.len() != model.dof() {
        return None;
    }
    let mut hm = dynamocap_codegen::HostModel::<f64>::from_loaded(model);
    let z = vec![0.0; q.len()];
    let mut y = vec![0.0; 6 * model.imus.len() + 3 * model.markers.len()];
    use dynamocap_estimator::DynamicsModel;
    hm.sensors(q, &z, &z, &mut y).ok()?;
    let pred = (0..model.imus.len())
        .map(|i| [y[6 * i + 3], y[6 * i + 4], y[6 * i + 5]])
        .collect();
    Some((pred, meas))
}

/// Turns registration correction `corr` about the unit sensor axis `u` so that the static
/// accelerometer reading predicted at the start pose (`pred`, model registration) matches the
/// mean measured one (`meas`) about that axis. Readings are `C^T f`, so `C' = C Exp(theta u)`
/// maps the prediction `p` to `Exp(-theta u) p`.
pub fn with_static_twist(
    corr: &Mat3<f64>,
    pred: &[f64; 3],
    meas: &[f64; 3],
    u: &[f64; 3],
) -> Mat3<f64> {
    let p = corr.tr_mul_vec(&Vec3(*pred));
    let m = Vec3(*meas);
    let uu = Vec3(*u);
    let pp = p - uu.scale(uu.dot(&p));
    let mp = m - uu.scale(uu.dot(&m));
    let theta = mp.cross(&pp).dot(&uu).atan2(mp.dot(&pp));
    corr.mul_mat(&Mat3::from_rotation_vector(&uu.scale(theta)))
}

/// Which structural twist a registration cannot take from the data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TwistKind {
    /// About the IMU's own joint axis, with no distal IMU behind a non-parallel joint: it
    /// trades one-for-one with that joint's angle offset.
    JointAxis,
    /// About a vertical first joint at a fixed base: gravity does not observe it.
    VerticalAxis,
}

/// A registration direction that the model's structure leaves undetermined.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StructuralTwist {
    /// Which kind.
    pub kind: TwistKind,
    /// The joint it trades with.
    pub joint: usize,
    /// Unit axis in the sensor frame (of the model's registration).
    pub axis_sensor: [f64; 3],
}

/// The directions of IMU `k`'s registration that no data can determine, from the model's
/// structure alone (the gravity direction and the joint axes at the zero pose).
pub fn structural_twists(model: &LoadedModel, k: usize) -> Vec<StructuralTwist> {
    let mut out = Vec::new();
    let mount = &model.imus[k];
    let BodyRef::Joint(j) = mount.body else {
        return out;
    };
    let axis_s = mount.rot_link_sensor.tr_mul_vec(&model.joints[j].axis);
    // The twist about the own joint axis trades with that joint's angle offset unless a
    // distal IMU sits behind a joint whose axis is not parallel to this one (in a planar
    // chain, offsetting q_j and -q_(j+1) leaves every distal reading alone).
    let axis_w = model.joints[j].axis;
    let disambiguated = (0..model.imus.len()).any(|o| {
        o != k
            && model.imus[o].body != mount.body
            && is_descendant_or_self(model, model.imus[o].body, j)
            && {
                let mut b = model.imus[o].body;
                let mut nonparallel = false;
                while let BodyRef::Joint(i) = b {
                    if i == j {
                        break;
                    }
                    // axis of joint i expressed in body j's frame
                    let a = axis_in_body(model, i, j);
                    if a.dot(&axis_w).abs() < 0.999 {
                        nonparallel = true;
                    }
                    b = model.joints[i].parent;
                }
                nonparallel
            }
    });
    if !disambiguated {
        out.push(StructuralTwist {
            kind: TwistKind::JointAxis,
            joint: j,
            axis_sensor: axis_s.0,
        });
    }
    if is_vertical_root_joint(model, j) {
        out.push(StructuralTwist {
            kind: TwistKind::VerticalAxis,
            joint: j,
            axis_sensor: axis_s.0,
        });
    }
    out
}

/// Whether joint `j` sits at the fixed base with its axis along gravity (within 2.6 deg):
/// gravity never observes its angle, which is a choice of heading.
pub fn is_vertical_root_joint(model: &LoadedModel, j: usize) -> bool {
    let joint = &model.joints[j];
    if joint.parent != BodyRef::Root {
        return false;
    }
    let a_w = joint.rot_parent_joint.mul_vec(&joint.axis);
    let g = Vec3(model.gravity);
    (a_w.dot(&g) / g.norm()).abs() > 0.999
}

/// Axis of joint `i` in the frame of body `j` (an ancestor of `i`), at the zero pose.
fn axis_in_body(model: &LoadedModel, i: usize, j: usize) -> Vec3<f64> {
    let mut v = model.joints[i].axis;
    let mut b = i;
    loop {
        // joint frame of b in its parent body frame
        v = model.joints[b].rot_parent_joint.mul_vec(&v);
        match model.joints[b].parent {
            BodyRef::Joint(p) if p == j => return v,
            BodyRef::Joint(p) => b = p,
            BodyRef::Root => return v,
        }
    }
}

fn is_descendant_or_self(model: &LoadedModel, body: BodyRef, j: usize) -> bool {
    let mut b = body;
    loop {
        match b {
            BodyRef::Root => return false,
            BodyRef::Joint(i) if i == j => return true,
            BodyRef::Joint(i) => b = model.joints[i].parent,
        }
    }
}

/// Removes from rotation `c` its twist about the unit axis `u` (swing-twist decomposition,
/// `c = swing * twist`): keeps the swing.
pub fn remove_twist(c: &Mat3<f64>, u: &[f64; 3]) -> Mat3<f64> {
    let q = quat_from_mat(c);
    let p = q[1] * u[0] + q[2] * u[1] + q[3] * u[2];
    let mut tw = [q[0], p * u[0], p * u[1], p * u[2]];
    let nrm = (tw[0] * tw[0] + tw[1] * tw[1] + tw[2] * tw[2] + tw[3] * tw[3]).sqrt();
    if nrm < 1e-12 {
        return *c; // 180-degree swing: twist undefined, keep as is
    }
    for v in tw.iter_mut() {
        *v /= nrm;
    }
    // swing = q * twist^-1
    let ti = [tw[0], -tw[1], -tw[2], -tw[3]];
    mat_from_quat(&quat_mul(&q, &ti))
}

fn quat_mul(a: &[f64; 4], b: &[f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

fn quat_from_mat(m: &Mat3<f64>) -> [f64; 4] {
    let v = m.to_rotation_vector();
    let th = v.norm();
    if th < 1e-15 {
        return [1.0, 0.0, 0.0, 0.0];
    }
    let s = (th / 2.0).sin() / th;
    [(th / 2.0).cos(), v.0[0] * s, v.0[1] * s, v.0[2] * s]
}

fn mat_from_quat(q: &[f64; 4]) -> Mat3<f64> {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    Mat3([
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ])
}

/// Eigen-decomposition of a symmetric 3x3 matrix by Jacobi rotations: eigenvalues and unit
/// eigenvectors.
pub fn symmetric_eigen3(a: &[[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut m = *a;
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..50 {
        let off = m[0][1].abs() + m[0][2].abs() + m[1][2].abs();
        if off < 1e-300 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if m[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (m[q][q] - m[p][p]) / (2.0 * m[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in m.iter_mut() {
                let (x, y) = (row[p], row[q]);
                row[p] = c * x - s * y;
                row[q] = s * x + c * y;
            }
            for k in 0..3 {
                let (x, y) = (m[p][k], m[q][k]);
                m[p][k] = c * x - s * y;
                m[q][k] = s * x + c * y;
            }
            for row in v.iter_mut() {
                let (x, y) = (row[p], row[q]);
                row[p] = c * x - s * y;
                row[q] = s * x + c * y;
            }
        }
    }
    let evals = [m[0][0], m[1][1], m[2][2]];
    let evecs = [
        [v[0][0], v[1][0], v[2][0]],
        [v[0][1], v[1][1], v[2][1]],
        [v[0][2], v[1][2], v[2][2]],
    ];
    (evals, evecs)
}

/// Writes `out_dir/model.toml` (and a copy of the URDF) with the calibrated rotations.
pub fn write_calibrated_model(
    model: &LoadedModel,
    cal: &Calibration,
    out_dir: &Path,
) -> Result<(), RunError> {
    let src = model.dir.join("model.toml");
    let text =
        std::fs::read_to_string(&src).map_err(|e| RunError(format!("{}: {e}", src.display())))?;
    let mut doc: toml::Value =
        toml::from_str(&text).map_err(|e| RunError(format!("{}: {e}", src.display())))?;
    std::fs::create_dir_all(out_dir)
        .map_err(|e| RunError(format!("{}: {e}", out_dir.display())))?;
    let urdf_name = model
        .urdf_path
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "model.urdf".into());
    let urdf_out = out_dir.join(&urdf_name);
    if urdf_out != model.urdf_path {
        std::fs::copy(&model.urdf_path, &urdf_out)
            .map_err(|e| RunError(format!("{}: {e}", urdf_out.display())))?;
    }
    let table = doc
        .as_table_mut()
        .ok_or_else(|| RunError("model.toml is not a table".into()))?;
    table.insert("urdf".into(), toml::Value::String(urdf_name));
    if let Some(g) = cal.accepted_gravity() {
        table.insert(
            "gravity".into(),
            toml::Value::Array(g.gravity.iter().map(|v| toml::Value::Float(*v)).collect()),
        );
    }
    if let Some(toml::Value::Array(imus)) = table.get_mut("imu") {
        for entry in imus.iter_mut() {
            let Some(t) = entry.as_table_mut() else {
                continue;
            };
            let Some(name) = t
                .get("name")
                .and_then(|v| v.as_str())
                .map(|s| s.to_string())
            else {
                continue;
            };
            let Some(c) = cal.imus.iter().find(|c| c.name == name) else {
                continue;
            };
            let r = rotation_of_entry(t);
            let new = r.mul_mat(&c.correction);
            t.remove("rpy");
            let rows: Vec<toml::Value> = new
                .0
                .iter()
                .map(|row| toml::Value::Array(row.iter().map(|v| toml::Value::Float(*v)).collect()))
                .collect();
            t.insert("rotation".into(), toml::Value::Array(rows));
            let k = cal.imus.iter().position(|c| c.name == name);
            match k.and_then(|k| cal.rotation_std(k)) {
                Some(sd) => {
                    t.insert(
                        "rotation_std_deg".into(),
                        toml::Value::Float(sd.to_degrees()),
                    );
                }
                None => {
                    t.remove("rotation_std_deg");
                }
            }
        }
    }
    let header = format!(
        "# Calibrated by `dynamocap calibrate` from {}.\n# IMU rotations re-estimated from IMU data (rotation_std_deg: their uncertainty, the prior of\n# the filter's registration states){}; everything else as in the original.\n",
        src.display(),
        match cal.accepted_gravity() {
            Some(g) => format!(
                ",\n# gravity re-estimated (base tilt {:.3} deg from the original's)",
                g.tilt_deg
            ),
            None => String::new(),
        }
    );
    let body = toml::to_string_pretty(&doc).map_err(|e| RunError(e.to_string()))?;
    let dst = out_dir.join("model.toml");
    std::fs::write(&dst, header + &body)
        .map_err(|e| RunError(format!("{}: {e}", dst.display())))?;
    Ok(())
}

fn rotation_of_entry(t: &toml::map::Map<String, toml::Value>) -> Mat3<f64> {
    let num = |v: &toml::Value| {
        v.as_float()
            .or_else(|| v.as_integer().map(|i| i as f64))
            .unwrap_or(0.0)
    };
    if let Some(toml::Value::Array(rows)) = t.get("rotation") {
        let mut m = Mat3::identity();
        for (i, row) in rows.iter().take(3).enumerate() {
            if let toml::Value::Array(r) = row {
                for (j, v) in r.iter().take(3).enumerate() {
                    m.0[i][j] = num(v);
                }
            }
        }
        return m;
    }
    if let Some(toml::Value::Array(rpy)) = t.get("rpy") {
        if rpy.len() == 3 {
            return Mat3::from_rpy(num(&rpy[0]), num(&rpy[1]), num(&rpy[2]));
        }
    }
    Mat3::identity()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn twist_removal_keeps_swing() {
        let u = [0.0, 0.0, 1.0];
        let swing = Mat3::from_rotation_vector(&Vec3([0.2, -0.1, 0.0]));
        let twist = Mat3::from_rotation_vector(&Vec3([0.0, 0.0, 0.7]));
        let c = swing.mul_mat(&twist);
        let r = remove_twist(&c, &u);
        for i in 0..3 {
            for j in 0..3 {
                assert!((r.0[i][j] - swing.0[i][j]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn eigen2_reconstructs_and_orders() {
        for a in [
            [[2.0, 0.3], [0.3, 1.0]],
            [[1.0, -0.7], [-0.7, 1.0]],
            [[0.5, 0.0], [0.0, 3.0]],
        ] {
            let (e, v) = symmetric_eigen2(&a);
            assert!(e[0] <= e[1]);
            for k in 0..2 {
                let n = v[k][0].hypot(v[k][1]);
                assert!((n - 1.0).abs() < 1e-12);
                for i in 0..2 {
                    let av = a[i][0] * v[k][0] + a[i][1] * v[k][1];
                    assert!((av - e[k] * v[k][i]).abs() < 1e-12, "{a:?}");
                }
            }
        }
    }

    #[test]
    fn tilt_axes_are_orthonormal_and_horizontal() {
        for g in [
            [0.0, 0.0, -9.81],
            [9.81, 0.0, 0.0],
            [0.3, -0.2, -9.8],
            [0.0, -9.81, 0.0],
        ] {
            let [a, b] = tilt_axes(&g);
            let gv = Vec3(g);
            for (x, y) in [(a, a), (b, b)] {
                assert!((x.dot(&y) - 1.0).abs() < 1e-12);
            }
            assert!(a.dot(&b).abs() < 1e-12);
            assert!(
                a.dot(&gv).abs() < 1e-12 && b.dot(&gv).abs() < 1e-12,
                "{g:?}"
            );
        }
    }

    #[test]
    fn eigen3_reconstructs() {
        let a = [[2.0, 0.3, -0.1], [0.3, 1.0, 0.2], [-0.1, 0.2, 0.5]];
        let (e, v) = symmetric_eigen3(&a);
        for k in 0..3 {
            for i in 0..3 {
                let av: f64 = (0..3).map(|j| a[i][j] * v[k][j]).sum();
                assert!((av - e[k] * v[k][i]).abs() < 1e-10);
            }
        }
    }
}

/// The trial reduced to `t` and the IMU columns of `names`: nothing else can be read.
pub fn imu_only(trial: &Trial, names: &[String]) -> crate::error::Result<Trial> {
    let mut cols = Vec::new();
    for n in names {
        for f in crate::io::trial::IMU_FIELDS {
            let c = format!("{n}.{f}");
            if let Some(v) = trial.column(&c) {
                cols.push((c, v.to_vec()));
            }
        }
    }
    Trial::from_columns(trial.t().to_vec(), cols)
        .map_err(|e| crate::error::Error::internal(e.to_string()))
}

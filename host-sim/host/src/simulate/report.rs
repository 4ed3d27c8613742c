//! What a simulation returns: the trial, its noise-free twin and the report of everything
//! drawn and checked.

use serde::Serialize;

use dynamocap_codegen::LoadedModel;

use super::error::SimError;
use super::integrate::Truth;
use super::options::{Motion, NoiseModel};
use super::reference::SinesReference;
use super::skin::SkinReport;
use crate::io::{
    BlockField, ImuField, JointField, MarkerField, Trial, FREE_SWING_FLAG, TRUE_TIME_COLUMN,
};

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

/// The range of the true motion per joint.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MotionRanges {
    /// Minimum of q.
    pub q_min: Vec<f64>,
    /// Maximum of q.
    pub q_max: Vec<f64>,
    /// Maximum of |qd|.
    pub qd_absmax: Vec<f64>,
    /// Maximum of |tau|.
    pub tau_absmax: Vec<f64>,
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
    /// The range of the true motion per joint (its fields stand in the JSON as the
    /// report's own).
    #[serde(flatten)]
    pub ranges: MotionRanges,
    /// The sensor error model used.
    pub noise: NoiseModel,
    /// Per-IMU drawn parameters.
    pub imus: Vec<ImuErrorReport>,
    /// Energy of the passive phase (release).
    pub energy: Option<EnergyCheck>,
    /// Largest difference between the clean readings and `sensors()` re-evaluated from the
    /// truth columns as stored (0 unless something is inconsistent).
    pub clean_check_max_err: f64,
    /// What `--skin` did (true mountings, soft-tissue artefacts); absent when it was off.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub skin: Option<SkinReport>,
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
    /// Per IMU (model.toml order), the soft-tissue rotation `phi` about its long axis per
    /// sample, rad; empty for an IMU without one or when the artefact is off.
    pub soft_tissue_phi: Vec<Vec<f64>>,
}

/// The trial table of `readings` (`[sample][6 per IMU, 3 per marker]`) at times `t`, with
/// the truth columns, `free_swing` when the motion has one, and `t_true` when given (the
/// nominal times of a trial with jittered time stamps).
pub(crate) fn trial_table(
    model: &LoadedModel,
    readings: &[Vec<f64>],
    truth: &Truth,
    t: Vec<f64>,
    t_true: Option<&[f64]>,
) -> Result<Trial, SimError> {
    let n = model.dof();
    let n_imu = model.imus.len();
    let ny = 6 * n_imu + 3 * model.markers.len();
    let mut cols: Vec<(String, Vec<f64>)> = Vec::with_capacity(ny + 4 * n + 2);
    let col = |idx: usize| readings.iter().map(|r| r[idx]).collect::<Vec<f64>>();
    for (s, info) in model.imu_info.iter().enumerate() {
        for (f, field) in ImuField::ALL.iter().enumerate() {
            cols.push((field.column(&info.name), col(6 * s + f)));
        }
    }
    for (m, info) in model.marker_info.iter().enumerate() {
        for (f, field) in MarkerField::ALL.iter().enumerate() {
            cols.push((field.column(&info.name), col(6 * n_imu + 3 * m + f)));
        }
    }
    let series = [
        (JointField::Q, &truth.q),
        (JointField::Qd, &truth.qd),
        (JointField::Qdd, &truth.qdd),
        (JointField::Tau, &truth.tau),
    ];
    for (field, data) in series {
        for (i, j) in model.coordinates().iter().enumerate() {
            cols.push((field.column(&j.name), data.iter().map(|r| r[i]).collect()));
        }
    }
    if let Some(f) = &truth.free_swing {
        cols.push((FREE_SWING_FLAG.to_string(), f.clone()));
    }
    if let Some(tt) = t_true {
        cols.push((TRUE_TIME_COLUMN.to_string(), tt.to_vec()));
    }
    Trial::from_columns(t, cols).map_err(SimError::Trial)
}

//! Running a recorded or simulated trial through the estimator: trial columns to
//! measurements, the filter loop in f32 or f64, and the estimates with their standard
//! deviations and per-step diagnostics.

use crate::config::{InitialPose, RunConfig, ZeroTorqueMode};
use crate::io::Trial;
use dynamocap_codegen::{HostModel, LoadedModel};
use dynamocap_estimator::filter::{FilterCounters, StepDiagnostics};
use dynamocap_estimator::{
    BlockStatus, DynamicsModel, FilterDims, Iekf, Mat3, Measurements, Real, Vec3,
};

/// Arithmetic of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    /// Single precision, as on the MCU.
    F32,
    /// Double precision.
    F64,
}

/// What a run produced, per sample (row-major `[sample][joint]`), in f64.
#[derive(Clone, Debug)]
pub struct RunOutput {
    /// Sample times, s.
    pub t: Vec<f64>,
    /// Joint angle estimates, rad.
    pub q: Vec<Vec<f64>>,
    /// Joint velocity estimates, rad/s.
    pub qd: Vec<Vec<f64>>,
    /// Torque estimates, N m.
    pub tau: Vec<Vec<f64>>,
    /// Standard deviations of q.
    pub q_std: Vec<Vec<f64>>,
    /// Standard deviations of qd.
    pub qd_std: Vec<Vec<f64>>,
    /// Standard deviations of tau.
    pub tau_std: Vec<Vec<f64>>,
    /// Per-step diagnostics.
    pub diagnostics: Vec<StepDiagnostics<f64>>,
    /// Totals.
    pub counters: FilterCounters,
    /// Cells of the trial that were NaN in the measurement columns used.
    pub nan_cells: usize,
    /// Registration corrections at the end (per IMU), when estimated.
    pub registration: Vec<Mat3<f64>>,
    /// Estimated gyro biases at the end (per IMU), when estimated.
    pub gyro_bias: Vec<[f64; 3]>,
    /// Estimated accelerometer biases at the end (per IMU, sensor frame, m/s^2), when
    /// estimated.
    pub acc_bias: Vec<[f64; 3]>,
    /// Posterior covariance of each IMU's registration error at the end (rad^2, sensor
    /// frame), when estimated.
    pub rotation_cov: Vec<[[f64; 3]; 3]>,
    /// Wall-clock seconds spent in the filter loop.
    pub filter_seconds: f64,
    /// Per measurement block (filter block order): its name, the number of steps it was
    /// used, and the mean normalized innovation squared over those steps.
    pub block_nis: Vec<(String, usize, f64)>,
    /// The normalized innovation squared per sample and block (`[sample][block]`, block
    /// order as `block_nis`): NaN where the block was not used; empty when
    /// `filter.block_nis` is off.
    pub step_nis: Vec<Vec<f64>>,
    /// The natural log of the determinant of each block's innovation covariance per sample
    /// (`[sample][block]`, NaN and empty as in `step_nis`): with the NIS, the block's
    /// log-likelihood.
    pub step_log_det_s: Vec<Vec<f64>>,
    /// The blocks of [`RunOptions::hold_out`], in its order, with their residuals.
    pub held_out: Vec<HeldOutBlock>,
}

/// An IMU block held out of the filter's update and predicted from its state.
#[derive(Clone, Debug)]
pub struct HeldOutBlock {
    /// `<imu>.gyro` or `<imu>.acc`.
    pub name: String,
    /// Measured minus predicted per sample (rad/s or m/s^2, sensor frame), the prediction
    /// at the state after the sample's update with the other blocks; NaN where the reading
    /// is missing or saturated, or the state's dynamics failed.
    pub residual: Vec<[f64; 3]>,
}

impl HeldOutBlock {
    /// The residual's RMS over the whole run and from one second after its first sample at
    /// times `t` (see [`Self::rms_from`]).
    pub fn rms_whole_and_after_1s(&self, t: &[f64]) -> (f64, f64) {
        let t0 = t.first().copied().unwrap_or(0.0);
        (
            self.rms_from(t, f64::NEG_INFINITY),
            self.rms_from(t, t0 + 1.0),
        )
    }

    /// Root mean square of the residual's norm over the samples at or after `t_from` (s)
    /// with a finite residual; NaN if there are none.
    pub fn rms_from(&self, t: &[f64], t_from: f64) -> f64 {
        let (mut sum, mut cnt) = (0.0, 0usize);
        for (r, tk) in self.residual.iter().zip(t) {
            if *tk >= t_from && r.iter().all(|v| v.is_finite()) {
                sum += r.iter().map(|v| v * v).sum::<f64>();
                cnt += 1;
            }
        }
        if cnt == 0 {
            f64::NAN
        } else {
            (sum / cnt as f64).sqrt()
        }
    }
}

/// The (IMU index, is accelerometer) of each held-out block name; an error naming a name
/// that is not `<imu>.gyro` or `<imu>.acc` of one of the model's IMUs, or one given twice.
fn held_out_blocks(model: &LoadedModel, names: &[String]) -> Result<Vec<(usize, bool)>, RunError> {
    let mut out: Vec<(usize, bool)> = Vec::new();
    for name in names {
        let parsed = name.rsplit_once('.').and_then(|(imu, kind)| {
            let k = model.imu_info.iter().position(|s| s.name == imu)?;
            match kind {
                "gyro" => Some((k, false)),
                "acc" => Some((k, true)),
                _ => None,
            }
        });
        let Some(b) = parsed else {
            let imus: Vec<&str> = model.imu_info.iter().map(|s| s.name.as_str()).collect();
            return Err(RunError(format!(
                "held-out block \"{name}\": expected <imu>.gyro or <imu>.acc with an IMU of the model ({})",
                imus.join(", ")
            )));
        };
        if out.contains(&b) {
            return Err(RunError(format!("held-out block \"{name}\" given twice")));
        }
        out.push(b);
    }
    Ok(out)
}

/// A problem that stops a run (bad inputs; data problems inside a trial are not errors).
#[derive(Debug, Clone, PartialEq)]
pub struct RunError(pub String);

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for RunError {}

/// The measurement columns of a trial for a model, resolved once.
pub struct TrialColumns<'a> {
    gyro: Vec<[&'a [f64]; 3]>,
    acc: Vec<[&'a [f64]; 3]>,
    markers: Vec<[&'a [f64]; 3]>,
    encoders: Vec<&'a [f64]>,
    zero_torque: Vec<bool>,
    /// NaN cells in the used measurement columns.
    pub nan_cells: usize,
}

fn col<'a>(trial: &'a Trial, name: &str) -> Result<&'a [f64], RunError> {
    trial.column(name).ok_or_else(|| {
        RunError(format!(
            "trial has no column \"{name}\" (required by the model)"
        ))
    })
}

impl<'a> TrialColumns<'a> {
    /// Resolves the columns the model and configuration need; a missing IMU column is an
    /// error naming it; markers and encoders are used only if configured and present.
    pub fn resolve(
        model: &LoadedModel,
        trial: &'a Trial,
        cfg: &RunConfig,
    ) -> Result<Self, RunError> {
        let mut gyro = Vec::new();
        let mut acc = Vec::new();
        let mut nan_cells = 0;
        let count = |c: &[f64]| c.iter().filter(|v| v.is_nan()).count();
        for s in &model.imu_info {
            let g = [
                col(trial, &format!("{}.gyr_x", s.name))?,
                col(trial, &format!("{}.gyr_y", s.name))?,
                col(trial, &format!("{}.gyr_z", s.name))?,
            ];
            let a = [
                col(trial, &format!("{}.acc_x", s.name))?,
                col(trial, &format!("{}.acc_y", s.name))?,
                col(trial, &format!("{}.acc_z", s.name))?,
            ];
            nan_cells += g.iter().chain(a.iter()).map(|c| count(c)).sum::<usize>();
            gyro.push(g);
            acc.push(a);
        }
        let mut markers = Vec::new();
        if cfg.measurements.markers {
            for s in &model.marker_info {
                let m = [
                    col(trial, &format!("{}.x", s.name))?,
                    col(trial, &format!("{}.y", s.name))?,
                    col(trial, &format!("{}.z", s.name))?,
                ];
                nan_cells += m.iter().map(|c| count(c)).sum::<usize>();
                markers.push(m);
            }
        }
        let mut encoders = Vec::new();
        if cfg.measurements.encoders {
            for j in &model.joint_info {
                encoders.push(col(trial, &format!("{}.q", j.name))?);
            }
        }
        let mode =
            ZeroTorqueMode::parse(&cfg.measurements.zero_torque).map_err(|e| RunError(e.0))?;
        let n = trial.t().len();
        let zero_torque: Vec<bool> = match mode {
            ZeroTorqueMode::None => Vec::new(),
            ZeroTorqueMode::Always => vec![true; n],
            ZeroTorqueMode::Window(a, b) => trial.t().iter().map(|&t| t >= a && t <= b).collect(),
            ZeroTorqueMode::Flag(c) => col(trial, &c)?.iter().map(|v| *v > 0.5).collect(),
        };
        Ok(TrialColumns {
            gyro,
            acc,
            markers,
            encoders,
            zero_torque,
            nan_cells,
        })
    }
}

/// The start pose `evaluate` and `tune` calibrate from: the trial's first-sample joint angles
/// when it has `<joint>.q` columns (a robot's encoders at the start), else `None` (calibrate
/// then uses the configuration's start pose or a static fit).
pub fn first_sample_pose(model: &LoadedModel, trial: &Trial, cfg: &RunConfig) -> Option<Vec<f64>> {
    let mut c = cfg.clone();
    c.initial.pose = InitialPose::Named("first_sample".into());
    initial_pose(model, trial, &c).ok()
}

/// The initial joint velocities of `initial.velocity`: `"gyros"` fits them to the first
/// row's gyroscope readings at `q0` (an IMU whose reading is missing or saturated is left
/// out; zero when the rest do not determine every joint, e.g. a first row of NaN); `"zero"`
/// starts at rest.
pub fn initial_velocity(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    q0: &[f64],
) -> Result<Vec<f64>, RunError> {
    let n = model.dof();
    if cfg.initial.velocity != "gyros" || !cfg.measurements.gyro {
        return Ok(vec![0.0; n]);
    }
    let mut gyro = Vec::with_capacity(model.imu_info.len());
    for s in &model.imu_info {
        let mut g = [0.0; 3];
        for (a, axis) in ["x", "y", "z"].iter().enumerate() {
            let c = col(trial, &format!("{}.gyr_{axis}", s.name))?;
            g[a] = c.first().copied().unwrap_or(f64::NAN);
        }
        // a saturated reading (as the filter treats it) says nothing about the velocity
        let saturated = g.iter().any(|v| v.abs() >= cfg.filter.gyro_range);
        gyro.push((!saturated).then_some(g));
    }
    Ok(dynamocap_codegen::velocity_from_gyros(model, q0, &gyro).unwrap_or_else(|| vec![0.0; n]))
}

/// The initial joint angles the configuration asks for.
pub fn initial_pose(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
) -> Result<Vec<f64>, RunError> {
    let n = model.dof();
    match &cfg.initial.pose {
        InitialPose::Values(v) => {
            if v.len() != n {
                return Err(RunError(format!(
                    "initial.pose has {} values, the model has {n} joints",
                    v.len()
                )));
            }
            Ok(v.clone())
        }
        InitialPose::Named(s) if s == "zero" => Ok(vec![0.0; n]),
        InitialPose::Named(s) if s == "static" => {
            crate::init::static_pose(model, trial).map_err(RunError)
        }
        InitialPose::Named(_) => {
            let mut q = Vec::with_capacity(n);
            for j in &model.joint_info {
                let c = col(trial, &format!("{}.q", j.name)).map_err(|_| {
                    RunError(format!(
                        "initial.pose = \"first_sample\" needs the column \"{}.q\"; give initial.pose as values or \"static\"",
                        j.name
                    ))
                })?;
                let v = c.first().copied().unwrap_or(f64::NAN);
                if !v.is_finite() {
                    return Err(RunError(format!(
                        "{}.q is not finite in the first row",
                        j.name
                    )));
                }
                q.push(v);
            }
            Ok(q)
        }
    }
}

/// Options of one run beyond the configuration file.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// f32 or f64.
    pub precision: Precision,
    /// Initial joint angles (rad); `None`: from the configuration.
    pub q0: Option<Vec<f64>>,
    /// IMU blocks held out of the update (`<imu>.gyro`, `<imu>.acc`): the filter never sees
    /// them and each sample's reading is predicted from the state instead
    /// ([`RunOutput::held_out`]), a validation that needs no ground truth.
    pub hold_out: Vec<String>,
}

impl Default for RunOptions {
    /// f64, the configuration's start pose, nothing held out.
    fn default() -> Self {
        RunOptions {
            precision: Precision::F64,
            q0: None,
            hold_out: Vec::new(),
        }
    }
}

/// Runs the trial through the filter.
pub fn run_trial(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    opts: &RunOptions,
) -> Result<RunOutput, RunError> {
    run_trial_with_progress(model, trial, cfg, opts, &mut |_, _| {})
}

/// [`run_trial`], calling `progress(steps_done, steps_total)` every 256 steps and at the end
/// (for the command line's progress bar).
pub fn run_trial_with_progress(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    opts: &RunOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RunOutput, RunError> {
    match opts.precision {
        Precision::F64 => run_generic::<f64>(model, trial, cfg, opts, progress, None),
        Precision::F32 => run_generic::<f32>(model, trial, cfg, opts, progress, None),
    }
}

/// Runs the trial through the filter and then a fixed-interval Rauch-Tung-Striebel smoother
/// (offline analysis): every estimate then uses the whole trial. The smoother runs in f64
/// on the filter's recorded posteriors, priors and transition Jacobians. With registration
/// states, the registration is taken as the filter had it at each step (the filter folds
/// those states into it after every step), so only joint states and biases are smoothed;
/// torque-rate states are refused (their transition is not recorded).
pub fn run_trial_smoothed(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    opts: &RunOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RunOutput, RunError> {
    let mut rec = SmootherRecord::default();
    let mut out = match opts.precision {
        Precision::F64 => run_generic::<f64>(model, trial, cfg, opts, progress, Some(&mut rec))?,
        Precision::F32 => run_generic::<f32>(model, trial, cfg, opts, progress, Some(&mut rec))?,
    };
    rts_smooth(&mut rec)?;
    let n = model.dof();
    let nx = rec.nx;
    for k in 0..out.t.len() {
        let x = &rec.x[k * nx..(k + 1) * nx];
        let p = &rec.p[k * nx * nx..(k + 1) * nx * nx];
        out.q[k] = x[..n].to_vec();
        out.qd[k] = x[n..2 * n].to_vec();
        out.tau[k] = x[2 * n..3 * n].to_vec();
        out.q_std[k] = (0..n).map(|i| p[i * nx + i].max(0.0).sqrt()).collect();
        out.qd_std[k] = (n..2 * n).map(|i| p[i * nx + i].max(0.0).sqrt()).collect();
        out.tau_std[k] = (2 * n..3 * n)
            .map(|i| p[i * nx + i].max(0.0).sqrt())
            .collect();
    }
    Ok(out)
}

/// What the smoother needs per step, in f64, flat (step after step; see
/// [`dynamocap_estimator::smoother::FilterRecord`]).
#[derive(Default)]
struct SmootherRecord {
    nx: usize,
    n2: usize,
    /// Posterior states (smoothed in place).
    x: Vec<f64>,
    /// Posterior covariances (smoothed in place).
    p: Vec<f64>,
    /// Prior states of the steps.
    xp: Vec<f64>,
    /// Prior covariances of the steps.
    pp: Vec<f64>,
    /// First 2n rows of the transition into each step.
    tr: Vec<f64>,
}

/// The estimator's Rauch-Tung-Striebel smoother over the record, in place.
fn rts_smooth(rec: &mut SmootherRecord) -> Result<(), RunError> {
    use dynamocap_estimator::smoother::{self, FilterRecord};
    let mut scratch = vec![0.0; smoother::scratch_len(rec.nx)];
    let filtered = FilterRecord {
        nx: rec.nx,
        rows: rec.n2,
        x: &mut rec.x,
        p: &mut rec.p,
        x_prior: &rec.xp,
        p_prior: &rec.pp,
        transition: &rec.tr,
    };
    smoother::rts_smooth(filtered, &mut scratch).map_err(|e| RunError(e.to_string()))
}

fn to_r<R: Real>(v: f64) -> R {
    R::from_f64(v)
}

/// The registration prior of a pinned direction, as a fraction of `initial.imu_rotation_std`.
pub const PINNED_REGISTRATION_RATIO: f64 = 0.01;

/// The structural twists of IMU `k` that the registration states keep (almost) fixed: all
/// of them, except the twist about the IMU's own joint when the start pose is precise
/// (`initial.q_std` at most [`crate::calibrate::MAX_POSE_STD_FOR_REGISTRATION`]).
fn pinned_twists(
    model: &LoadedModel,
    cfg: &RunConfig,
    k: usize,
) -> Vec<crate::registration::StructuralTwist> {
    use crate::registration::{structural_twists, TwistKind, MAX_POSE_STD_FOR_REGISTRATION};
    structural_twists(model, k)
        .into_iter()
        .filter(|tw| {
            tw.kind != TwistKind::JointAxis || cfg.initial.q_std > MAX_POSE_STD_FOR_REGISTRATION
        })
        .collect()
}

/// The prior covariance (rad^2, sensor frame) of IMU `k`'s registration error: the
/// registration's own uncertainty squared (model.toml's `rotation_std_deg`, written by
/// calibrate), else `initial.imu_rotation_std^2`, in every direction except those the
/// model's structure leaves undetermined ([`crate::calibrate::structural_twists`]), which get
/// [`PINNED_REGISTRATION_RATIO`] of that std. Free, such a direction trades with a joint
/// angle offset (or the unobserved vertical angle) and drifts (development run on the
/// simulated KUKA trial with exact registration: joint 6 off by 2.5 deg). The twist about the
/// IMU's own joint is left free when the start pose is precise (`initial.q_std` at most
/// [`crate::calibrate::MAX_POSE_STD_FOR_REGISTRATION`]): the start pose then determines it.
/// `corr`: a registration correction already applied (the axes turn with it).
pub fn registration_prior(
    model: &LoadedModel,
    cfg: &RunConfig,
    k: usize,
    corr: Option<&Mat3<f64>>,
) -> Mat3<f64> {
    prior_pinning(model, cfg, k, corr, &pinned_twists(model, cfg, k))
}

/// [`registration_prior`] with IMU `k`'s pinned twists already at hand.
fn prior_pinning(
    model: &LoadedModel,
    cfg: &RunConfig,
    k: usize,
    corr: Option<&Mat3<f64>>,
    twists: &[crate::registration::StructuralTwist],
) -> Mat3<f64> {
    let s = model
        .imu_info
        .get(k)
        .and_then(|i| i.rotation_std)
        .unwrap_or(cfg.initial.imu_rotation_std);
    let mut pinned: Vec<Vec3<f64>> = Vec::new();
    for tw in twists {
        let a = Vec3(tw.axis_sensor);
        let mut u = match corr {
            Some(c) => c.tr_mul_vec(&a),
            None => a,
        };
        // Gram-Schmidt against the axes already pinned (the vertical first joint is also the
        // first IMU's own joint axis)
        for p in &pinned {
            u = u - p.scale(p.dot(&u));
        }
        let nu = u.norm();
        if nu > 0.1 {
            pinned.push(u.scale(1.0 / nu));
        }
    }
    // s^2 (I - (1 - ratio^2) sum u u^T)
    let mut c = Mat3::<f64>::identity();
    let shrink = 1.0 - PINNED_REGISTRATION_RATIO * PINNED_REGISTRATION_RATIO;
    for i in 0..3 {
        for j in 0..3 {
            let mut v = if i == j { 1.0 } else { 0.0 };
            for u in &pinned {
                v -= shrink * u.0[i] * u.0[j];
            }
            c.0[i][j] = s * s * v;
        }
    }
    // exact symmetry for the filter's check ((shrink u_i) u_j and (shrink u_j) u_i round
    // differently)
    for i in 0..3 {
        for j in 0..i {
            c.0[j][i] = c.0[i][j];
        }
    }
    c
}

fn run_generic<R: Real>(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    opts: &RunOptions,
    progress: &mut dyn FnMut(usize, usize),
    mut record: Option<&mut SmootherRecord>,
) -> Result<RunOutput, RunError> {
    cfg.validate().map_err(|e| RunError(e.0))?;
    if record.is_some() && cfg.estimate.torque_rate {
        return Err(RunError(
            "the smoother (--smooth) does not support estimate.torque_rate yet: turn one off"
                .into(),
        ));
    }
    let cols = TrialColumns::resolve(model, trial, cfg)?;
    let hold = held_out_blocks(model, &opts.hold_out)?;
    let n = model.dof();
    let dims = FilterDims {
        dof: n,
        imus: model.imus.len(),
        markers: model.markers.len(),
        gyro_bias: cfg.estimate.gyro_bias,
        imu_rotation: cfg.estimate.imu_rotation,
        torque_rate: cfg.estimate.torque_rate,
        acc_bias: cfg.estimate.acc_bias,
    };
    let q0 = match &opts.q0 {
        Some(q) => {
            if q.len() != n {
                return Err(RunError(format!(
                    "--q0 has {} values, the model has {n} joints",
                    q.len()
                )));
            }
            q.clone()
        }
        None => initial_pose(model, trial, cfg)?,
    };
    let qd0 = initial_velocity(model, trial, cfg, &q0)?;
    // tau0 holds the pose and velocity without acceleration: the gravity and Coriolis torque
    let mut hm = HostModel::<f64>::from_loaded(model);
    let mut g0 = vec![0.0; n];
    hm.inverse_dynamics(&q0, &qd0, &vec![0.0; n], &mut g0)
        .map_err(|e| RunError(e.to_string()))?;
    let x0: Vec<R> = q0
        .iter()
        .chain(qd0.iter())
        .chain(g0.iter())
        .map(|v| to_r(*v))
        .collect();

    let mut fc = cfg.filter_config();
    fc.record_transition = record.is_some();
    let fcr = convert_config::<R>(&fc);
    let mut storage = vec![R::from_f64(0.0); dims.buffer_len()];
    let rm = HostModel::<R>::from_loaded(model);
    let mut blocks = vec![BlockStatus::Absent; dims.block_count()];
    let mut f = Iekf::new(rm, dims, fcr, &mut storage, &mut blocks, &x0)
        .map_err(|e| RunError(e.to_string()))?;
    for (k, s) in model.imu_info.iter().enumerate() {
        if let Some(ov) = cfg.noise.imu.get(&s.name) {
            f.set_imu_noise(
                k,
                to_r(ov.gyro.unwrap_or(cfg.noise.gyro)),
                to_r(ov.acc.unwrap_or(cfg.noise.acc)),
            );
        }
    }
    for name in cfg.noise.imu.keys() {
        if !model.imu_info.iter().any(|s| &s.name == name) {
            return Err(RunError(format!(
                "noise.imu.{name}: the model has no IMU \"{name}\""
            )));
        }
    }
    if dims.imu_rotation {
        let statics = crate::registration::static_start_readings(model, trial, &q0);
        for k in 0..dims.imus {
            let twists = pinned_twists(model, cfg, k);
            let mut corr = None;
            if let Some((pred, meas)) = &statics {
                // a pinned twist about the IMU's own joint is taken from the static start
                // at the start pose (as calibrate does with a known start pose)
                for tw in &twists {
                    if tw.kind == crate::registration::TwistKind::JointAxis {
                        let c0: Mat3<f64> = corr.unwrap_or_else(Mat3::identity);
                        let u = c0.tr_mul_vec(&Vec3(tw.axis_sensor)).0;
                        let c = crate::registration::with_static_twist(&c0, &pred[k], &meas[k], &u);
                        f.set_imu_registration(k, &convert_mat(&c));
                        corr = Some(c);
                    }
                }
            }
            let cov = prior_pinning(model, cfg, k, corr.as_ref(), &twists);
            f.set_registration_prior(k, &convert_mat(&cov))
                .map_err(|e| RunError(format!("registration prior of IMU {k}: {e}")))?;
        }
    }
    let t = trial.t();
    let steps = t.len();
    let nimu = dims.imus;
    let nm = cols.markers.len();
    let mut gyro = vec![[R::from_f64(0.0); 3]; nimu];
    let mut acc = vec![[R::from_f64(0.0); 3]; nimu];
    let mut mk = vec![[R::from_f64(0.0); 3]; nm];
    let mut enc = vec![R::from_f64(0.0); cols.encoders.len()];
    let mut zt = vec![false; if cols.zero_torque.is_empty() { 0 } else { n }];
    let mut out = RunOutput {
        t: Vec::with_capacity(steps),
        q: Vec::with_capacity(steps),
        qd: Vec::with_capacity(steps),
        tau: Vec::with_capacity(steps),
        q_std: Vec::with_capacity(steps),
        qd_std: Vec::with_capacity(steps),
        tau_std: Vec::with_capacity(steps),
        diagnostics: Vec::with_capacity(steps),
        counters: FilterCounters::default(),
        nan_cells: cols.nan_cells,
        registration: Vec::new(),
        gyro_bias: Vec::new(),
        acc_bias: Vec::new(),
        rotation_cov: Vec::new(),
        filter_seconds: 0.0,
        block_nis: Vec::new(),
        step_nis: Vec::with_capacity(if cfg.filter.block_nis { steps } else { 0 }),
        step_log_det_s: Vec::with_capacity(if cfg.filter.block_nis { steps } else { 0 }),
        held_out: opts
            .hold_out
            .iter()
            .map(|name| HeldOutBlock {
                name: name.clone(),
                residual: Vec::with_capacity(steps),
            })
            .collect(),
    };
    let mut held = vec![[0.0f64; 3]; hold.len()];
    let nb = dims.block_count();
    let mut nis_sum = vec![0.0f64; nb];
    let mut nis_cnt = vec![0usize; nb];
    let start = std::time::Instant::now();
    for k in 0..steps {
        if k % 256 == 0 {
            progress(k, steps);
        }
        for i in 0..nimu {
            for a in 0..3 {
                gyro[i][a] = to_r(cols.gyro[i][a][k]);
                acc[i][a] = to_r(cols.acc[i][a][k]);
            }
        }
        // a held-out reading goes to the comparison, the filter sees it missing
        for (h, &(i, is_acc)) in held.iter_mut().zip(&hold) {
            let src = if is_acc { &mut acc[i] } else { &mut gyro[i] };
            for a in 0..3 {
                h[a] = src[a].to_f64();
                src[a] = R::from_f64(f64::NAN);
            }
        }
        for (i, m) in cols.markers.iter().enumerate() {
            for a in 0..3 {
                mk[i][a] = to_r(m[a][k]);
            }
        }
        for (i, e) in cols.encoders.iter().enumerate() {
            enc[i] = to_r(e[k]);
        }
        if !zt.is_empty() {
            zt.fill(cols.zero_torque[k]);
        }
        let meas = Measurements {
            gyro: if cfg.measurements.gyro { &gyro } else { &[] },
            acc: if cfg.measurements.acc { &acc } else { &[] },
            markers: &mk,
            encoders: &enc,
            zero_torque: &zt,
        };
        let d = f.step(t[k], &meas).map_err(|e| RunError(e.to_string()))?;
        // the per-step rows only when computed (NaN otherwise); the counts always
        let rows = cfg.filter.block_nis;
        let mut row = if rows { vec![f64::NAN; nb] } else { Vec::new() };
        let mut log_det = row.clone();
        for b in 0..nb {
            let (st, nis) = f.block_status(b);
            if st == BlockStatus::Used {
                if rows {
                    row[b] = nis.to_f64();
                    log_det[b] = f.block_innovation_det(b).to_f64().ln();
                }
                // the first sample has no prediction step: its innovation is the prior's
                if k > 0 {
                    nis_sum[b] += nis.to_f64();
                    nis_cnt[b] += 1;
                }
            }
        }
        if rows {
            out.step_nis.push(row);
            out.step_log_det_s.push(log_det);
        }
        for ((h, &(i, is_acc)), o) in held.iter().zip(&hold).zip(out.held_out.iter_mut()) {
            let range = if is_acc {
                cfg.filter.acc_range
            } else {
                cfg.filter.gyro_range
            };
            // the filter's own test of a reading: a missing or saturated one is not compared
            let mut p = [R::from_f64(0.0); 3];
            let predicted = dynamocap_estimator::filter::reading_usable(h, range)
                && f.predicted_block(dims.imu_block(i, is_acc), &mut p)
                    .is_some();
            o.residual.push(if predicted {
                [0, 1, 2].map(|a| h[a] - p[a].to_f64())
            } else {
                [f64::NAN; 3]
            });
        }
        if let Some(rec) = record.as_deref_mut() {
            let to64 = |v: &[R]| v.iter().map(|x| x.to_f64()).collect::<Vec<f64>>();
            rec.nx = dims.state_len();
            rec.n2 = 2 * n;
            rec.x.extend(to64(f.state()));
            rec.p.extend(to64(f.covariance()));
            let (xp, pp) = f.prior();
            rec.xp.extend(to64(xp));
            rec.pp.extend(to64(pp));
            rec.tr.extend(to64(f.transition()));
        }
        let x = f.state();
        out.t.push(t[k]);
        out.q.push(x[..n].iter().map(|v| v.to_f64()).collect());
        out.qd
            .push(x[n..2 * n].iter().map(|v| v.to_f64()).collect());
        out.tau
            .push(x[2 * n..3 * n].iter().map(|v| v.to_f64()).collect());
        out.q_std.push((0..n).map(|i| f.std(i).to_f64()).collect());
        out.qd_std
            .push((n..2 * n).map(|i| f.std(i).to_f64()).collect());
        out.tau_std
            .push((2 * n..3 * n).map(|i| f.std(i).to_f64()).collect());
        out.diagnostics.push(StepDiagnostics {
            iterations: d.iterations,
            cost_before: d.cost_before.to_f64(),
            cost_after: d.cost_after.to_f64(),
            blocks_used: d.blocks_used,
            blocks_skipped: d.blocks_skipped,
            blocks_rejected: d.blocks_rejected,
            health: d.health,
            dt: d.dt.to_f64(),
        });
    }
    out.filter_seconds = start.elapsed().as_secs_f64();
    progress(steps, steps);
    for b in 0..nb {
        let (kind, i) = f.block_info(b);
        use dynamocap_estimator::filter::BlockKind;
        let name = match kind {
            BlockKind::Gyro => format!("{}.gyro", model.imu_info[i].name),
            BlockKind::Acc => format!("{}.acc", model.imu_info[i].name),
            BlockKind::Marker => format!("{}.marker", model.marker_info[i].name),
            BlockKind::Encoder => format!("{}.encoder", model.joint_info[i].name),
            BlockKind::ZeroTorque => format!("{}.zero_torque", model.joint_info[i].name),
        };
        let mean = if nis_cnt[b] > 0 {
            nis_sum[b] / nis_cnt[b] as f64
        } else {
            f64::NAN
        };
        out.block_nis.push((name, nis_cnt[b], mean));
    }
    out.counters = f.counters();
    for k in 0..nimu {
        let r = f.imu_registration(k);
        let mut m = Mat3::<f64>::identity();
        for i in 0..3 {
            for j in 0..3 {
                m.0[i][j] = r.0[i][j].to_f64();
            }
        }
        out.registration.push(m);
        if dims.imu_rotation {
            let ro = dims.rotation_offset() + 3 * k;
            let nx = dims.state_len();
            let p = f.covariance();
            let mut c = [[0.0; 3]; 3];
            for (i, row) in c.iter_mut().enumerate() {
                for (j, v) in row.iter_mut().enumerate() {
                    *v = p[(ro + i) * nx + ro + j].to_f64();
                }
            }
            out.rotation_cov.push(c);
        }
        for (accelerometer, biases) in [(false, &mut out.gyro_bias), (true, &mut out.acc_bias)] {
            if let Some(bo) = dims.imu_bias_offset(k, accelerometer) {
                let x = f.state();
                biases.push([x[bo].to_f64(), x[bo + 1].to_f64(), x[bo + 2].to_f64()]);
            }
        }
    }
    Ok(out)
}

fn convert_mat<R: Real>(m: &Mat3<f64>) -> Mat3<R> {
    let mut r = Mat3::<R>::identity();
    for i in 0..3 {
        for j in 0..3 {
            r.0[i][j] = R::from_f64(m.0[i][j]);
        }
    }
    r
}

/// The f64 configuration in scalar `R`.
pub fn convert_config<R: Real>(
    c: &dynamocap_estimator::FilterConfig<f64>,
) -> dynamocap_estimator::FilterConfig<R> {
    use dynamocap_estimator::filter::{InitialStd, ProcessNoise};
    let f = R::from_f64;
    dynamocap_estimator::FilterConfig {
        max_iterations: c.max_iterations,
        convergence: f(c.convergence),
        gyro_std: f(c.gyro_std),
        acc_std: f(c.acc_std),
        marker_std: f(c.marker_std),
        encoder_std: f(c.encoder_std),
        zero_torque_std: f(c.zero_torque_std),
        process: ProcessNoise {
            q: f(c.process.q),
            qd: f(c.process.qd),
            tau: f(c.process.tau),
            gyro_bias: f(c.process.gyro_bias),
            imu_rotation: f(c.process.imu_rotation),
            torque_rate: f(c.process.torque_rate),
            acc_bias: f(c.process.acc_bias),
            tau_accel: f(c.process.tau_accel),
            tau_jerk: f(c.process.tau_jerk),
            tau_pose: f(c.process.tau_pose),
            tau_pose_rate: f(c.process.tau_pose_rate),
        },
        initial: InitialStd {
            q: f(c.initial.q),
            qd: f(c.initial.qd),
            tau: f(c.initial.tau),
            gyro_bias: f(c.initial.gyro_bias),
            imu_rotation: f(c.initial.imu_rotation),
            torque_rate: f(c.initial.torque_rate),
            acc_bias: f(c.initial.acc_bias),
        },
        gate_chi2_3: f(c.gate_chi2_3),
        gate_chi2_1: f(c.gate_chi2_1),
        gyro_range: f(c.gyro_range),
        acc_range: f(c.acc_range),
        max_substep: f(c.max_substep),
        max_substeps: c.max_substeps,
        variance_floor: f(if std::mem::size_of::<R>() == 4 {
            1e-10
        } else {
            c.variance_floor
        }),
        adaptive_noise: f(c.adaptive_noise),
        jerk_step: c.jerk_step,
        record_transition: c.record_transition,
        block_nis: c.block_nis,
    }
}

/// Root-mean-square differences per joint between estimates and truth columns
/// (`<joint>.q`, `.qd`, `.tau`) over the samples with `t >= t_from` and `mask` true.
#[derive(Clone, Debug, PartialEq)]
pub struct JointRmsd {
    /// Joint name.
    pub joint: String,
    /// Angle RMSD, degrees.
    pub q_deg: f64,
    /// Velocity RMSD, rad/s.
    pub qd_rad_s: f64,
    /// Torque RMSD, N m.
    pub tau_nm: f64,
}

/// RMSD per joint of a run against the truth columns of its trial; `None` if the trial has
/// no truth.
pub fn rmsd(
    model: &LoadedModel,
    trial: &Trial,
    out: &RunOutput,
    t_from: f64,
    mask: Option<&[f64]>,
) -> Option<Vec<JointRmsd>> {
    let mut res = Vec::new();
    for (j, info) in model.joint_info.iter().enumerate() {
        let q = trial.column(&format!("{}.q", info.name))?;
        let qd = trial.column(&format!("{}.qd", info.name));
        let tau = trial.column(&format!("{}.tau", info.name));
        let mut acc = [0.0f64; 3];
        let mut cnt = [0usize; 3];
        for k in 0..out.t.len() {
            if out.t[k] < t_from {
                continue;
            }
            if let Some(m) = mask {
                if m[k].is_nan() || m[k] <= 0.5 {
                    continue;
                }
            }
            let add = |a: &mut f64, c: &mut usize, e: f64| {
                if e.is_finite() {
                    *a += e * e;
                    *c += 1;
                }
            };
            add(&mut acc[0], &mut cnt[0], out.q[k][j] - q[k]);
            if let Some(c) = qd {
                add(&mut acc[1], &mut cnt[1], out.qd[k][j] - c[k]);
            }
            if let Some(c) = tau {
                add(&mut acc[2], &mut cnt[2], out.tau[k][j] - c[k]);
            }
        }
        let r = |i: usize| {
            if cnt[i] > 0 {
                (acc[i] / cnt[i] as f64).sqrt()
            } else {
                f64::NAN
            }
        };
        res.push(JointRmsd {
            joint: info.name.clone(),
            q_deg: r(0).to_degrees(),
            qd_rad_s: r(1),
            tau_nm: r(2),
        });
    }
    Some(res)
}

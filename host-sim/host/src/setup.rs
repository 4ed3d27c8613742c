//! Setting up a filter from a model, a configuration and a trial, once for the host run
//! ([`crate::pipeline`]) and the firmware's build script: the state dimensions, the start
//! pose, the start rates from the gyroscopes, the start torque by inverse dynamics, the
//! per-IMU noise, the configuration in the run's scalar, the registration priors, and the
//! f32 configuration rendered as a bit-exact Rust constant.

use crate::config::{InitialPose, InitialVelocity, RunConfig};
use crate::io::Trial;
use dynamocap_codegen::{HostModel, LoadedModel};
use dynamocap_estimator::filter::{InitialStd, MonitorConfig, ProcessNoise};
use dynamocap_estimator::{DynamicsModel, FilterConfig, FilterDims, Iekf, Mat3, Real, Vec3};
use std::fmt::Write as _;

message_error!(
    /// A problem that stops a run (bad inputs; data problems inside a trial are not errors).
    RunError
);

/// Everything a filter starts from, in f64: what [`Iekf::new`] and
/// [`Iekf::set_imu_noise`] take.
#[derive(Clone, Debug, PartialEq)]
pub struct FilterSetup {
    /// The state's dimensions (the model's joints, IMUs and markers, the configured states).
    pub dims: FilterDims,
    /// The estimator's configuration ([`RunConfig::filter_config`]).
    pub config: FilterConfig<f64>,
    /// The initial state `[q0, qd0, tau0]` (3 dof values).
    pub x0: Vec<f64>,
    /// Per model IMU `[gyro std, acc std]`: the `noise.imu` override or the global noise.
    pub imu_noise: Vec<[f64; 2]>,
    /// Per joint the URDF position limits (`None`: continuous, or no real limits), for the
    /// health monitor's plausibility check.
    pub joint_limits: Vec<Option<(f64, f64)>>,
}

impl FilterSetup {
    /// The setup `cfg` asks for on `trial`: `q0` (checked against the model's joints) or,
    /// `None`, the configuration's start pose; the start velocity ([`initial_velocity`]) and
    /// torque ([`initial_torque`]) at it; the per-IMU noise ([`imu_noise`]).
    pub fn new(
        model: &LoadedModel,
        trial: &Trial,
        cfg: &RunConfig,
        q0: Option<&[f64]>,
    ) -> Result<Self, RunError> {
        let q0 = start_pose(model, trial, cfg, q0)?;
        let qd0 = initial_velocity(model, trial, cfg, &q0)?;
        let tau0 = initial_torque(model, &q0, &qd0)?;
        let mut x0 = q0;
        x0.extend_from_slice(&qd0);
        x0.extend_from_slice(&tau0);
        Ok(FilterSetup {
            dims: filter_dims(model, cfg),
            config: cfg.filter_config(),
            x0,
            imu_noise: imu_noise(model, cfg)?,
            joint_limits: model.coordinates().iter().map(|j| j.limits).collect(),
        })
    }

    /// The start pose, rad.
    pub fn q0(&self) -> &[f64] {
        &self.x0[..self.dims.dof]
    }

    /// The initial state in scalar `R`.
    pub fn x0_in<R: Real>(&self) -> Vec<R> {
        self.x0.iter().map(|v| R::from_f64(*v)).collect()
    }

    /// The configuration in scalar `R` ([`convert_config`]).
    pub fn config_in<R: Real>(&self) -> FilterConfig<R> {
        convert_config(&self.config)
    }

    /// Sets the per-IMU noise of `filter` (in scalar `R`).
    pub fn apply_imu_noise<R: Real, M: DynamicsModel<R>>(&self, filter: &mut Iekf<'_, R, M>) {
        for (k, [g, a]) in self.imu_noise.iter().enumerate() {
            filter.set_imu_noise(k, R::from_f64(*g), R::from_f64(*a));
        }
    }

    /// Sets the joint limits of `filter` (in scalar `R`).
    pub fn apply_joint_limits<R: Real, M: DynamicsModel<R>>(&self, filter: &mut Iekf<'_, R, M>) {
        for (j, lim) in self.joint_limits.iter().enumerate() {
            if let Some((lo, hi)) = lim {
                filter.set_joint_limits(j, R::from_f64(*lo), R::from_f64(*hi));
            }
        }
    }
}

/// The state's dimensions for `model` under `cfg` (`[estimate]` chooses the optional states).
pub fn filter_dims(model: &LoadedModel, cfg: &RunConfig) -> FilterDims {
    FilterDims {
        dof: model.dof(),
        imus: model.imus.len(),
        markers: model.markers.len(),
        gyro_bias: cfg.estimate.gyro_bias,
        imu_rotation: cfg.estimate.imu_rotation,
        torque_rate: cfg.estimate.torque_rate,
        acc_bias: cfg.estimate.acc_bias,
    }
}

/// The start pose `evaluate` and `tune` calibrate from: the trial's first-sample joint angles
/// when it has `<joint>.q` columns (a robot's encoders at the start), else `None` (calibrate
/// then uses the configuration's start pose or a static fit).
pub fn first_sample_pose(model: &LoadedModel, trial: &Trial, cfg: &RunConfig) -> Option<Vec<f64>> {
    let mut c = cfg.clone();
    c.initial.pose = InitialPose::FirstSample;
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
    if cfg.initial.velocity != InitialVelocity::Gyros || !cfg.measurements.gyro {
        return Ok(vec![0.0; n]);
    }
    let imus = trial
        .require_imus(&model.imu_names())
        .map_err(|e| RunError(required_column(&e)))?;
    let mut gyro = Vec::with_capacity(imus.len());
    for imu in &imus {
        let g = imu.gyr.map(|c| c.first().copied().unwrap_or(f64::NAN));
        // a saturated reading (as the filter treats it) says nothing about the velocity
        let saturated = g.iter().any(|v| v.abs() >= cfg.filter.gyro_range);
        gyro.push((!saturated).then_some(g));
    }
    Ok(dynamocap_codegen::velocity_from_gyros(model, q0, &gyro).unwrap_or_else(|| vec![0.0; n]))
}

/// The run's message for a required column the trial lacks (the column the trial's error
/// names).
pub(crate) fn required_column(e: &crate::io::TrialError) -> String {
    format!(
        "trial has no column \"{}\" (required by the model)",
        e.column_name.as_deref().unwrap_or_default()
    )
}

/// The start pose of a run: `q0` (a known pose, checked against the model's joints) or,
/// `None`, the one the configuration asks for ([`initial_pose`]).
pub fn start_pose(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    q0: Option<&[f64]>,
) -> Result<Vec<f64>, RunError> {
    let n = model.dof();
    match q0 {
        Some(q) if q.len() != n => Err(RunError(format!(
            "--q0 has {} values, the model has {n} joints",
            q.len()
        ))),
        Some(q) => Ok(q.to_vec()),
        None => initial_pose(model, trial, cfg),
    }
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
        InitialPose::Zero => Ok(vec![0.0; n]),
        InitialPose::Static => crate::init::static_pose(model, trial).map_err(RunError),
        InitialPose::FirstSample => {
            let mut q = Vec::with_capacity(n);
            for j in model.coordinates() {
                let c = trial.column(&format!("{}.q", j.name)).ok_or_else(|| {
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

/// The start torque: what holds `q0` at `qd0` without acceleration (the gravity and Coriolis
/// torque), by inverse dynamics in f64.
pub fn initial_torque(model: &LoadedModel, q0: &[f64], qd0: &[f64]) -> Result<Vec<f64>, RunError> {
    let n = model.dof();
    let mut hm = HostModel::<f64>::from_loaded(model);
    let mut tau0 = vec![0.0; n];
    hm.inverse_dynamics(q0, qd0, &vec![0.0; n], &mut tau0)
        .map_err(|e| RunError(e.to_string()))?;
    Ok(tau0)
}

/// Per model IMU `[gyro std, acc std]`: its `noise.imu.<name>` values where given, the global
/// `noise.gyro` / `noise.acc` otherwise; an error for an override naming no IMU of the model.
pub fn imu_noise(model: &LoadedModel, cfg: &RunConfig) -> Result<Vec<[f64; 2]>, RunError> {
    for name in cfg.noise.imu.keys() {
        if !model.imu_info.iter().any(|s| &s.name == name) {
            return Err(RunError(format!(
                "noise.imu.{name}: the model has no IMU \"{name}\""
            )));
        }
    }
    Ok(model
        .imu_info
        .iter()
        .map(|s| {
            let ov = cfg.noise.imu.get(&s.name);
            [
                ov.and_then(|o| o.gyro).unwrap_or(cfg.noise.gyro),
                ov.and_then(|o| o.acc).unwrap_or(cfg.noise.acc),
            ]
        })
        .collect())
}

/// Calls `$then!($args; fields)` with every field of [`FilterConfig`] in declaration order and
/// how it is carried: `plain` (counts and switches, as they are), `real` (a float), or
/// `{ Type: fields }` (a nested struct of floats; `{ Type: floats; counts }` with counts). [`convert_config`] and
/// [`render_filter_config`] both run over this one list; the struct literal
/// `convert_config` builds fails to compile until a new field is listed here.
macro_rules! with_filter_config_fields {
    ($then:ident!($($args:tt)*)) => {
        $then!($($args)*;
            max_iterations: plain,
            convergence: real,
            gyro_std: real,
            acc_std: real,
            marker_std: real,
            encoder_std: real,
            zero_torque_std: real,
            process: { ProcessNoise: q, qd, tau, gyro_bias, imu_rotation, torque_rate, acc_bias,
                tau_accel, tau_jerk, tau_pose, tau_pose_rate },
            initial: { InitialStd: q, qd, tau, gyro_bias, imu_rotation, torque_rate, acc_bias },
            gate_chi2_3: real,
            gate_chi2_1: real,
            gyro_range: real,
            acc_range: real,
            max_substep: real,
            max_substeps: plain,
            variance_floor: real,
            adaptive_noise: real,
            jerk_step: plain,
            record_transition: plain,
            block_nis: plain,
            monitor: { MonitorConfig: hold, lost_q_std, lost_accel, lost_qd_std, lost_tau_std,
                stuck_sigma, gate_ratio, diverged_rejection, max_speed, limit_margin;
                reacquire_iterations, reacquire_steps, stuck_samples, window }
        )
    };
}

/// The f64 configuration in scalar `R`. In f32 the variance floor is 1e-10 (the f64 floor,
/// 1e-14, is below f32's resolution of the variances it guards).
pub fn convert_config<R: Real>(c: &FilterConfig<f64>) -> FilterConfig<R> {
    macro_rules! field {
        (plain, $v:expr) => {
            $v
        };
        (real, $v:expr) => {
            R::from_f64($v)
        };
        ({ $ty:ident: $($sub:ident),* ; $($psub:ident),* }, $v:expr) => {
            $ty { $($sub: R::from_f64($v.$sub),)* $($psub: $v.$psub),* }
        };
        ({ $ty:ident: $($sub:ident),* }, $v:expr) => {
            $ty { $($sub: R::from_f64($v.$sub)),* }
        };
    }
    macro_rules! convert {
        ($c:ident; $($name:ident: $kind:tt),*) => {
            FilterConfig { $($name: field!($kind, $c.$name)),* }
        };
    }
    let mut out = with_filter_config_fields!(convert!(c));
    if std::mem::size_of::<R>() == 4 {
        out.variance_floor = R::from_f64(1e-10);
    }
    out
}

/// `x` as a Rust expression of its exact bits, `f32::from_bits(0x........)`.
pub fn f32_literal(x: f32) -> String {
    format!("f32::from_bits({:#010x})", x.to_bits())
}

/// `c` as a Rust constant expression, field by field, every float as [`f32_literal`] (so
/// the firmware's constant is bit-exact); the types are named by their paths in
/// `dynamocap_estimator`, so the expression needs no imports.
pub fn render_filter_config(c: &FilterConfig<f32>) -> String {
    macro_rules! value {
        (plain, $v:expr) => {
            $v.to_string()
        };
        (real, $v:expr) => {
            f32_literal($v)
        };
        ({ $ty:ident: $($sub:ident),* ; $($psub:ident),* }, $v:expr) => {
            format!(
                "dynamocap_estimator::filter::{} {{ {} }}",
                stringify!($ty),
                [$(format!("{}: {}", stringify!($sub), f32_literal($v.$sub)),)*
                 $(format!("{}: {}", stringify!($psub), $v.$psub)),*]
                .join(", ")
            )
        };
        ({ $ty:ident: $($sub:ident),* }, $v:expr) => {
            format!(
                "dynamocap_estimator::filter::{} {{ {} }}",
                stringify!($ty),
                [$(format!("{}: {}", stringify!($sub), f32_literal($v.$sub))),*].join(", ")
            )
        };
    }
    macro_rules! render {
        ($s:ident, $c:ident; $($name:ident: $kind:tt),*) => {
            $(let _ = writeln!($s, "    {}: {},", stringify!($name), value!($kind, $c.$name));)*
        };
    }
    let mut s = String::from("dynamocap_estimator::FilterConfig {\n");
    with_filter_config_fields!(render!(s, c));
    s.push('}');
    s
}

/// The registration prior of a pinned direction, as a fraction of `initial.imu_rotation_std`.
pub const PINNED_REGISTRATION_RATIO: f64 = 0.01;

/// With registration states: each IMU's registration prior, and for a pinned twist about the
/// IMU's own joint the correction the static start at `q0` gives (as calibrate does with a
/// known start pose).
pub fn setup_registration<R: Real, M: DynamicsModel<R>>(
    filter: &mut Iekf<'_, R, M>,
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    q0: &[f64],
) -> Result<(), RunError> {
    let statics = crate::calibrate::static_start_readings(model, trial, q0);
    for k in 0..model.imus.len() {
        let twists = pinned_twists(model, cfg, k);
        let mut corr = None;
        if let Some((pred, meas)) = &statics {
            for tw in &twists {
                if tw.kind == crate::calibrate::TwistKind::JointAxis {
                    let c0: Mat3<f64> = corr.unwrap_or_else(Mat3::identity);
                    let u = c0.tr_mul_vec(&Vec3(tw.axis_sensor)).0;
                    let c = crate::calibrate::with_static_twist(&c0, &pred[k], &meas[k], &u);
                    filter.set_imu_registration(k, &c.cast());
                    corr = Some(c);
                }
            }
        }
        let cov = prior_pinning(model, cfg, k, corr.as_ref(), &twists);
        filter
            .set_registration_prior(k, &cov.cast())
            .map_err(|e| RunError(format!("registration prior of IMU {k}: {e}")))?;
    }
    Ok(())
}

/// The structural twists of IMU `k` that the registration states keep (almost) fixed: all
/// of them, except the twist about the IMU's own joint when the start pose is precise
/// (`initial.q_std` at most [`crate::calibrate::MAX_POSE_STD_FOR_REGISTRATION`]).
fn pinned_twists(
    model: &LoadedModel,
    cfg: &RunConfig,
    k: usize,
) -> Vec<crate::calibrate::StructuralTwist> {
    use crate::calibrate::{structural_twists, TwistKind, MAX_POSE_STD_FOR_REGISTRATION};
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
    twists: &[crate::calibrate::StructuralTwist],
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

/// Starts IMU k's gyroscope-bias states at its mean reading over the trial's still
/// intervals (`initial.static_gyro_bias`): at rest a gyroscope reads its bias (and the
/// earth's 7.3e-5 rad/s). Without a still interval of `derive::MIN_STATIC` s in all, an
/// error naming the trial's need, not a silent zero.
pub fn start_static_gyro_bias<R: Real, M: DynamicsModel<R>>(
    f: &mut Iekf<'_, R, M>,
    model: &LoadedModel,
    trial: &Trial,
) -> Result<(), RunError> {
    let mut chans = Vec::new();
    for imu in &model.imu_info {
        let b = trial
            .imu_block(&imu.name)
            .map_err(|e| RunError(e.to_string()))?
            .ok_or_else(|| RunError(format!("no columns of IMU {}", imu.name)))?;
        chans.push((
            b.name,
            [b.gyr[0], b.gyr[1], b.gyr[2], b.acc[0], b.acc[1], b.acc[2]],
        ));
    }
    let noise = crate::config::derive::imu_noise(trial.t(), &chans);
    for (k, n) in noise.iter().enumerate() {
        let Some(m) = n.static_gyro_mean else {
            return Err(RunError(format!(
                "initial.static_gyro_bias: the trial has under {} s at rest (every IMU \
                 within its noise) to take the gyroscope biases from: start the recording with the \
                 person still, or set initial.static_gyro_bias = false",
                crate::config::derive::MIN_STATIC
            )));
        };
        f.set_gyro_bias(k, &m.map(R::from_f64)).map_err(|e| {
            RunError(format!(
                "initial.static_gyro_bias (needs estimate.gyro_bias): {e}"
            ))
        })?;
    }
    Ok(())
}

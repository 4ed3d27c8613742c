//! Our own trial simulator: `dynamocap simulate`.
//!
//! Makes a trial in the CSV format of `../shared/data/README.md` from a model directory, on
//! the project's own dynamics ([`HostModel`], the same [`DynamicsModel`] the filter uses):
//!
//! * **motion** ([`Motion`]): `sines` (prescribed joint motion, analytic `q, qd, qdd`, torque by
//!   inverse dynamics: exact truth, no integration), `track` (computed-torque tracking of the same
//!   kind of reference, integrated with fixed-step RK4 at the simulation rate, torque held per
//!   step), `release` (a pose held still, then passive motion under gravity, RK4), `walk` (a
//!   torque random walk from rest, RK4), or on the seated person of `model human-arm` the daily
//!   tasks `reach`, `drink`, `comb` and `rom` (minimum-jerk moves between key poses, prescribed
//!   like `sines`; `tasks`);
//! * **sensors**: the noise-free readings of [`DynamicsModel::sensors`] at the true
//!   `(q, qd, qdd)` of each sample, then a sensor error model a hardware engineer expects
//!   ([`NoiseModel`]): per-triad scale error and axis misalignment (fixed per sensor), constant
//!   and random-walk bias, white noise, quantization, saturation, dropped samples, timestamp
//!   jitter; optical markers get white noise;
//! * **skin** ([`SkinOptions`], `--skin`; off by default): the soft-tissue artefact of the IMUs
//!   with an `[imu.soft_tissue]` table, a random true mounting per IMU (in the report), the
//!   ICM-42688-P error preset ([`NoiseModel::icm42688`]);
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
//! use dynamocap_host::simulate::{simulate_full, Motion, SimOptions};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let model = dynamocap_codegen::load_model_dir("../shared/data/pendulum3".as_ref(), Default::default())?;
//! let opts = SimOptions { motion: Motion::Release, duration: 10.0, rate: 128.0, ..SimOptions::default() };
//! let out = simulate_full(&model, &opts)?;
//! out.trial.write_csv("release.csv")?;
//! std::fs::write("release.json", out.report.to_json())?;
//! # Ok(()) }
//! ```

mod checks;
mod error;
mod integrate;
mod motion;
mod options;
mod reference;
mod report;
mod rng;
mod sensors;
mod skin;
mod tasks;
mod validate;

pub use error::SimError;
pub use options::{
    parse_skin, suggested_sim_rate, Motion, NoiseModel, SensorModel, SimOptions, SkinOptions,
    DEFAULT_ACC_BIAS, DEFAULT_ACC_BIAS_WALK, DEFAULT_ACC_LSB, DEFAULT_ACC_NOISE, DEFAULT_ACC_RANGE,
    DEFAULT_GYRO_BIAS, DEFAULT_GYRO_BIAS_WALK, DEFAULT_GYRO_LSB, DEFAULT_GYRO_NOISE,
    DEFAULT_GYRO_RANGE, DEFAULT_MARKER_NOISE, DEFAULT_MISALIGNMENT, DEFAULT_SCALE_ERROR,
    DEFAULT_SIM_RATE, ENERGY_DRIFT_WARN, MAX_SAMPLES,
};
pub use reference::SinesReference;
pub use report::{EnergyCheck, ImuErrorReport, MotionRanges, SimOutput, SimReport};
pub use skin::{
    MountReport, SkinReport, SoftTissueReport, ICM42688_ACC_DENSITY, ICM42688_GYRO_DENSITY,
    MOUNT_ANGLE_MAX, MOUNT_ANGLE_MIN, MOUNT_OFFSET_MAX, MOUNT_OFFSET_MIN, WOBBLE_DAMPING,
    WOBBLE_FREQ,
};

use dynamocap_codegen::{HostModel, LoadedModel};

use crate::io::Trial;

/// Simulates a trial; see [`simulate_full`] for the clean trial and the report.
pub fn simulate(model: &LoadedModel, opts: &SimOptions) -> Result<Trial, SimError> {
    simulate_full(model, opts).map(|o| o.trial)
}

/// Simulates a trial and returns it with its noise-free twin and the report.
///
/// Errors (never panics): invalid options ([`SimError::InvalidOption`],
/// [`SimError::SimRateNotMultiple`], [`SimError::ReleasePose`], [`SimError::TooManySamples`]),
/// a model without IMUs or joints, a failing dynamics evaluation or a diverging integration.
pub fn simulate_full(model: &LoadedModel, opts: &SimOptions) -> Result<SimOutput, SimError> {
    let timing = validate::check_options(model, opts)?;
    // the preset replaces the error flags (check_options refused both at once)
    let preset;
    let opts = if opts.skin.sensor_model == SensorModel::Icm42688 {
        preset = SimOptions {
            noise: NoiseModel::icm42688(opts.rate),
            ..opts.clone()
        };
        &preset
    } else {
        opts
    };
    let samples = timing.samples;
    let mut host = HostModel::<f64>::from_loaded(model);
    let mut warnings = Vec::new();
    // the stages in this order: each random stream is drawn the same whatever the others do,
    // and the warnings come out in the order of the stages
    let motion = motion::simulate_motion(model, &mut host, opts, &timing, &mut warnings)?;
    let truth = &motion.truth;
    // the sensors where they truly sit (the filter reads `model`)
    let (true_model, mounts) = if opts.skin.random_mount {
        skin::random_mounts(model, opts.seed)
    } else {
        (model.clone(), Vec::new())
    };
    let mut true_host = HostModel::<f64>::from_loaded(&true_model);
    let mut clean = sensors::clean_readings(model, &mut true_host, truth, opts)?;
    let (t_true, t_meas) = sensors::time_stamps(samples, opts);
    // the re-prediction check on the rigid mounts, before the skin moves them
    let clean_check_max_err = checks::clean_check(&mut true_host, truth, &clean, &t_true)?;
    let (sta_reports, soft_tissue_phi) = if opts.skin.soft_tissue {
        skin::apply_soft_tissue(model, &true_model, truth, &mut clean, opts)?
    } else {
        (Vec::new(), Vec::new())
    };
    let (noisy, imu_reports) = sensors::with_sensor_errors(model, &clean, opts, &mut warnings);
    let energy_check = checks::energy_check(model, &mut host, truth, &t_true, opts, &mut warnings)?;
    let ranges = checks::motion_ranges(model, truth, &mut warnings);
    let jittered = (opts.noise.jitter > 0.0).then_some(t_true.as_slice());
    let trial = report::trial_table(model, &noisy, truth, t_meas, jittered)?;
    let clean_trial = report::trial_table(model, &clean, truth, t_true.clone(), None)?;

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
            Motion::Sines | Motion::Reach | Motion::Drink | Motion::Comb | Motion::Rom => {
                "none (analytic prescribed motion, inverse dynamics)".to_string()
            }
            _ => "RK4, fixed step, torque held per step".to_string(),
        },
        joint_names: model.joint_names(),
        imu_names: model.imu_names(),
        marker_names: model.marker_names(),
        gravity: model.gravity,
        damping: opts.damping,
        reference: motion.reference,
        gains: motion.gains,
        tracking_error_max: motion.tracking_error_max,
        release_pose: motion.release_pose,
        release_time: motion.release_time,
        torque_walk: (opts.motion == Motion::Walk)
            .then_some((opts.torque_walk, opts.torque_walk_accel)),
        q0: truth.q[0].clone(),
        qd0: truth.qd[0].clone(),
        ranges,
        noise: opts.noise.clone(),
        imus: imu_reports,
        energy: energy_check,
        clean_check_max_err,
        skin: (opts.skin != SkinOptions::default()).then_some(SkinReport {
            options: opts.skin,
            wobble: (WOBBLE_FREQ, WOBBLE_DAMPING),
            mounts,
            soft_tissue: sta_reports,
        }),
        warnings,
    };
    Ok(SimOutput {
        trial,
        clean: clean_trial,
        report,
        soft_tissue_phi,
    })
}

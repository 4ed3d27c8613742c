//! Large models: hanging chains of 12, 24 and 48 joints with an IMU on every link
//! ([`dynamocap_host::testing::chain_model`]: 0.1 m, 0.2 kg rods, axes alternating x and y),
//! simulated with the filter's own process model and estimated from their IMUs alone.
//!
//! The truth: from rest at the hanging pose, the inertia-shaped torque random walk of
//! `process.tau_accel` ([`SimOptions::own_model_walk`], RK4 at 1 kHz through the same forward
//! dynamics the filter uses), readings from the model's own sensor function plus white noise
//! of the default configuration's levels (gyro 0.01 rad/s, acc 0.1 m/s^2), 4 s at 100 Hz. The
//! walk is 0.1 rad/s^2/sqrt(s) from the hanging pose: the walk's drawn start (+-0.2 rad per
//! joint held by constant torques) or 0.5 rad/s^2/sqrt(s) spin a chain of 24 or more joints
//! up within seconds (a distal link whose walking torque passes its gravity capacity,
//! m g L / 2 = 0.1 N m, turns over); the trials are checked to stay slow.
//!
//! Each size runs with the configuration that is exact for the data
//! ([`SimOptions::own_model_config`]) and with the shipped default configuration (what a model
//! without a configuration of its own gets), in f64; and the matched one in f32 at 12 and 24
//! joints. Asserted: every estimate finite, the mean joint-angle RMSD over the samples after
//! the first 0.5 s under 1 deg, and no divergence, lost motion or recovery (f32: no divergence
//! or lost motion; its covariance needs repairs on some steps from about 20 joints). A model
//! the filter cannot estimate is refused before the run: 48 joints in f32 (mass matrix too
//! ill-conditioned for single precision) and a state over `MAX_STATE_LEN`.
//! Needs nothing from ../shared; the printed step times are BENCHMARKS.md's "Large models".

use dynamocap_codegen::LoadedModel;
use dynamocap_host::config::RunConfig;
use dynamocap_host::io::Trial;
use dynamocap_host::limits::{mass_condition_number, mass_pivot, MAX_STATE_LEN, PIVOT_MARGIN};
use dynamocap_host::pipeline::{rmsd, run_trial, Precision, RunOptions, RunOutput};
use dynamocap_host::simulate::{simulate, SimOptions};
use dynamocap_host::testing::chain_model;

const GYRO_STD: f64 = 0.01;
const ACC_STD: f64 = 0.1;
const TORQUE_WALK_ACCEL: f64 = 0.1;
const DURATION: f64 = 4.0;
/// The RMSD window starts here, s.
const T_FROM: f64 = 0.5;
const BOUND_DEG: f64 = 1.0;

fn walk_options(joints: usize) -> SimOptions {
    let mut opts = SimOptions::own_model_walk(DURATION, 1, GYRO_STD, ACC_STD, TORQUE_WALK_ACCEL);
    opts.release_pose = Some(vec![0.0; joints]);
    opts
}

fn walk_trial(model: &LoadedModel) -> Trial {
    let label = format!("{} joints", model.dof());
    dynamocap_tests::simulate_within_speed(model, &walk_options(model.dof()), 2.0, &label)
}

fn run(model: &LoadedModel, trial: &Trial, cfg: &RunConfig, precision: Precision) -> RunOutput {
    let opts = RunOptions {
        precision,
        ..RunOptions::default()
    };
    run_trial(model, trial, cfg, &opts).expect("run")
}

/// Checks one run and returns its mean q RMSD (deg) after [`T_FROM`].
fn check(label: &str, model: &LoadedModel, trial: &Trial, out: &RunOutput, strict: bool) -> f64 {
    let e = &out.estimates;
    for j in 0..model.dof() {
        for (what, v) in [("q", &e.q[j]), ("qd", &e.qd[j]), ("tau", &e.tau[j])] {
            assert!(
                v.iter().all(|x| x.is_finite()),
                "{label}: {}.{what} not finite",
                model.joint_info[j].name
            );
        }
    }
    let r = rmsd(model, trial, out, T_FROM, None).expect("truth");
    let mean = r.iter().map(|j| j.q_deg).sum::<f64>() / r.len() as f64;
    let worst = r.iter().map(|j| j.q_deg).fold(0.0, f64::max);
    let c = &out.counters;
    let nx = 3 * model.dof();
    eprintln!(
        "{label}: nx {nx}, mean q RMSD after {T_FROM} s {mean:.3} deg (worst joint {worst:.3}), \
         {:.2} ms per filter step, divergences {}, motion lost {}, recoveries {}, rejected {}",
        1e3 * out.filter_seconds / e.t.len() as f64,
        c.divergences,
        c.motion_lost,
        c.recoveries,
        c.rejected_blocks
    );
    assert!(mean < BOUND_DEG, "{label}: mean q RMSD {mean:.3} deg");
    assert_eq!(c.divergences, 0, "{label}: diverged");
    assert_eq!(c.motion_lost, 0, "{label}: lost the motion");
    if strict {
        assert_eq!(c.recoveries, 0, "{label}: needed recoveries");
    }
    mean
}

fn chain_runs(joints: usize, f32_too: bool) {
    let model = chain_model(joints);
    let trial = walk_trial(&model);
    let matched = walk_options(joints).own_model_config();
    let shipped = dynamocap_host::shipped::parse_shipped("chain").unwrap();
    let out = run(&model, &trial, &matched, Precision::F64);
    check(
        &format!("{joints} joints, matched, f64"),
        &model,
        &trial,
        &out,
        true,
    );
    let out = run(&model, &trial, &shipped, Precision::F64);
    check(
        &format!("{joints} joints, default.toml, f64"),
        &model,
        &trial,
        &out,
        true,
    );
    if f32_too {
        let out = run(&model, &trial, &matched, Precision::F32);
        let label = format!("{joints} joints, matched, f32");
        check(&label, &model, &trial, &out, joints <= 12);
    }
}

#[test]
fn chain_of_12_joints() {
    chain_runs(12, true);
}

#[test]
fn chain_of_24_joints() {
    chain_runs(24, true);
}

#[test]
fn chain_of_48_joints() {
    chain_runs(48, false);
}

/// 48 joints in f32: refused before the run, naming the precision, the pivot and the way out;
/// the same model's pivot passes f64's test by far. The largest chain f32 takes is printed.
#[test]
fn chain_of_48_joints_is_refused_in_f32() {
    let model = chain_model(48);
    let mut opts = walk_options(48);
    opts.duration = 0.05;
    let trial = simulate(&model, &opts).unwrap();
    let cfg = opts.own_model_config();
    let f32_opts = RunOptions {
        precision: Precision::F32,
        ..RunOptions::default()
    };
    let err = run_trial(&model, &trial, &cfg, &f32_opts).unwrap_err();
    dynamocap_host::testing::assert_mentions(
        &err,
        &["too ill-conditioned for f32", "j48", "--precision f64"],
    );
    let q = vec![0.0; 48];
    let p = mass_pivot(&model, &q).unwrap();
    assert!(p.ratio > 1e4 * PIVOT_MARGIN * 48.0 * f64::EPSILON);
    let largest = (12..48)
        .take_while(|&n| {
            let p = mass_pivot(&chain_model(n), &vec![0.0; n]).unwrap();
            p.ratio >= PIVOT_MARGIN * n as f64 * f32::EPSILON as f64
        })
        .last()
        .unwrap();
    eprintln!(
        "f32 takes the chain up to {largest} joints; 48 joints: pivot {:.2e} of the diagonal, \
         condition number {:.2e}",
        p.ratio,
        mass_condition_number(&model, &q).unwrap()
    );
    assert!((24..48).contains(&largest), "{largest}");
}

/// A state over `MAX_STATE_LEN` (171 joints, nx 513) is refused before anything of its size
/// is allocated.
#[test]
fn state_over_the_limit_is_refused() {
    let joints = MAX_STATE_LEN / 3 + 1;
    let model = chain_model(joints);
    let mut opts = walk_options(joints);
    opts.duration = 0.02;
    let trial = simulate(&model, &opts).unwrap();
    let err = run_trial(
        &model,
        &trial,
        &RunConfig::default(),
        &RunOptions::default(),
    )
    .unwrap_err();
    dynamocap_host::testing::assert_mentions(
        &err,
        &[
            "513 values",
            &format!("more than the {MAX_STATE_LEN}"),
            "O(nx^3)",
        ],
    );
}

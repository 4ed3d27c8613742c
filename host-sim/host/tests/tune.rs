//! Choosing noise without ground truth (`dynamocap tune`, `dynamocap_host::tune`) on
//! simulated trials of the project's pendulum (no ../shared): three trials of one sensor
//! mounting, the model.toml's IMU rotations 5-9 deg off. The registration consistency across
//! the trials must expose a process noise ten times too small (the filter cannot follow the
//! motion and each trial's registration absorbs a different part of it) and score the noise
//! the trials were simulated with near the best. Where the model is exact, ten times too much
//! process noise only costs precision, which three trials do not resolve (measured: the true
//! setting best on seeds 1-3 and 7-9, 14% behind on 4-6): that direction is seen only where
//! the data hold unmodelled motion for the state to chase, as in the recorded trials
//! (BENCHMARKS.md section 2). Malformed grids and too few trials are errors that name the
//! problem.

use dynamocap_codegen::{load_from_text, LoadedModel};
use dynamocap_host::config::RunConfig;
use dynamocap_host::io::Trial;
use dynamocap_host::pipeline::first_sample_pose;
use dynamocap_host::simulate::{simulate, SimOptions};
use dynamocap_host::tune::{settings, tune, with_value, GridAxis};
use std::path::{Path, PathBuf};

/// Seeds of the three trials.
const SEEDS: [u64; 3] = [1, 2, 3];
const GYRO_STD: f64 = 0.005;
const ACC_STD: f64 = 0.05;
/// The inertia-shaped torque walk the trials follow, rad/s^2/sqrt(s) (the filter-consistency
/// test's: the pendulum swings by up to about 0.8 rad).
const TORQUE_WALK_ACCEL: f64 = 0.5;
/// Rotation errors added to model.toml's rpy of the three moving IMUs, rad (5-9 deg, none
/// about the joint axes alone).
const RPY_ERRORS: [(&str, [f64; 3]); 3] = [
    ("imu_bar1", [0.10, -0.06, 0.03]),
    ("imu_bar2", [-0.08, 0.12, -0.04]),
    ("imu_bar3", [0.05, 0.09, 0.10]),
];

fn pendulum_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/pendulum3")
}

fn texts() -> (String, String) {
    let d = pendulum_dir();
    (
        std::fs::read_to_string(d.join("model.toml")).unwrap(),
        std::fs::read_to_string(d.join("model.urdf")).unwrap(),
    )
}

/// model.toml with the rpy errors added.
fn mounted_off(toml_text: &str) -> String {
    let mut doc: toml::Value = toml::from_str(toml_text).unwrap();
    for entry in doc["imu"].as_array_mut().unwrap() {
        let t = entry.as_table_mut().unwrap();
        let name = t["name"].as_str().unwrap().to_string();
        if let Some((_, e)) = RPY_ERRORS.iter().find(|(n, _)| *n == name) {
            let rpy: Vec<f64> = t["rpy"].clone().try_into().unwrap();
            let v: Vec<toml::Value> = rpy
                .iter()
                .zip(e)
                .map(|(a, b)| toml::Value::Float(a + b))
                .collect();
            t.insert("rpy".into(), toml::Value::Array(v));
        }
    }
    toml::to_string(&doc).unwrap()
}

fn model(toml_text: &str, urdf: &str) -> LoadedModel {
    load_from_text(&pendulum_dir(), toml_text, urdf, Default::default()).unwrap()
}

fn walk_options(seed: u64) -> SimOptions {
    SimOptions::own_model_walk(20.0, seed, GYRO_STD, ACC_STD, TORQUE_WALK_ACCEL)
}

fn walk_trial(truth: &LoadedModel, seed: u64) -> Trial {
    simulate(truth, &walk_options(seed)).expect("simulate walk")
}

/// The configuration that tells the truth about the trials (the grid sets the walk's size).
fn base_config() -> RunConfig {
    walk_options(1).own_model_config()
}

#[test]
fn registration_consistency_exposes_too_little_process_noise() {
    let (toml_text, urdf) = texts();
    let truth = model(&toml_text, &urdf);
    let trials: Vec<Trial> = SEEDS.iter().map(|&s| walk_trial(&truth, s)).collect();
    let off = model(&mounted_off(&toml_text), &urdf);
    let base = base_config();
    let axes = [GridAxis::parse("process.tau_accel=0.05,0.5,5").unwrap()];
    let grid = settings(&base, &axes).unwrap();
    let q0: Vec<Option<Vec<f64>>> = trials
        .iter()
        .map(|t| first_sample_pose(&off, t, &base))
        .collect();
    assert!(q0.iter().all(|q| q.is_some()), "simulated trials carry q");
    let scores = tune(&off, &trials, &q0, &grid, 2, &|_, _| {}).unwrap();
    for s in &scores {
        eprintln!(
            "process.tau_accel = {}: {:.4} deg ({:?})",
            s.labels[0], s.score_deg, s.per_imu
        );
    }
    assert_eq!(scores.len(), 3);
    assert!(scores.iter().all(|s| s.error.is_none()));
    let score = |v: &str| {
        scores
            .iter()
            .find(|s| s.labels[0] == v)
            .map(|s| s.score_deg)
            .unwrap()
    };
    let best = scores[0].score_deg;
    // the true walk at or near the best; ten times too little far behind (measured 3.4x
    // here, 4.5x and 6.2x on seeds 4-6 and 7-9)
    assert!(
        score("0.5") <= 1.5 * best,
        "true walk {:.4} deg, best {best:.4}",
        score("0.5")
    );
    assert!(
        score("0.05") > 2.0 * score("0.5"),
        "too little noise {:.4} deg vs the true {:.4}",
        score("0.05"),
        score("0.5")
    );
    // the bundled pendulum's base IMU is not scored (its readings do not depend on the state)
    let names: Vec<&str> = scores[0].per_imu.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["imu_bar1", "imu_bar2", "imu_bar3"]);
}

#[test]
fn grid_and_trial_errors_name_the_problem() {
    let err = |s: &str| GridAxis::parse(s).unwrap_err();
    assert!(
        err("process.tau").contains("section.key=v1,v2"),
        "{}",
        err("process.tau")
    );
    assert!(err("tau=1").contains("section.key"), "{}", err("tau=1"));
    assert!(err("process.tau=abc").contains("\"abc\" is not a TOML value"));
    assert!(
        err("process.tau=").contains("no values"),
        "{}",
        err("process.tau=")
    );
    let ax = GridAxis::parse("noise.gyro = 0.01, 0.02").unwrap();
    assert_eq!(ax.key, "noise.gyro");
    assert_eq!(ax.values.len(), 2);

    let base = RunConfig::default();
    let e = with_value(&base, "process.nope", &toml::Value::Float(1.0)).unwrap_err();
    assert!(e.contains("process.nope") && e.contains("nope"), "{e}");
    let e = with_value(&base, "noise.gyro", &toml::Value::Float(-1.0)).unwrap_err();
    assert!(e.contains("noise.gyro"), "{e}");
    let e = with_value(&base, "noise.gyro", &toml::Value::String("x".into())).unwrap_err();
    assert!(e.contains("noise.gyro"), "{e}");
    let c = with_value(&base, "noise.imu.imu_bar1.gyro", &toml::Value::Float(0.3)).unwrap();
    assert_eq!(c.noise.imu["imu_bar1"].gyro, Some(0.3));

    let (toml_text, urdf) = texts();
    let truth = model(&toml_text, &urdf);
    let one = [walk_trial(&truth, 1)];
    let grid = settings(&base, &[]).unwrap();
    let e = tune(&truth, &one, &[None], &grid, 1, &|_, _| {}).unwrap_err();
    assert!(e.0.contains("two or more trials"), "{e}");
}

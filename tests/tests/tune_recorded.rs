//! The shipped pendulum configuration is what `dynamocap tune` chooses on the authors' three
//! pendulum trials with the grid its comments give: the file is the output of a procedure a
//! user can repeat, not a hand setting. (The KUKA grid takes 17 min; its command and result
//! are in the KUKA file and BENCHMARKS.md section 2.) The runner-up is about 1% behind
//! (measured 0.3288 against 0.3325 deg): a filter change may move the optimum, and then the
//! file is re-derived with the command, which is the procedure. Needs ../shared.

use dynamocap_codegen::load_model_dir;
use dynamocap_host::calibrate::imu_only;
use dynamocap_host::config::RunConfig;
use dynamocap_host::io::Trial;
use dynamocap_host::pipeline::first_sample_pose;
use dynamocap_host::tune::{settings, tune, GridAxis};
use dynamocap_tests::shared_dir;
use std::path::Path;

/// The grid of the `dynamocap tune` command in host-sim/configs/pendulum3.toml.
const GRID: [&str; 5] = [
    "process.qd=0",
    "noise.gyro=0.01,0.02,0.05,0.1,0.2",
    "noise.acc=0.03,0.1,0.3",
    "process.tau=0.3,0.5,1,2",
    "process.tau_accel=1,2,3,5,10",
];

#[test]
fn shipped_pendulum_noise_is_what_tune_chooses() {
    let Some(shared) = shared_dir("shipped_pendulum_noise_is_what_tune_chooses") else {
        return;
    };
    let dir = shared.join("data/pendulum3");
    let model = load_model_dir(&dir, Default::default()).expect("pendulum3 model");
    let shipped_path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../host-sim/configs/pendulum3.toml");
    let shipped = RunConfig::read(&shipped_path).expect("shipped pendulum configuration");
    let text = std::fs::read_to_string(&shipped_path).unwrap();
    for g in GRID {
        assert!(
            text.contains(&format!("--grid {g}")),
            "the file's command has --grid {g}"
        );
    }
    // tune's base: the shipped file (calibrate uses its IMU measurements only)
    let base = shipped.clone();
    let mut trials = Vec::new();
    let mut q0 = Vec::new();
    for n in [1, 3, 5] {
        let full = Trial::read(dir.join(format!("trial_{n}.csv"))).expect("trial");
        q0.push(first_sample_pose(&model, &full, &base));
        trials.push(imu_only(&full, &model.imu_names()).expect("IMU columns"));
    }
    let axes: Vec<GridAxis> = GRID.iter().map(|g| GridAxis::parse(g).unwrap()).collect();
    let grid = settings(&base, &axes).unwrap();
    assert_eq!(grid.len(), 300);
    let scores = tune(&model, &trials, &q0, &grid, 2, &|_, _| {}).expect("tune");
    let best = &scores[0];
    eprintln!("best {:?}: {:.4} deg", best.labels, best.score_deg);
    let value = |key: &str| -> f64 {
        let i = axes.iter().position(|a| a.key == key).unwrap();
        best.labels[i].parse().unwrap()
    };
    assert_eq!(value("process.qd"), shipped.process.qd);
    assert_eq!(value("noise.gyro"), shipped.noise.gyro);
    assert_eq!(value("noise.acc"), shipped.noise.acc);
    assert_eq!(value("process.tau"), shipped.process.tau);
    assert_eq!(value("process.tau_accel"), shipped.process.tau_accel);
    eprintln!(
        "runner-up {:?}: {:.4} deg",
        scores[1].labels, scores[1].score_deg
    );
}

//! Accelerometer-bias states (`estimate.acc_bias`): on a simulated pendulum walk (the filter's
//! own process model, no ../shared) whose accelerometers carry constant biases, the filter
//! recovers them (measured: within 0.01 m/s^2 of 0.14-0.50 m/s^2 biases), and the angles
//! are far better than without the states (0.29 / 0.16 deg against 1.41 / 1.63 deg mean).
//! Without biases in the data the states stay near zero but cost precision while a bias and
//! a tilt still trade (until the links have turned): 0.17 deg against 0.04 deg mean over the
//! trial, so they are a lever to measure per system, not a default.

use dynamocap_codegen::{load_model_dir, LoadedModel};
use dynamocap_host::config::RunConfig;
use dynamocap_host::io::Trial;
use dynamocap_host::pipeline::{run_trial, JointRmsd, RunOptions, RunOutput};
use dynamocap_host::simulate::{simulate_full, SimOptions};
use std::path::Path;

const GYRO_STD: f64 = 0.005;
const ACC_STD: f64 = 0.05;
const TORQUE_WALK_ACCEL: f64 = 0.5;

fn pendulum() -> LoadedModel {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/pendulum3");
    load_model_dir(&dir, Default::default()).expect("models/pendulum3")
}

fn options(seed: u64, acc_bias: f64) -> SimOptions {
    let mut o = SimOptions::own_model_walk(30.0, seed, GYRO_STD, ACC_STD, TORQUE_WALK_ACCEL);
    o.noise.acc_bias = acc_bias;
    o
}

fn config(opts: &SimOptions, acc_bias_states: bool) -> RunConfig {
    let mut cfg = opts.own_model_config();
    cfg.estimate.acc_bias = acc_bias_states;
    cfg.initial.acc_bias_std = 0.3;
    cfg.process.acc_bias = 1e-4;
    cfg
}

fn run(model: &LoadedModel, trial: &Trial, cfg: &RunConfig) -> RunOutput {
    run_trial(model, trial, cfg, &RunOptions::default()).expect("run")
}

fn mean_q_deg(model: &LoadedModel, trial: &Trial, out: &RunOutput) -> f64 {
    let r: Vec<JointRmsd> = dynamocap_host::score::RmsdSet::of(model, trial, out)
        .whole
        .unwrap();
    r.iter().map(|j| j.q_deg).sum::<f64>() / r.len() as f64
}

#[test]
fn accelerometer_biases_are_recovered_and_pay_where_the_data_have_them() {
    let model = pendulum();
    for seed in [1, 2] {
        let opts = options(seed, 0.2);
        let sim = simulate_full(&model, &opts).expect("simulate");
        let with = run(&model, &sim.trial, &config(&opts, true));
        let without = run(&model, &sim.trial, &config(&opts, false));
        assert!(without.acc_bias.is_empty());
        assert_eq!(with.acc_bias.len(), model.imus.len());
        for (k, (est, truth)) in with.acc_bias.iter().zip(&sim.report.imus).enumerate() {
            let err = est
                .iter()
                .zip(&truth.acc_bias)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt();
            let size = truth.acc_bias.iter().map(|b| b * b).sum::<f64>().sqrt();
            eprintln!(
                "seed {seed} {}: bias {:?} estimated {:?} (error {err:.3} of {size:.3} m/s^2)",
                truth.name, truth.acc_bias, est
            );
            assert!(
                err < 0.25 * size.max(0.1),
                "seed {seed} imu {k}: error {err:.3} m/s^2 of a {size:.3} bias"
            );
        }
        let (qw, qo) = (
            mean_q_deg(&model, &sim.trial, &with),
            mean_q_deg(&model, &sim.trial, &without),
        );
        eprintln!("seed {seed}: q RMSD mean {qw:.3} deg with the states, {qo:.3} without");
        assert!(qw < qo, "seed {seed}: {qw:.3} with, {qo:.3} without");
    }
    // no biases in the data: the states stay small, the angles pay a bounded price
    let opts = options(3, 0.0);
    let sim = simulate_full(&model, &opts).expect("simulate");
    let with = run(&model, &sim.trial, &config(&opts, true));
    let without = run(&model, &sim.trial, &config(&opts, false));
    for est in &with.acc_bias {
        let size = est.iter().map(|b| b * b).sum::<f64>().sqrt();
        assert!(size < 0.05, "{est:?} estimated from unbiased data");
    }
    let (qw, qo) = (
        mean_q_deg(&model, &sim.trial, &with),
        mean_q_deg(&model, &sim.trial, &without),
    );
    eprintln!("unbiased: q RMSD mean {qw:.3} deg with the states, {qo:.3} without");
    assert!(qw < 0.25, "{qw:.3} deg with the states ({qo:.3} without)");
}

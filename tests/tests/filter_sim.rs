//! The filter on simulated trials with exact truth (../shared/sim): accuracy bounds of the
//! estimator issue, NEES/NIS consistency, and f32 against f64.

use dynamocap_codegen::{load_model_dir, LoadedModel};
use dynamocap_host::config::RunConfig;
use dynamocap_host::io::Trial;
use dynamocap_host::pipeline::{rmsd, run_trial, Precision, RunOptions, RunOutput};
use dynamocap_host::workflow::derive_config::derive_config;
use dynamocap_tests::{chi2_mean_interval_at, effective_samples, read_json, shared_dir};
use std::path::Path;

/// Configuration for a simulated trial: derived from its IMU columns alone by the library's
/// documented procedure (`dynamocap_host::config::derive`, what `dynamocap config --trial`
/// prints): sensor noise from the readings, bias states when they show a bias, process noise
/// from the motion's spectrum (an integrated torque random walk: torque-rate states whose
/// rate follows an inertia-shaped jerk walk, the acceleration's change within a sample on the
/// torque, the jerk in the prediction step, no velocity noise). The derived noise must match
/// the simulation's (its meta file) within 5 %: step 1 of the procedure checked.
fn sim_config(model: &LoadedModel, trial: &Trial, meta: &serde_json::Value) -> RunConfig {
    let d = derive_config(model, &[("sim".into(), trial)]).expect("derived configuration");
    let noise = &meta["noise"];
    for (got, key) in [(d.cfg.noise.gyro, "gyro_std"), (d.cfg.noise.acc, "acc_std")] {
        let want = noise[key].as_f64().expect(key);
        assert!(
            (got / want - 1.0).abs() < 0.05,
            "derived {key} {got} against the simulation's {want}"
        );
    }
    d.cfg
}

struct Case {
    model: LoadedModel,
    trial: Trial,
    cfg: RunConfig,
}

fn load_case(shared: &Path, model_rel: &str, trial: &str) -> Case {
    let model = load_model_dir(&shared.join(model_rel), Default::default()).expect("model");
    let trial_path = shared.join("sim").join(trial);
    let meta = read_json(&trial_path.with_extension("meta.json"));
    let trial = Trial::read(&trial_path).expect("trial");
    let cfg = sim_config(&model, &trial, &meta);
    Case { model, trial, cfg }
}

fn torque_rms(trial: &Trial, joint: &str, t_from: f64) -> f64 {
    let tau = trial.column(&format!("{joint}.tau")).unwrap();
    let (mut s, mut n) = (0.0, 0);
    for (k, &t) in trial.t().iter().enumerate() {
        if t >= t_from {
            s += tau[k] * tau[k];
            n += 1;
        }
    }
    (s / n as f64).sqrt()
}

fn run(case: &Case, precision: Precision) -> RunOutput {
    run_trial(
        &case.model,
        &case.trial,
        &case.cfg,
        &RunOptions {
            precision,
            ..RunOptions::default()
        },
    )
    .expect("run")
}

/// The accuracy bounds of the estimator issue on one simulated trial.
fn check_bounds(case: &Case, out: &RunOutput, vertical_first_joint: bool) {
    let r = rmsd(&case.model, &case.trial, out, 1.0, None).expect("truth");
    for (j, jr) in r.iter().enumerate() {
        let q_bound = if vertical_first_joint && j == 0 {
            1.5
        } else {
            0.5
        };
        let tau_bound = (0.05 * torque_rms(&case.trial, &jr.joint, 1.0)).max(0.1);
        eprintln!(
            "{}: q {:.3} deg (bound {q_bound}), tau {:.4} N m (bound {tau_bound:.3})",
            jr.joint, jr.q_deg, jr.tau_nm
        );
        assert!(
            jr.q_deg < q_bound,
            "{}: q RMSD {:.3} deg >= {q_bound}",
            jr.joint,
            jr.q_deg
        );
        assert!(
            jr.tau_nm < tau_bound,
            "{}: tau RMSD {:.4} N m >= {tau_bound:.3}",
            jr.joint,
            jr.tau_nm
        );
    }
}

/// Consistency where the filter's model is not the truth: these trials come from an
/// independent simulator's computed-torque tracking of sums of sines, a deterministic motion
/// that no random walk describes exactly, with process noise from the documented procedure
/// (an upper estimate: it takes the highest frequency for every joint). The strict test, on
/// data from the filter's own process model, is `filter_consistency.rs`; here the filter must
/// not be far off. NEES per joint and state (q, qd, tau), the time average of the squared
/// normalized error, against the chi-square interval of its effective number of independent
/// samples (estimated from the series: the errors are strongly time-correlated), at a
/// family-wise 99% over the tested states (Bonferroni), with two tolerances for the model
/// mismatch: the lower end halved (the procedure's noise may make the filter pessimistic by up
/// to 2x in variance) and the upper end raised by 25% (the smooth torque is not a random
/// walk: measured, the KUKA's torques run 1.0-1.14). A state the measurements do not inform
/// (its standard deviation still above half its prior at the end, e.g. the angle of a vertical
/// first joint, which no IMU observes) is printed but not tested: its NEES only measures the
/// prior. Per measurement block the mean NIS (expectation 3) must lie within [1, 6] and the
/// median over the blocks within [1.5, 4.5] (measured: KUKA 2.4-3.2, test_arm3 1.3-1.7, the
/// slower arm's noise is the more overstated).
fn check_consistency(case: &Case, out: &RunOutput) {
    let n = case.model.dof();
    let prior = [
        case.cfg.initial.q_std,
        case.cfg.initial.qd_std,
        case.cfg.initial.tau_std,
    ];
    let e = &out.estimates;
    let rows: Vec<usize> = (0..e.t.len()).filter(|&k| e.t[k] >= 1.0).collect();
    let alpha = 0.01 / (3 * n) as f64;
    let mut tested = 0;
    let mut failures = Vec::new();
    for j in 0..n {
        let name = &case.model.joint_info[j].name;
        for (g, what) in ["q", "qd", "tau"].iter().enumerate() {
            let truth = case.trial.column(&format!("{name}.{what}")).unwrap();
            let (est, std) = match g {
                0 => (&e.q, &e.q_std),
                1 => (&e.qd, &e.qd_std),
                _ => (&e.tau, &e.tau_std),
            };
            let e: Vec<f64> = rows
                .iter()
                .map(|&k| (est[j][k] - truth[k]) / std[j][k])
                .collect();
            let nees = e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64;
            let n_eff = effective_samples(&e);
            let (lo, hi) = chi2_mean_interval_at(n_eff, alpha);
            let (lo, hi) = (lo / 2.0, hi * 1.25);
            let informed = std[j][*rows.last().unwrap()] < 0.5 * prior[g];
            eprintln!(
                "NEES {name}.{what}: {nees:.3} ({n_eff:.0} effective samples, tested interval [{lo:.2}, {hi:.2}]){}",
                if informed { "" } else { " - not informed by the data, not tested" }
            );
            if informed {
                if !(nees >= lo && nees <= hi) {
                    failures.push(format!(
                        "{name}.{what}: NEES {nees:.3} outside [{lo:.2}, {hi:.2}]"
                    ));
                }
                tested += 1;
            }
        }
    }
    assert!(tested >= 2 * n, "only {tested} states informed by the data");
    let mut all = Vec::new();
    for (name, used, nis) in &out.block_nis {
        if *used == 0 {
            continue;
        }
        eprintln!("NIS {name}: {nis:.3} over {used} steps (expect 3)");
        if !(*nis > 1.0 && *nis < 6.0) {
            failures.push(format!("{name}: mean NIS {nis:.3} outside [1, 6]"));
        }
        all.push(*nis);
    }
    all.sort_by(|a, b| a.total_cmp(b));
    let median = all[all.len() / 2];
    eprintln!("median block NIS {median:.3}");
    assert!(failures.is_empty(), "{}", failures.join("; "));
    assert!(
        median > 1.5 && median < 4.5,
        "median block NIS {median:.3} outside [1.5, 4.5]"
    );
}

/// The simulated track `trial` of the model in `model_rel`: within the bounds and consistent
/// in f64, and with `also_f32` within the bounds in f32 too.
fn sim_track(test: &str, model_rel: &str, trial: &str, vertical_first_joint: bool, also_f32: bool) {
    let Some(shared) = shared_dir(test) else {
        return;
    };
    let case = load_case(&shared, model_rel, trial);
    let out = run(&case, Precision::F64);
    check_bounds(&case, &out, vertical_first_joint);
    check_consistency(&case, &out);
    if also_f32 {
        let out32 = run(&case, Precision::F32);
        check_bounds(&case, &out32, vertical_first_joint);
    }
}

#[test]
fn kuka_sim_track_within_bounds_and_consistent() {
    sim_track(
        "kuka_sim_track",
        "data/kuka_iiwa7",
        "kuka_iiwa7_track.csv",
        true,
        true,
    );
}

#[test]
fn test_arm3_sim_track_within_bounds_and_consistent() {
    sim_track(
        "test_arm3_sim_track",
        "reference/test_arm3",
        "test_arm3_track.csv",
        false,
        false,
    );
}

#[test]
fn f32_matches_f64_on_real_kuka_trial() {
    let Some(shared) = shared_dir("f32_vs_f64_kuka_trial_1") else {
        return;
    };
    let model = load_model_dir(&shared.join("data/kuka_iiwa7"), Default::default()).unwrap();
    let trial = Trial::read(shared.join("data/kuka_iiwa7/trial_1.csv")).unwrap();
    let cfg = RunConfig::read(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../host-sim/configs/kuka_iiwa7.toml"),
    )
    .expect("shipped KUKA configuration");
    let opts = |precision| RunOptions {
        precision,
        ..RunOptions::default()
    };
    let a = run_trial(&model, &trial, &cfg, &opts(Precision::F64)).unwrap();
    let b = run_trial(&model, &trial, &cfg, &opts(Precision::F32)).unwrap();
    let n = model.dof();
    for j in 0..n {
        let mut s = 0.0;
        let (a, b) = (&a.estimates, &b.estimates);
        for k in 0..a.t.len() {
            s += (a.q[j][k] - b.q[j][k]).powi(2);
        }
        let rms_deg = (s / a.t.len() as f64).sqrt().to_degrees();
        eprintln!(
            "{}: f32 vs f64 {rms_deg:.5} deg RMS",
            model.joint_info[j].name
        );
        assert!(
            rms_deg < 0.05,
            "{}: f32 and f64 differ by {rms_deg:.4} deg RMS",
            model.joint_info[j].name
        );
    }
    assert_eq!(
        b.counters.recoveries, 0,
        "f32 run needed recoveries: {:?}",
        b.counters
    );
}

/// Gyroscope-bias estimation: on the simulated KUKA trial with constant gyro biases (up to
/// 0.025 rad/s), the derived configuration turns the bias states on (the probe run's biases
/// show them; on the trial without biases it leaves them off) and keeps the estimator issue's
/// bounds.
#[test]
fn kuka_sim_with_gyro_biases_within_bounds_with_derived_config() {
    let Some(shared) = shared_dir("kuka_sim_track_bias") else {
        return;
    };
    let case = load_case(&shared, "data/kuka_iiwa7", "kuka_iiwa7_track_bias.csv");
    assert!(
        case.cfg.estimate.gyro_bias,
        "the derivation turns the gyro-bias states on for the biased trial"
    );
    let clean = load_case(&shared, "data/kuka_iiwa7", "kuka_iiwa7_track.csv");
    assert!(
        !clean.cfg.estimate.gyro_bias,
        "and leaves them off without biases"
    );
    let out = run(&case, Precision::F64);
    check_bounds(&case, &out, true);
}

/// The rows of `trial` kept with gaps of 1 to 4 samples (a fixed pattern): irregular time
/// stamps that are exact (the readings are those at the stamped times).
fn irregular_rows(trial: &Trial) -> Trial {
    let mut keep = Vec::new();
    let (mut k, mut g) = (0, 0usize);
    while k < trial.len() {
        keep.push(k);
        g = (g * 7 + 3) % 11;
        k += 1 + g % 4;
    }
    let t: Vec<f64> = keep.iter().map(|&k| trial.t()[k]).collect();
    let cols = trial
        .columns()
        .iter()
        .zip(trial.data())
        .filter(|(n, _)| n.as_str() != "t")
        .map(|(n, d)| (n.clone(), keep.iter().map(|&k| d[k]).collect()))
        .collect();
    Trial::from_columns(t, cols).expect("subsampled trial")
}

/// The derivation at 50, 100, 200 and 1000 Hz and with irregular time stamps (a 400 Hz trial
/// with rows dropped in gaps of 1 to 4 samples, about 160 Hz): `models/arm6` simulated by the
/// library (computed-torque tracking, 8 s, white noise 0.005 rad/s and 0.05 m/s^2 with
/// quantization, a constant gyroscope bias per axis of sigma 0.01 rad/s). The derived noise is
/// the simulated one within 10 %, the bias states are on, and the run with the derived
/// configuration keeps the estimator issue's bounds (its first joint, a vertical yaw, 1.5
/// deg).
#[test]
fn derived_config_at_50_to_1000_hz_and_irregular_time_stamps() {
    use dynamocap_host::simulate::{simulate_full, Motion, NoiseModel, SimOptions};
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/arm6");
    let model = load_model_dir(&dir, Default::default()).expect("arm6");
    for (rate, irregular) in [
        (50.0, false),
        (100.0, false),
        (200.0, false),
        (1000.0, false),
        (400.0, true),
    ] {
        let noise = NoiseModel {
            gyro_bias: 0.01,
            gyro_lsb: 1e-4,
            acc_lsb: 1e-3,
            ..NoiseModel::white(0.005, 0.05, 0.0)
        };
        let sim = SimOptions {
            motion: Motion::Track,
            duration: 8.0,
            rate,
            seed: 4,
            noise,
            ..SimOptions::default()
        };
        let mut trial = simulate_full(&model, &sim).expect("simulate").trial;
        if irregular {
            trial = irregular_rows(&trial);
        }
        let what = format!("{rate} Hz{}", if irregular { " irregular" } else { "" });
        let d = derive_config(&model, &[(what.clone(), &trial)]).expect("derive");
        eprintln!("{what}: {}", d.steps.join("; "));
        let (g, a) = (d.cfg.noise.gyro, d.cfg.noise.acc);
        assert!((g / 0.005 - 1.0).abs() < 0.1, "{what}: gyro noise {g}");
        assert!((a / 0.05 - 1.0).abs() < 0.1, "{what}: acc noise {a}");
        assert!(d.cfg.estimate.gyro_bias, "{what}: bias states off");
        let case = Case {
            model: model.clone(),
            trial,
            cfg: d.cfg,
        };
        let out = run(&case, Precision::F64);
        check_bounds(&case, &out, true);
    }
}

/// A model the project has not tuned for: a hanging chain of seven joints
/// (`dynamocap_host::testing::chain_model`: 0.1 m, 0.2 kg rods, axes alternating x and y, an
/// IMU on every link), computed-torque tracking at 200 Hz for 10 s with the simulator's
/// consumer-MEMS gyroscope biases (sigma 0.01 rad/s per axis), white noise and quantization:
/// the derived configuration turns the bias states on and keeps the estimator issue's bounds.
#[test]
fn derived_config_on_a_seven_joint_chain_at_200_hz_with_gyro_biases() {
    use dynamocap_host::simulate::{simulate_full, Motion, NoiseModel, SimOptions};
    let model = dynamocap_host::testing::chain_model(7);
    let sim = SimOptions {
        motion: Motion::Track,
        duration: 10.0,
        rate: 200.0,
        seed: 9,
        amplitude: 0.5,
        noise: NoiseModel {
            gyro_bias: 0.01,
            gyro_lsb: 1e-4,
            acc_lsb: 1e-3,
            ..NoiseModel::white(0.005, 0.05, 0.0)
        },
        ..SimOptions::default()
    };
    let trial = simulate_full(&model, &sim).expect("simulate").trial;
    let d = derive_config(&model, &[("chain7".into(), &trial)]).expect("derive");
    eprintln!("chain7: {}", d.steps.join("; "));
    assert!(d.cfg.estimate.gyro_bias, "bias states off");
    let case = Case {
        model,
        trial,
        cfg: d.cfg,
    };
    let out = run(&case, Precision::F64);
    check_bounds(&case, &out, false);
}

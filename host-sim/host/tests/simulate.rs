//! Tests of `dynamocap simulate` (host-sim/src/simulate.rs): reproducibility, exactness of the
//! clean readings, every sensor error model, energy conservation of the passive swing, tracking,
//! option errors, and agreement with the independent simulator of `../shared/sim`.
//!
//! Most tests use a small model written inline; the `shared_*` tests need `../shared` (skipped
//! with a message when it is absent, a failure under `CI=true`).

use std::path::{Path, PathBuf};

use dynamocap_codegen::{load_from_text, load_model_dir, HostModel, LoadedModel};
use dynamocap_estimator::dynamics::kinematics::{positions, LinkState};
use dynamocap_estimator::DynamicsModel;
use dynamocap_host::io::Trial;
use dynamocap_host::simulate::{
    simulate, simulate_full, Motion, NoiseModel, SimError, SimOptions, SimOutput, SinesReference,
};

/// A two-link arm: a continuous shoulder and a limited elbow, both about y.
const ARM2_URDF: &str = include_str!("data/arm2.urdf");

const ARM2_TOML: &str = r#"
urdf = "model.urdf"
gravity = [0.0, 0.0, -9.81]

[[imu]]
name = "imu_u"
link = "upper"
xyz = [0.02, 0.03, -0.1]
rpy = [0.1, 0.2, 0.3]

[[imu]]
name = "imu_l"
link = "lower"
xyz = [0.0, -0.02, -0.2]
rpy = [-0.4, 0.0, 1.2]

[[marker]]
name = "m_l"
link = "lower"
xyz = [0.0, 0.0, -0.25]
"#;

const IMUS: [&str; 2] = ["imu_u", "imu_l"];
const FIELDS: [&str; 6] = ["gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z"];

fn arm2() -> LoadedModel {
    load_from_text(
        Path::new("inline/arm2"),
        ARM2_TOML,
        ARM2_URDF,
        Default::default(),
    )
    .expect("inline model loads")
}

fn clean_opts(motion: Motion, duration: f64) -> SimOptions {
    SimOptions {
        motion,
        duration,
        rate: 100.0,
        noise: NoiseModel::none(),
        ..SimOptions::default()
    }
}

/// The two-link arm of [`arm2`] with `motion` for `duration` s at 100 Hz, seed `seed` and
/// sensor errors `noise`.
fn simulate_noisy(motion: Motion, duration: f64, seed: u64, noise: NoiseModel) -> SimOutput {
    let opts = SimOptions {
        seed,
        noise,
        ..clean_opts(motion, duration)
    };
    simulate_full(&arm2(), &opts).unwrap()
}

fn col<'a>(t: &'a Trial, name: &str) -> &'a [f64] {
    t.column(name)
        .unwrap_or_else(|| panic!("column {name} missing"))
}

fn std_dev(x: &[f64]) -> f64 {
    let m = x.iter().sum::<f64>() / x.len() as f64;
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}

fn shared_dir() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared");
    if d.is_dir() {
        Some(d)
    } else if std::env::var("CI").as_deref() == Ok("true") {
        panic!(
            "../shared not found at {} (required under CI=true)",
            d.display()
        );
    } else {
        println!("SKIPPED: ../shared not found");
        None
    }
}

/// Re-evaluates `sensors()` from the truth columns of a trial, row by row.
fn predicted(model: &LoadedModel, trial: &Trial) -> Vec<Vec<f64>> {
    let mut host = HostModel::<f64>::from_loaded(model);
    let names = model.joint_names();
    let n = names.len();
    let get = |f: &str| -> Vec<&[f64]> {
        names
            .iter()
            .map(|j| col(trial, &format!("{j}.{f}")))
            .collect()
    };
    let (q, qd, qdd) = (get("q"), get("qd"), get("qdd"));
    let mut out = Vec::with_capacity(trial.len());
    for k in 0..trial.len() {
        let row = |c: &Vec<&[f64]>| (0..n).map(|i| c[i][k]).collect::<Vec<f64>>();
        let mut y = vec![0.0; host.sensor_len()];
        host.sensors(&row(&q), &row(&qd), &row(&qdd), &mut y)
            .unwrap();
        out.push(y);
    }
    out
}

fn sensor_columns(model: &LoadedModel) -> Vec<String> {
    let mut c = Vec::new();
    for s in model.imu_names() {
        for f in FIELDS {
            c.push(format!("{s}.{f}"));
        }
    }
    for m in model.marker_names() {
        for f in ["x", "y", "z"] {
            c.push(format!("{m}.{f}"));
        }
    }
    c
}

fn assert_bit_identical(a: &Trial, b: &Trial) {
    assert_eq!(a.columns(), b.columns());
    assert_eq!(a.t(), b.t());
    for (name, (x, y)) in a.columns().iter().zip(a.data().iter().zip(b.data())) {
        assert!(
            x.iter().zip(y).all(|(u, v)| u.to_bits() == v.to_bits()),
            "column {name} differs"
        );
    }
}

fn noisy_everything() -> NoiseModel {
    NoiseModel {
        drop_rate: 0.05,
        jitter: 0.001,
        ..NoiseModel::default()
    }
}

// ---------------------------------------------------------------------------------------------

#[test]
fn reproducible_per_seed_and_through_csv() {
    let model = arm2();
    for motion in [Motion::Sines, Motion::Track, Motion::Release] {
        let opts = SimOptions {
            motion,
            duration: 3.0,
            seed: 42,
            noise: noisy_everything(),
            ..SimOptions::default()
        };
        let a = simulate_full(&model, &opts).unwrap();
        let b = simulate_full(&model, &opts).unwrap();
        assert_bit_identical(&a.trial, &b.trial);
        assert_eq!(a.report, b.report);

        let other = simulate(
            &model,
            &SimOptions {
                seed: 43,
                ..opts.clone()
            },
        )
        .unwrap();
        assert_ne!(
            col(&a.trial, "imu_u.gyr_x")[5].to_bits(),
            col(&other, "imu_u.gyr_x")[5].to_bits(),
            "{motion}: another seed must give other noise"
        );

        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("trial.csv");
        a.trial.write_csv(&p).unwrap();
        let back = Trial::read(&p).unwrap();
        assert_bit_identical(&a.trial, &back);
    }
}

#[test]
fn streams_are_independent_of_other_settings() {
    // Turning drops on must not change the noise of the samples that are kept, and the
    // motion of a seed must not depend on the noise options.
    let model = arm2();
    let base = SimOptions {
        duration: 5.0,
        seed: 9,
        ..SimOptions::default()
    };
    let a = simulate(&model, &base).unwrap();
    let mut with_drops = base.clone();
    with_drops.noise.drop_rate = 0.2;
    let b = simulate(&model, &with_drops).unwrap();
    let clean = simulate(
        &model,
        &SimOptions {
            noise: NoiseModel::none(),
            ..base.clone()
        },
    )
    .unwrap();
    for name in ["imu_l.acc_y", "imu_u.gyr_z"] {
        let (x, y) = (col(&a, name), col(&b, name));
        let kept = x.iter().zip(y).filter(|(_, v)| !v.is_nan()).count();
        assert!(kept > 300 && kept < 480);
        assert!(x
            .iter()
            .zip(y)
            .all(|(u, v)| v.is_nan() || u.to_bits() == v.to_bits()));
    }
    assert_eq!(col(&a, "elbow.q"), col(&clean, "elbow.q"));
}

#[test]
fn zero_noise_readings_equal_sensors_of_truth() {
    let model = arm2();
    for motion in [Motion::Sines, Motion::Track, Motion::Release] {
        let out = simulate_full(&model, &clean_opts(motion, 4.0)).unwrap();
        assert_eq!(out.report.clean_check_max_err, 0.0);
        let pred = predicted(&model, &out.trial);
        for (c, name) in sensor_columns(&model).iter().enumerate() {
            let v = col(&out.trial, name);
            let w = col(&out.clean, name);
            for k in 0..out.trial.len() {
                assert_eq!(
                    v[k].to_bits(),
                    pred[k][c].to_bits(),
                    "{motion} {name} row {k}"
                );
                assert_eq!(v[k].to_bits(), w[k].to_bits());
            }
        }
        assert_eq!(out.trial.t(), out.clean.t());
        assert!(!out.trial.has_column("t_true"));
        assert_eq!(out.trial.total_nan_count(), 0);
    }
}

#[test]
fn layout_and_names() {
    let model = arm2();
    let out = simulate_full(&model, &clean_opts(Motion::Release, 2.0)).unwrap();
    let t = &out.trial;
    assert_eq!(t.len(), 201);
    assert_eq!(t.t()[200], 2.0);
    assert_eq!(t.imu_names(), vec!["imu_u", "imu_l"]);
    assert_eq!(t.marker_names(), vec!["m_l"]);
    assert_eq!(t.joint_names(), vec!["shoulder", "elbow"]);
    for j in ["shoulder", "elbow"] {
        let truth = t.joint_truth(j).unwrap().unwrap();
        assert!(truth.qdd.is_some());
    }
    assert!(t.has_column("free_swing"));
    let json = out.report.to_json();
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["motion"], "release");
    assert_eq!(v["imus"][1]["name"], "imu_l");
    // sines and track have no free_swing column
    let s = simulate(&model, &clean_opts(Motion::Sines, 1.0)).unwrap();
    assert!(!s.has_column("free_swing"));
}

#[test]
fn white_noise_statistics() {
    let model = arm2();
    let out = simulate_noisy(Motion::Sines, 300.0, 5, NoiseModel::white(0.01, 0.1, 0.002));
    for name in sensor_columns(&model) {
        let want = if name.contains(".gyr_") {
            0.01
        } else if name.contains(".acc_") {
            0.1
        } else {
            0.002
        };
        let d: Vec<f64> = col(&out.trial, &name)
            .iter()
            .zip(col(&out.clean, &name))
            .map(|(a, b)| a - b)
            .collect();
        let s = std_dev(&d);
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        assert!(
            (s / want - 1.0).abs() < 0.1,
            "{name}: std {s}, configured {want}"
        );
        assert!(mean.abs() < 0.05 * want, "{name}: mean {mean}");
    }
    // Different axes and sensors are uncorrelated.
    let dx: Vec<f64> = col(&out.trial, "imu_u.gyr_x")
        .iter()
        .zip(col(&out.clean, "imu_u.gyr_x"))
        .map(|(a, b)| a - b)
        .collect();
    let dy: Vec<f64> = col(&out.trial, "imu_l.gyr_x")
        .iter()
        .zip(col(&out.clean, "imu_l.gyr_x"))
        .map(|(a, b)| a - b)
        .collect();
    let corr = dx.iter().zip(&dy).map(|(a, b)| a * b).sum::<f64>() / (dx.len() as f64 * 1e-4);
    assert!(corr.abs() < 0.05, "correlation {corr}");
}

#[test]
fn constant_bias_equals_report() {
    let noise = NoiseModel {
        gyro_bias: 0.02,
        acc_bias: 0.1,
        ..NoiseModel::none()
    };
    let out = simulate_noisy(Motion::Sines, 2.0, 11, noise);
    let mut drawn = Vec::new();
    assert_eq!(out.report.imus.len(), IMUS.len());
    for (imu, r) in IMUS.iter().zip(&out.report.imus) {
        assert_eq!(r.name, *imu);
        for (f, field) in FIELDS.iter().enumerate() {
            let b = if f < 3 {
                r.gyro_bias[f]
            } else {
                r.acc_bias[f - 3]
            };
            drawn.push(b);
            let name = format!("{imu}.{field}");
            for (a, c) in col(&out.trial, &name).iter().zip(col(&out.clean, &name)) {
                assert!((a - c - b).abs() < 1e-12, "{name}: {a} - {c} != {b}");
            }
        }
        assert_eq!(r.gyro_bias, r.gyro_bias_final);
    }
    assert!(drawn.iter().all(|b| *b != 0.0 && b.abs() < 0.5));
}

#[test]
fn bias_random_walk_increments() {
    let walk = 0.01;
    let noise = NoiseModel {
        gyro_bias_walk: walk,
        ..NoiseModel::none()
    };
    let out = simulate_noisy(Motion::Sines, 200.0, 2, noise);
    let d: Vec<f64> = col(&out.trial, "imu_l.gyr_y")
        .iter()
        .zip(col(&out.clean, "imu_l.gyr_y"))
        .map(|(a, b)| a - b)
        .collect();
    assert!(d[0].abs() < 1e-15, "the walk starts at 0");
    let inc: Vec<f64> = d.windows(2).map(|w| w[1] - w[0]).collect();
    let want = walk * (0.01f64).sqrt();
    let s = std_dev(&inc);
    assert!(
        (s / want - 1.0).abs() < 0.1,
        "increment std {s}, want {want}"
    );
    let last = *d.last().unwrap();
    assert!((last - out.report.imus[1].gyro_bias_final[1]).abs() < 1e-12);
    // accelerometer untouched
    assert_eq!(
        col(&out.trial, "imu_l.acc_x"),
        col(&out.clean, "imu_l.acc_x")
    );
}

#[test]
fn scale_and_misalignment_match_reported_matrices() {
    let noise = NoiseModel {
        scale_error: 0.02,
        misalignment: 0.01,
        ..NoiseModel::none()
    };
    let out = simulate_noisy(Motion::Track, 2.0, 4, noise);
    assert_eq!(out.report.imus.len(), IMUS.len());
    for (imu, r) in IMUS.iter().zip(&out.report.imus) {
        for (tri, m) in [(0usize, r.gyro_matrix), (3, r.acc_matrix)] {
            let c: Vec<&[f64]> = (0..3)
                .map(|a| col(&out.clean, &format!("{imu}.{}", FIELDS[tri + a])))
                .collect();
            for a in 0..3 {
                let y = col(&out.trial, &format!("{imu}.{}", FIELDS[tri + a]));
                for k in 0..y.len() {
                    let want = m[a][0] * c[0][k] + m[a][1] * c[1][k] + m[a][2] * c[2][k];
                    assert!((y[k] - want).abs() < 1e-12);
                }
            }
            let off = m[0][1].abs() + m[1][2].abs() + m[2][0].abs();
            assert!(off > 0.0 && off < 0.2);
        }
        for a in 0..3 {
            assert!((r.gyro_matrix[a][a] - 1.0 - r.gyro_scale[a]).abs() < 1e-15);
        }
    }
}

#[test]
fn quantization_steps() {
    let noise = NoiseModel {
        gyro_lsb: 0.01,
        acc_lsb: 0.05,
        gyro_noise: 0.003,
        ..NoiseModel::none()
    };
    let out = simulate_noisy(Motion::Sines, 5.0, 0, noise);
    for imu in IMUS {
        for (f, lsb) in [("gyr_x", 0.01), ("acc_z", 0.05)] {
            let name = format!("{imu}.{f}");
            for (y, c) in col(&out.trial, &name).iter().zip(col(&out.clean, &name)) {
                let steps = y / lsb;
                assert!(
                    (steps - steps.round()).abs() < 1e-6,
                    "{name}: {y} not a multiple of {lsb}"
                );
                if f == "acc_z" {
                    assert!((y - c).abs() <= 0.5 * lsb + 1e-12);
                }
            }
        }
    }
}

#[test]
fn saturation_clips_at_the_range() {
    let model = arm2();
    let (gr, ar) = (0.5, 10.0);
    let opts = SimOptions {
        noise: NoiseModel {
            gyro_range: gr,
            acc_range: ar,
            ..NoiseModel::none()
        },
        amplitude: 1.5,
        ..clean_opts(Motion::Sines, 10.0)
    };
    let out = simulate_full(&model, &opts).unwrap();
    let mut clipped = (0, 0);
    for imu in IMUS {
        for f in FIELDS {
            let range = if f.starts_with("gyr") { gr } else { ar };
            let name = format!("{imu}.{f}");
            for (y, c) in col(&out.trial, &name).iter().zip(col(&out.clean, &name)) {
                assert!(y.abs() <= range, "{name}: {y} beyond +-{range}");
                if c.abs() > range {
                    assert_eq!(*y, range.copysign(*c));
                    if f.starts_with("gyr") {
                        clipped.0 += 1
                    } else {
                        clipped.1 += 1
                    }
                } else {
                    assert_eq!(y, c);
                }
            }
        }
    }
    assert!(
        clipped.0 > 0 && clipped.1 > 0,
        "the motion must exceed both ranges: {clipped:?}"
    );
    let reported: usize = out.report.imus.iter().map(|r| r.gyro_saturated).sum();
    assert_eq!(reported, clipped.0);
    assert!(out.report.warnings.iter().any(|w| w.contains("saturated")));
}

#[test]
fn dropped_samples_are_nan_blocks_at_the_rate() {
    let rate = 0.1;
    let noise = NoiseModel {
        drop_rate: rate,
        ..NoiseModel::default()
    };
    let out = simulate_noisy(Motion::Sines, 100.0, 8, noise);
    let n = out.trial.len();
    let mut patterns = Vec::new();
    for (s, imu) in IMUS.iter().enumerate() {
        let cols: Vec<&[f64]> = FIELDS
            .iter()
            .map(|f| col(&out.trial, &format!("{imu}.{f}")))
            .collect();
        let mut dropped = Vec::new();
        for k in 0..n {
            let nan = cols.iter().filter(|c| c[k].is_nan()).count();
            assert!(nan == 0 || nan == 6, "{imu} row {k}: partial block");
            dropped.push(nan == 6);
        }
        let count = dropped.iter().filter(|d| **d).count();
        let frac = count as f64 / n as f64;
        assert!((frac - rate).abs() < 0.01, "{imu}: dropped fraction {frac}");
        assert_eq!(out.report.imus[s].dropped, count);
        patterns.push(dropped);
    }
    assert_ne!(patterns[0], patterns[1], "IMUs drop independently");
    for name in ["m_l.x", "elbow.q", "shoulder.tau"] {
        assert_eq!(out.trial.nan_count(name), Some(0));
    }
    assert_eq!(out.clean.total_nan_count(), 0);
}

#[test]
fn jittered_timestamps_stay_increasing() {
    for (jitter, check_std) in [(0.001, true), (0.05, false)] {
        let noise = NoiseModel {
            jitter,
            ..NoiseModel::none()
        };
        let out = simulate_noisy(Motion::Sines, 60.0, 3, noise);
        let t = out.trial.t();
        assert!(
            t.windows(2).all(|w| w[1] > w[0]),
            "jitter {jitter}: time not increasing"
        );
        assert!(out.trial.check_time().is_empty());
        let truth = col(&out.trial, "t_true");
        assert_eq!(truth, out.clean.t());
        let d: Vec<f64> = t.iter().zip(truth).map(|(a, b)| a - b).collect();
        assert!(d.iter().all(|e| e.abs() <= 0.45 * 0.01 + 1e-15));
        if check_std {
            let s = std_dev(&d);
            assert!((s / jitter - 1.0).abs() < 0.1, "jitter std {s}");
        }
        // readings are taken at the true times: identical to the clean trial
        assert_eq!(
            col(&out.trial, "imu_u.gyr_x"),
            col(&out.clean, "imu_u.gyr_x")
        );
    }
}

/// Total mechanical energy from the model (independent of the simulator's own bookkeeping).
fn total_energy(model: &LoadedModel, q: &[f64], qd: &[f64]) -> f64 {
    let n = q.len();
    let mut host = HostModel::<f64>::from_loaded(model);
    let mut m = vec![0.0; n * n];
    host.mass_matrix(q, &mut m).unwrap();
    let mut e = 0.0;
    for r in 0..n {
        for c in 0..n {
            e += 0.5 * qd[r] * m[r * n + c] * qd[c];
        }
    }
    let mut links = vec![LinkState::<f64>::new(); n];
    positions(&model.multibody(), q, &mut links);
    for (j, l) in model.joints.iter().zip(&links) {
        let com = l.p_world + l.rot_world.mul_vec(&j.com);
        e -= j.mass * (0..3).map(|a| model.gravity[a] * com.0[a]).sum::<f64>();
    }
    e
}

fn joint_rows(model: &LoadedModel, t: &Trial, field: &str) -> Vec<Vec<f64>> {
    let cols: Vec<&[f64]> = model
        .joint_names()
        .iter()
        .map(|j| col(t, &format!("{j}.{field}")))
        .collect();
    (0..t.len())
        .map(|k| cols.iter().map(|c| c[k]).collect())
        .collect()
}

#[test]
fn release_conserves_energy_without_damping() {
    let model = arm2();
    let opts = SimOptions {
        release_pose: Some(vec![1.2, -0.9]),
        hold: 1.0,
        ..clean_opts(Motion::Release, 11.0)
    };
    let out = simulate_full(&model, &opts).unwrap();
    let tr = &out.trial;
    let free = col(tr, "free_swing");
    let (q, qd) = (joint_rows(&model, tr, "q"), joint_rows(&model, tr, "qd"));
    let mut e0 = None;
    let (mut drift, mut kin_max) = (0.0f64, 0.0f64);
    for k in 0..tr.len() {
        let t = tr.t()[k];
        if t < 1.0 - 1e-9 {
            // static hold
            assert_eq!(free[k], 0.0);
            assert_eq!(q[k], vec![1.2, -0.9]);
            assert_eq!(qd[k], vec![0.0, 0.0]);
            for imu in IMUS {
                assert_eq!(col(tr, &format!("{imu}.gyr_x"))[k], 0.0);
                let f: f64 = ["acc_x", "acc_y", "acc_z"]
                    .iter()
                    .map(|a| col(tr, &format!("{imu}.{a}"))[k].powi(2))
                    .sum::<f64>()
                    .sqrt();
                assert!(
                    (f - 9.81).abs() < 1e-9,
                    "static accelerometer reads |g|: {f}"
                );
            }
            continue;
        }
        assert_eq!(free[k], 1.0);
        assert_eq!(col(tr, "elbow.tau")[k], 0.0);
        let e = total_energy(&model, &q[k], &qd[k]);
        let e0 = *e0.get_or_insert(e);
        drift = drift.max((e - e0).abs());
        let mut host = HostModel::<f64>::from_loaded(&model);
        let mut m = vec![0.0; 4];
        host.mass_matrix(&q[k], &mut m).unwrap();
        let kin = 0.5
            * (0..2)
                .map(|r| {
                    (0..2)
                        .map(|c| qd[k][r] * m[r * 2 + c] * qd[k][c])
                        .sum::<f64>()
                })
                .sum::<f64>();
        kin_max = kin_max.max(kin);
    }
    let rel = drift / kin_max;
    assert!(kin_max > 1.0, "the arm must swing: max kinetic {kin_max} J");
    assert!(rel < 1e-6, "relative energy drift {rel:e} over 10 s");
    let rep = out.report.energy.as_ref().unwrap();
    assert!(rep.rel_drift < 1e-6);
    assert!((rep.rel_drift - rel).abs() < 1e-9);
    assert_eq!(out.report.release_time, Some(1.0));
    // (the elbow may swing past its URDF limits: a warning, not an energy problem)
    assert!(
        !out.report.warnings.iter().any(|w| w.contains("energy")),
        "{:?}",
        out.report.warnings
    );
}

#[test]
fn release_matches_half_step_run_and_damping_dissipates() {
    let model = arm2();
    let opts = SimOptions {
        release_pose: Some(vec![0.7, 1.1]),
        hold: 0.5,
        ..clean_opts(Motion::Release, 5.0)
    };
    let a = simulate(&model, &opts).unwrap();
    let b = simulate(
        &model,
        &SimOptions {
            sim_rate: Some(2000.0),
            ..opts.clone()
        },
    )
    .unwrap();
    let (qa, qb) = (joint_rows(&model, &a, "q"), joint_rows(&model, &b, "q"));
    let max = qa
        .iter()
        .zip(&qb)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(u, v)| (u - v).abs()))
        .fold(0.0, f64::max);
    assert!(max < 1e-7, "1 kHz vs 2 kHz RK4 differ by {max} rad");
    assert!(max > 0.0);

    let damped = simulate_full(
        &model,
        &SimOptions {
            damping: 0.05,
            ..opts.clone()
        },
    )
    .unwrap();
    let tr = &damped.trial;
    let (q, qd) = (joint_rows(&model, tr, "q"), joint_rows(&model, tr, "qd"));
    let free = col(tr, "free_swing");
    let e: Vec<f64> = (0..tr.len())
        .filter(|k| free[*k] == 1.0)
        .map(|k| total_energy(&model, &q[k], &qd[k]))
        .collect();
    assert!(
        e.windows(2).all(|w| w[1] <= w[0] + 1e-9),
        "damped energy must not grow"
    );
    assert!(e[0] - e[e.len() - 1] > 0.01);
    // the truth tau stays 0 (damping is not in tau)
    assert!(col(tr, "shoulder.tau")[60..].iter().all(|v| *v == 0.0));
}

#[test]
fn track_follows_the_reference() {
    let model = arm2();
    let out = simulate_full(&model, &clean_opts(Motion::Track, 10.0)).unwrap();
    let r = out.report.reference.clone().unwrap();
    let q = joint_rows(&model, &out.trial, "q");
    let (mut qr, mut qdr, mut qddr) = (vec![0.0; 2], vec![0.0; 2], vec![0.0; 2]);
    let mut worst = 0.0f64;
    for (k, t) in out.trial.t().iter().enumerate() {
        r.eval(*t, &mut qr, &mut qdr, &mut qddr);
        for i in 0..2 {
            worst = worst.max((q[k][i] - qr[i]).abs());
        }
    }
    assert!(worst < 1e-3, "tracking error {worst} rad");
    let emax = out.report.tracking_error_max.clone().unwrap();
    assert!(emax.iter().all(|e| *e < 1e-3));
    let span = out.report.ranges.q_max[0] - out.report.ranges.q_min[0];
    assert!(span > 0.5, "the reference moves: span {span}");
    assert_eq!(out.report.gains.map(|g| g.0.round()), Some(158.0));
    // the motion of sines and track with the same seed follows the same reference
    let s = simulate_full(&model, &clean_opts(Motion::Sines, 10.0)).unwrap();
    assert_eq!(s.report.reference, out.report.reference);
    let qs = joint_rows(&model, &s.trial, "q");
    let diff = qs
        .iter()
        .zip(&q)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(u, v)| (u - v).abs()))
        .fold(0.0, f64::max);
    assert!(diff < 1e-3);
}

#[test]
fn sines_truth_is_consistent() {
    // tau is the inverse dynamics of (q, qd, qdd), and qdd the derivative of qd.
    let model = arm2();
    let out = simulate_full(
        &model,
        &SimOptions {
            rate: 1000.0,
            ..clean_opts(Motion::Sines, 3.0)
        },
    )
    .unwrap();
    let tr = &out.trial;
    let (q, qd, qdd, tau) = (
        joint_rows(&model, tr, "q"),
        joint_rows(&model, tr, "qd"),
        joint_rows(&model, tr, "qdd"),
        joint_rows(&model, tr, "tau"),
    );
    let mut host = HostModel::<f64>::from_loaded(&model);
    let mut id = vec![0.0; 2];
    for k in 1..tr.len() - 1 {
        host.inverse_dynamics(&q[k], &qd[k], &qdd[k], &mut id)
            .unwrap();
        assert_eq!(id, tau[k]);
        for i in 0..2 {
            let fd = (qd[k + 1][i] - qd[k - 1][i]) / 0.002;
            assert!((fd - qdd[k][i]).abs() < 1e-3 * (1.0 + qdd[k][i].abs()));
        }
    }
    // elbow stays within 90 % of its limits
    assert!(
        out.report.ranges.q_max[1] <= 1.8 + 1e-12 && out.report.ranges.q_min[1] >= -1.8 - 1e-12
    );
}

#[test]
fn bad_options_are_errors() {
    let model = arm2();
    let ok = clean_opts(Motion::Release, 1.0);
    let cases: Vec<(SimOptions, &str)> = vec![
        (
            SimOptions {
                duration: 0.0,
                ..ok.clone()
            },
            "--duration",
        ),
        (
            SimOptions {
                duration: f64::NAN,
                ..ok.clone()
            },
            "--duration",
        ),
        (
            SimOptions {
                rate: -5.0,
                ..ok.clone()
            },
            "--rate",
        ),
        (
            SimOptions {
                sim_rate: Some(1050.0),
                ..ok.clone()
            },
            "integer multiple",
        ),
        (
            SimOptions {
                sim_rate: Some(50.0),
                ..ok.clone()
            },
            "integer multiple",
        ),
        (
            SimOptions {
                release_pose: Some(vec![0.0, 2.5]),
                ..ok.clone()
            },
            "outside its limits",
        ),
        (
            SimOptions {
                release_pose: Some(vec![0.0]),
                ..ok.clone()
            },
            "2 joints",
        ),
        (
            SimOptions {
                release_pose: Some(vec![0.0, f64::INFINITY]),
                ..ok.clone()
            },
            "not finite",
        ),
        (
            SimOptions {
                hold: -1.0,
                ..ok.clone()
            },
            "--hold",
        ),
        (
            SimOptions {
                damping: -0.1,
                ..ok.clone()
            },
            "--damping",
        ),
        (
            SimOptions {
                noise: NoiseModel {
                    gyro_noise: -1.0,
                    ..NoiseModel::none()
                },
                ..ok.clone()
            },
            "--gyro-noise",
        ),
        (
            SimOptions {
                noise: NoiseModel {
                    drop_rate: 1.5,
                    ..NoiseModel::none()
                },
                ..ok.clone()
            },
            "--drop-rate",
        ),
        (
            SimOptions {
                duration: 1e9,
                ..ok.clone()
            },
            "samples",
        ),
        (
            SimOptions {
                motion: Motion::Sines,
                freq_min: 0.0,
                ..ok.clone()
            },
            "--freq-min",
        ),
        (
            SimOptions {
                motion: Motion::Sines,
                freq_max: 60.0,
                ..ok.clone()
            },
            "Nyquist",
        ),
        (
            SimOptions {
                motion: Motion::Sines,
                components: 0,
                ..ok.clone()
            },
            "--components",
        ),
        (
            SimOptions {
                motion: Motion::Track,
                track_bandwidth: 500.0,
                ..ok.clone()
            },
            "--track-bandwidth",
        ),
        (
            SimOptions {
                motion: Motion::Sines,
                reference: Some(SinesReference {
                    center: vec![0.0],
                    amp: vec![vec![]],
                    freq_hz: vec![vec![]],
                    phase: vec![vec![]],
                }),
                ..ok.clone()
            },
            "one row per joint",
        ),
    ];
    for (opts, want) in cases {
        let e = simulate(&model, &opts).expect_err(want);
        let msg = e.to_string();
        assert!(
            msg.contains(want),
            "message {msg:?} should mention {want:?}"
        );
    }
    // a model without IMUs
    let no_imu = load_from_text(
        Path::new("inline/noimu"),
        "urdf = \"m.urdf\"\ngravity = [0.0, 0.0, -9.81]\n",
        ARM2_URDF,
        Default::default(),
    )
    .unwrap();
    let e = simulate(&no_imu, &ok).unwrap_err();
    assert!(matches!(e, SimError::NoImus { .. }));
    assert!(e.to_string().contains("no IMU"));
}

// ---- against the independent simulator of ../shared/sim ------------------------------------

fn read_meta(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn vec_f64(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn shared_pendulum3_release_matches_independent_simulator() {
    let Some(shared) = shared_dir() else { return };
    let model = load_model_dir(&shared.join("data/pendulum3"), Default::default()).unwrap();
    let meta = read_meta(&shared.join("sim/pendulum3_release.meta.json"));
    let reference = Trial::read(shared.join("sim/pendulum3_release_clean.csv")).unwrap();
    let opts = SimOptions {
        motion: Motion::Release,
        duration: meta["duration_s"].as_f64().unwrap(),
        rate: meta["out_rate_hz"].as_f64().unwrap(),
        sim_rate: Some(meta["sim_rate_hz"].as_f64().unwrap()),
        release_pose: Some(vec_f64(&meta["q0"])),
        hold: 0.0,
        damping: vec_f64(&meta["damping_Nms_per_rad"])[0],
        noise: NoiseModel::none(),
        ..SimOptions::default()
    };
    let out = simulate_full(&model, &opts).unwrap();
    assert_eq!(out.trial.len(), reference.len());
    // A triple pendulum is chaotic: compare the first 3 s closely, the rest loosely.
    let mut worst_q = 0.0f64;
    for j in model.joint_names() {
        let (a, b) = (
            col(&out.trial, &format!("{j}.q")),
            col(&reference, &format!("{j}.q")),
        );
        for k in 0..a.len() {
            if reference.t()[k] <= 3.0 {
                worst_q = worst_q.max((a[k] - b[k]).abs());
            }
        }
    }
    assert!(
        worst_q < 1e-6,
        "q differs from ../shared/sim by {worst_q} rad in the first 3 s"
    );
    let mut worst_y = 0.0f64;
    for name in sensor_columns(&model) {
        if let Some(b) = reference.column(&name) {
            let a = col(&out.trial, &name);
            for k in 0..a.len() {
                if reference.t()[k] <= 3.0 {
                    worst_y = worst_y.max((a[k] - b[k]).abs());
                }
            }
        }
    }
    assert!(worst_y < 1e-4, "clean sensors differ by {worst_y}");
    println!(
        "pendulum3 release vs ../shared/sim (0-3 s): q {worst_q:.2e} rad, sensors {worst_y:.2e}"
    );
}

#[test]
fn shared_test_arm3_track_matches_independent_simulator() {
    let Some(shared) = shared_dir() else { return };
    let model = load_model_dir(&shared.join("reference/test_arm3"), Default::default()).unwrap();
    let meta = read_meta(&shared.join("sim/test_arm3_track.meta.json"));
    let reference = Trial::read(shared.join("sim/test_arm3_track_clean.csv")).unwrap();
    let tq = &meta["torque"];
    let n = model.dof();
    let amp = vec_f64(&tq["amp"]);
    let freqs: Vec<Vec<f64>> = tq["freqs_hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(vec_f64)
        .collect();
    let phases: Vec<Vec<f64>> = tq["phases_rad"]
        .as_array()
        .unwrap()
        .iter()
        .map(vec_f64)
        .collect();
    let r = SinesReference {
        center: vec_f64(&tq["track"]["center"]),
        amp: (0..n).map(|i| vec![amp[i]; freqs[i].len()]).collect(),
        freq_hz: freqs,
        phase: phases,
    };
    let kp = tq["track"]["Kp"].as_f64().unwrap();
    let bandwidth = kp.sqrt() / (2.0 * std::f64::consts::PI);
    let run = |sim_rate: f64| {
        let opts = SimOptions {
            motion: Motion::Track,
            duration: meta["duration_s"].as_f64().unwrap(),
            rate: meta["out_rate_hz"].as_f64().unwrap(),
            sim_rate: Some(sim_rate),
            reference: Some(r.clone()),
            track_bandwidth: bandwidth,
            noise: NoiseModel::none(),
            ..SimOptions::default()
        };
        let out = simulate_full(&model, &opts).unwrap();
        assert_eq!(out.trial.len(), reference.len());
        let (mut wq, mut wtau, mut wy) = (0.0f64, 0.0f64, 0.0f64);
        for j in model.joint_names() {
            for (f, w) in [("q", &mut wq), ("tau", &mut wtau)] {
                let (a, b) = (
                    col(&out.trial, &format!("{j}.{f}")),
                    col(&reference, &format!("{j}.{f}")),
                );
                *w = a
                    .iter()
                    .zip(b)
                    .map(|(x, y)| (x - y).abs())
                    .fold(*w, f64::max);
            }
        }
        for name in sensor_columns(&model) {
            let (a, b) = (col(&out.trial, &name), col(&reference, &name));
            wy = a
                .iter()
                .zip(b)
                .map(|(x, y)| (x - y).abs())
                .fold(wy, f64::max);
        }
        println!(
            "test_arm3 track at {sim_rate} Hz vs ../shared/sim: q {wq:.2e} rad, tau {wtau:.2e} N m, sensors {wy:.2e}"
        );
        (wq, wtau, wy)
    };
    // ../shared/sim evaluates the torque continuously (it tracks the reference exactly); ours is
    // held per integration step like a digital controller, which lags by about half a step:
    // the difference must be small and shrink in proportion to the step.
    let (q1, tau1, y1) = run(1000.0);
    assert!(
        q1 < 1e-2 && tau1 < 0.2 && y1 < 0.5,
        "1 kHz: {q1} {tau1} {y1}"
    );
    let (q4, tau4, y4) = run(4000.0);
    assert!(
        q4 < 0.3 * q1,
        "ZOH error must shrink with the step: {q1} -> {q4}"
    );
    assert!(tau4 < 0.3 * tau1 && y4 < 0.3 * y1);
}

#[test]
#[ignore = "timing; run with --release -- --ignored --nocapture"]
fn timing_kuka_track_30s() {
    let Some(shared) = shared_dir() else { return };
    let model = load_model_dir(&shared.join("data/kuka_iiwa7"), Default::default()).unwrap();
    assert_eq!(model.dof(), 6);
    let opts = SimOptions {
        motion: Motion::Track,
        duration: 30.0,
        rate: 100.0,
        ..SimOptions::default()
    };
    let t0 = std::time::Instant::now();
    let out = simulate_full(&model, &opts).unwrap();
    let dt = t0.elapsed();
    println!(
        "kuka_iiwa7 (6 DoF) track 30 s at 100 Hz, RK4 at {} Hz: {:.3} s ({} rows), max tracking error {:?}",
        out.report.sim_rate,
        dt.as_secs_f64(),
        out.trial.len(),
        out.report.tracking_error_max
    );
}

/// The filter's start velocity (`initial.velocity = "gyros"`) is the least-squares fit to
/// the first sample's gyroscopes: on a clean simulated trial that starts in motion it is the
/// true velocity; saturated readings are left out (none left: at rest); `"zero"` starts at
/// rest.
#[test]
fn start_velocity_is_fitted_to_the_first_gyroscope_sample() {
    use dynamocap_host::config::RunConfig;
    use dynamocap_host::pipeline::initial_velocity;
    let model = arm2();
    let out = simulate_full(&model, &clean_opts(Motion::Sines, 2.0)).unwrap();
    let first = |what: &str| -> Vec<f64> {
        model
            .joint_info
            .iter()
            .map(|j| col(&out.trial, &format!("{}.{what}", j.name))[0])
            .collect()
    };
    let (q0, qd_true) = (first("q"), first("qd"));
    assert!(
        qd_true.iter().any(|v| v.abs() > 0.1),
        "the trial starts in motion"
    );
    let mut cfg = RunConfig::default();
    assert_eq!(
        cfg.initial.velocity,
        dynamocap_host::config::InitialVelocity::Gyros
    );
    let qd0 = initial_velocity(&model, &out.trial, &cfg, &q0).unwrap();
    for (a, b) in qd0.iter().zip(&qd_true) {
        assert!((a - b).abs() < 1e-9, "{qd0:?} vs {qd_true:?}");
    }
    // every reading at or beyond the gyro range (saturated): nothing to fit, start at rest
    let mut sat = cfg.clone();
    sat.filter.gyro_range = 1e-3;
    let rest = initial_velocity(&model, &out.trial, &sat, &q0).unwrap();
    assert!(rest.iter().all(|v| *v == 0.0), "{rest:?}");
    cfg.initial.velocity = dynamocap_host::config::InitialVelocity::Zero;
    let rest = initial_velocity(&model, &out.trial, &cfg, &q0).unwrap();
    assert!(rest.iter().all(|v| *v == 0.0));
}

#[test]
fn walk_starts_held_and_its_torque_increments_have_the_stated_spread() {
    let model = arm2();
    let n = model.dof();
    let (sigma, sigma_a) = (0.3, 0.5);
    let opts = SimOptions {
        seed: 5,
        torque_walk: sigma,
        torque_walk_accel: 0.0,
        release_pose: Some(vec![0.2, -0.3]),
        ..clean_opts(Motion::Walk, 60.0)
    };
    let out = simulate_full(&model, &opts).unwrap();
    let names = model.joint_names();
    // from rest, held: the torque at t = 0 is the gravity torque of the pose
    let mut hm = HostModel::<f64>::from_loaded(&model);
    let (zero, mut hold) = (vec![0.0; n], vec![0.0; n]);
    hm.inverse_dynamics(&[0.2, -0.3], &zero, &zero, &mut hold)
        .unwrap();
    for (i, j) in names.iter().enumerate() {
        assert!(col(&out.trial, &format!("{j}.qd"))[0].abs() < 1e-15);
        assert!((col(&out.trial, &format!("{j}.tau"))[0] - hold[i]).abs() < 1e-12);
    }
    // isotropic: increments of sigma sqrt(h) per joint and sample interval
    let want = sigma * (0.01f64).sqrt();
    for j in &names {
        let tau = col(&out.trial, &format!("{j}.tau"));
        let inc: Vec<f64> = tau.windows(2).map(|w| w[1] - w[0]).collect();
        let s = std_dev(&inc);
        assert!(
            (s / want - 1.0).abs() < 0.05,
            "{j}: increment std {s}, want {want}"
        );
    }
    assert_eq!(out.report.torque_walk, Some((sigma, 0.0)));

    // inertia-shaped: M^-1 times the increment has sigma_a sqrt(h) on every joint
    let opts = SimOptions {
        torque_walk: 0.0,
        torque_walk_accel: sigma_a,
        ..opts
    };
    let out = simulate_full(&model, &opts).unwrap();
    let rows = |f: &str| joint_rows(&model, &out.trial, f);
    let (q, tau) = (rows("q"), rows("tau"));
    let mut acc_inc = vec![Vec::new(); n];
    let mut mass = vec![0.0; n * n];
    for k in 0..q.len() - 1 {
        hm.mass_matrix(&q[k], &mut mass).unwrap();
        let d: Vec<f64> = (0..n).map(|i| tau[k + 1][i] - tau[k][i]).collect();
        // solve the 2x2 M a = d
        let det = mass[0] * mass[3] - mass[1] * mass[2];
        let a = [
            (mass[3] * d[0] - mass[1] * d[1]) / det,
            (-mass[2] * d[0] + mass[0] * d[1]) / det,
        ];
        for i in 0..n {
            acc_inc[i].push(a[i]);
        }
    }
    let want = sigma_a * (0.01f64).sqrt();
    for (i, inc) in acc_inc.iter().enumerate() {
        let s = std_dev(inc);
        assert!(
            (s / want - 1.0).abs() < 0.05,
            "joint {i}: acceleration increment std {s}, want {want}"
        );
    }

    // a negative intensity is an option error naming the flag
    let bad = SimOptions {
        torque_walk: -1.0,
        ..opts
    };
    match simulate_full(&model, &bad) {
        Err(SimError::InvalidOption { name, .. }) => assert_eq!(name, "torque-walk"),
        other => panic!("expected an option error, got {:?}", other.map(|_| ())),
    }
}

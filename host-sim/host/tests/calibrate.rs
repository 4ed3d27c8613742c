//! Registration calibration on simulated trials of the project's own arm (no ../shared):
//! injected IMU rotation errors of 5-20 deg are recovered within 0.5 deg from the IMU
//! columns alone, the undetermined directions are reported, and a trial without motion is
//! rejected with a message instead of a wrong answer.

use dynamocap_codegen::{load_from_text, load_model_dir, LoadedModel};
use dynamocap_estimator::{Mat3, Vec3};
use dynamocap_host::calibrate::{
    calibrate, remove_twist, set_rotation, structural_twists, with_static_twist,
    write_calibrated_model, TwistKind, Undetermined,
};
use dynamocap_host::config::RunConfig;
use dynamocap_host::init::static_pose;
use dynamocap_host::io::Trial;
use dynamocap_host::pipeline::{
    registration_prior, run_trial, RunOptions, RunOutput, PINNED_REGISTRATION_RATIO,
};
use dynamocap_host::simulate::{simulate, Motion, NoiseModel, SimOptions};
use std::path::Path;

fn arm6_text() -> (String, String) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/arm6");
    (
        std::fs::read_to_string(dir.join("model.toml")).unwrap(),
        std::fs::read_to_string(dir.join("model.urdf")).unwrap(),
    )
}

fn load(toml: &str, urdf: &str) -> LoadedModel {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/arm6");
    load_from_text(&dir, toml, urdf, Default::default()).unwrap()
}

/// The model with IMU `k`'s rotation replaced by `rot` (model.toml text edited).
fn with_rotations(toml: &str, rots: &[(String, Mat3<f64>)]) -> String {
    let mut doc: toml::Value = toml::from_str(toml).unwrap();
    for entry in doc["imu"].as_array_mut().unwrap() {
        let t = entry.as_table_mut().unwrap();
        let name = t["name"].as_str().unwrap().to_string();
        if let Some((_, r)) = rots.iter().find(|(n, _)| *n == name) {
            set_rotation(t, r);
        }
    }
    toml::to_string(&doc).unwrap()
}

fn angle_deg(a: &Mat3<f64>, b: &Mat3<f64>) -> f64 {
    a.transpose()
        .mul_mat(b)
        .to_rotation_vector()
        .norm()
        .to_degrees()
}

/// The arm of models/arm6 as given and a trial of it moving with `amplitude`.
fn arm6_moving(amplitude: f64) -> (LoadedModel, dynamocap_host::io::Trial) {
    let (toml, urdf) = arm6_text();
    let model = load(&toml, &urdf);
    let trial = sim_trial(&model, amplitude);
    (model, trial)
}

fn sim_trial(model: &LoadedModel, amplitude: f64) -> dynamocap_host::io::Trial {
    let opts = SimOptions {
        motion: Motion::Sines,
        duration: 30.0,
        rate: 100.0,
        seed: 7,
        noise: NoiseModel::white(0.005, 0.05, 0.0),
        amplitude,
        ..SimOptions::default()
    };
    simulate(model, &opts).unwrap()
}

/// The arm as given (the truth), a trial of it moving, and the model with the [`INJECTED`]
/// rotation errors with the injected rotations (see [`injected_model`]).
#[allow(clippy::type_complexity)] // four results of one setup, named at the call
fn arm6_injected() -> (
    LoadedModel,
    dynamocap_host::io::Trial,
    LoadedModel,
    Vec<(String, Mat3<f64>, usize)>,
) {
    let (toml, urdf) = arm6_text();
    let truth = load(&toml, &urdf);
    let trial = sim_trial(&truth, 0.6);
    let (wrong, rots) = injected_model(&toml, &urdf, &truth, &INJECTED);
    (truth, trial, wrong, rots)
}

/// The model with IMU rotation errors `errs` (index, rotation vector in the sensor frame)
/// injected into its model.toml, and per error (name, injected rotation, index).
fn injected_model(
    toml: &str,
    urdf: &str,
    truth: &LoadedModel,
    errs: &[(usize, [f64; 3])],
) -> (LoadedModel, Vec<(String, Mat3<f64>, usize)>) {
    let mut rots = Vec::new();
    for &(k, e) in errs {
        let name = truth.imu_info[k].name.clone();
        // model.toml rotation of this IMU in its link frame = mount rotation when the link is
        // the body (all arm6 IMUs sit on moving links except the tool one, which is re-attached)
        let inj = Mat3::from_rotation_vector(&Vec3(e));
        let deg = Vec3(e).norm().to_degrees();
        assert!((5.0..=20.0).contains(&deg), "injected {deg} deg");
        rots.push((name, inj, k));
    }
    let toml_text_rots: Vec<(String, Mat3<f64>)> = {
        let doc: toml::Value = toml::from_str(toml).unwrap();
        rots.iter()
            .map(|(name, inj, _)| {
                let entry = doc["imu"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .find(|e| e["name"].as_str() == Some(name))
                    .unwrap();
                let base = match (entry.get("rotation"), entry.get("rpy")) {
                    (Some(r), _) => {
                        let r: Vec<Vec<f64>> = r.clone().try_into().unwrap();
                        Mat3([
                            [r[0][0], r[0][1], r[0][2]],
                            [r[1][0], r[1][1], r[1][2]],
                            [r[2][0], r[2][1], r[2][2]],
                        ])
                    }
                    (None, Some(v)) => {
                        let v: Vec<f64> = v.clone().try_into().unwrap();
                        Mat3::from_rpy(v[0], v[1], v[2])
                    }
                    _ => Mat3::identity(),
                };
                (name.clone(), base.mul_mat(inj))
            })
            .collect()
    };
    (load(&with_rotations(toml, &toml_text_rots), urdf), rots)
}

/// Rotation errors of 5-20 deg about mixed axes on every IMU but the first (whose twist
/// about the vertical base joint is undetermined by construction).
const INJECTED: [(usize, [f64; 3]); 5] = [
    (1, [0.05, -0.08, 0.03]),
    (2, [0.2, 0.1, -0.15]),
    (3, [-0.1, 0.25, 0.05]),
    (4, [0.3, -0.1, 0.1]),
    (5, [0.0, 0.12, -0.2]),
];

/// The trial's true pose at its first sample, tool joint order.
fn first_pose(model: &LoadedModel, trial: &Trial) -> Vec<f64> {
    model
        .joint_info
        .iter()
        .map(|j| trial.column(&format!("{}.q", j.name)).unwrap()[0])
        .collect()
}

/// Per joint q RMSD (deg) against the trial's truth after `t_from` seconds.
fn q_rmsd_deg(model: &LoadedModel, trial: &Trial, out: &RunOutput, t_from: f64) -> Vec<f64> {
    (0..model.dof())
        .map(|j| {
            let truth = trial
                .column(&format!("{}.q", model.joint_info[j].name))
                .unwrap();
            let (mut s, mut c) = (0.0, 0);
            for (k, t) in out.estimates.t.iter().enumerate() {
                if *t >= t_from {
                    s += (out.estimates.q[j][k] - truth[k]).powi(2);
                    c += 1;
                }
            }
            (s / c as f64).sqrt().to_degrees()
        })
        .collect()
}

#[test]
fn online_registration_states_absorb_injected_errors() {
    let (_, trial, wrong, _) = arm6_injected();
    let opts = RunOptions::default();
    let mut cfg = RunConfig::default();
    cfg.estimate.imu_rotation = false;
    let off = run_trial(&wrong, &trial, &cfg, &opts).unwrap();
    cfg.estimate.imu_rotation = true;
    let on = run_trial(&wrong, &trial, &cfg, &opts).unwrap();
    let e_off = q_rmsd_deg(&wrong, &trial, &off, 5.0);
    let e_on = q_rmsd_deg(&wrong, &trial, &on, 5.0);
    for j in 0..wrong.dof() {
        eprintln!(
            "{}: q RMSD after 5 s {:.3} deg without registration states, {:.3} with",
            wrong.joint_info[j].name, e_off[j], e_on[j]
        );
    }
    // The tool IMU's twist about its own joint is pinned (it trades with that joint's angle
    // and this trial does not start at rest): that joint keeps the injected twist as an
    // offset, every other joint is recovered.
    let tool = INJECTED.len();
    let tw = structural_twists(&wrong, tool);
    let own = tw
        .iter()
        .find(|t| t.kind == TwistKind::JointAxis)
        .expect("the tool IMU's own-axis twist is structural");
    let inj = Mat3::from_rotation_vector(&Vec3(INJECTED[tool - 1].1));
    // the injected error seen from the wrong registration: truth = wrong * inj^T
    let swing = remove_twist(&inj, &inj.mul_vec(&Vec3(own.axis_sensor)).0);
    let twist_deg = swing
        .transpose()
        .mul_mat(&inj)
        .to_rotation_vector()
        .norm()
        .to_degrees();
    let worst_off = e_off.iter().cloned().fold(0.0, f64::max);
    assert!(
        worst_off > 1.0,
        "the injected errors must matter: {worst_off:.3} deg"
    );
    for (j, (e, info)) in e_on.iter().zip(&wrong.joint_info).enumerate() {
        if j == own.joint {
            assert!(
                (e - twist_deg).abs() < 0.5,
                "{}: {e:.3} deg, the pinned twist is {twist_deg:.3} deg",
                info.name
            );
        } else {
            assert!(*e < 0.5, "{}: {e:.3} deg", info.name);
        }
    }
}

#[test]
fn registration_prior_pins_the_structural_twists() {
    let (toml, urdf) = arm6_text();
    let model = load(&toml, &urdf);
    let cfg = RunConfig::default();
    let s = cfg.initial.imu_rotation_std;
    let tw = structural_twists(&model, 0);
    assert!(
        tw.iter().any(|t| t.kind == TwistKind::VerticalAxis),
        "{tw:?}"
    );
    let c = registration_prior(&model, &cfg, 0, None);
    // exactly symmetric for every IMU (the filter refuses anything else)
    for k in 0..model.imus.len() {
        let ck = registration_prior(&model, &cfg, k, None);
        for i in 0..3 {
            for j in 0..3 {
                assert_eq!(ck.0[i][j], ck.0[j][i], "IMU {k} [{i}][{j}]");
            }
        }
    }
    let along = |u: &[f64; 3]| -> f64 {
        (0..3)
            .map(|i| (0..3).map(|j| u[i] * c.0[i][j] * u[j]).sum::<f64>())
            .sum()
    };
    let u = tw[0].axis_sensor;
    let pinned = (PINNED_REGISTRATION_RATIO * s).powi(2);
    assert!((along(&u) - pinned).abs() < 1e-12 * s * s, "{}", along(&u));
    // a direction perpendicular to it keeps the full prior
    let a = if u[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let d: f64 = (0..3).map(|i| a[i] * u[i]).sum();
    let mut p = [a[0] - d * u[0], a[1] - d * u[1], a[2] - d * u[2]];
    let np = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    p.iter_mut().for_each(|v| *v /= np);
    assert!((along(&p) - s * s).abs() < 1e-12, "{}", along(&p));
    // a model.toml uncertainty replaces the configured prior
    let mut m2 = model.clone();
    m2.imu_info[0].rotation_std = Some(0.01);
    let c2 = registration_prior(&m2, &cfg, 0, None);
    assert!(
        (c2.0[0][0] + c2.0[1][1] + c2.0[2][2] - (2.0 + PINNED_REGISTRATION_RATIO.powi(2)) * 1e-4)
            .abs()
            < 1e-12
    );
}

#[test]
fn calibrated_model_carries_its_uncertainty() {
    let (model, trial) = arm6_moving(0.6);
    let q0 = first_pose(&model, &trial);
    let cal = calibrate(&model, &trial, &RunConfig::default(), Some(&q0)).unwrap();
    let dir = std::env::temp_dir().join(format!("dynamocap-calibrated-{}", std::process::id()));
    write_calibrated_model(&model, &cal, &dir).unwrap();
    let loaded = load_model_dir(&dir, Default::default()).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let applied = cal.apply(&model);
    for k in 0..model.imus.len() {
        let sd = cal
            .rotation_std(k)
            .expect("every IMU has a determined direction");
        assert!(sd > 0.0 && sd < 0.01, "{}: {sd}", cal.imus[k].name);
        let l = loaded.imu_info[k].rotation_std.unwrap();
        assert!((l - sd).abs() < 1e-9 * sd, "{l} vs {sd}");
        assert_eq!(applied.imu_info[k].rotation_std, Some(sd));
        let d = angle_deg(
            &loaded.imus[k].rot_link_sensor,
            &applied.imus[k].rot_link_sensor,
        );
        assert!(d < 1e-6, "{}: {d} deg", cal.imus[k].name);
    }
}

#[test]
fn recovers_injected_rotation_errors() {
    let (truth, trial, wrong, rots) = arm6_injected();
    let q0 = first_pose(&truth, &trial);
    let cfg = RunConfig::default();
    let cal = calibrate(&wrong, &trial, &cfg, Some(&q0)).expect("calibration");
    for (_, _, k) in &rots {
        let est = wrong.imus[*k]
            .rot_link_sensor
            .mul_mat(&cal.imus[*k].correction);
        let before = angle_deg(
            &wrong.imus[*k].rot_link_sensor,
            &truth.imus[*k].rot_link_sensor,
        );
        let after = angle_deg(&est, &truth.imus[*k].rot_link_sensor);
        eprintln!(
            "{}: {before:.2} deg off before, {after:.3} deg after",
            cal.imus[*k].name
        );
        assert!(
            after < 0.5,
            "{}: {after:.3} deg from the truth after calibration",
            cal.imus[*k].name
        );
    }
}

#[test]
fn reports_undetermined_directions() {
    let (model, trial) = arm6_moving(0.6);
    // no known start pose: the configuration gives the filter's starting values only
    let mut cfg = RunConfig::default();
    let q0 = first_pose(&model, &trial);
    cfg.initial.pose = dynamocap_host::config::InitialPose::Values(q0);
    let cal = calibrate(&model, &trial, &cfg, None).expect("calibration");
    // the first IMU sits on the vertical base joint: its twist about that axis is not observed
    let first = &cal.imus[0];
    assert!(
        first
            .undetermined
            .iter()
            .any(|u| matches!(u, Undetermined::VerticalAxisTwist { .. })),
        "{}: {:?}",
        first.name,
        first.undetermined
    );
    // the last IMU's twist about its own joint axis trades with that joint's offset; without
    // a start pose it is kept from model.toml and said so
    let last = cal.imus.last().unwrap();
    assert!(
        last.undetermined.iter().any(|u| matches!(
            u,
            Undetermined::JointAxisTwist {
                from_start_pose: false,
                ..
            }
        )),
        "{}: {:?}",
        last.name,
        last.undetermined
    );
    for c in &cal.imus {
        for u in &c.undetermined {
            assert!(!u.to_string().is_empty());
        }
    }
}

#[test]
fn rejects_a_trial_without_motion() {
    let (model, trial) = arm6_moving(0.002);
    let q0 = vec![0.0; model.dof()];
    let err = calibrate(&model, &trial, &RunConfig::default(), Some(&q0)).unwrap_err();
    assert!(err.0.contains("too little motion"), "{err}");
}

#[test]
fn static_twist_turns_the_prediction_onto_the_reading() {
    let u = Vec3([0.0, 0.6, 0.8]);
    let truth = Mat3::from_rotation_vector(&u.scale(0.2));
    let pred = [1.0, -2.0, 9.5];
    let meas = truth.tr_mul_vec(&Vec3(pred)).0;
    let c = with_static_twist(&Mat3::identity(), &pred, &meas, &u.0);
    assert!(
        angle_deg(&c, &truth) < 1e-9,
        "{} deg",
        angle_deg(&c, &truth)
    );
    // on top of an existing correction, only the twist about u changes
    let c0 = Mat3::from_rotation_vector(&Vec3([0.05, 0.0, 0.0]));
    let c = with_static_twist(
        &c0,
        &pred,
        &c0.mul_mat(&truth).tr_mul_vec(&Vec3(pred)).0,
        &u.0,
    );
    assert!(angle_deg(&c, &c0.mul_mat(&truth)) < 1e-9);
}

#[test]
fn torque_rate_states_run_and_the_smoother_refuses_them_clearly() {
    let (model, trial) = arm6_moving(0.6);
    let mut cfg = RunConfig::default();
    cfg.estimate.torque_rate = true;
    cfg.process.tau = 0.0;
    cfg.process.tau_accel = 5.0;
    cfg.process.tau_jerk = 100.0;
    let opts = RunOptions::default();
    let out = run_trial(&model, &trial, &cfg, &opts).unwrap();
    let e = q_rmsd_deg(&model, &trial, &out, 1.0);
    assert!(e.iter().all(|v| *v < 0.5), "{e:?}");
    let smooth = RunOptions {
        smooth: true,
        ..RunOptions::default()
    };
    let err = match run_trial(&model, &trial, &cfg, &smooth) {
        Ok(_) => panic!("the smoother must refuse torque-rate states"),
        Err(e) => e,
    };
    assert!(err.to_string().contains("torque_rate"), "{err}");
}

/// arm6 with its gravity turned by the rotation vector `rv` (root frame, rad).
fn tilted(model: &LoadedModel, rv: [f64; 3]) -> LoadedModel {
    let mut m = model.clone();
    m.gravity = Mat3::from_rotation_vector(&Vec3(rv))
        .mul_vec(&Vec3(model.gravity))
        .0;
    m
}

fn gravity_angle_deg(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let (a, b) = (Vec3(*a), Vec3(*b));
    a.cross(&b).norm().atan2(a.dot(&b)).to_degrees()
}

#[test]
fn recovers_an_injected_base_tilt_and_writes_it() {
    let (toml, urdf) = arm6_text();
    let level = load(&toml, &urdf);
    let mut cfg = RunConfig::default();
    cfg.estimate.gravity_tilt = true;
    // 1.4 deg about a horizontal axis between -x and y, and a level control
    for (rv, what) in [([-0.018, 0.016, 0.0], "tilted"), ([0.0; 3], "level")] {
        let truth = tilted(&level, rv);
        let trial = sim_trial(&truth, 0.6);
        let q0 = first_pose(&level, &trial);
        let cal = calibrate(&level, &trial, &cfg, Some(&q0)).expect("calibration");
        let g = cal.gravity.as_ref().expect("gravity estimated");
        assert!(g.rejected.is_none(), "{what}: {:?}", g.rejected);
        assert_eq!(g.determined, [true, true], "{what}: {g:?}");
        let injected = gravity_angle_deg(&level.gravity, &truth.gravity);
        let err = gravity_angle_deg(&g.gravity, &truth.gravity);
        eprintln!(
            "{what}: injected {injected:.3} deg, estimated {:.3} deg, {err:.4} deg off (std {:.4} {:.4}), {} passes",
            g.tilt_deg, g.std_deg[0], g.std_deg[1], g.passes
        );
        assert!(err < 0.05, "{what}: tilt {err:.4} deg off");
        assert!((Vec3(g.gravity).norm() - Vec3(level.gravity).norm()).abs() < 1e-12);
        // the calibrated model carries the gravity, in memory and in the written model.toml
        assert_eq!(cal.apply(&level).gravity, g.gravity);
        let dir = tempfile::tempdir().unwrap();
        write_calibrated_model(&level, &cal, dir.path()).unwrap();
        let back = load_model_dir(dir.path(), Default::default()).unwrap();
        assert!(gravity_angle_deg(&back.gravity, &g.gravity) < 1e-9);
        // and the IMU rotations stay where they were (the truth has the model's registration)
        for (k, c) in cal.imus.iter().enumerate() {
            let est = level.imus[k].rot_link_sensor.mul_mat(&c.correction);
            let d = angle_deg(&est, &truth.imus[k].rot_link_sensor);
            assert!(d < 0.5, "{what} {}: {d:.3} deg", c.name);
        }
    }
}

#[test]
fn a_tilt_beyond_the_plausible_keeps_the_given_gravity_and_says_so() {
    let (toml, urdf) = arm6_text();
    let level = load(&toml, &urdf);
    let truth = tilted(&level, [0.14, 0.0, 0.0]); // 8 deg
    let trial = sim_trial(&truth, 0.6);
    let q0 = first_pose(&level, &trial);
    let mut cfg = RunConfig::default();
    cfg.estimate.gravity_tilt = true;
    let cal = calibrate(&level, &trial, &cfg, Some(&q0)).expect("calibration");
    let g = cal.gravity.as_ref().unwrap();
    let why = g.rejected.as_deref().expect("rejected");
    eprintln!("{why}");
    assert!(why.contains("gravity kept"), "{why}");
    assert_eq!(g.gravity, level.gravity);
    assert_eq!(cal.apply(&level).gravity, level.gravity);
    // without the option nothing about gravity is estimated
    let cal = calibrate(&level, &trial, &RunConfig::default(), Some(&q0)).unwrap();
    assert!(cal.gravity.is_none());
}

/// A trial held still at `pose` for its first second, then released.
fn held_trial(model: &LoadedModel, pose: &[f64]) -> Trial {
    let opts = SimOptions {
        motion: Motion::Release,
        duration: 3.0,
        rate: 100.0,
        seed: 3,
        noise: NoiseModel::white(0.005, 0.05, 0.0),
        release_pose: Some(pose.to_vec()),
        hold: 1.0,
        ..SimOptions::default()
    };
    simulate(model, &opts).unwrap()
}

#[test]
fn static_start_pose_names_the_joints_gravity_does_not_see() {
    let (toml, urdf) = arm6_text();
    let arm = load(&toml, &urdf);
    // upright: the two roll joints turn about the vertical, like the first one
    let trial = held_trial(&arm, &[0.0; 6]);
    let err = static_pose(&arm, &trial).unwrap_err();
    eprintln!("{err}");
    assert!(
        err.contains("do not determine wrist_roll, flange_roll") && err.contains("--q0"),
        "{err}"
    );
    assert!(!err.contains("base_yaw"), "{err}");
    // calibrate without a start pose then stops with that message
    let mut cfg = RunConfig::default();
    cfg.initial.pose = dynamocap_host::config::InitialPose::Static;
    let e = calibrate(&arm, &trial, &cfg, None).unwrap_err();
    assert!(e.0.contains("wrist_roll"), "{e}");
    // the bundled pendulum hangs with its axes horizontal: every angle is seen, and found
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/pendulum3");
    let pendulum = load_model_dir(&dir, Default::default()).unwrap();
    let pose = [0.3, -0.2, 0.25];
    let trial = held_trial(&pendulum, &pose);
    let q = static_pose(&pendulum, &trial).unwrap();
    for (a, b) in q.iter().zip(pose) {
        assert!((a - b).abs() < 0.01, "{q:?} vs {pose:?}");
    }
}

#[test]
fn a_model_without_gravity_has_no_tilt_to_estimate() {
    let (toml, urdf) = arm6_text();
    let level = load(&toml, &urdf);
    let trial = sim_trial(&level, 0.6);
    let q0 = first_pose(&level, &trial);
    let mut weightless = level.clone();
    weightless.gravity = [0.0; 3];
    let mut cfg = RunConfig::default();
    cfg.estimate.gravity_tilt = true;
    let e = calibrate(&weightless, &trial, &cfg, Some(&q0)).unwrap_err();
    assert!(e.0.contains("gravity is zero"), "{e}");
}

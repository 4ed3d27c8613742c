//! Registration calibration on simulated trials of the project's own arm (no ../shared):
//! injected IMU rotation errors of 5-20 deg are recovered within 0.5 deg from the IMU
//! columns alone, the undetermined directions are reported, and a trial without motion is
//! rejected with a message instead of a wrong answer.

use dynamocap_codegen::{load_from_text, LoadedModel};
use dynamocap_estimator::{Mat3, Vec3};
use dynamocap_host_sim::calibrate::{calibrate, Undetermined};
use dynamocap_host_sim::config::RunConfig;
use dynamocap_host_sim::simulate::{simulate, Motion, NoiseModel, SimOptions};
use std::path::Path;

fn arm6_text() -> (String, String) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/arm6");
    (
        std::fs::read_to_string(dir.join("model.toml")).unwrap(),
        std::fs::read_to_string(dir.join("model.urdf")).unwrap(),
    )
}

fn load(toml: &str, urdf: &str) -> LoadedModel {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/arm6");
    load_from_text(&dir, toml, urdf, Default::default()).unwrap()
}

/// The model with IMU `k`'s rotation replaced by `rot` (model.toml text edited).
fn with_rotations(toml: &str, rots: &[(String, Mat3<f64>)]) -> String {
    let mut doc: toml::Value = toml::from_str(toml).unwrap();
    for entry in doc["imu"].as_array_mut().unwrap() {
        let t = entry.as_table_mut().unwrap();
        let name = t["name"].as_str().unwrap().to_string();
        if let Some((_, r)) = rots.iter().find(|(n, _)| *n == name) {
            t.remove("rpy");
            let rows: Vec<toml::Value> = r
                .0
                .iter()
                .map(|row| toml::Value::Array(row.iter().map(|v| toml::Value::Float(*v)).collect()))
                .collect();
            t.insert("rotation".into(), toml::Value::Array(rows));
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

fn sim_trial(model: &LoadedModel, amplitude: f64) -> dynamocap_host_sim::io::Trial {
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

#[test]
fn recovers_injected_rotation_errors() {
    let (toml, urdf) = arm6_text();
    let truth = load(&toml, &urdf);
    let trial = sim_trial(&truth, 0.6);
    // errors of 5-20 deg about mixed axes on every IMU but the first (whose twist about the
    // vertical base joint is undetermined by construction)
    let errs: [(usize, [f64; 3]); 5] = [
        (1, [0.05, -0.08, 0.03]),
        (2, [0.2, 0.1, -0.15]),
        (3, [-0.1, 0.25, 0.05]),
        (4, [0.3, -0.1, 0.1]),
        (5, [0.0, 0.12, -0.2]),
    ];
    let mut rots = Vec::new();
    for (k, e) in errs {
        let name = truth.imu_info[k].name.clone();
        // model.toml rotation of this IMU in its link frame = mount rotation when the link is
        // the body (all arm6 IMUs sit on moving links except the tool one, which is re-attached)
        let inj = Mat3::from_rotation_vector(&Vec3(e));
        let deg = Vec3(e).norm().to_degrees();
        assert!((5.0..=20.0).contains(&deg), "injected {deg} deg");
        rots.push((name, inj, k));
    }
    let toml_text_rots: Vec<(String, Mat3<f64>)> = {
        let doc: toml::Value = toml::from_str(&toml).unwrap();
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
    let wrong = load(&with_rotations(&toml, &toml_text_rots), &urdf);
    let q0: Vec<f64> = truth
        .joint_info
        .iter()
        .map(|j| trial.column(&format!("{}.q", j.name)).unwrap()[0])
        .collect();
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
    let (toml, urdf) = arm6_text();
    let model = load(&toml, &urdf);
    let trial = sim_trial(&model, 0.6);
    // no known start pose: the configuration gives the filter's starting values only
    let mut cfg = RunConfig::default();
    let q0: Vec<f64> = model
        .joint_info
        .iter()
        .map(|j| trial.column(&format!("{}.q", j.name)).unwrap()[0])
        .collect();
    cfg.initial.pose = dynamocap_host_sim::config::InitialPose::Values(q0);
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
    let (toml, urdf) = arm6_text();
    let model = load(&toml, &urdf);
    let trial = sim_trial(&model, 0.002);
    let q0 = vec![0.0; model.dof()];
    let err = calibrate(&model, &trial, &RunConfig::default(), Some(&q0)).unwrap_err();
    assert!(err.0.contains("too little motion"), "{err}");
}

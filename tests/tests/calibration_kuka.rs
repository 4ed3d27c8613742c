//! `calibrate` on copies of the recorded KUKA trials that hold only `t` and the IMU columns
//! (plus the known start pose): every IMU rotation within 2 deg of the encoder-fitted
//! oracle_imu_rotations.toml, which is read here for the comparison only; and the base tilt
//! that the shipped configuration estimates agrees between the two trials; and each trial's
//! calibration meets the accuracy bounds on the other trial.

use dynamocap_codegen::{load_from_text, load_model_dir};
use dynamocap_host::calibrate::calibrate;
use dynamocap_host::config::RunConfig;
use dynamocap_host::io::Trial;
use dynamocap_host::pipeline::{run_trial, RunOptions};
use dynamocap_host::reference_numbers::References;
use dynamocap_host::score::RmsdSet;
use dynamocap_tests::{calibrated_bounds, shared_dir};
use std::path::Path;

#[test]
fn kuka_calibration_matches_oracle_rotations() {
    let Some(shared) = shared_dir("kuka_calibration_vs_oracle") else {
        return;
    };
    let dir = shared.join("data/kuka_iiwa7");
    let refs = References::for_data(&shared.join("data")).expect("the data README reads");
    let model = load_model_dir(&dir, Default::default()).unwrap();
    let model_toml = std::fs::read_to_string(dir.join("model.toml")).unwrap();
    let oracle_toml = std::fs::read_to_string(dir.join("oracle_imu_rotations.toml")).unwrap();
    // the oracle file holds only [[imu]] tables: take urdf and gravity from model.toml
    let head: String = model_toml
        .lines()
        .take_while(|l| !l.starts_with("[["))
        .map(|l| format!("{l}\n"))
        .collect();
    let urdf = std::fs::read_to_string(&model.urdf_path).unwrap();
    let oracle = load_from_text(&dir, &(head + &oracle_toml), &urdf, Default::default()).unwrap();
    let cfg = RunConfig::read(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../host-sim/configs/kuka_iiwa7.toml"),
    )
    .unwrap();
    let mut tilts = Vec::new();
    let mut calibrated = Vec::new();
    for trial_name in ["trial_1.csv", "trial_3.csv"] {
        let full = Trial::read(dir.join(trial_name)).unwrap();
        let q0: Vec<f64> = model
            .joint_info
            .iter()
            .map(|j| full.column(&format!("{}.q", j.name)).unwrap()[0])
            .collect();
        let imu_cols: Vec<(String, Vec<f64>)> = full
            .columns()
            .iter()
            .filter(|c| c.starts_with("imu_") && (c.contains(".gyr_") || c.contains(".acc_")))
            .map(|c| (c.clone(), full.column(c).unwrap().to_vec()))
            .collect();
        let imu_only = Trial::from_columns(full.t().to_vec(), imu_cols).unwrap();
        assert!(imu_only.columns().iter().all(|c| c.starts_with("imu_")));
        let cal = calibrate(&model, &imu_only, &cfg, Some(&q0)).unwrap();
        // the shipped configuration estimates the base's tilt as well
        let g = cal.gravity.as_ref().expect("gravity estimated");
        assert!(g.rejected.is_none(), "{trial_name}: {:?}", g.rejected);
        eprintln!(
            "{trial_name}: gravity {:?}, base tilt {:.3} deg (std {:.3} {:.3})",
            g.gravity, g.tilt_deg, g.std_deg[0], g.std_deg[1]
        );
        tilts.push(g.gravity);
        calibrated.push((trial_name, cal.apply(&model), full));
        for (k, c) in cal.imus.iter().enumerate() {
            let est = model.imus[k].rot_link_sensor.mul_mat(&c.correction);
            let d = est
                .transpose()
                .mul_mat(&oracle.imus[k].rot_link_sensor)
                .to_rotation_vector()
                .norm()
                .to_degrees();
            let given = model.imus[k]
                .rot_link_sensor
                .transpose()
                .mul_mat(&oracle.imus[k].rot_link_sensor)
                .to_rotation_vector()
                .norm()
                .to_degrees();
            eprintln!(
                "{trial_name} {}: {d:.2} deg from the oracle (model.toml: {given:.2})",
                c.name
            );
            assert!(
                d < 2.0,
                "{trial_name} {}: {d:.2} deg from the oracle",
                c.name
            );
        }
    }
    // one robot, one base: the two trials' tilts (about 1.2 deg) agree to a fraction of it
    let (a, b) = (
        dynamocap_estimator::Vec3(tilts[0]),
        dynamocap_estimator::Vec3(tilts[1]),
    );
    let apart = a.cross(&b).norm().atan2(a.dot(&b)).to_degrees();
    eprintln!("the two trials' gravity directions are {apart:.3} deg apart");
    assert!(apart < 0.25, "{apart:.3} deg apart");
    // calibrated on one trial, scored on the other (start pose from its first sample): the
    // accuracy bounds still hold, so the calibration is the robot's, not the trial's
    for (from, cal_model, _) in &calibrated {
        for (to, _, trial) in &calibrated {
            if from == to {
                continue;
            }
            let out = run_trial(cal_model, trial, &cfg, &RunOptions::default()).unwrap();
            let r = RmsdSet::of(cal_model, trial, &out).whole.unwrap();
            let mean = r.iter().map(|j| j.q_deg).sum::<f64>() / r.len() as f64;
            let n: u32 = to[6..7].parse().unwrap();
            eprintln!(
                "calibrated on {from}, run on {to}: q {:.3} deg mean, per joint {:?}, tau {:?}",
                mean,
                r.iter()
                    .map(|j| (j.q_deg * 100.0).round() / 100.0)
                    .collect::<Vec<_>>(),
                r.iter()
                    .map(|j| (j.tau_nm * 100.0).round() / 100.0)
                    .collect::<Vec<_>>()
            );
            for (ok, what) in calibrated_bounds("kuka_iiwa7", n, &r, &refs) {
                assert!(ok, "{from} -> {to}: {what}");
            }
        }
    }
}

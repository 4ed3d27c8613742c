//! Sensors on a person's skin (`simulate --skin`): off, the trials are the old ones bit for
//! bit; the soft-tissue artefact turns the sensor about the long axis by the fraction of the
//! axial joint (plus wobble) and the gyroscope sees that turn's rate; a random mounting is
//! seeded, within its ranges, in the report and is what the readings come from; the
//! ICM-42688-P preset's white noise is the datasheet density over the Nyquist band.

use std::path::Path;

use dynamocap_codegen::{load_from_text, HostModel, LoadOptions, LoadedModel};
use dynamocap_estimator::{DynamicsModel, Mat3, Vec3};
use dynamocap_host::human::{human_arm_files, Person, Sex, Side};
use dynamocap_host::io::Trial;
use dynamocap_host::simulate::{
    parse_skin, simulate_full, Motion, NoiseModel, SimOptions, SimOutput, ICM42688_ACC_DENSITY,
    ICM42688_GYRO_DENSITY, MOUNT_ANGLE_MAX, MOUNT_ANGLE_MIN, MOUNT_OFFSET_MAX, MOUNT_OFFSET_MIN,
};

/// The person of `dynamocap model human-arm --height 1.75 --mass 72`.
fn person_files() -> (String, String) {
    let p = Person {
        height: 1.75,
        mass: 72.0,
        sex: Sex::Male,
        side: Side::Right,
    };
    let f = human_arm_files(&p).unwrap();
    (f.model_toml, f.urdf)
}

fn load(toml: &str, urdf: &str) -> Result<LoadedModel, String> {
    load_from_text(
        Path::new("inline/person"),
        toml,
        urdf,
        LoadOptions { strict: true },
    )
    .map_err(|e| e.to_string())
}

fn person() -> LoadedModel {
    let (t, u) = person_files();
    load(&t, &u).unwrap()
}

fn sim(model: &LoadedModel, motion: Motion, rate: f64, skin: &str, noise: NoiseModel) -> SimOutput {
    let opts = SimOptions {
        motion,
        duration: 4.0,
        rate,
        seed: 3,
        noise,
        skin: parse_skin(skin).unwrap(),
        ..SimOptions::default()
    };
    simulate_full(model, &opts).unwrap_or_else(|e| panic!("{motion} {skin}: {e}"))
}

fn col<'a>(t: &'a Trial, name: &str) -> &'a [f64] {
    t.column(name).unwrap_or_else(|| panic!("no column {name}"))
}

fn triad(t: &Trial, imu: &str, kind: &str, k: usize) -> [f64; 3] {
    ["x", "y", "z"].map(|a| col(t, &format!("{imu}.{kind}_{a}"))[k])
}

/// FNV-1a of a trial's CSV bytes.
fn csv_hash(t: &Trial) -> u64 {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.csv");
    t.write_csv(&p).unwrap();
    std::fs::read(&p)
        .unwrap()
        .iter()
        .fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
            (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
        })
}

fn rot(a: [f64; 3], angle: f64) -> Mat3<f64> {
    let (s, c) = angle.sin_cos();
    Mat3::axis_angle(&dynamocap_estimator::Vec3(a), s, c)
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[test]
fn skin_off_trials_are_the_old_ones_bit_for_bit() {
    // hashes of the CSVs written by the simulator before `--skin` existed (commit 553d2b1):
    // `simulate --model-dir <human-arm 1.75 m 72 kg> --motion drink --duration 4 --seed 3`
    let out = sim(
        &person(),
        Motion::Drink,
        100.0,
        "none",
        NoiseModel::default(),
    );
    assert_eq!(csv_hash(&out.trial), 0x8176_4993_00f0_1ff8);
    assert!(out.report.skin.is_none() && out.soft_tissue_phi.is_empty());
    // `simulate --model-dir models/arm6 --motion track --duration 3 --seed 2`
    let arm6 = dynamocap_codegen::load_model_dir(
        "../../models/arm6".as_ref(),
        LoadOptions { strict: true },
    )
    .unwrap();
    let opts = SimOptions {
        motion: Motion::Track,
        duration: 3.0,
        seed: 2,
        ..SimOptions::default()
    };
    let t = simulate_full(&arm6, &opts).unwrap().trial;
    assert_eq!(csv_hash(&t), 0x36d5_d8ef_04be_d240);
}

#[test]
fn soft_tissue_gyro_is_the_link_rate_plus_phi_dot() {
    let model = person();
    let rate = 1000.0;
    let off = sim(&model, Motion::Drink, rate, "none", NoiseModel::none());
    let on = sim(
        &model,
        Motion::Drink,
        rate,
        "soft-tissue",
        NoiseModel::none(),
    );
    let skin = on.report.skin.as_ref().unwrap();
    let names: Vec<&str> = skin.soft_tissue.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["imu_upper_arm", "imu_forearm"]);
    for st in &skin.soft_tissue {
        let s = model
            .imu_names()
            .iter()
            .position(|n| *n == st.name)
            .unwrap();
        let phi = &on.soft_tissue_phi[s];
        let a = st.long_axis_sensor;
        let (mut err, mut err_acc, mut phid_max) = (0.0f64, 0.0f64, 0.0f64);
        for k in 1..phi.len() - 1 {
            // the mount's own turn rate, by a finite difference of its rotation angle
            let phid = (phi[k + 1] - phi[k - 1]) * rate / 2.0;
            let rt = rot(a, -phi[k]);
            let g = rt.mul_vec(&Vec3(triad(&off.clean, &st.name, "gyr", k))).0;
            let f = rt.mul_vec(&Vec3(triad(&off.clean, &st.name, "acc", k))).0;
            let g_on = triad(&on.clean, &st.name, "gyr", k);
            let f_on = triad(&on.clean, &st.name, "acc", k);
            for i in 0..3 {
                err = err.max((g_on[i] - g[i] - phid * a[i]).abs());
                err_acc = err_acc.max((f_on[i] - f[i]).abs());
            }
            phid_max = phid_max.max(phid.abs());
        }
        assert!(err < 2e-4, "{}: gyro off by {err} rad/s", st.name);
        assert!(
            err_acc < 1e-9,
            "{}: accelerometer off by {err_acc}",
            st.name
        );
        // the phi-dot term matters: leaving it out would fail the check above
        assert!(phid_max > 50.0 * 2e-4, "{}: phi' only {phid_max}", st.name);
    }
}

#[test]
fn soft_tissue_follows_the_axial_joint_by_the_fraction() {
    let model = person();
    let off = sim(&model, Motion::Drink, 100.0, "none", NoiseModel::none());
    let on = sim(
        &model,
        Motion::Drink,
        100.0,
        "soft-tissue",
        NoiseModel::none(),
    );
    let skin = on.report.skin.as_ref().unwrap();
    for (st, fraction) in skin.soft_tissue.iter().zip([-0.3, -0.15]) {
        assert_eq!(st.fraction, fraction);
        let q = col(&on.trial, &format!("{}.q", st.follows));
        let range =
            q.iter().cloned().fold(f64::MIN, f64::max) - q.iter().cloned().fold(f64::MAX, f64::min);
        assert!(range > 0.2, "{} moves only {range} rad", st.follows);
        let a = st.long_axis_sensor;
        // the turn from the readings alone: the rigid mount's specific force to the skin's,
        // about the long axis (the accelerometer sees the same vector in a turned frame)
        let (mut sxy, mut sxx, mut dev) = (0.0, 0.0, 0.0f64);
        for (k, &qk) in q.iter().enumerate() {
            let fa = triad(&off.clean, &st.name, "acc", k);
            let fb = triad(&on.clean, &st.name, "acc", k);
            let turn = -dot(a, cross(fa, fb)).atan2(dot(fa, fb) - dot(a, fa) * dot(a, fb));
            sxy += turn * qk;
            sxx += qk * qk;
            dev = dev.max((turn - fraction * qk).abs());
        }
        let slope = sxy / sxx;
        assert!(
            (slope - fraction).abs() < 0.01 * fraction.abs(),
            "{}: turn {slope} per rad of {}, not {fraction}",
            st.name,
            st.follows
        );
        // what is left is the wobble, small in a slow task
        assert!(
            dev <= st.wobble_absmax + 1e-9 && dev < 0.02,
            "{}: {dev}",
            st.name
        );
        assert!(
            st.phi_absmax > 0.9 * fraction.abs() * q.iter().fold(0.0f64, |m, x| m.max(x.abs()))
        );
    }
}

#[test]
fn random_mounting_is_seeded_in_range_reported_and_read() {
    let model = person();
    let a = sim(
        &model,
        Motion::Reach,
        100.0,
        "random-mount",
        NoiseModel::none(),
    );
    let b = sim(
        &model,
        Motion::Reach,
        100.0,
        "random-mount",
        NoiseModel::none(),
    );
    assert_eq!(a.report.skin, b.report.skin);
    let mounts = &a.report.skin.as_ref().unwrap().mounts;
    assert_eq!(mounts.len(), model.imus.len());
    let opts = SimOptions {
        seed: 4,
        ..SimOptions {
            motion: Motion::Reach,
            duration: 4.0,
            noise: NoiseModel::none(),
            skin: parse_skin("random-mount").unwrap(),
            ..SimOptions::default()
        }
    };
    let other = simulate_full(&model, &opts).unwrap();
    assert_ne!(other.report.skin.unwrap().mounts[0].angle, mounts[0].angle);
    let mut true_model = model.clone();
    for (m, (mount, name)) in mounts.iter().zip(model.imu_names()).enumerate() {
        assert_eq!(mount.name, name);
        assert!((MOUNT_ANGLE_MIN..=MOUNT_ANGLE_MAX).contains(&mount.angle));
        let off = dot(mount.offset, mount.offset).sqrt();
        assert!(
            (MOUNT_OFFSET_MIN..=MOUNT_OFFSET_MAX).contains(&off),
            "{off}"
        );
        // the nominal rotation turned by the drawn one is the reported true rotation
        let r0 = model.imus[m].rot_link_sensor;
        let r = r0.mul_mat(&rot(mount.axis, mount.angle));
        for i in 0..3 {
            for j in 0..3 {
                assert!((r.0[i][j] - mount.rot_link_sensor[i][j]).abs() < 1e-12);
            }
        }
        true_model.imus[m].rot_link_sensor = Mat3(mount.rot_link_sensor);
        true_model.imus[m].r_link_sensor = Vec3(mount.r_link_sensor);
    }
    let meta = a.report.to_json();
    assert!(meta.contains("\"mounts\"") && meta.contains("\"rot_link_sensor\""));
    // the readings are those of the reported true mounts, not of model.toml's
    let joints = model.joint_names();
    let row = |f: &str, k: usize| -> Vec<f64> {
        joints
            .iter()
            .map(|j| col(&a.clean, &format!("{j}.{f}"))[k])
            .collect()
    };
    let ny = 6 * model.imus.len() + 3 * model.markers.len();
    let (mut ht, mut hn) = (
        HostModel::<f64>::from_loaded(&true_model),
        HostModel::<f64>::from_loaded(&model),
    );
    let (mut yt, mut yn) = (vec![0.0; ny], vec![0.0; ny]);
    let (mut err_true, mut err_nominal) = (0.0f64, 0.0f64);
    for k in (0..a.clean.len()).step_by(10) {
        let (q, qd, qdd) = (row("q", k), row("qd", k), row("qdd", k));
        ht.sensors(&q, &qd, &qdd, &mut yt).unwrap();
        hn.sensors(&q, &qd, &qdd, &mut yn).unwrap();
        for (s, name) in model.imu_names().iter().enumerate() {
            for (i, kind) in ["gyr", "acc"].iter().enumerate() {
                let v = triad(&a.clean, name, kind, k);
                for c in 0..3 {
                    err_true = err_true.max((v[c] - yt[6 * s + 3 * i + c]).abs());
                    err_nominal = err_nominal.max((v[c] - yn[6 * s + 3 * i + c]).abs());
                }
            }
        }
    }
    assert!(err_true < 1e-9, "{err_true}");
    assert!(err_nominal > 0.1, "{err_nominal}");
}

#[test]
fn icm42688_white_noise_is_the_density_over_the_nyquist_band() {
    let rate = 100.0;
    let icm = NoiseModel::icm42688(rate);
    let (gs, as_) = (icm.gyro_noise, icm.acc_noise);
    // 2.8 mdps/sqrt(Hz) and 70 ug/sqrt(Hz) over 50 Hz
    assert!((gs - 0.0028f64.to_radians() * 50f64.sqrt()).abs() < 1e-15);
    assert!((as_ - 70e-6 * 9.80665 * 50f64.sqrt()).abs() < 1e-15);
    assert!((ICM42688_GYRO_DENSITY - 0.0028f64.to_radians()).abs() < 1e-18);
    assert!((ICM42688_ACC_DENSITY - 70e-6 * 9.80665).abs() < 1e-15);
    // the trial's residual after the reported fixed errors is that white noise (walks and
    // quantization off to see it alone)
    let noise = NoiseModel {
        gyro_bias_walk: 0.0,
        acc_bias_walk: 0.0,
        gyro_lsb: 0.0,
        acc_lsb: 0.0,
        ..icm.clone()
    };
    let model = person();
    let out = sim(&model, Motion::Comb, rate, "none", noise);
    for (kind, want) in [("gyr", gs), ("acc", as_)] {
        let (mut ss, mut n) = (0.0, 0.0);
        for (s, rep) in out.report.imus.iter().enumerate() {
            let (m, b) = if kind == "gyr" {
                (rep.gyro_matrix, rep.gyro_bias)
            } else {
                (rep.acc_matrix, rep.acc_bias)
            };
            let name = &model.imu_names()[s];
            for k in 0..out.trial.len() {
                let y = triad(&out.trial, name, kind, k);
                let c = Mat3(m).mul_vec(&Vec3(triad(&out.clean, name, kind, k))).0;
                for i in 0..3 {
                    let r = y[i] - c[i] - b[i];
                    ss += r * r;
                    n += 1.0;
                }
            }
        }
        let std = (ss / n).sqrt();
        // ~4800 samples: the std's own sampling error is ~1 %
        assert!((std / want - 1.0).abs() < 0.05, "{kind}: {std} vs {want}");
    }
    // the preset through the options: those values, the +-2000 deg/s and +-16 g ranges
    let p = sim(
        &model,
        Motion::Comb,
        rate,
        "icm42688",
        NoiseModel::default(),
    );
    assert_eq!(p.report.noise, icm);
    assert!((icm.gyro_range - 2000f64.to_radians()).abs() < 1e-12);
    assert!((icm.acc_range - 16.0 * 9.80665).abs() < 1e-12);
    // never silently: the preset with an error flag changed is refused, naming --skin
    let opts = SimOptions {
        noise: NoiseModel::none(),
        skin: parse_skin("icm42688").unwrap(),
        ..SimOptions::default()
    };
    let e = simulate_full(&model, &opts).unwrap_err().to_string();
    assert!(e.starts_with("--skin: icm42688"), "{e}");
}

#[test]
fn soft_tissue_tables_are_checked_on_loading() {
    let (t, u) = person_files();
    assert!(t.contains("[imu.soft_tissue]\nlong_axis = [0, 0, 1]\nfollows = \"shoulder_rotation\""));
    let unknown = t.replacen("fraction = -0.3", "fraction = -0.3\nstiffness = 3", 1);
    let e = load(&unknown, &u).unwrap_err();
    assert!(e.contains("unknown field `stiffness`"), "{e}");
    let big = t.replacen("fraction = -0.3", "fraction = -1.5", 1);
    let e = load(&big, &u).unwrap_err();
    assert!(
        e.contains("imu \"imu_upper_arm\": soft_tissue.fraction"),
        "{e}"
    );
    let zero = t.replacen("long_axis = [0, 0, 1]", "long_axis = [0, 0, 0]", 1);
    assert!(load(&zero, &u).unwrap_err().contains("long_axis"));
    // a joint the model does not have is refused when the artefact is simulated
    let wrong = t.replacen("\"shoulder_rotation\"", "\"knee\"", 1);
    let m = load(&wrong, &u).unwrap();
    let opts = SimOptions {
        motion: Motion::Reach,
        duration: 2.0,
        skin: parse_skin("soft-tissue").unwrap(),
        ..SimOptions::default()
    };
    let e = simulate_full(&m, &opts).unwrap_err().to_string();
    assert!(e.contains("--skin") && e.contains("\"knee\""), "{e}");
}

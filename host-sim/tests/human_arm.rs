//! `dynamocap model human-arm`: the seated person's trunk-and-arm model directory.
//!
//! Checked: the link masses against de Leva's (1996) Table 4 (percentages typed here again,
//! not taken from the generator), the URDF through urdf-rs and the project's loader (strict),
//! `model eval` on random states within the joint limits (M symmetric positive definite,
//! forward dynamics inverting M qdd + bias, the gravity torque equal to the gradient of a
//! potential energy from this file's own forward kinematics of the URDF), Pinocchio's CRBA
//! and RNEA on the same states (when a Python with `pinocchio` is found:
//! `DYNAMOCAP_PINOCCHIO_PYTHON`, else `python3`; SKIPPED without it, a failure under
//! `CI=true`), the left model as the mirror image of the right, and the refusals (adult
//! ranges, an existing directory).

// Index loops mirror the matrix algebra they check.
#![allow(clippy::needless_range_loop)]

mod support;
use std::path::Path;
use std::process::{Command, Output};

use dynamocap_codegen::{load_model_dir, LoadOptions};
use dynamocap_estimator::dynamics::kinematics::{positions, LinkState};
use dynamocap_estimator::BodyRef;
use serde_json::{json, Value};

const JOINTS: [&str; 10] = [
    "trunk_flexion",
    "trunk_lateral_bending",
    "trunk_rotation",
    "shoulder_flexion",
    "shoulder_abduction",
    "shoulder_rotation",
    "elbow_flexion",
    "forearm_pronation",
    "wrist_flexion",
    "wrist_deviation",
];
const IMUS: [&str; 4] = ["imu_sternum", "imu_upper_arm", "imu_forearm", "imu_hand"];

/// de Leva 1996 Table 4, % of body mass: head+neck, upper, middle, lower trunk, upper arm,
/// forearm, hand.
const MALE_PERCENT: [f64; 7] = [6.94, 15.96, 16.33, 11.17, 2.71, 1.62, 0.61];
const FEMALE_PERCENT: [f64; 7] = [6.68, 15.45, 14.65, 12.47, 2.55, 1.38, 0.56];
const MASSIVE_LINKS: [&str; 7] = [
    "head",
    "thorax",
    "abdomen",
    "pelvis",
    "upper_arm",
    "forearm",
    "hand",
];

use support::run;

fn ok(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "exit {:?}: {err}", o.status.code());
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Writes the model of the given flags into `dir`.
fn generate(dir: &Path, flags: &[&str]) {
    let mut args = vec!["model", "human-arm", "--out", s(dir)];
    args.extend_from_slice(flags);
    ok(&run(&args));
}

fn read_urdf(dir: &Path) -> urdf_rs::Robot {
    urdf_rs::read_file(dir.join("model.urdf")).expect("urdf-rs reads the URDF")
}

/// A small deterministic generator (xorshift), uniform in [0, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `count` random states (q within the URDF limits, kept 10 deg off the shoulder's
/// singular abduction of 90 deg; qd and tau moderate).
fn random_states(robot: &urdf_rs::Robot, count: usize, seed: u64) -> Vec<Value> {
    let mut r = Rng(seed);
    let limits: Vec<(f64, f64)> = JOINTS
        .iter()
        .map(|n| {
            let j = robot.joints.iter().find(|j| j.name == *n).unwrap();
            (j.limit.lower, j.limit.upper)
        })
        .collect();
    (0..count)
        .map(|_| {
            let q: Vec<f64> = limits
                .iter()
                .enumerate()
                .map(|(i, &(lo, hi))| loop {
                    let v = lo + (hi - lo) * r.next();
                    if i != 4 || (v.to_degrees() - 90.0).abs() > 10.0 {
                        break v;
                    }
                })
                .collect();
            let qd: Vec<f64> = (0..10).map(|_| 4.0 * r.next() - 2.0).collect();
            let tau: Vec<f64> = (0..10).map(|_| 20.0 * r.next() - 10.0).collect();
            json!({"q": q, "qd": qd, "tau": tau})
        })
        .collect()
}

/// `model eval` of `states` on the model in `dir`: the samples.
fn eval(dir: &Path, states: &[Value], tmp: &Path) -> Vec<Value> {
    let p = tmp.join("states.json");
    std::fs::write(&p, json!({ "states": states }).to_string()).unwrap();
    let out = ok(&run(&[
        "model",
        "eval",
        "--model-dir",
        s(dir),
        "--states",
        s(&p),
    ]));
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["joint_names"], json!(JOINTS));
    v["samples"].as_array().unwrap().clone()
}

fn vecf(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn matf(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(vecf).collect()
}

fn assert_near(what: &str, a: f64, b: f64, tol: f64) {
    assert!((a - b).abs() <= tol, "{what}: {a} vs {b} (tol {tol})");
}

#[test]
fn masses_and_lengths_follow_de_leva() {
    let tmp = tempfile::tempdir().unwrap();
    for (sex, pct, stature, upper_arm_mm) in [
        ("male", MALE_PERCENT, 1.741, 281.7),
        ("female", FEMALE_PERCENT, 1.735, 275.1),
    ] {
        for (h, m) in [(1.60, 55.0), (1.80, 80.0), (2.0, 110.0)] {
            let dir = tmp.path().join(format!("{sex}_{h}"));
            let (hs, ms) = (h.to_string(), m.to_string());
            generate(&dir, &["--height", &hs, "--mass", &ms, "--sex", sex]);
            let robot = read_urdf(&dir);
            let total: f64 = robot.links.iter().map(|l| l.inertial.mass.value).sum();
            let want = m * pct.iter().sum::<f64>() / 100.0;
            assert!(
                (total - want).abs() <= 0.01 * want,
                "{sex} {h} m {m} kg: links {total} kg, de Leva's share {want} kg"
            );
            for (link, p) in MASSIVE_LINKS.iter().zip(pct) {
                let l = robot.links.iter().find(|l| l.name == *link).unwrap();
                assert_near(link, l.inertial.mass.value, m * p / 100.0, 1e-9);
            }
            let elbow = robot
                .joints
                .iter()
                .find(|j| j.name == "elbow_flexion")
                .unwrap();
            assert_near(
                "upper arm length",
                -elbow.origin.xyz.0[2],
                upper_arm_mm / 1000.0 * h / stature,
                1e-9,
            );
        }
    }
}

#[test]
fn loads_in_urdf_rs_and_the_project_loader() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("arm");
    generate(&dir, &["--height", "1.75", "--mass", "72"]);
    let robot = read_urdf(&dir);
    assert_eq!(robot.links.len(), 13);
    let m = load_model_dir(&dir, LoadOptions { strict: true }).expect("loads strictly");
    assert_eq!(m.joint_names(), JOINTS);
    assert_eq!(m.imu_names(), IMUS);
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
    for info in &m.joint_info {
        let (lo, hi) = info.limits.expect("limits");
        assert!(lo <= 0.0 && hi > 0.0 && hi - lo < 2.0 * std::f64::consts::PI);
    }
    // the shoulder's three axes are orthogonal at q = 0 (flexion y, abduction x, rotation z)
    let ax: Vec<[f64; 3]> = m.joint_info[3..6].iter().map(|j| j.axis_urdf).collect();
    assert_eq!(ax, [[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]);
    let shown = ok(&run(&["model", "show", "--model-dir", s(&dir), "--strict"]));
    assert!(shown.contains("10 moving joints"), "{shown}");
    assert!(shown.contains("merged into it (fixed or locked joints): abdomen, head"));
}

/// The potential energy m g z summed over the links, from this file's own forward
/// kinematics of the URDF (every origin here has rpy 0, which is asserted).
fn potential(robot: &urdf_rs::Robot, q: &[f64]) -> f64 {
    type M3 = [[f64; 3]; 3];
    fn mul(a: &M3, b: &M3) -> M3 {
        let mut c = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                c[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
            }
        }
        c
    }
    fn apply(a: &M3, v: &[f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|i| (0..3).map(|k| a[i][k] * v[k]).sum())
    }
    fn axis_angle(a: &[f64; 3], t: f64) -> M3 {
        let (s, c) = t.sin_cos();
        let k = [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]];
        let kk = mul(&k, &k);
        let mut r = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] = if i == j { 1.0 } else { 0.0 } + s * k[i][j] + (1.0 - c) * kk[i][j];
            }
        }
        r
    }
    let mut pose: std::collections::HashMap<&str, (M3, [f64; 3])> = Default::default();
    let eye = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    pose.insert("pelvis", (eye, [0.0; 3]));
    // joints are written parents first
    for j in &robot.joints {
        assert_eq!(j.origin.rpy.0, [0.0; 3]);
        let (rp, pp) = pose[j.parent.link.as_str()];
        let o = apply(&rp, &j.origin.xyz.0);
        let p = [pp[0] + o[0], pp[1] + o[1], pp[2] + o[2]];
        let r = match JOINTS.iter().position(|n| *n == j.name) {
            Some(i) => mul(&rp, &axis_angle(&j.axis.xyz.0, q[i])),
            None => rp,
        };
        pose.insert(j.child.link.as_str(), (r, p));
    }
    robot
        .links
        .iter()
        .map(|l| {
            let (r, p) = pose[l.name.as_str()];
            let c = apply(&r, &l.inertial.origin.xyz.0);
            l.inertial.mass.value * 9.81 * (p[2] + c[2])
        })
        .sum()
}

/// Cholesky of a symmetric matrix: false when it is not positive definite.
fn positive_definite(m: &[Vec<f64>]) -> bool {
    let n = m.len();
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = m[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            if i == j {
                if s <= 0.0 {
                    return false;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    true
}

#[test]
fn model_eval_is_consistent_over_random_states_within_limits() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("arm");
    generate(&dir, &["--height", "1.82", "--mass", "85"]);
    let robot = read_urdf(&dir);
    let states = random_states(&robot, 40, 0x5eed);
    let got = eval(&dir, &states, tmp.path());
    // the same states at rest: the bias is the gravity torque
    let rest: Vec<Value> = states
        .iter()
        .map(|st| json!({"q": st["q"], "qd": vec![0.0; 10], "tau": vec![0.0; 10]}))
        .collect();
    let gravity = eval(&dir, &rest, tmp.path());
    for (k, (st, g)) in states.iter().zip(&got).enumerate() {
        let mm = matf(&g["M"]);
        let (bias, qdd, tau) = (vecf(&g["bias"]), vecf(&g["qdd"]), vecf(&st["tau"]));
        let scale = mm.iter().flatten().fold(0.0f64, |a, x| a.max(x.abs()));
        for i in 0..10 {
            for j in 0..10 {
                assert_near(
                    &format!("[{k}] M symmetric"),
                    mm[i][j],
                    mm[j][i],
                    1e-12 * scale,
                );
            }
            // forward dynamics inverts M qdd + bias = tau
            let lhs: f64 = (0..10).map(|j| mm[i][j] * qdd[j]).sum::<f64>() + bias[i];
            assert_near(
                &format!("[{k}] M qdd + bias"),
                lhs,
                tau[i],
                1e-8 * (1.0 + tau[i].abs()),
            );
        }
        assert!(
            positive_definite(&mm),
            "[{k}] M not positive definite: {mm:?}"
        );
        // gravity torque = dV/dq by central differences of this file's potential energy
        let q = vecf(&st["q"]);
        let grav = vecf(&gravity[k]["bias"]);
        for i in 0..10 {
            let h = 1e-6;
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[i] += h;
            qm[i] -= h;
            let fd = (potential(&robot, &qp) - potential(&robot, &qm)) / (2.0 * h);
            assert_near(
                &format!("[{k}] G[{}]", JOINTS[i]),
                grav[i],
                fd,
                1e-6 * (1.0 + fd.abs()),
            );
        }
    }
}

/// The Python interpreter with `pinocchio`, if any (under `CI=true` it must exist).
fn pinocchio_python() -> Option<String> {
    support::python_with("pinocchio", "DYNAMOCAP_PINOCCHIO_PYTHON", "pip install pin")
}

/// Pinocchio's CRBA (full symmetric M) and RNEA(q, qd, qdd) per state of a JSON file.
const PINOCCHIO_SCRIPT: &str = r#"
import json, sys
import numpy as np
import pinocchio as pin
model = pin.buildModelFromUrdf(sys.argv[1])
data = model.createData()
states = json.load(open(sys.argv[2]))["states"]
out = {"names": [n for n in model.names[1:]], "samples": []}
for s in states:
    q, qd, qdd = (np.array(s[k]) for k in ("q", "qd", "qdd"))
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    tau = pin.rnea(model, data, q, qd, qdd)
    out["samples"].append({"M": M.tolist(), "tau": tau.tolist()})
print(json.dumps(out))
"#;

#[test]
fn matches_pinocchio() {
    let Some(py) = pinocchio_python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    for (side, sex) in [("right", "male"), ("left", "female")] {
        let dir = tmp.path().join(side);
        generate(
            &dir,
            &[
                "--height", "1.7", "--mass", "66", "--side", side, "--sex", sex,
            ],
        );
        let states = random_states(&read_urdf(&dir), 20, 7);
        let got = eval(&dir, &states, tmp.path());
        // Pinocchio's inverse dynamics at our forward dynamics' qdd must give back tau
        let with_qdd: Vec<Value> = states
            .iter()
            .zip(&got)
            .map(|(st, g)| json!({"q": st["q"], "qd": st["qd"], "qdd": g["qdd"]}))
            .collect();
        let p = tmp.path().join("pin_states.json");
        std::fs::write(&p, json!({ "states": with_qdd }).to_string()).unwrap();
        let o = Command::new(&py)
            .args(["-c", PINOCCHIO_SCRIPT, s(&dir.join("model.urdf")), s(&p)])
            .output()
            .unwrap();
        let v: Value = serde_json::from_str(&ok(&o)).unwrap();
        assert_eq!(v["names"], json!(JOINTS));
        for (k, ((st, g), pinv)) in states
            .iter()
            .zip(&got)
            .zip(v["samples"].as_array().unwrap())
            .enumerate()
        {
            let (a, b) = (matf(&g["M"]), matf(&pinv["M"]));
            for i in 0..10 {
                for j in 0..10 {
                    assert_near(
                        &format!("{side} [{k}] M[{i}][{j}]"),
                        a[i][j],
                        b[i][j],
                        1e-10,
                    );
                }
            }
            let (tau, pt) = (vecf(&st["tau"]), vecf(&pinv["tau"]));
            for i in 0..10 {
                assert_near(&format!("{side} [{k}] RNEA[{i}]"), pt[i], tau[i], 1e-8);
            }
        }
    }
}

/// World positions of the IMUs at `q` through the project's kinematics.
fn imu_positions(dir: &Path, q: &[f64]) -> Vec<[f64; 3]> {
    let m = load_model_dir(dir, LoadOptions::default()).unwrap();
    let mut links = vec![LinkState::<f64>::new(); m.dof()];
    positions(&m.multibody(), q, &mut links);
    m.imus
        .iter()
        .map(|imu| {
            let BodyRef::Joint(b) = imu.body else {
                panic!("IMU on the root")
            };
            let (l, r) = (&links[b], imu.r_link_sensor);
            (l.p_world + l.rot_world.mul_vec(&r)).0
        })
        .collect()
}

#[test]
fn the_left_arm_mirrors_the_right() {
    let tmp = tempfile::tempdir().unwrap();
    let (right, left) = (tmp.path().join("right"), tmp.path().join("left"));
    generate(&right, &["--height", "1.9", "--mass", "90"]);
    generate(
        &left,
        &["--height", "1.9", "--mass", "90", "--side", "left"],
    );
    let states = random_states(&read_urdf(&right), 10, 3);
    let (r, l) = (
        eval(&right, &states, tmp.path()),
        eval(&left, &states, tmp.path()),
    );
    let close = |what: &str, a: &[f64], b: &[f64]| {
        for (x, y) in a.iter().zip(b) {
            assert_near(what, *x, *y, 1e-9 * (1.0 + y.abs()));
        }
    };
    for (k, (a, b)) in r.iter().zip(&l).enumerate() {
        // the same angles are the mirrored motion: same mass matrix, torques, accelerations
        let flat = |v: &Value| matf(v).concat();
        close(&format!("[{k}] M"), &flat(&a["M"]), &flat(&b["M"]));
        close(&format!("[{k}] bias"), &vecf(&a["bias"]), &vecf(&b["bias"]));
        close(&format!("[{k}] qdd"), &vecf(&a["qdd"]), &vecf(&b["qdd"]));
        // readings in mirrored right-handed sensor frames: acc (a vector) as M a, gyro (an
        // axial vector) as -M w, M = diag(1, -1, 1)
        for imu in IMUS {
            let (ga, gb) = (vecf(&a["imu"][imu]["gyro"]), vecf(&b["imu"][imu]["gyro"]));
            let (aa, ab) = (vecf(&a["imu"][imu]["acc"]), vecf(&b["imu"][imu]["acc"]));
            close(imu, &[-ga[0], ga[1], -ga[2]], &gb);
            close(imu, &[aa[0], -aa[1], aa[2]], &ab);
        }
        let q = vecf(&states[k]["q"]);
        for (pa, pb) in imu_positions(&right, &q)
            .iter()
            .zip(imu_positions(&left, &q))
        {
            close("IMU position", &[pa[0], -pa[1], pa[2]], &pb);
        }
    }
    // and the arm is on its side: the right hand at y < 0 at rest
    let p = imu_positions(&right, &[0.0; 10]);
    assert!(p[3][1] < -0.1 && imu_positions(&left, &[0.0; 10])[3][1] > 0.1);
}

#[test]
fn out_of_range_bodies_are_refused_with_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("never");
    for (h, m, want) in [
        (
            "1.2",
            "40",
            "--height 1.2 m is outside the adult range 1.40-2.10 m",
        ),
        ("2.3", "90", "--height 2.3 m is outside the adult range"),
        (
            "1.75",
            "30",
            "--mass 30 kg is outside the adult range 35-150 kg",
        ),
        ("1.75", "160", "--mass 160 kg is outside"),
        (
            "1.45",
            "120",
            "body mass index of 57.1 kg/m^2, outside 15-50",
        ),
        ("2.05", "50", "body mass index of 11.9"),
        ("NaN", "70", "--height NaN m is outside"),
    ] {
        let o = run(&[
            "model",
            "human-arm",
            "--height",
            h,
            "--mass",
            m,
            "--out",
            s(&dir),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{h} {m}: {err}");
        assert!(err.contains(want), "{h} {m}: {err}");
        assert!(!dir.exists(), "nothing written");
    }
    let o = run(&[
        "model",
        "human-arm",
        "--height",
        "1.7",
        "--mass",
        "60",
        "--side",
        "up",
        "--out",
        s(&dir),
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn an_existing_directory_is_replaced_only_with_force() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("arm");
    // an existing empty directory is filled
    std::fs::create_dir(&dir).unwrap();
    generate(&dir, &["--height", "1.75", "--mass", "70"]);
    let before = std::fs::read_to_string(dir.join("model.urdf")).unwrap();
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    let args = |force: bool| {
        let mut a = vec![
            "model",
            "human-arm",
            "--height",
            "1.6",
            "--mass",
            "55",
            "--out",
            s(&dir),
        ];
        if force {
            a.push("--force");
        }
        run(&a)
    };
    let o = args(false);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("already holds filter.toml, model.toml, model.urdf, notes.txt; use --force"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("model.urdf")).unwrap(),
        before
    );
    ok(&args(true));
    let after = std::fs::read_to_string(dir.join("model.urdf")).unwrap();
    assert_ne!(after, before);
    assert!(after.contains("height 1.6 m, mass 55 kg"));
    assert_eq!(
        std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
        "mine"
    );
    // no staging directory left behind
    let names: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().collect();
    assert_eq!(names.len(), 1, "{names:?}");
}

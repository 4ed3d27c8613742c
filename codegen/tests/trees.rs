//! Loader tests on whole trees: a robot URDF as the public collections write them, a
//! branched tree, a chain with massless links (a 3-DoF joint), fixed-joint merging and
//! sensor re-attachment, `[locked]` joints against the equivalent reduced model, a
//! humanoid-like tree with more than 30 joints, and the `model show` text.

mod common;
use common::*;
use dynamocap_codegen::{describe, load_model_dir, DerivativeBuffers, HostModel, LoadOptions};
use dynamocap_estimator::{BodyRef, DynamicsModel, JointKind, Mat3, Vec3};

// ---------------------------------------------------------------- real-world URDF

/// A URDF in the style of the ROS robot descriptions (xacro output): an XML declaration,
/// comments, a xacro namespace, top-level materials, visual and collision meshes,
/// `<transmission>`, `<gazebo>` (top-level and with plugins), a `world` link, a link
/// without `<inertial>`, a continuous joint without `<limit>`, joints without `<origin>`,
/// `<dynamics>`, `<safety_controller>`, `<calibration>`, a mimic finger, scientific
/// notation and irregular whitespace. Kept as a data file, so that it reads as XML.
const ROS_STYLE: &str = include_str!("data/ros_style.urdf");

const ROS_STYLE_TOML: &str = r#"
urdf = "model.urdf"
gravity = [0.0, 0.0, -9.81]
[locked]
finger_right_joint = 0.02

[[imu]]
name = "imu_cam"
link = "camera_optical_frame"
xyz = [0.0, 0.0, 0.0]

[[imu]]
name = "imu_upper"
link = "upper_arm_link"
xyz = [0.02, 0.0, 0.2]
rpy = [0.0, 0.0, 1.0]

[[marker]]
name = "base_marker"
link = "base_link"
xyz = [0.1, 0.0, 0.0]
"#;

#[test]
fn ros_style_urdf_loads() {
    let m = load_ok(ROS_STYLE_TOML, ROS_STYLE);
    assert_eq!(m.name, "demo_arm");
    assert_eq!(m.root_link, "world");
    assert_eq!(m.root_merged_links, ["base_link"]);
    assert_eq!(
        m.joint_names(),
        [
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_joint",
            "finger_left_joint"
        ]
    );
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
    assert_eq!(m.joint_info[3].urdf_type, "continuous");
    assert_eq!(m.joint_info[3].limits, None);
    assert_eq!(m.joint_info[4].limits, Some((0.0, 0.04)));
    assert_eq!(m.joints[4].kind, JointKind::Prismatic);
    assert_eq!(
        m.joint_info[3].merged_links,
        ["flange", "camera_optical_frame", "finger_right"]
    );
    // the wrist body carries its own and the locked finger's mass
    assert!((m.joints[3].mass - 1.319).abs() < 1e-12);
    assert_eq!(m.imu_info[0].body_link, "wrist_link");
    assert_eq!(m.imus[0].body, BodyRef::Joint(3));
    assert_eq!(m.markers[0].body, BodyRef::Root);
    // the world joint's offset is in the first joint's placement
    assert!((m.joints[0].r_parent_joint.0[2] - (0.5 + 0.089159)).abs() < 1e-12);
    let (q, qd, tau) = state(m.dof(), 1);
    check_identities(&m, &q, &qd, &tau);
}

#[test]
fn ros_style_urdf_without_lock_rejects_the_mimic() {
    let t = ROS_STYLE_TOML.replace("finger_right_joint = 0.02", "");
    let msg = load_err(&t, ROS_STYLE);
    assert_mentions(&msg, &["mimic", "finger_right_joint", "[locked]"]);
}

#[test]
fn urdf_1_2_limits_and_quaternions_are_accepted() {
    // URDF 1.1+ `quat_xyzw` origins and 1.2 omitted limits (infinite) are handled
    let u = r#"<robot name="v12" version="1.2">
      <link name="base"/>
      <link name="a"><inertial><mass value="1"/><origin xyz="0.1 0 0"/>
        <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
      <joint name="j" type="revolute"><parent link="base"/><child link="a"/>
        <origin xyz="0 0 0" quat_xyzw="0 0 0.7071067811865476 0.7071067811865476"/>
        <axis xyz="0 0 1"/><limit effort="1"/></joint>
    </robot>"#;
    let m = load_ok(&toml(""), u);
    assert_eq!(m.joint_info[0].limits, None);
    let r = m.joints[0].rot_parent_joint.0;
    assert!((r[1][0] - 1.0).abs() < 1e-12, "{r:?}");
}

// ---------------------------------------------------------------- branched tree

fn arm_segment(side: &str, sign: f64) -> (String, String) {
    // The upper arm, forearm and hand: (link, mass, COM, principal inertia) ...
    let bodies = [
        ("upper", 2.0, [0.0, 0.0, -0.15], [0.02, 0.02, 0.004]),
        ("fore", 1.2, [0.0, 0.0, -0.12], [0.01, 0.01, 0.002]),
        ("hand", 0.4, [0.0, 0.0, -0.05], [0.001, 0.0012, 0.0008]),
    ];
    // ... and the revolute joint into each, from the torso down: (joint, xyz, rpy, axis).
    let joints = [
        (
            "shoulder",
            [0.0, sign * 0.2, 0.4],
            [sign * 0.1, 0.0, 0.0],
            [1.0, 0.0, 0.0],
        ),
        ("elbow", [0.0, 0.0, -0.3], [0.0, 0.2, 0.0], [0.0, 1.0, 0.0]),
        ("wrist", [0.0, 0.0, -0.25], [0.0, 0.0, 0.3], [0.0, 0.0, 1.0]),
    ];
    let (mut links, mut chain) = (String::new(), String::new());
    let mut parent = "torso".to_string();
    for ((body, mass, com, inertia), (name, xyz, rpy, axis)) in bodies.into_iter().zip(joints) {
        let child = format!("{side}_{body}");
        links += &link(&child, Some((mass, com, inertia)));
        let name = format!("{side}_{name}");
        chain += &joint(&name, "revolute", &parent, &child, xyz, rpy, Some(axis));
        parent = child;
    }
    (links, chain)
}

/// torso (root) with a neck and two arms; URDF joint order interleaves the arms.
fn two_arms(with_right: bool) -> String {
    let (ll, lj) = arm_segment("l", 1.0);
    let (rl, rj) = arm_segment("r", -1.0);
    let lj: Vec<&str> = lj.split_inclusive("</joint>\n").collect();
    let rj: Vec<&str> = rj.split_inclusive("</joint>\n").collect();
    let neck = rev_at("neck", "torso", "head", [0.0, 0.0, 0.5], [0.0, 0.0, 1.0]);
    let mut joints = neck;
    for k in 0..3 {
        joints += lj[k];
        if with_right {
            joints += rj[k];
        }
    }
    robot(&format!(
        "{}{}{}{}{}",
        body("torso"),
        link("head", Some((4.0, [0.0, 0.02, 0.1], [0.02, 0.02, 0.015]))),
        ll,
        if with_right { rl } else { String::new() },
        joints
    ))
}

const HAND_IMUS: &str = "[[imu]]\nname = \"imu_l\"\nlink = \"l_hand\"\nxyz = [0.0, 0.01, -0.05]\n\
                         [[imu]]\nname = \"imu_r\"\nlink = \"r_hand\"\nxyz = [0.0, -0.01, -0.05]\n";

#[test]
fn branched_tree_order_and_parents() {
    let m = load_ok(&toml(HAND_IMUS), &two_arms(true));
    assert_eq!(
        m.joint_names(),
        [
            "neck",
            "l_shoulder",
            "l_elbow",
            "l_wrist",
            "r_shoulder",
            "r_elbow",
            "r_wrist"
        ]
    );
    let parents: Vec<BodyRef> = m.joints.iter().map(|j| j.parent).collect();
    use BodyRef::*;
    assert_eq!(
        parents,
        [Root, Root, Joint(1), Joint(2), Root, Joint(4), Joint(5)]
    );
    assert_eq!(m.imus[0].body, Joint(3));
    assert_eq!(m.imus[1].body, Joint(6));
    m.multibody().check().unwrap();
}

#[test]
fn branched_tree_dynamics_decouple_the_branches() {
    let full = load_ok(&toml(HAND_IMUS), &two_arms(true));
    let left_only = load_ok(
        &toml("[[imu]]\nname = \"imu_l\"\nlink = \"l_hand\"\nxyz = [0.0, 0.01, -0.05]\n"),
        &two_arms(false),
    );
    assert_eq!(left_only.dof(), 4);
    let n = full.dof();
    for seed in 0..4 {
        let (q, qd, tau) = state(n, seed);
        check_identities(&full, &q, &qd, &tau);
        let e = eval(&full, &q, &qd, &tau);
        // a fixed torso: the branches do not couple through M
        let left = [1usize, 2, 3];
        let others = [0usize, 4, 5, 6];
        for &i in &left {
            for &j in &others {
                assert_eq!(e.m[i * n + j], 0.0, "M[{i}][{j}]");
            }
        }
        for &i in &[4usize, 5, 6] {
            assert_eq!(e.m[i * n], 0.0, "M[{i}][neck]");
        }
        // the left-arm block and the left arm's readings equal those of the left arm alone
        let sub = |v: &[f64]| [0usize, 1, 2, 3].map(|i| v[i]).to_vec();
        let el = eval(&left_only, &sub(&q), &sub(&qd), &sub(&tau));
        for (a, &i) in [0usize, 1, 2, 3].iter().enumerate() {
            for (b, &j) in [0usize, 1, 2, 3].iter().enumerate() {
                assert!((e.m[i * n + j] - el.m[a * 4 + b]).abs() < 1e-14);
            }
        }
        assert_close("left qdd", &sub(&e.qdd), &el.qdd, 1e-12);
        assert_close("left bias", &sub(&e.bias), &el.bias, 1e-12);
        assert_close("left imu", &e.y[..6], &el.y[..6], 1e-12);
        // the left hand IMU does not see the right arm
        let mut h = HostModel::<f64>::from_loaded(&full);
        let mut buf = DerivativeBuffers::<f64>::new(n, 12);
        h.derivatives(&q, &qd, &tau, &mut buf.view()).unwrap();
        for r in 0..6 {
            for c in [4usize, 5, 6] {
                assert_eq!(buf.dy_dq[r * n + c], 0.0);
                assert_eq!(buf.dy_dqd[r * n + c], 0.0);
                assert_eq!(buf.dy_dtau[r * n + c], 0.0);
            }
        }
    }
}

// ---------------------------------------------------------------- massless links

/// A 3-DoF (x, y, z) ball joint made of revolute joints through two massless links,
/// carrying one rigid body with COM offset `c` and inertia `i` (diagonal), with an IMU.
fn ball_joint(c: [f64; 3], i: [f64; 3]) -> String {
    robot(&format!(
        "{}{}{}{}{}{}{}",
        body("base"),
        link("m1", None),
        link("m2", None),
        link("seg", Some((2.5, c, i))),
        rev_at("rx", "base", "m1", [0.0, 0.0, 0.3], [1.0, 0.0, 0.0]),
        rev_at("ry", "m1", "m2", [0.0; 3], [0.0, 1.0, 0.0]),
        joint(
            "rz",
            "continuous",
            "m2",
            "seg",
            [0.0; 3],
            [0.0; 3],
            Some([0.0, 0.0, 1.0])
        ),
    ))
}

fn rot(axis: usize, a: f64) -> Mat3<f64> {
    let mut e = [0.0; 3];
    e[axis] = 1.0;
    Mat3::<f64>::axis_angle(&Vec3(e), a.sin(), a.cos())
}

#[test]
fn chain_with_massless_links_matches_rigid_body_energy() {
    let c = [0.05, -0.02, 0.2];
    let inertia = [0.03, 0.025, 0.01];
    let g = 9.81;
    let m = load_ok(
        &toml("[[imu]]\nname = \"imu\"\nlink = \"seg\"\nxyz = [0.0, 0.0, 0.0]"),
        &ball_joint(c, inertia),
    );
    assert_eq!(m.dof(), 3);
    assert!(m.warnings.is_empty());
    assert_eq!(m.joints[0].mass, 0.0);
    assert_eq!(m.joints[1].mass, 0.0);
    for seed in 0..5 {
        let (q, qd, tau) = state(3, seed + 10);
        let q: Vec<f64> = q.iter().map(|x| x * 0.8).collect();
        check_identities(&m, &q, &qd, &tau);
        // independent rigid-body kinematics of the 3-DoF joint
        let r1 = rot(0, q[0]);
        let r2 = r1.mul_mat(&rot(1, q[1]));
        let r3 = r2.mul_mat(&rot(2, q[2]));
        let cols = [
            Vec3([1.0, 0.0, 0.0]),
            r1.mul_vec(&Vec3([0.0, 1.0, 0.0])),
            r2.mul_vec(&Vec3([0.0, 0.0, 1.0])),
        ];
        let p = r3.mul_vec(&Vec3(c));
        let iw = r3
            .mul_mat(&Mat3([
                [inertia[0], 0.0, 0.0],
                [0.0, inertia[1], 0.0],
                [0.0, 0.0, inertia[2]],
            ]))
            .mul_mat(&r3.transpose());
        let energy = |v: &[f64; 3]| {
            let w = cols[0].scale(v[0]) + cols[1].scale(v[1]) + cols[2].scale(v[2]);
            let vc = w.cross(&p);
            0.5 * 2.5 * vc.dot(&vc) + 0.5 * w.dot(&iw.mul_vec(&w))
        };
        let e = eval(&m, &q, &qd, &tau);
        for i in 0..3 {
            for j in 0..3 {
                let mut ei = [0.0; 3];
                let mut ej = [0.0; 3];
                let mut eij = [0.0; 3];
                ei[i] = 1.0;
                ej[j] = 1.0;
                eij[i] += 1.0;
                eij[j] += 1.0;
                let mij = if i == j {
                    2.0 * energy(&ei)
                } else {
                    energy(&eij) - energy(&ei) - energy(&ej)
                };
                assert!(
                    (e.m[i * 3 + j] - mij).abs() < 1e-12,
                    "M[{i}][{j}] {} vs {mij}",
                    e.m[i * 3 + j]
                );
            }
        }
        // gravity torque: dV/dq with V = m g z_com, by central differences of the
        // independent kinematics
        let zc = |q: &[f64]| {
            let r = rot(0, q[0]).mul_mat(&rot(1, q[1])).mul_mat(&rot(2, q[2]));
            r.mul_vec(&Vec3(c)).0[2]
        };
        let mut gq = vec![0.0; 3];
        let mut h = HostModel::<f64>::from_loaded(&m);
        h.inverse_dynamics(&q, &[0.0; 3], &[0.0; 3], &mut gq)
            .unwrap();
        for i in 0..3 {
            let (mut a, mut b) = (q.clone(), q.clone());
            a[i] += 1e-6;
            b[i] -= 1e-6;
            let dv = 2.5 * g * (zc(&a) - zc(&b)) / 2e-6;
            assert!((gq[i] - dv).abs() < 1e-7, "G[{i}] {} vs {dv}", gq[i]);
        }
        // gyro = angular velocity in the segment frame
        let w = cols[0].scale(qd[0]) + cols[1].scale(qd[1]) + cols[2].scale(qd[2]);
        let wl = r3.transpose().mul_vec(&w);
        assert_close("gyro", &e.y[..3], &wl.0, 1e-12);
    }
}

#[test]
fn chain_of_fixed_massless_links_reattaches_sensors() {
    // seg -> (fixed) a -> (fixed) b, both massless; IMU and marker on b
    let u = robot(&format!(
        "{}{}{}{}{}{}{}",
        body("base"),
        body("seg"),
        link("a", None),
        link("b", None),
        rev("j", "base", "seg", [0.0, 0.0, 1.0]),
        joint(
            "fa",
            "fixed",
            "seg",
            "a",
            [0.1, 0.2, 0.0],
            [0.3, 0.0, 0.0],
            None
        ),
        joint(
            "fb",
            "fixed",
            "a",
            "b",
            [0.0, 0.0, 0.05],
            [0.0, -0.4, 0.7],
            None
        ),
    ));
    let t = toml(
        "[[imu]]\nname = \"imu_b\"\nlink = \"b\"\nxyz = [0.01, 0.02, 0.03]\nrpy = [0.1, 0.2, 0.3]\n\
         [[marker]]\nname = \"mk_b\"\nlink = \"b\"\nxyz = [0.0, 0.0, 0.1]\n",
    );
    let m = load_ok(&t, &u);
    assert_eq!(m.dof(), 1);
    assert_eq!(m.joint_info[0].merged_links, ["a", "b"]);
    assert_eq!(m.imu_info[0].link, "b");
    assert_eq!(m.imu_info[0].body_link, "seg");
    assert_eq!(m.marker_info[0].body_link, "seg");
    let ra = Mat3::from_rpy(0.3, 0.0, 0.0);
    let rb = ra.mul_mat(&Mat3::from_rpy(0.0, -0.4, 0.7));
    let pb = Vec3([0.1, 0.2, 0.0]) + ra.mul_vec(&Vec3([0.0, 0.0, 0.05]));
    let p_imu = pb + rb.mul_vec(&Vec3([0.01, 0.02, 0.03]));
    let r_imu = rb.mul_mat(&Mat3::from_rpy(0.1, 0.2, 0.3));
    assert_close("imu xyz", &m.imus[0].r_link_sensor.0, &p_imu.0, 1e-15);
    for k in 0..3 {
        assert_close(
            "imu rot",
            &m.imus[0].rot_link_sensor.0[k],
            &r_imu.0[k],
            1e-15,
        );
    }
    let p_mk = pb + rb.mul_vec(&Vec3([0.0, 0.0, 0.1]));
    assert_close("marker", &m.markers[0].r_link_marker.0, &p_mk.0, 1e-15);
}

#[test]
fn fixed_child_inertia_is_lumped_with_parallel_axis() {
    let u = robot(&format!(
        "{}{}{}{}{}",
        body("base"),
        link("seg", Some((2.0, [0.0; 3], [0.01, 0.01, 0.01]))),
        "<link name=\"tool\"><inertial><origin xyz=\"0.1 0 0\" rpy=\"1.5707963267948966 0 0\"/>\
         <mass value=\"1\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.02\" iyz=\"0\" izz=\"0.03\"/>\
         </inertial></link>",
        rev("j", "base", "seg", [0.0, 0.0, 1.0]),
        joint(
            "tool_joint",
            "fixed",
            "seg",
            "tool",
            [0.3, 0.0, 0.0],
            [0.0, 0.0, std::f64::consts::FRAC_PI_2],
            None
        ),
    ));
    let m = load_ok(&toml(""), &u);
    let j = &m.joints[0];
    assert!((j.mass - 3.0).abs() < 1e-15);
    // tool COM in seg: (0.3, 0, 0) + Rz(90)(0.1, 0, 0) = (0.3, 0.1, 0)
    let com = [0.1, 0.1 / 3.0, 0.0];
    assert_close("com", &j.com.0, &com, 1e-14);
    // tool axes in seg: Rz(90) Rx(90) diag(0.01, 0.02, 0.03) -> diag(0.03, 0.01, 0.02)
    let parts = [
        (2.0, [0.0, 0.0, 0.0], [0.01, 0.01, 0.01]),
        (1.0, [0.3, 0.1, 0.0], [0.03, 0.01, 0.02]),
    ];
    let mut expect = [[0.0; 3]; 3];
    for (mass, p, d) in parts {
        let r = [p[0] - com[0], p[1] - com[1], p[2] - com[2]];
        let rr = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
        for a in 0..3 {
            for b in 0..3 {
                let delta = if a == b { 1.0 } else { 0.0 };
                expect[a][b] += d[a] * delta + mass * (rr * delta - r[a] * r[b]);
            }
        }
    }
    for (a, row) in expect.iter().enumerate() {
        assert_close("inertia", &j.inertia_com.0[a], row, 1e-14);
    }
}

// ---------------------------------------------------------------- [locked]

/// A 4-joint arm with rpy on every origin and a skew axis; `j2` (revolute) and `slide`
/// (prismatic) are the joints to lock. `j2_type`/`j2_origin` and `slide_*` let the test
/// write the reduced model.
fn lockable(j2: (&str, [f64; 3], [f64; 3]), slide: (&str, [f64; 3], [f64; 3])) -> String {
    robot(&format!(
        "{}{}{}{}{}{}{}{}{}",
        body("base"),
        link("l1", Some((1.5, [0.02, 0.01, 0.1], [0.02, 0.018, 0.01]))),
        link("l2", Some((1.1, [0.1, -0.01, 0.0], [0.004, 0.012, 0.011]))),
        link(
            "l3",
            Some((0.7, [0.05, 0.02, -0.01], [0.003, 0.005, 0.004]))
        ),
        link(
            "l4",
            Some((0.3, [0.0, 0.0, 0.04], [0.0008, 0.0009, 0.0005]))
        ),
        joint(
            "j1",
            "revolute",
            "base",
            "l1",
            [0.0, 0.0, 0.1],
            [0.0, 0.0, 0.3],
            Some([0.0, 0.0, 1.0])
        ),
        joint("j2", j2.0, "l1", "l2", j2.1, j2.2, Some([0.6, 0.0, 0.8])),
        joint(
            "j3",
            "revolute",
            "l2",
            "l3",
            [0.25, 0.02, -0.03],
            [-0.3, 0.5, 0.2],
            Some([0.0, 1.0, 0.0])
        ),
        joint(
            "slide",
            slide.0,
            "l3",
            "l4",
            slide.1,
            slide.2,
            Some([0.0, 0.6, -0.8])
        ),
    ))
}

const LOCK_SENSORS: &str =
    "[[imu]]\nname = \"imu2\"\nlink = \"l2\"\nxyz = [0.05, -0.02, 0.03]\nrpy = [0.3, -0.6, 1.1]\n\
    [[imu]]\nname = \"imu4\"\nlink = \"l4\"\nxyz = [0.0, 0.01, 0.02]\n\
    [[marker]]\nname = \"m2\"\nlink = \"l2\"\nxyz = [0.15, 0.01, 0.0]\n\
    [[marker]]\nname = \"m4\"\nlink = \"l4\"\nxyz = [0.0, 0.0, 0.05]\n";

#[test]
fn locked_joints_equal_the_reduced_model() {
    let j2_xyz = [0.05, 0.0, 0.3];
    let j2_rpy = [0.4, -0.2, 0.1];
    let s_xyz = [0.1, 0.05, 0.02];
    let s_rpy = [0.2, 0.3, -0.4];
    let full = lockable(("revolute", j2_xyz, j2_rpy), ("prismatic", s_xyz, s_rpy));
    let (v2, vs): (f64, f64) = (0.7, 0.05);
    let locked = load_ok(
        &toml(&format!(
            "[locked]\nj2 = {v2}\nslide = {vs}\n{LOCK_SENSORS}"
        )),
        &full,
    );
    // the reduced model: the joint turned fixed, its motion put into the origin
    let a = Vec3([0.6, 0.0, 0.8]);
    let r2 = Mat3::from_rpy(j2_rpy[0], j2_rpy[1], j2_rpy[2]).mul_mat(&Mat3::<f64>::axis_angle(
        &a,
        v2.sin(),
        v2.cos(),
    ));
    let rs = Mat3::from_rpy(s_rpy[0], s_rpy[1], s_rpy[2]);
    let s_xyz_locked = (Vec3(s_xyz) + rs.mul_vec(&Vec3([0.0, 0.6, -0.8]).scale(vs))).0;
    let reduced_urdf = lockable(
        ("fixed", j2_xyz, rpy_of(&r2)),
        ("fixed", s_xyz_locked, s_rpy),
    );
    let reduced = load_ok(&toml(LOCK_SENSORS), &reduced_urdf);

    assert_eq!(locked.joint_names(), ["j1", "j3"]);
    assert_eq!(reduced.joint_names(), ["j1", "j3"]);
    assert_eq!(
        locked.locked,
        [("j2".to_string(), v2), ("slide".to_string(), vs)]
    );
    assert_eq!(locked.joint_info[0].merged_links, ["l2"]);
    assert_eq!(locked.joint_info[1].merged_links, ["l4"]);
    assert_eq!(locked.imu_info[0].body_link, "l1");
    assert_eq!(locked.imu_info[1].body_link, "l3");
    for seed in 0..5 {
        let (q, qd, tau) = state(2, seed);
        let a = eval(&locked, &q, &qd, &tau);
        let b = eval(&reduced, &q, &qd, &tau);
        assert_close("M", &a.m, &b.m, 1e-13);
        assert_close("bias", &a.bias, &b.bias, 1e-13);
        assert_close("qdd", &a.qdd, &b.qdd, 1e-12);
        assert_close("y", &a.y, &b.y, 1e-12);
        check_identities(&locked, &q, &qd, &tau);
    }
    // locking at 0 equals turning the joint fixed as it is
    let zero = load_ok(&toml(&format!("[locked]\nj2 = 0.0\n{LOCK_SENSORS}")), &full);
    let fixed = load_ok(
        &toml(LOCK_SENSORS),
        &lockable(("fixed", j2_xyz, j2_rpy), ("prismatic", s_xyz, s_rpy)),
    );
    let (q, qd, tau) = state(3, 7);
    let a = eval(&zero, &q, &qd, &tau);
    let b = eval(&fixed, &q, &qd, &tau);
    assert_close("M", &a.m, &b.m, 1e-14);
    assert_close("y", &a.y, &b.y, 1e-13);
}

#[test]
fn locked_joint_equals_the_full_model_held_at_that_value() {
    // kinematics: with the joint held (q = v, qd = 0, qdd = 0), the marker positions agree
    let full_urdf = lockable(
        ("revolute", [0.05, 0.0, 0.3], [0.4, -0.2, 0.1]),
        ("prismatic", [0.1, 0.05, 0.02], [0.2, 0.3, -0.4]),
    );
    let full = load_ok(&toml(LOCK_SENSORS), &full_urdf);
    let locked = load_ok(
        &toml(&format!("[locked]\nj2 = -0.9\n{LOCK_SENSORS}")),
        &full_urdf,
    );
    assert_eq!(full.joint_names(), ["j1", "j2", "j3", "slide"]);
    let qf = [0.3, -0.9, 0.5, 0.02];
    let ql = [0.3, 0.5, 0.02];
    let mut hf = HostModel::<f64>::from_loaded(&full);
    let mut hl = HostModel::<f64>::from_loaded(&locked);
    let mut yf = vec![0.0; hf.sensor_len()];
    let mut yl = vec![0.0; hl.sensor_len()];
    hf.sensors(&qf, &[0.0; 4], &[0.0; 4], &mut yf).unwrap();
    hl.sensors(&ql, &[0.0; 3], &[0.0; 3], &mut yl).unwrap();
    // static readings (accelerometers see gravity, markers positions) agree
    assert_close("static readings", &yl, &yf, 1e-13);
}

// ---------------------------------------------------------------- humanoid, > 30 joints

/// One segment of [`humanoid`]: name, parent link, joint origin, the axes of its revolute
/// joints (x = 0, y = 1, z = 2), mass, COM and principal moments.
type Segment = (
    &'static str,
    &'static str,
    [f64; 3],
    &'static [usize],
    f64,
    [f64; 3],
    [f64; 3],
);
/// A [`Segment`] with owned names (the mirrored ones are made).
type OwnedSegment = (
    String,
    String,
    [f64; 3],
    &'static [usize],
    f64,
    [f64; 3],
    [f64; 3],
);

/// The segment with owned names.
fn owned(s: &Segment) -> OwnedSegment {
    (s.0.to_string(), s.1.to_string(), s.2, s.3, s.4, s.5, s.6)
}

/// The right-hand limb of a left one: `l_` names become `r_`, the origins are reflected
/// in the sagittal plane (`0.0 - y` keeps a zero positive).
fn mirrored(left: &[Segment]) -> Vec<OwnedSegment> {
    let right = |n: &str| {
        n.strip_prefix("l_")
            .map_or(n.to_string(), |r| format!("r_{r}"))
    };
    left.iter()
        .map(|s| {
            let mut m = owned(s);
            (m.0, m.1) = (right(s.0), right(s.1));
            m.2[1] = 0.0 - m.2[1];
            m
        })
        .collect()
}

/// A humanoid-like fixed-base tree: pelvis root, two spine segments, neck and head, two
/// arms (shoulder 3, elbow 1, wrist 2) and two legs (hip 3, knee 1, ankle 2, toe 1), every
/// multi-DoF joint built from revolute joints through massless links. 35 joints.
fn humanoid() -> (String, String) {
    let mut links = String::new();
    let mut joints = String::new();
    let mut imus = String::new();
    let mut dof = 0;
    // (name, parent, origin, axes, mass, com, inertia); the right limbs mirror the left ones
    #[rustfmt::skip]
    let spine: [Segment; 3] = [
        ("spine1", "pelvis", [0.0, 0.0, 0.1], &[0, 1, 2], 8.0, [0.0, 0.0, 0.1], [0.08, 0.07, 0.05]),
        ("spine2", "spine1", [0.0, 0.0, 0.2], &[0, 1, 2], 10.0, [0.0, 0.0, 0.12], [0.1, 0.09, 0.06]),
        ("head", "spine2", [0.0, 0.0, 0.3], &[0, 1, 2], 5.0, [0.0, 0.0, 0.1], [0.02, 0.02, 0.015]),
    ];
    #[rustfmt::skip]
    let left_arm: [Segment; 3] = [
        ("l_upper", "spine2", [0.0, 0.18, 0.25], &[0, 1, 2], 2.0, [0.0, 0.0, -0.14], [0.015, 0.015, 0.003]),
        ("l_fore", "l_upper", [0.0, 0.0, -0.28], &[1], 1.2, [0.0, 0.0, -0.12], [0.008, 0.008, 0.0015]),
        ("l_hand", "l_fore", [0.0, 0.0, -0.25], &[0, 2], 0.4, [0.0, 0.0, -0.06], [0.001, 0.0012, 0.0005]),
    ];
    #[rustfmt::skip]
    let left_leg: [Segment; 4] = [
        ("l_thigh", "pelvis", [0.0, 0.1, -0.05], &[0, 1, 2], 7.0, [0.0, 0.0, -0.2], [0.1, 0.1, 0.02]),
        ("l_shank", "l_thigh", [0.0, 0.0, -0.42], &[1], 3.5, [0.0, 0.0, -0.18], [0.04, 0.04, 0.006]),
        ("l_foot", "l_shank", [0.0, 0.0, -0.4], &[1, 0], 1.0, [0.05, 0.0, -0.04], [0.002, 0.004, 0.004]),
        ("l_toe", "l_foot", [0.15, 0.0, -0.06], &[1], 0.2, [0.02, 0.0, 0.0], [0.0002, 0.0002, 0.0002]),
    ];
    let segs: Vec<OwnedSegment> = (spine.iter().map(owned))
        .chain(left_arm.iter().map(owned))
        .chain(mirrored(&left_arm))
        .chain(left_leg.iter().map(owned))
        .chain(mirrored(&left_leg))
        .collect();
    links += &link("pelvis", Some((10.0, [0.0; 3], [0.1, 0.1, 0.1])));
    for (name, parent, origin, axes, mass, com, inertia) in segs {
        let name = name.as_str();
        let mut prev = parent;
        for (k, &ax) in axes.iter().enumerate() {
            let mut axis = [0.0; 3];
            axis[ax] = 1.0;
            let last = k + 1 == axes.len();
            let child = if last {
                name.to_string()
            } else {
                format!("{name}_v{k}")
            };
            if !last {
                links += &link(&child, None);
            }
            let xyz = if k == 0 { origin } else { [0.0; 3] };
            joints += &rev_at(&format!("{name}_r{ax}"), &prev, &child, xyz, axis);
            dof += 1;
            prev = child;
        }
        links += &link(name, Some((mass, com, inertia)));
        imus += &format!(
            "[[imu]]\nname = \"imu_{name}\"\nlink = \"{name}\"\nxyz = [0.02, 0.01, {}]\nrpy = [0.1, 0.2, 0.3]\n",
            com[2] * 0.5
        );
    }
    assert_eq!(dof, 35);
    (robot(&(links + &joints)), toml(&imus))
}

#[test]
fn humanoid_with_35_joints() {
    let (u, t) = humanoid();
    let m = load_ok(&t, &u);
    assert_eq!(m.dof(), 35);
    assert_eq!(m.imus.len(), 17);
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
    m.multibody().check().unwrap();
    // depth-first: the whole spine/head/arms subtree precedes the legs
    let names = m.joint_names();
    let pos = |s: &str| names.iter().position(|n| n == s).unwrap();
    assert!(pos("r_hand_r2") < pos("l_thigh_r0"));
    assert!(pos("l_toe_r1") < pos("r_thigh_r0"));
    assert_eq!(pos("spine1_r0"), 0);
    for (i, j) in m.joints.iter().enumerate() {
        if let BodyRef::Joint(p) = j.parent {
            assert!(p < i);
        }
    }
    let (q, qd, tau) = state(35, 3);
    let q: Vec<f64> = q.iter().map(|x| x * 0.6).collect();
    check_identities(&m, &q, &qd, &tau);
}

// ---------------------------------------------------------------- model show

#[test]
fn describe_lists_tree_merges_locks_sensors_and_warnings() {
    let t = ROS_STYLE_TOML.replace("gravity = [0.0, 0.0, -9.81]\n", "");
    let m = load_ok(&t, ROS_STYLE);
    let s = describe(&m);
    println!("{s}");
    assert_mentions(
        &s,
        &[
            "model \"demo_arm\"",
            "gravity: [0, 0, -9.81]",
            "root link: \"world\"",
            "links merged into the root: base_link",
            "5 moving joints",
            "joint \"shoulder_pan_joint\" revolute",
            "limits [-6.283185, 6.283185] rad",
            "joint \"wrist_joint\" continuous",
            "no limits",
            "joint \"finger_left_joint\" prismatic",
            "limits [0, 0.04] m",
            "axis [0, 0, 1]",
            "mass 8.393 kg",
            "merged into it (fixed or locked joints): flange, camera_optical_frame, finger_right",
            "locked joints",
            "\"finger_right_joint\" = 0.02",
            "IMUs (2):",
            "\"imu_cam\" on link \"camera_optical_frame\", re-attached to link \"wrist_link\" (body of joint \"wrist_joint\")",
            "\"imu_upper\" on link \"upper_arm_link\" (body of joint \"shoulder_lift_joint\")",
            "markers (1):",
            "\"base_marker\" on link \"base_link\", re-attached to root link \"world\"",
            "warnings (1):",
            "gravity",
        ],
    );
    // children are indented below their parents
    let line = |needle: &str| s.lines().find(|l| l.contains(needle)).unwrap().to_string();
    let indent = |l: String| l.len() - l.trim_start().len();
    assert!(indent(line("joint \"elbow_joint\"")) > indent(line("joint \"shoulder_lift_joint\"")));
    // a normalized axis shows both
    let u = ROS_STYLE.replace("<axis xyz=\"0 1 0\"/>\n    <limit lower=\"-3.14\" upper=\"3.14\" effort=\"150.0\" velocity=\"3.15\"/>\n    <dynamics damping=\"0.5\"/>", "<axis xyz=\"0 2 0\"/>");
    let m = load_ok(ROS_STYLE_TOML, &u);
    assert_mentions(
        &describe(&m),
        &["axis [0, 1, 0] (URDF [0, 2, 0], normalized)"],
    );
}

#[test]
fn describe_test_arm3_from_shared() {
    let Some(shared) = shared_dir() else {
        return;
    };
    let m = load_model_dir(&shared.join("reference/test_arm3"), LoadOptions::default())
        .expect("test_arm3 loads");
    let s = describe(&m);
    println!("{s}");
    assert_mentions(
        &s,
        &[
            "model \"test_arm3\"",
            "gravity: [0, -9.81, 0]",
            "3 moving joints",
            "joint \"joint3\" revolute",
            "imu_mount",
            "tool",
            "warnings: none",
        ],
    );
}

#[test]
fn shared_models_load_and_warn_as_expected() {
    let Some(shared) = shared_dir() else {
        return;
    };
    for dir in ["reference/test_arm3", "data/kuka_iiwa7"] {
        let m = load_model_dir(&shared.join(dir), LoadOptions { strict: true })
            .unwrap_or_else(|e| panic!("{dir}: {e}"));
        assert!(m.warnings.is_empty(), "{dir}: {:?}", m.warnings);
        let s = describe(&m);
        assert!(s.contains("warnings: none"), "{s}");
        let (q, qd, tau) = state(m.dof(), 5);
        check_identities(&m, &q, &qd, &tau);
    }
    // the pendulum's fixed root link "static" (from OpenSim) has an unphysical inertia:
    // a warning (its inertia never enters the dynamics), an error under --strict
    let dir = shared.join("data/pendulum3");
    let m = load_model_dir(&dir, LoadOptions::default()).unwrap();
    assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
    assert_mentions(&m.warnings[0], &["link \"static\"", "triangle inequality"]);
    assert!(describe(&m).contains("warnings (1):"));
    let (q, qd, tau) = state(m.dof(), 5);
    check_identities(&m, &q, &qd, &tau);
    let e = load_model_dir(&dir, LoadOptions { strict: true }).unwrap_err();
    assert_mentions(&e.to_string(), &["static", "--strict"]);
}

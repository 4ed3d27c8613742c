//! Property tests on random URDF trees through the loader: random parents, joint types,
//! origins, skew non-unit axes, full inertia tensors (rotated through `<inertial><origin
//! rpy>`), massless links, fixed joints and sensors on fixed-attached links. Checked: M
//! symmetric positive definite, `M qdd + bias = RNEA`, forward dynamics inverts RNEA,
//! dual-number derivatives equal central differences, f32 close to f64, and a `[locked]`
//! joint equals the reduced model (the joint turned fixed with its motion in the origin).

mod common;
use common::*;
use dynamocap_codegen::LoadErrorKind;
use dynamocap_estimator::{Mat3, Vec3};
use proptest::prelude::*;

#[derive(Clone, Debug)]
struct JointSpec {
    parent: usize,
    ty: &'static str,
    xyz: [f64; 3],
    rpy: [f64; 3],
    axis: [f64; 3],
}

/// mass, COM, second moments (x, y, z) and inertial rpy
type InertialSpec = (f64, [f64; 3], [f64; 3], [f64; 3]);

#[derive(Clone, Debug)]
struct LinkSpec {
    /// mass, COM, second moments (x, y, z) and inertial rpy; `None` = no `<inertial>`
    inertial: Option<InertialSpec>,
}

#[derive(Clone, Debug)]
struct TreeSpec {
    joints: Vec<JointSpec>,
    links: Vec<LinkSpec>,
    imu_links: Vec<(usize, [f64; 3], [f64; 3])>,
    marker_links: Vec<(usize, [f64; 3])>,
}

fn v3(r: f64) -> impl Strategy<Value = [f64; 3]> {
    [-r..r, -r..r, -r..r]
}

fn tree() -> impl Strategy<Value = TreeSpec> {
    (1usize..7).prop_flat_map(|nj| {
        let joints = (0..nj)
            .map(|k| {
                (
                    0..=k,
                    prop_oneof![
                        4 => Just("revolute"),
                        1 => Just("continuous"),
                        2 => Just("prismatic"),
                        2 => Just("fixed")
                    ],
                    v3(0.3),
                    v3(3.1),
                    v3(1.0).prop_filter("axis not too short", |a| {
                        a[0] * a[0] + a[1] * a[1] + a[2] * a[2] > 0.04
                    }),
                )
                    .prop_map(|(parent, ty, xyz, rpy, axis)| JointSpec {
                        parent,
                        ty,
                        xyz,
                        rpy,
                        axis,
                    })
            })
            .collect::<Vec<_>>();
        let links = (0..=nj)
            .map(|_| {
                prop_oneof![
                    1 => Just(LinkSpec { inertial: None }),
                    4 => (0.2..3.0f64, v3(0.15), [0.001..0.02f64, 0.001..0.02, 0.001..0.02], v3(3.1))
                        .prop_map(|(m, c, s, r)| LinkSpec { inertial: Some((m, c, s, r)) }),
                ]
            })
            .collect::<Vec<_>>();
        let imus = proptest::collection::vec((0..=nj, v3(0.1), v3(3.1)), 0..3);
        let markers = proptest::collection::vec((0..=nj, v3(0.1)), 0..2);
        (joints, links, imus, markers).prop_map(|(joints, links, imu_links, marker_links)| {
            TreeSpec {
                joints,
                links,
                imu_links,
                marker_links,
            }
        })
    })
}

fn urdf_of(t: &TreeSpec) -> String {
    let mut s = String::new();
    for (i, l) in t.links.iter().enumerate() {
        match l.inertial {
            None => s += &format!("<link name=\"L{i}\"/>\n"),
            Some((m, c, sm, r)) => {
                // second moments -> principal moments: physical (triangle inequality) by construction
                let (ixx, iyy, izz) = (sm[1] + sm[2], sm[0] + sm[2], sm[0] + sm[1]);
                s += &format!(
                    "<link name=\"L{i}\"><inertial><origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/>\
                     <mass value=\"{m}\"/><inertia ixx=\"{ixx}\" ixy=\"0\" ixz=\"0\" iyy=\"{iyy}\" \
                     iyz=\"0\" izz=\"{izz}\"/></inertial></link>\n",
                    c[0], c[1], c[2], r[0], r[1], r[2]
                );
            }
        }
    }
    for (k, j) in t.joints.iter().enumerate() {
        s += &joint(
            &format!("J{k}"),
            j.ty,
            &format!("L{}", j.parent),
            &format!("L{}", k + 1),
            j.xyz,
            j.rpy,
            Some(j.axis),
        );
    }
    robot(&s)
}

fn toml_of(t: &TreeSpec, locked: &str) -> String {
    let mut s = String::from(locked);
    for (k, (l, xyz, rpy)) in t.imu_links.iter().enumerate() {
        s += &format!(
            "[[imu]]\nname = \"imu{k}\"\nlink = \"L{l}\"\nxyz = [{}, {}, {}]\nrpy = [{}, {}, {}]\n",
            xyz[0], xyz[1], xyz[2], rpy[0], rpy[1], rpy[2]
        );
    }
    for (k, (l, xyz)) in t.marker_links.iter().enumerate() {
        s += &format!(
            "[[marker]]\nname = \"mk{k}\"\nlink = \"L{l}\"\nxyz = [{}, {}, {}]\n",
            xyz[0], xyz[1], xyz[2]
        );
    }
    toml(&s)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, max_global_rejects: 4096, ..ProptestConfig::default() })]

    #[test]
    fn random_trees_satisfy_the_dynamics_identities(t in tree(), seed in 0u64..1000) {
        let loaded = load(&toml_of(&t, ""), &urdf_of(&t));
        let m = match loaded {
            Ok(m) => m,
            // massless leaves and mass on the axis are legitimately degenerate
            Err(e) if matches!(e.kind, LoadErrorKind::Degenerate { .. }) => {
                prop_assume!(false);
                unreachable!()
            }
            Err(e) => panic!("unexpected error {e}"),
        };
        prop_assume!(m.dof() > 0);
        // the only warnings are about normalized axes
        for w in &m.warnings {
            prop_assert!(w.contains("normalized"), "{}", w);
        }
        let (q, qd, tau) = state(m.dof(), seed);
        let q: Vec<f64> = q.iter().map(|x| x * 0.7).collect();
        check_identities(&m, &q, &qd, &tau);
    }

    #[test]
    fn locking_a_joint_equals_the_reduced_model(t in tree(), pick in 0usize..16, v in -1.2..1.2f64, seed in 0u64..1000) {
        let moving: Vec<usize> = (0..t.joints.len()).filter(|&k| t.joints[k].ty != "fixed").collect();
        prop_assume!(!moving.is_empty());
        let k = moving[pick % moving.len()];
        let full = load(&toml_of(&t, &format!("[locked]\nJ{k} = {v}\n")), &urdf_of(&t));
        let Ok(locked) = full else {
            prop_assume!(false);
            unreachable!()
        };
        let mut r = t.clone();
        let j = &mut r.joints[k];
        let an = (j.axis[0] * j.axis[0] + j.axis[1] * j.axis[1] + j.axis[2] * j.axis[2]).sqrt();
        let a = Vec3([j.axis[0] / an, j.axis[1] / an, j.axis[2] / an]);
        let ro = Mat3::from_rpy(j.rpy[0], j.rpy[1], j.rpy[2]);
        if j.ty == "prismatic" {
            j.xyz = (Vec3(j.xyz) + ro.mul_vec(&a.scale(v))).0;
        } else {
            let rl = ro.mul_mat(&Mat3::<f64>::axis_angle(&a, v.sin(), v.cos()));
            // away from gimbal lock the rpy round trip is accurate
            prop_assume!(rl.0[2][0].abs() < 0.999);
            j.rpy = rpy_of(&rl);
        }
        j.ty = "fixed";
        let reduced = load(&toml_of(&r, ""), &urdf_of(&r)).expect("reduced model loads");
        prop_assert_eq!(locked.joint_names(), reduced.joint_names());
        prop_assume!(locked.dof() > 0);
        let (q, qd, tau) = state(locked.dof(), seed);
        let a = eval(&locked, &q, &qd, &tau);
        let b = eval(&reduced, &q, &qd, &tau);
        assert_close("M", &a.m, &b.m, 1e-10);
        assert_close("bias", &a.bias, &b.bias, 1e-10);
        assert_close("y at qdd = 0", &{
            let mut h = dynamocap_codegen::HostModel::<f64>::from_loaded(&locked);
            let mut y = vec![0.0; dynamocap_estimator::DynamicsModel::sensor_len(&h)];
            dynamocap_estimator::DynamicsModel::sensors(&mut h, &q, &qd, &vec![0.0; q.len()], &mut y).unwrap();
            y
        }, &{
            let mut h = dynamocap_codegen::HostModel::<f64>::from_loaded(&reduced);
            let mut y = vec![0.0; dynamocap_estimator::DynamicsModel::sensor_len(&h)];
            dynamocap_estimator::DynamicsModel::sensors(&mut h, &q, &qd, &vec![0.0; q.len()], &mut y).unwrap();
            y
        }, 1e-10);
    }
}

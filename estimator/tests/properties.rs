//! Property tests of the generic multibody core on descriptions built directly from
//! [`Joint`] structs (no loader): random trees of revolute and prismatic joints, and a
//! humanoid-like tree with more than 30 joints (3-DoF joints of revolute joints through
//! massless bodies). Checked: M symmetric positive definite, `M qdd + bias = RNEA`,
//! forward dynamics inverts RNEA, dual-number derivatives equal central differences,
//! f32 close to f64, and wrong sizes are errors, not panics.

use dynamocap_estimator::dynamics::kinematics::LinkState;
use dynamocap_estimator::linalg::cholesky_in_place;
use dynamocap_estimator::testing::assert_close;
use dynamocap_estimator::{
    BodyRef, Derivatives, Dual, DynamicsError, DynamicsModel, GenericModel, GenericScratch,
    ImuMount, Joint, JointKind, MarkerMount, Mat3, Multibody, Real, Scalar, Vec3,
};
use proptest::prelude::*;

const W: usize = 4;

/// An owned model plus scratch, in scalar `R`.
struct Owned<R: Real> {
    joints: Vec<Joint<R>>,
    imus: Vec<ImuMount<R>>,
    markers: Vec<MarkerMount<R>>,
    gravity: Vec3<R>,
    scratch: Scratch<R>,
}

/// The scratch of a [`GenericModel`] for `n` joints and `ny` sensor outputs.
struct Scratch<R: Real> {
    links: Vec<LinkState<R>>,
    dual_links: Vec<LinkState<Dual<R, W>>>,
    dual_vec: Vec<Dual<R, W>>,
    vec: Vec<R>,
    mat: Vec<R>,
}

fn c<R: Real>(x: f64) -> R {
    R::from_f64(x)
}

impl<R: Real> Scratch<R> {
    fn new(n: usize, ny: usize) -> Self {
        Scratch {
            links: vec![LinkState::new(); n],
            dual_links: vec![LinkState::new(); n],
            dual_vec: vec![<Dual<R, W> as Scalar>::cst(c(0.0)); 4 * n + ny],
            vec: vec![c(0.0); 3 * n],
            mat: vec![c(0.0); n * n],
        }
    }
    fn borrow(&mut self) -> GenericScratch<'_, R, W> {
        GenericScratch {
            links: &mut self.links,
            dual_links: &mut self.dual_links,
            dual_vec: &mut self.dual_vec,
            vec: &mut self.vec,
            mat: &mut self.mat,
        }
    }
}

impl<R: Real> Owned<R> {
    fn new(j: &[Joint<f64>], imus: &[ImuMount<f64>], markers: &[MarkerMount<f64>]) -> Self {
        Owned {
            joints: j.iter().map(Joint::cast).collect(),
            imus: imus.iter().map(ImuMount::cast).collect(),
            markers: markers.iter().map(MarkerMount::cast).collect(),
            gravity: Vec3([c(0.0), c(0.0), c(-9.81)]),
            scratch: Scratch::new(j.len(), 6 * imus.len() + 3 * markers.len()),
        }
    }
    fn model(&mut self) -> GenericModel<'_, R, W> {
        let mb = Multibody {
            joints: &self.joints,
            imus: &self.imus,
            markers: &self.markers,
            gravity: self.gravity,
        };
        GenericModel::new(mb, self.scratch.borrow()).expect("scratch sized for the model")
    }
}

#[derive(Debug)]
struct Spec {
    joints: Vec<Joint<f64>>,
    imus: Vec<ImuMount<f64>>,
    markers: Vec<MarkerMount<f64>>,
}

fn unit(a: [f64; 3]) -> Vec3<f64> {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    Vec3([a[0] / n, a[1] / n, a[2] / n])
}

/// A rigid body's rotational inertia about its COM: `R diag(Iyy+Izz-like) R^T` from
/// second moments, so physical by construction.
fn inertia(sm: [f64; 3], rpy: [f64; 3]) -> Mat3<f64> {
    let d = Mat3([
        [sm[1] + sm[2], 0.0, 0.0],
        [0.0, sm[0] + sm[2], 0.0],
        [0.0, 0.0, sm[0] + sm[1]],
    ]);
    let r = Mat3::from_rpy(rpy[0], rpy[1], rpy[2]);
    r.mul_mat(&d).mul_mat(&r.transpose())
}

fn v3(r: f64) -> impl Strategy<Value = [f64; 3]> {
    [-r..r, -r..r, -r..r]
}

fn spec() -> impl Strategy<Value = Spec> {
    (1usize..8).prop_flat_map(|n| {
        let joints = (0..n)
            .map(|i| {
                (
                    0..=i,
                    prop::bool::weighted(0.75),
                    v3(3.1),
                    v3(0.3),
                    v3(1.0).prop_filter("axis", |a| a.iter().map(|x| x * x).sum::<f64>() > 0.04),
                    0.2..3.0f64,
                    v3(0.15),
                    [0.001..0.02f64, 0.001..0.02, 0.001..0.02],
                    v3(3.1),
                )
                    .prop_map(
                        move |(p, rev, rpy, xyz, axis, mass, com, sm, irpy)| Joint {
                            // p == i means the root
                            parent: if p == 0 {
                                BodyRef::Root
                            } else {
                                BodyRef::Joint(p - 1)
                            },
                            kind: if rev {
                                JointKind::Revolute
                            } else {
                                JointKind::Prismatic
                            },
                            rot_parent_joint: Mat3::from_rpy(rpy[0], rpy[1], rpy[2]),
                            r_parent_joint: Vec3(xyz),
                            axis: unit(axis),
                            mass,
                            com: Vec3(com),
                            inertia_com: inertia(sm, irpy),
                        },
                    )
            })
            .collect::<Vec<_>>();
        let body = move |b: usize| {
            if b == 0 {
                BodyRef::Root
            } else {
                BodyRef::Joint((b - 1) % n)
            }
        };
        let imus = prop::collection::vec((0..=n, v3(0.1), v3(3.1)), 0..3).prop_map(move |v| {
            v.into_iter()
                .map(|(b, p, r)| ImuMount {
                    body: body(b),
                    r_link_sensor: Vec3(p),
                    rot_link_sensor: Mat3::from_rpy(r[0], r[1], r[2]),
                })
                .collect::<Vec<_>>()
        });
        let markers = prop::collection::vec((0..=n, v3(0.1)), 0..3).prop_map(move |v| {
            v.into_iter()
                .map(|(b, p)| MarkerMount {
                    body: body(b),
                    r_link_marker: Vec3(p),
                })
                .collect::<Vec<_>>()
        });
        (joints, imus, markers).prop_map(|(joints, imus, markers)| Spec {
            joints,
            imus,
            markers,
        })
    })
}

fn fd(
    m: &mut GenericModel<'_, f64, W>,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let n = q.len();
    let mut qdd = vec![0.0; n];
    m.forward_dynamics(q, qd, tau, &mut qdd).unwrap();
    let mut y = vec![0.0; m.sensor_len()];
    m.sensors(q, qd, &qdd, &mut y).unwrap();
    (qdd, y)
}

fn check(s: &Spec, q: &[f64], qd: &[f64], tau: &[f64]) {
    let n = s.joints.len();
    let mut o = Owned::<f64>::new(&s.joints, &s.imus, &s.markers);
    let mut m = o.model();
    let ny = m.sensor_len();
    let mut mm = vec![0.0; n * n];
    m.mass_matrix(q, &mut mm).unwrap();
    for i in 0..n {
        for j in 0..n {
            assert!((mm[i * n + j] - mm[j * n + i]).abs() <= 1e-12 * (1.0 + mm[i * n + i]));
        }
    }
    let mut l = mm.clone();
    cholesky_in_place(&mut l, n).expect("M positive definite");
    let dmax = (0..n).map(|i| l[i * n + i]).fold(0.0f64, f64::max);
    let dmin = (0..n).map(|i| l[i * n + i]).fold(f64::INFINITY, f64::min);
    let cond = (dmax / dmin).powi(2);

    let mut bias = vec![0.0; n];
    m.inverse_dynamics(q, qd, &vec![0.0; n], &mut bias).unwrap();
    let qdd_any: Vec<f64> = (0..n).map(|i| (1.3 * i as f64).cos()).collect();
    let mut t = vec![0.0; n];
    m.inverse_dynamics(q, qd, &qdd_any, &mut t).unwrap();
    let mq: Vec<f64> = (0..n)
        .map(|i| bias[i] + (0..n).map(|j| mm[i * n + j] * qdd_any[j]).sum::<f64>())
        .collect();
    assert_close("M qdd + bias", &mq, &t, 1e-10);
    let (qdd, y) = fd(&mut m, q, qd, tau);
    m.inverse_dynamics(q, qd, &qdd, &mut t).unwrap();
    assert_close("RNEA(FD)", &t, tau, 1e-9);

    // dual-number derivatives vs central differences
    let mut bufs: Vec<Vec<f64>> = [n, n * n, n * n, n * n, n * n, ny, ny * n, ny * n, ny * n]
        .iter()
        .map(|&k| vec![0.0; k])
        .collect();
    {
        let [a, b, c_, d, e, f, g, h, i] = &mut bufs[..] else {
            unreachable!()
        };
        let mut out = Derivatives {
            qdd: a,
            mass_chol: b,
            dqdd_dq: c_,
            dqdd_dqd: d,
            dqdd_dtau: e,
            y: f,
            dy_dq: g,
            dy_dqd: h,
            dy_dtau: i,
        };
        m.derivatives(q, qd, tau, &mut out).unwrap();
    }
    assert_close("derivatives qdd", &bufs[0], &qdd, 1e-12);
    assert_close("derivatives y", &bufs[5], &y, 1e-12);
    let h = 1e-6;
    for which in 0..3 {
        for col in 0..n {
            let mut p = [q.to_vec(), qd.to_vec(), tau.to_vec()];
            let mut mi = p.clone();
            p[which][col] += h;
            mi[which][col] -= h;
            let (qa, ya) = fd(&mut m, &p[0], &p[1], &p[2]);
            let (qb, yb) = fd(&mut m, &mi[0], &mi[1], &mi[2]);
            let dq: Vec<f64> = (0..n).map(|i| (qa[i] - qb[i]) / (2.0 * h)).collect();
            let dy: Vec<f64> = (0..ny).map(|i| (ya[i] - yb[i]) / (2.0 * h)).collect();
            let (mq, my) = (&bufs[2 + which], &bufs[6 + which]);
            let aq: Vec<f64> = (0..n).map(|i| mq[i * n + col]).collect();
            let ay: Vec<f64> = (0..ny).map(|i| my[i * n + col]).collect();
            assert_close(&format!("dqdd/dx{which}[{col}]"), &aq, &dq, 1e-5);
            assert_close(&format!("dy/dx{which}[{col}]"), &ay, &dy, 1e-5);
        }
    }

    // f32 close to f64
    let mut o32 = Owned::<f32>::new(&s.joints, &s.imus, &s.markers);
    let mut m32 = o32.model();
    let f = |v: &[f64]| v.iter().map(|x| *x as f32).collect::<Vec<f32>>();
    let b = |v: &[f32]| v.iter().map(|x| *x as f64).collect::<Vec<f64>>();
    let mut mm32 = vec![0.0f32; n * n];
    m32.mass_matrix(&f(q), &mut mm32).unwrap();
    assert_close("f32 M", &b(&mm32), &mm, 1e-4);
    let mut qdd32 = vec![0.0f32; n];
    m32.forward_dynamics(&f(q), &f(qd), &f(tau), &mut qdd32)
        .unwrap();
    let tol = (1e-5 * cond).max(1e-3);
    assert_close("f32 qdd", &b(&qdd32), &qdd, tol);
    let mut y32 = vec![0.0f32; ny];
    m32.sensors(&f(q), &f(qd), &qdd32, &mut y32).unwrap();
    assert_close("f32 y", &b(&y32), &y, tol);
}

fn state(n: usize, seed: u64, qscale: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut s = seed ^ 0x9e37_79b9_7f4a_7c15;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    (
        (0..n).map(|_| qscale * next()).collect(),
        (0..n).map(|_| 2.0 * next()).collect(),
        (0..n).map(|_| 3.0 * next()).collect(),
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn random_trees_satisfy_the_dynamics_identities(s in spec(), seed in 0u64..10_000) {
        let (q, qd, tau) = state(s.joints.len(), seed, 1.5);
        check(&s, &q, &qd, &tau);
    }
}

/// Humanoid-like tree: pelvis (root), spine (2 x 3-DoF), head (3), arms (3 + 1 + 2 each),
/// legs (3 + 1 + 2 + 1 each), 3-DoF joints as revolute x/y/z through massless bodies.
fn humanoid() -> Spec {
    let mut joints: Vec<Joint<f64>> = Vec::new();
    let mut imus = Vec::new();
    let mut markers = Vec::new();
    // (parent segment index or None = root, offset, axes, mass, com)
    #[allow(clippy::type_complexity)]
    let segs: [(Option<usize>, [f64; 3], &[usize], f64, [f64; 3]); 17] = [
        (None, [0.0, 0.0, 0.1], &[0, 1, 2], 8.0, [0.0, 0.0, 0.1]),
        (Some(0), [0.0, 0.0, 0.2], &[0, 1, 2], 10.0, [0.0, 0.0, 0.12]),
        (Some(1), [0.0, 0.0, 0.3], &[0, 1, 2], 5.0, [0.0, 0.0, 0.1]),
        (
            Some(1),
            [0.0, 0.18, 0.25],
            &[0, 1, 2],
            2.0,
            [0.0, 0.0, -0.14],
        ),
        (Some(3), [0.0, 0.0, -0.28], &[1], 1.2, [0.0, 0.0, -0.12]),
        (Some(4), [0.0, 0.0, -0.25], &[0, 2], 0.4, [0.0, 0.0, -0.06]),
        (
            Some(1),
            [0.0, -0.18, 0.25],
            &[0, 1, 2],
            2.0,
            [0.0, 0.0, -0.14],
        ),
        (Some(6), [0.0, 0.0, -0.28], &[1], 1.2, [0.0, 0.0, -0.12]),
        (Some(7), [0.0, 0.0, -0.25], &[0, 2], 0.4, [0.0, 0.0, -0.06]),
        (None, [0.0, 0.1, -0.05], &[0, 1, 2], 7.0, [0.0, 0.0, -0.2]),
        (Some(9), [0.0, 0.0, -0.42], &[1], 3.5, [0.0, 0.0, -0.18]),
        (Some(10), [0.0, 0.0, -0.4], &[1, 0], 1.0, [0.05, 0.0, -0.04]),
        (Some(11), [0.15, 0.0, -0.06], &[1], 0.2, [0.02, 0.0, 0.0]),
        (None, [0.0, -0.1, -0.05], &[0, 1, 2], 7.0, [0.0, 0.0, -0.2]),
        (Some(13), [0.0, 0.0, -0.42], &[1], 3.5, [0.0, 0.0, -0.18]),
        (Some(14), [0.0, 0.0, -0.4], &[1, 0], 1.0, [0.05, 0.0, -0.04]),
        (Some(15), [0.15, 0.0, -0.06], &[1], 0.2, [0.02, 0.0, 0.0]),
    ];
    // joint index of each segment's body (its last joint)
    let mut seg_body = Vec::new();
    for (parent, off, axes, mass, com) in segs {
        let mut prev = match parent {
            None => BodyRef::Root,
            Some(p) => BodyRef::Joint(seg_body[p]),
        };
        for (k, &ax) in axes.iter().enumerate() {
            let mut a = [0.0; 3];
            a[ax] = 1.0;
            let last = k + 1 == axes.len();
            joints.push(Joint {
                parent: prev,
                kind: JointKind::Revolute,
                rot_parent_joint: Mat3::identity(),
                r_parent_joint: Vec3(if k == 0 { off } else { [0.0; 3] }),
                axis: Vec3(a),
                mass: if last { mass } else { 0.0 },
                com: Vec3(if last { com } else { [0.0; 3] }),
                inertia_com: if last {
                    inertia(
                        [0.01 * mass * 0.1, 0.01 * mass * 0.12, 0.01 * mass * 0.5],
                        [0.1, 0.0, 0.0],
                    )
                } else {
                    Mat3([[0.0; 3]; 3])
                },
            });
            prev = BodyRef::Joint(joints.len() - 1);
        }
        seg_body.push(joints.len() - 1);
        imus.push(ImuMount {
            body: prev,
            r_link_sensor: Vec3([0.02, 0.01, com[2] * 0.5]),
            rot_link_sensor: Mat3::from_rpy(0.1, 0.2, 0.3),
        });
        markers.push(MarkerMount {
            body: prev,
            r_link_marker: Vec3([0.0, 0.03, com[2]]),
        });
    }
    Spec {
        joints,
        imus,
        markers,
    }
}

#[test]
fn humanoid_tree_with_35_joints() {
    let s = humanoid();
    assert_eq!(s.joints.len(), 35);
    let mb = Multibody {
        joints: &s.joints,
        imus: &s.imus,
        markers: &s.markers,
        gravity: Vec3([0.0, 0.0, -9.81]),
    };
    mb.check().unwrap();
    assert_eq!(mb.sensor_len(), 17 * 9);
    for seed in 0..2 {
        let (q, qd, tau) = state(35, seed, 1.0);
        check(&s, &q, &qd, &tau);
    }
}

#[test]
fn wrong_sizes_are_errors_not_panics() {
    let s = humanoid();
    let n = s.joints.len();
    let mut o = Owned::<f64>::new(&s.joints, &s.imus, &s.markers);
    let mut m = o.model();
    let mut mm = vec![0.0; n * n];
    assert!(matches!(
        m.mass_matrix(&vec![0.0; n - 1], &mut mm),
        Err(DynamicsError::Dimension { what: "q", .. })
    ));
    assert!(m.mass_matrix(&vec![0.0; n], &mut mm[..n]).is_err());
    let mut t = vec![0.0; n];
    assert!(m
        .inverse_dynamics(&vec![0.0; n], &vec![0.0; n], &[0.0; 3], &mut t)
        .is_err());
    let mut y = vec![0.0; 5];
    assert!(m
        .sensors(&vec![0.0; n], &vec![0.0; n], &vec![0.0; n], &mut y)
        .is_err());
    // too little scratch
    let mut small = Scratch::<f64>::new(3, 0);
    let mb = Multibody {
        joints: &s.joints,
        imus: &s.imus,
        markers: &s.markers,
        gravity: Vec3([0.0, 0.0, -9.81]),
    };
    let r = GenericModel::<f64, W>::new(mb, small.borrow());
    assert!(matches!(r.err(), Some(DynamicsError::Scratch)));
    // a non-finite state is an error from the factorization, not a panic
    let mut qdd = vec![0.0; n];
    let mut q = vec![0.0; n];
    q[0] = f64::NAN;
    assert!(m
        .forward_dynamics(&q, &vec![0.0; n], &vec![0.0; n], &mut qdd)
        .is_err());
}

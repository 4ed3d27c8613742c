//! `d tau / d(q, qd)` of RNEA and the sensor partials as loops over the derivative directions
//! (see [`sym_rnea_derivative_sections`]).

// The per-link tangents are indexed like the numeric kernels.
#![allow(clippy::needless_range_loop)]

use super::graph::Ex;
use super::render::Section;
use super::symbolic::{cst, dv, loop_in, seeded, set_ndir, tsym, val, vsym, Sym};
use dynamocap_estimator::dynamics::kinematics::{self, LinkState};
use dynamocap_estimator::dynamics::rnea;
use dynamocap_estimator::{BodyRef, Joint, JointKind, Mat3, Multibody, Scalar, Vec3};

/// `R_parent_link`, `r_parent_link` of joint `j` at `q`, as [`kinematics::positions`].
fn joint_transform(j: &Joint<f64>, q: Sym) -> (Mat3<Sym>, Vec3<Sym>) {
    match j.kind {
        JointKind::Revolute => {
            let (s, c) = q.sin_cos();
            let rj = Mat3::axis_angle(&j.axis, s, c);
            (
                j.rot_parent_joint.mul_mat_s(&rj),
                Vec3::cst(j.r_parent_joint),
            )
        }
        JointKind::Prismatic => {
            let d = j.rot_parent_joint.apply(&j.axis.times(q));
            (
                Mat3::cst(&j.rot_parent_joint),
                d.add_real(&j.r_parent_joint),
            )
        }
    }
}

/// One link of [`kinematics::motion`] (with velocity and gravity): the link's angular
/// velocity, angular acceleration and acceleration from its parent's.
#[allow(clippy::too_many_arguments)]
fn motion_step(
    j: &Joint<f64>,
    w_p: Vec3<Sym>,
    al_p: Vec3<Sym>,
    a_p: Vec3<Sym>,
    rt: &Mat3<Sym>,
    r: &Vec3<Sym>,
    qd: Sym,
    qdd: Sym,
) -> [Vec3<Sym>; 3] {
    let a_o = a_p + al_p.cross(r) + w_p.cross(&w_p.cross(r));
    let w_c = rt.tr_mul_vec(&w_p);
    let al_c = rt.tr_mul_vec(&al_p);
    let a_c = rt.tr_mul_vec(&a_o);
    match j.kind {
        JointKind::Revolute => {
            let wj = j.axis.times(qd);
            let alpha = al_c + j.axis.times(qdd) + w_c.cross(&wj);
            [w_c + wj, alpha, a_c]
        }
        JointKind::Prismatic => {
            let vj = j.axis.times(qd);
            let acc = a_c + j.axis.times(qdd) + w_c.cross(&vj).scale(2.0);
            [w_c, al_c, acc]
        }
    }
}

/// The link's own wrench (force, moment about its origin) from its motion, as
/// [`rnea::backward`].
fn own_wrench(j: &Joint<f64>, w: Vec3<Sym>, al: Vec3<Sym>, acc: Vec3<Sym>) -> [Vec3<Sym>; 2] {
    let a_com = acc + al.cross_real(&j.com) + w.cross(&w.cross_real(&j.com));
    let f_own = a_com.scale(j.mass);
    let iw = j.inertia_com.apply(&w);
    let n_own = j.inertia_com.apply(&al) + w.cross(&iw) - f_own.cross_real(&j.com);
    [f_own, n_own]
}

/// A child's wrench in its parent's frame.
fn propagate(rp: &Mat3<Sym>, rr: &Vec3<Sym>, f: &Vec3<Sym>, m: &Vec3<Sym>) -> [Vec3<Sym>; 2] {
    let f_p = rp.mul_vec(f);
    let m_p = rp.mul_vec(m) + rr.cross(&f_p);
    [f_p, m_p]
}

/// The joint torque (force) of a transmitted wrench about (along) the axis.
fn joint_tau(j: &Joint<f64>, f: &Vec3<Sym>, m: &Vec3<Sym>) -> Sym {
    match j.kind {
        JointKind::Revolute => m.dot_real(&j.axis),
        JointKind::Prismatic => f.dot_real(&j.axis),
    }
}

/// The joint whose body `body` is, if any of its directions `dirs[joint]` moves it (a
/// sensor on the root or on an unmoved body has no partials).
fn moved_body(body: BodyRef, dirs: &[Vec<usize>]) -> Option<usize> {
    match body {
        BodyRef::Joint(b) if !dirs[b].is_empty() => Some(b),
        _ => None,
    }
}

/// The opening of a loop over the directions `ds` (a block for a single one).
fn loop_head(ds: &[usize]) -> String {
    if let [d] = ds {
        return format!("{{\n        let d = {d};");
    }
    let items: Vec<String> = ds.iter().map(|d| d.to_string()).collect();
    format!("for d in [{}] {{", items.join(", "))
}

/// `d tau / d(q, qd)` at `(q, qd, qdd)` into the runtime array `dtau[i][d]` (directions
/// `d < n`: `q[d]`, `d >= n`: `qd[d - n]`), as loops over the directions instead of
/// straight-line forward mode: per link, the tangent of the motion (`tan[i][d]`: angular
/// velocity, angular acceleration, acceleration) is a linear map of the parent's and the
/// tangent of the transmitted wrench (`wr[i][d]`: force, moment) a linear map of the link's
/// motion tangent and the children's wrench tangents; their coefficients are loop-invariant
/// (computed once, before the loops), the loop bodies are short. The link's own directions
/// (`q[i]` and `qd[i]` seed its motion; `q[i]` also rotates its wrench into the parent's
/// frame) are straight-line corrections. Directions without any effect (e.g. a vertical
/// first axis under gravity) are left out. Much less code than unrolled forward mode in
/// `2n` directions, which matters for the instruction cache and the MCU's flash.
///
/// With `with_sensors`, also the sensor partials `dy[r][d]` (directions `d >= 2n`: `qdd[d - 2n]`):
/// motion tangents in the qdd directions for the links that carry IMUs (or have them
/// downstream), world-pose tangents `pos[i][d]` (rotation row-major, origin) in the q
/// directions for the links with markers, and one loop per sensor.
pub(super) fn sym_rnea_derivative_sections(
    model: &Multibody<'_, f64>,
    q: &[Sym],
    qd: &[Sym],
    qdd: &[Sym],
    with_sensors: bool,
) -> Vec<Section> {
    let n = q.len();
    let mut links = vec![LinkState::<Sym>::new(); n];
    kinematics::positions(model, q, &mut links);
    kinematics::motion(model, Some(qd), qdd, true, &mut links);
    let mut tau = vec![cst(0.0); n];
    rnea::backward(model, &mut links, &mut tau);
    let parent_motion = |i: usize| {
        let pm = kinematics::body_motion(model, &links, model.joints[i].parent, true);
        (pm.omega, pm.alpha, pm.acc)
    };
    let parent_of = |i: usize| match model.joints[i].parent {
        BodyRef::Joint(p) => Some(p),
        BodyRef::Root => None,
    };
    // links with an IMU (marker) on them or on a descendant: only those need motion
    // tangents in the qdd directions (pose tangents)
    let mut imu_sub = vec![false; n];
    let mut mk_sub = vec![false; n];
    if with_sensors {
        let bodies = model.imus.iter().map(|s| (s.body, true));
        for (body, imu) in bodies.chain(model.markers.iter().map(|s| (s.body, false))) {
            let mut b = body;
            while let BodyRef::Joint(i) = b {
                if imu {
                    imu_sub[i] = true;
                } else {
                    mk_sub[i] = true;
                }
                b = model.joints[i].parent;
            }
        }
    }
    // own directions: motion tangents seeded by q[i] (0), qd[i] (1) and qdd[i] (2), the
    // derivative of the wrench propagated to the parent by q[i], and the derivative of
    // the link's world pose (rotation, origin) by q[i]
    set_ndir(3);
    let mut own = Vec::with_capacity(n);
    let mut special = Vec::with_capacity(n);
    let mut own_pos: Vec<[Ex; 12]> = Vec::with_capacity(n);
    for i in 0..n {
        let j = &model.joints[i];
        let qs = seeded(q[i], 0);
        let qds = seeded(qd[i], 1);
        let qdds = seeded(qdd[i], 2);
        let (rt, r) = joint_transform(j, qs);
        let (w_p, al_p, a_p) = parent_motion(i);
        let mo = motion_step(j, w_p, al_p, a_p, &rt, &r, qds, qdds);
        let t: [[Ex; 9]; 3] = [0, 1, 2].map(|k| std::array::from_fn(|c| dv(mo[c / 3].0[c % 3], k)));
        own.push(t);
        let sp: Option<[Ex; 6]> = parent_of(i).map(|_| {
            let w = propagate(&rt, &r, &links[i].force, &links[i].moment);
            std::array::from_fn(|c| dv(w[c / 3].0[c % 3], 0))
        });
        special.push(sp);
        let pm = kinematics::body_motion(model, &links, j.parent, true);
        let rw = pm.rot_world.mul_mat(&rt);
        let pw = pm.p_world + pm.rot_world.mul_vec(&r);
        own_pos.push(std::array::from_fn(|c| {
            dv(
                if c < 9 {
                    rw.0[c / 3][c % 3]
                } else {
                    pw.0[c - 9]
                },
                0,
            )
        }));
    }
    let nz = |v: &[Ex]| v.iter().any(|e| *e != Ex::Zero);
    // directions q (0..n), qd (n..2n) and, for the sensors, qdd (2n..3n)
    let mut active = vec![false; 3 * n];
    for i in 0..n {
        active[i] =
            nz(&own[i][0]) || special[i].is_some_and(|s| nz(&s)) || (mk_sub[i] && nz(&own_pos[i]));
        active[n + i] = nz(&own[i][1]);
        active[2 * n + i] = imu_sub[i] && nz(&own[i][2]);
    }
    // directions that move link i: those of its ancestors and its own (`dirs3` with qdd)
    let mut dirs3: Vec<Vec<usize>> = Vec::with_capacity(n);
    for i in 0..n {
        let mut d = parent_of(i).map(|p| dirs3[p].clone()).unwrap_or_default();
        d.extend([i, n + i, 2 * n + i].into_iter().filter(|&k| active[k]));
        d.sort_unstable();
        dirs3.push(d);
    }
    let dirs: Vec<Vec<usize>> = dirs3
        .iter()
        .map(|d| d.iter().copied().filter(|&k| k < 2 * n).collect())
        .collect();
    let dirs_pos: Vec<Vec<usize>> = dirs3
        .iter()
        .map(|d| d.iter().copied().filter(|&k| k < n).collect())
        .collect();
    let all: Vec<usize> = (0..2 * n).filter(|&k| active[k]).collect();
    set_ndir(1);
    let mut secs = Vec::new();
    for i in 0..n {
        let j = &model.joints[i];
        let l = &links[i];
        if let Some(p) = parent_of(i) {
            let fwd = if imu_sub[i] { &dirs3[p] } else { &dirs[p] };
            if !fwd.is_empty() {
                let (w_p, al_p, a_p) = parent_motion(i);
                let arr = format!("tan[{p}][d]");
                let (w_p, al_p, a_p) = (
                    tvec(&w_p, &arr, 0),
                    tvec(&al_p, &arr, 3),
                    tvec(&a_p, &arr, 6),
                );
                let mo = motion_step(j, w_p, al_p, a_p, &l.rot_parent, &l.r_parent, qd[i], qdd[i]);
                let outputs = (0..9)
                    .map(|c| {
                        (
                            format!("tan[{i}][d][{c}]"),
                            dv(mo[c / 3].0[c % 3], 0),
                            false,
                        )
                    })
                    .collect();
                secs.push(Section {
                    head: Some(loop_head(fwd)),
                    outputs,
                });
            }
            if mk_sub[i] && !dirs_pos[p].is_empty() {
                // world pose: R_i = R_p rt, p_i = p_p + R_p r
                let pm = kinematics::body_motion(model, &links, j.parent, true);
                let arr = format!("pos[{p}][d]");
                let rp = tmat(&pm.rot_world, &arr);
                let pp = tvec(&pm.p_world, &arr, 9);
                let rw = rp.mul_mat(&l.rot_parent);
                let pw = pp + rp.mul_vec(&l.r_parent);
                let outputs = (0..12)
                    .map(|c| {
                        let e = if c < 9 {
                            rw.0[c / 3][c % 3]
                        } else {
                            pw.0[c - 9]
                        };
                        (format!("pos[{i}][d][{c}]"), dv(e, 0), false)
                    })
                    .collect();
                secs.push(Section {
                    head: Some(loop_head(&dirs_pos[p])),
                    outputs,
                });
            }
        }
        let mut outputs = Vec::new();
        for (k, d) in [i, n + i, 2 * n + i].into_iter().enumerate() {
            if active[d] {
                for c in 0..9 {
                    outputs.push((format!("tan[{i}][{d}][{c}]"), own[i][k][c], false));
                }
            }
        }
        if mk_sub[i] && active[i] {
            for c in 0..12 {
                outputs.push((format!("pos[{i}][{i}][{c}]"), own_pos[i][c], false));
            }
        }
        secs.push(Section {
            head: None,
            outputs,
        });
    }
    for i in (0..n).rev() {
        let j = &model.joints[i];
        let l = &links[i];
        let children: Vec<usize> = (0..n).filter(|&c| parent_of(c) == Some(i)).collect();
        let has_parent = parent_of(i).is_some();
        let others: Vec<usize> = all
            .iter()
            .copied()
            .filter(|d| !dirs[i].contains(d))
            .collect();
        for (moving, ds) in [(true, &dirs[i]), (false, &others)] {
            if ds.is_empty() || (!moving && children.is_empty()) {
                continue;
            }
            let mut f = Vec3::zero();
            let mut m = Vec3::zero();
            for &c in &children {
                let arr = format!("wr[{c}][d]");
                let (fc, mc) = (
                    tvec(&links[c].force, &arr, 0),
                    tvec(&links[c].moment, &arr, 3),
                );
                let [fp, mp] = propagate(&links[c].rot_parent, &links[c].r_parent, &fc, &mc);
                f = f + fp;
                m = m + mp;
            }
            if moving {
                let arr = format!("tan[{i}][d]");
                let (w, al, acc) = (
                    tvec(&l.omega, &arr, 0),
                    tvec(&l.alpha, &arr, 3),
                    tvec(&l.acc, &arr, 6),
                );
                let [fo, mo] = own_wrench(j, w, al, acc);
                f = f + fo;
                m = m + mo;
            }
            let mut outputs = Vec::new();
            if has_parent {
                for c in 0..6 {
                    let e = if c < 3 { f.0[c] } else { m.0[c - 3] };
                    outputs.push((format!("wr[{i}][d][{c}]"), dv(e, 0), false));
                }
            }
            outputs.push((format!("dtau[{i}][d]"), dv(joint_tau(j, &f, &m), 0), false));
            secs.push(Section {
                head: Some(loop_head(ds)),
                outputs,
            });
        }
        let mut outputs = Vec::new();
        for &c in &children {
            let Some(sp) = special[c] else { continue };
            if !active[c] || !nz(&sp) {
                continue;
            }
            if has_parent {
                for (k, e) in sp.iter().enumerate() {
                    outputs.push((format!("wr[{i}][{c}][{k}]"), *e, true));
                }
            }
            let sf = Vec3([0, 1, 2].map(|k| vsym(sp[k])));
            let sm = Vec3([0, 1, 2].map(|k| vsym(sp[3 + k])));
            outputs.push((format!("dtau[{i}][{c}]"), val(joint_tau(j, &sf, &sm)), true));
        }
        if !outputs.is_empty() {
            secs.push(Section {
                head: None,
                outputs,
            });
        }
    }
    if with_sensors {
        // sensor partials `dy[r][d]`: IMUs from their body's motion tangent, markers from
        // its pose tangent (sensors on the root have none)
        for (k, imu) in model.imus.iter().enumerate() {
            let Some(b) = moved_body(imu.body, &dirs3) else {
                continue;
            };
            let l = &links[b];
            let arr = format!("tan[{b}][d]");
            let w = tvec(&l.omega, &arr, 0);
            let al = tvec(&l.alpha, &arr, 3);
            let a = tvec(&l.acc, &arr, 6);
            let r = &imu.r_link_sensor;
            let a_s = a + al.cross_real(r) + w.cross(&w.cross_real(r));
            let g = imu.rot_link_sensor.apply_tr(&w);
            let f = imu.rot_link_sensor.apply_tr(&a_s);
            let outputs = (0..6)
                .map(|c| {
                    let e = if c < 3 { g.0[c] } else { f.0[c - 3] };
                    (format!("dy[{}][d]", 6 * k + c), dv(e, 0), false)
                })
                .collect();
            secs.push(Section {
                head: Some(loop_head(&dirs3[b])),
                outputs,
            });
        }
        let off = 6 * model.imus.len();
        for (k, mk) in model.markers.iter().enumerate() {
            let Some(b) = moved_body(mk.body, &dirs_pos) else {
                continue;
            };
            let l = &links[b];
            let arr = format!("pos[{b}][d]");
            let rw = tmat(&l.rot_world, &arr);
            let pw = tvec(&l.p_world, &arr, 9);
            let p = pw + rw.mul_vec(&Vec3::cst(mk.r_link_marker));
            let outputs = (0..3)
                .map(|c| (format!("dy[{}][d]", off + 3 * k + c), dv(p.0[c], 0), false))
                .collect();
            secs.push(Section {
                head: Some(loop_head(&dirs_pos[b])),
                outputs,
            });
        }
    }
    secs
}

/// Tangent symbols of a vector: primal values `v`, derivatives from the loop inputs
/// `{arr}[{k0 + k}]`.
fn tvec(v: &Vec3<Sym>, arr: &str, k0: usize) -> Vec3<Sym> {
    Vec3([0, 1, 2].map(|k| tsym(val(v.0[k]), loop_in(format!("{arr}[{}]", k0 + k)))))
}

/// Tangent symbols of a rotation: primal `m`, derivatives from the loop inputs
/// `{arr}[0..9]` (row-major).
fn tmat(m: &Mat3<Sym>, arr: &str) -> Mat3<Sym> {
    Mat3(std::array::from_fn(|r| {
        std::array::from_fn(|c| tsym(val(m.0[r][c]), loop_in(format!("{arr}[{}]", 3 * r + c))))
    }))
}

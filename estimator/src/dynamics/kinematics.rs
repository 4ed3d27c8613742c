//! Forward kinematics of the tree: link poses, angular velocity and acceleration, and
//! the classical acceleration of each link origin with gravity folded in.

use crate::model::{BodyRef, JointKind, Multibody};
use crate::scalar::Scalar;
use crate::spatial::{Mat3, Vec3};

/// Per-link quantities of one evaluation, generic over the scalar (real or dual).
///
/// Motion quantities are in the link's own frame. `acc` is the classical acceleration of
/// the link origin minus gravity (`a - g`), i.e. the specific force an accelerometer at the
/// link origin would read, in link coordinates.
#[derive(Clone, Copy, Debug)]
pub struct LinkState<S> {
    /// `R_parent_link`.
    pub rot_parent: Mat3<S>,
    /// `r_parent_link`: link origin in the parent body frame.
    pub r_parent: Vec3<S>,
    /// `R_world_link`.
    pub rot_world: Mat3<S>,
    /// `p_world_link`: link origin in the world frame.
    pub p_world: Vec3<S>,
    /// Angular velocity relative to the world, link frame.
    pub omega: Vec3<S>,
    /// Angular acceleration, link frame.
    pub alpha: Vec3<S>,
    /// Classical acceleration of the origin minus gravity, link frame.
    pub acc: Vec3<S>,
    /// Force transmitted to this link through its joint (RNEA), link frame.
    pub force: Vec3<S>,
    /// Moment about the link origin transmitted through its joint (RNEA), link frame.
    pub moment: Vec3<S>,
}

impl<S: Scalar> LinkState<S> {
    /// All zeros (rotations identity).
    pub fn new() -> Self {
        LinkState {
            rot_parent: Mat3::identity(),
            r_parent: Vec3::zero(),
            rot_world: Mat3::identity(),
            p_world: Vec3::zero(),
            omega: Vec3::zero(),
            alpha: Vec3::zero(),
            acc: Vec3::zero(),
            force: Vec3::zero(),
            moment: Vec3::zero(),
        }
    }
}

impl<S: Scalar> Default for LinkState<S> {
    fn default() -> Self {
        Self::new()
    }
}

/// Pose and motion of one body (see [`LinkState`] for the frames).
#[derive(Clone, Copy, Debug)]
pub struct BodyMotion<S> {
    /// `R_world_body`.
    pub rot_world: Mat3<S>,
    /// `p_world_body`.
    pub p_world: Vec3<S>,
    /// Angular velocity, body frame.
    pub omega: Vec3<S>,
    /// Angular acceleration, body frame.
    pub alpha: Vec3<S>,
    /// Acceleration of the origin minus gravity, body frame.
    pub acc: Vec3<S>,
}

/// Motion of a body; the root is at rest with `acc = -g` (or zero without gravity).
#[inline(always)]
pub fn body_motion<S: Scalar>(
    model: &Multibody<'_, S::Real>,
    links: &[LinkState<S>],
    body: BodyRef,
    with_gravity: bool,
) -> BodyMotion<S> {
    match body {
        BodyRef::Root => {
            let acc = if with_gravity {
                -Vec3::cst(model.gravity)
            } else {
                Vec3::zero()
            };
            BodyMotion {
                rot_world: Mat3::identity(),
                p_world: Vec3::zero(),
                omega: Vec3::zero(),
                alpha: Vec3::zero(),
                acc,
            }
        }
        BodyRef::Joint(i) => {
            let l = &links[i];
            BodyMotion {
                rot_world: l.rot_world,
                p_world: l.p_world,
                omega: l.omega,
                alpha: l.alpha,
                acc: l.acc,
            }
        }
    }
}

/// The whole state of every link at `(q, qd, qdd)` with gravity: [`positions`], then
/// [`motion`] (what inverse dynamics and the sensor readings both start from).
#[inline(always)]
pub fn state<S: Scalar>(
    model: &Multibody<'_, S::Real>,
    q: &[S],
    qd: &[S],
    qdd: &[S],
    links: &mut [LinkState<S>],
) {
    positions(model, q, links);
    motion(model, Some(qd), qdd, true, links);
}

/// Positions: `rot_parent`, `r_parent`, `rot_world`, `p_world` of every link.
///
/// `links.len()` must be at least `model.dof()` and `q.len() == model.dof()` (callers check).
pub fn positions<S: Scalar>(model: &Multibody<'_, S::Real>, q: &[S], links: &mut [LinkState<S>]) {
    for (i, j) in model.joints.iter().enumerate() {
        let (rot_parent, r_parent) = match j.kind {
            JointKind::Revolute => {
                let (s, c) = q[i].sin_cos();
                let rj = Mat3::axis_angle(&j.axis, s, c);
                (
                    j.rot_parent_joint.mul_mat_s(&rj),
                    Vec3::cst(j.r_parent_joint),
                )
            }
            JointKind::Prismatic => {
                let d = j.rot_parent_joint.apply(&j.axis.times(q[i]));
                (
                    Mat3::cst(&j.rot_parent_joint),
                    d.add_real(&j.r_parent_joint),
                )
            }
        };
        let (rw, pw) = match j.parent {
            BodyRef::Root => (rot_parent, r_parent),
            BodyRef::Joint(p) => {
                let lp = &links[p];
                (
                    lp.rot_world.mul_mat(&rot_parent),
                    lp.p_world + lp.rot_world.mul_vec(&r_parent),
                )
            }
        };
        let l = &mut links[i];
        l.rot_parent = rot_parent;
        l.r_parent = r_parent;
        l.rot_world = rw;
        l.p_world = pw;
    }
}

/// Velocities and accelerations after [`positions`]. `qd = None` means zero velocity;
/// `with_gravity = false` drops gravity (for mass-matrix columns).
pub fn motion<S: Scalar>(
    model: &Multibody<'_, S::Real>,
    qd: Option<&[S]>,
    qdd: &[S],
    with_gravity: bool,
    links: &mut [LinkState<S>],
) {
    for (i, j) in model.joints.iter().enumerate() {
        let pm = body_motion(model, links, j.parent, with_gravity);
        let (w_p, al_p, a_p) = (pm.omega, pm.alpha, pm.acc);
        let l = &links[i];
        let r = l.r_parent;
        let rt = l.rot_parent;
        let qdi = qd.map(|v| v[i]);
        // parent motion at the child origin, parent coordinates
        let mut a_o = a_p + al_p.cross(&r);
        if qd.is_some() {
            a_o = a_o + w_p.cross(&w_p.cross(&r));
        }
        let w_c = rt.tr_mul_vec(&w_p);
        let al_c = rt.tr_mul_vec(&al_p);
        let a_c = rt.tr_mul_vec(&a_o);
        let (omega, alpha, acc) = match j.kind {
            JointKind::Revolute => {
                let mut omega = w_c;
                let mut alpha = al_c + j.axis.times(qdd[i]);
                if let Some(v) = qdi {
                    let wj = j.axis.times(v);
                    omega = omega + wj;
                    alpha = alpha + w_c.cross(&wj);
                }
                (omega, alpha, a_c)
            }
            JointKind::Prismatic => {
                let mut acc = a_c + j.axis.times(qdd[i]);
                if let Some(v) = qdi {
                    let vj = j.axis.times(v);
                    acc = acc
                        + w_c
                            .cross(&vj)
                            .scale(<S::Real as crate::scalar::Real>::from_f64(2.0));
                }
                (w_c, al_c, acc)
            }
        };
        let l = &mut links[i];
        l.omega = omega;
        l.alpha = alpha;
        l.acc = acc;
    }
}

//! Recursive Newton-Euler inverse dynamics (backward pass) on the kinematics of
//! [`super::kinematics`].

use super::kinematics::LinkState;
use crate::model::{BodyRef, JointKind, Multibody};
use crate::scalar::Scalar;
use crate::spatial::Vec3;

/// Backward pass: joint forces `tau[i]` from link motion already in `links` (positions and
/// motion computed). Writes `force`/`moment` of every link.
pub fn backward<S: Scalar>(
    model: &Multibody<'_, S::Real>,
    links: &mut [LinkState<S>],
    tau: &mut [S],
) {
    let n = model.dof();
    for l in links[..n].iter_mut() {
        l.force = Vec3::zero();
        l.moment = Vec3::zero();
    }
    for i in (0..n).rev() {
        let j = &model.joints[i];
        let l = &links[i];
        let (w, al) = (l.omega, l.alpha);
        // acceleration of the centre of mass (with -g), link frame
        let a_com = l.acc + al.cross_real(&j.com) + w.cross(&w.cross_real(&j.com));
        let f_own = a_com.scale(j.mass);
        let iw = j.inertia_com.apply(&w);
        let n_own = j.inertia_com.apply(&al) + w.cross(&iw) - f_own.cross_real(&j.com);
        let f = l.force + f_own;
        let m = l.moment + n_own;
        tau[i] = match j.kind {
            JointKind::Revolute => m.dot_real(&j.axis),
            JointKind::Prismatic => f.dot_real(&j.axis),
        };
        let (rp, rr) = (l.rot_parent, l.r_parent);
        let l = &mut links[i];
        l.force = f;
        l.moment = m;
        if let BodyRef::Joint(p) = j.parent {
            let f_p = rp.mul_vec(&f);
            let m_p = rp.mul_vec(&m) + rr.cross(&f_p);
            let lp = &mut links[p];
            lp.force = lp.force + f_p;
            lp.moment = lp.moment + m_p;
        }
    }
}

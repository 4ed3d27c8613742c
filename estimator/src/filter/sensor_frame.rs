//! The registered sensor frame of an IMU: `G = C Exp(d)`, the stored registration
//! correction `C` times the estimated error `d` (with registration states), and readings
//! expressed in it.

use super::FilterDims;
use crate::scalar::Real;
use crate::spatial::{Mat3, Vec3};

/// `C`: the registration correction of IMU `k` as stored in `reg` (9 per IMU, row-major).
pub(super) fn stored_registration<R: Real>(reg: &[R], k: usize) -> Mat3<R> {
    let mut c = Mat3::identity();
    for i in 0..3 {
        for j in 0..3 {
            c.0[i][j] = reg[9 * k + 3 * i + j];
        }
    }
    c
}

/// `G = C Exp(d)`: the full registration of IMU `k` at state `xs`.
pub(super) fn registration_total<R: Real>(
    reg: &[R],
    k: usize,
    xs: &[R],
    d: &FilterDims,
) -> Mat3<R> {
    let mut c = stored_registration(reg, k);
    if d.imu_rotation {
        let ro = d.rotation_offset() + 3 * k;
        let e = Mat3::from_rotation_vector(&Vec3([xs[ro], xs[ro + 1], xs[ro + 2]]));
        c = c.mul_mat(&e);
    }
    c
}

/// A model reading `v` (in the model's sensor frame) expressed in the registered sensor
/// frame: `G^T v`.
pub(super) fn rotated<R: Real>(
    reg: &[R],
    k: usize,
    xs: &[R],
    d: &FilterDims,
    v: &Vec3<R>,
) -> Vec3<R> {
    registration_total(reg, k, xs, d).tr_mul_vec(v)
}

/// Nearest rotation by one Gram-Schmidt pass (keeps a folded registration orthonormal).
pub(super) fn orthonormalize<R: Real>(m: &Mat3<R>) -> Mat3<R> {
    let c0 = Vec3([m.0[0][0], m.0[1][0], m.0[2][0]]);
    let c1 = Vec3([m.0[0][1], m.0[1][1], m.0[2][1]]);
    let x = c0.scale(R::from_f64(1.0) / c0.norm());
    let y = c1 - x.scale(x.dot(&c1));
    let y = y.scale(R::from_f64(1.0) / y.norm());
    let z = x.cross(&y);
    Mat3([
        [x.0[0], y.0[0], z.0[0]],
        [x.0[1], y.0[1], z.0[1]],
        [x.0[2], y.0[2], z.0[2]],
    ])
}

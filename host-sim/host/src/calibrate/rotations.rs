//! Swing-twist decomposition of a rotation, through unit quaternions.

use dynamocap_estimator::Mat3;

/// Removes from rotation `c` its twist about the unit axis `u` (swing-twist decomposition,
/// `c = swing * twist`): keeps the swing.
pub fn remove_twist(c: &Mat3<f64>, u: &[f64; 3]) -> Mat3<f64> {
    let q = quat_from_mat(c);
    let p = q[1] * u[0] + q[2] * u[1] + q[3] * u[2];
    let mut tw = [q[0], p * u[0], p * u[1], p * u[2]];
    let nrm = (tw[0] * tw[0] + tw[1] * tw[1] + tw[2] * tw[2] + tw[3] * tw[3]).sqrt();
    if nrm < 1e-12 {
        return *c; // 180-degree swing: twist undefined, keep as is
    }
    for v in tw.iter_mut() {
        *v /= nrm;
    }
    // swing = q * twist^-1
    let ti = [tw[0], -tw[1], -tw[2], -tw[3]];
    mat_from_quat(&quat_mul(&q, &ti))
}

fn quat_mul(a: &[f64; 4], b: &[f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

fn quat_from_mat(m: &Mat3<f64>) -> [f64; 4] {
    let v = m.to_rotation_vector();
    let th = v.norm();
    if th < 1e-15 {
        return [1.0, 0.0, 0.0, 0.0];
    }
    let s = (th / 2.0).sin() / th;
    [(th / 2.0).cos(), v.0[0] * s, v.0[1] * s, v.0[2] * s]
}

fn mat_from_quat(q: &[f64; 4]) -> Mat3<f64> {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    Mat3([
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ])
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynamocap_estimator::Vec3;

    #[test]
    fn twist_removal_keeps_swing() {
        let u = [0.0, 0.0, 1.0];
        let swing = Mat3::from_rotation_vector(&Vec3([0.2, -0.1, 0.0]));
        let twist = Mat3::from_rotation_vector(&Vec3([0.0, 0.0, 0.7]));
        let c = swing.mul_mat(&twist);
        let r = remove_twist(&c, &u);
        for i in 0..3 {
            for j in 0..3 {
                assert!((r.0[i][j] - swing.0[i][j]).abs() < 1e-12);
            }
        }
    }
}

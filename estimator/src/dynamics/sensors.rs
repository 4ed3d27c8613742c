//! Sensor models: gyroscope, accelerometer (specific force) and marker position.
//!
//! Layout of the stacked sensor vector: per IMU (model.toml order) gyro xyz then
//! accelerometer xyz, then per marker its world position xyz.

use super::kinematics::{body_motion, LinkState};
use crate::model::Multibody;
use crate::scalar::Scalar;

/// Writes all sensor readings into `y` (`y.len() >= model.sensor_len()`), from links whose
/// positions and motion (with gravity) are computed.
pub fn readings<S: Scalar>(model: &Multibody<'_, S::Real>, links: &[LinkState<S>], y: &mut [S]) {
    for (k, imu) in model.imus.iter().enumerate() {
        let bm = body_motion(model, links, imu.body, true);
        let (w, al, a) = (bm.omega, bm.alpha, bm.acc);
        let r = &imu.r_link_sensor;
        let a_s = a + al.cross_real(r) + w.cross(&w.cross_real(r));
        let g = imu.rot_link_sensor.apply_tr(&w);
        let f = imu.rot_link_sensor.apply_tr(&a_s);
        y[6 * k..6 * k + 3].copy_from_slice(&g.0);
        y[6 * k + 3..6 * k + 6].copy_from_slice(&f.0);
    }
    let off = 6 * model.imus.len();
    for (k, mk) in model.markers.iter().enumerate() {
        let bm = body_motion(model, links, mk.body, true);
        let (rw, pw) = (bm.rot_world, bm.p_world);
        let p = pw + rw.mul_vec(&crate::spatial::Vec3::cst(mk.r_link_marker));
        y[off + 3 * k..off + 3 * k + 3].copy_from_slice(&p.0);
    }
}

//! Sensors on a person's skin (`dynamocap simulate --skin`): the soft-tissue artefact, an
//! unknown (random) mounting of each IMU, and the ICM-42688-P error preset.
//!
//! * **Soft-tissue artefact** (`soft-tissue`), for each IMU with an `[imu.soft_tissue]`
//!   table in model.toml: the sensor turns on its segment about the segment's long axis `a`,
//!   `R_link_sensor(t) = R0 Rot(a_s, phi(t))` (about the sensor's own origin; no translation
//!   is modelled), with `phi = fraction * q_follows + w`. The wobble `w` is the skin's
//!   inertial lag, a damped second-order response to the bone's angular acceleration about
//!   the long axis: `w'' + 2 zeta wn w' + wn^2 w = -alpha_axial` ([`WOBBLE_FREQ`],
//!   [`WOBBLE_DAMPING`]). The readings are those of the moving mount: the gyroscope
//!   `Rot^T w_s + phi' a_s`, the accelerometer `Rot^T f_s` (same point, turned frame).
//! * **Unknown mounting** (`random-mount`): each IMU sits turned by an angle uniform in
//!   [[`MOUNT_ANGLE_MIN`], [`MOUNT_ANGLE_MAX`]] about a uniformly random axis and displaced
//!   by [[`MOUNT_OFFSET_MIN`], [`MOUNT_OFFSET_MAX`]] in a random direction from its model.toml
//!   placement (seeded); the filter, reading model.toml, does not know. The truth is in the
//!   report ([`MountReport`]).
//! * **ICM-42688-P** (`icm42688`): [`NoiseModel::icm42688`].

use std::f64::consts::PI;

use serde::Serialize;

use dynamocap_codegen::LoadedModel;
use dynamocap_estimator::{Mat3, Vec3};

use super::error::SimError;
use super::integrate::Truth;
use super::options::{NoiseModel, SimOptions, SkinOptions};
use super::rng::{Rng, Stream};

/// Natural frequency of the soft-tissue wobble, Hz (wobbling-mass responses of limb soft
/// tissue are reported at roughly 10-20 Hz; a mid value).
pub const WOBBLE_FREQ: f64 = 15.0;
/// Damping ratio of the soft-tissue wobble (reported roughly 0.2-0.5; a mid value).
pub const WOBBLE_DAMPING: f64 = 0.3;
/// Smallest angle of a random mounting, rad (5 deg).
pub const MOUNT_ANGLE_MIN: f64 = 5.0 * PI / 180.0;
/// Largest angle of a random mounting, rad (25 deg).
pub const MOUNT_ANGLE_MAX: f64 = 25.0 * PI / 180.0;
/// Smallest offset of a random mounting, m.
pub const MOUNT_OFFSET_MIN: f64 = 0.01;
/// Largest offset of a random mounting, m.
pub const MOUNT_OFFSET_MAX: f64 = 0.03;
/// ICM-42688-P gyroscope rate noise spectral density, rad/s/sqrt(Hz) (datasheet: 2.8
/// mdps/sqrt(Hz)).
pub const ICM42688_GYRO_DENSITY: f64 = 0.0028 * PI / 180.0;
/// ICM-42688-P accelerometer noise spectral density, m/s^2/sqrt(Hz) (datasheet: 70
/// ug/sqrt(Hz)).
pub const ICM42688_ACC_DENSITY: f64 = 70e-6 * 9.80665;

impl NoiseModel {
    /// ICM-42688-P class errors at the output rate `rate` (Hz). White noise: the datasheet's
    /// noise densities (gyroscope 2.8 mdps/sqrt(Hz), accelerometer 70 ug/sqrt(Hz)) over the
    /// Nyquist band, `std = density * sqrt(rate / 2)` (an upper bound: the sensor's own
    /// low-pass filter may be narrower). Full scale +-2000 deg/s and +-16 g with 16-bit
    /// output registers. Scale error 0.5 % (the datasheet's sensitivity tolerance, taken as
    /// one std), cross-axis 1 % (typical cross-axis sensitivity, taken as one std per term).
    /// Constant biases 0.5 deg/s and 20 mg (the board-level initial offset tolerances as we
    /// read them, taken as one std); bias random walks as [`NoiseModel::default`] (the
    /// datasheet gives no bias instability). No drops, no jitter, no marker noise change.
    pub fn icm42688(rate: f64) -> Self {
        let band = (rate / 2.0).sqrt();
        NoiseModel {
            gyro_noise: ICM42688_GYRO_DENSITY * band,
            acc_noise: ICM42688_ACC_DENSITY * band,
            gyro_bias: 0.5 * PI / 180.0,
            acc_bias: 0.020 * 9.80665,
            scale_error: 0.005,
            misalignment: 0.01,
            ..NoiseModel::default()
        }
    }
}

/// One IMU's true mounting under `random-mount`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MountReport {
    /// IMU name.
    pub name: String,
    /// The drawn rotation's angle, rad.
    pub angle: f64,
    /// Its axis (unit), in the nominal sensor frame.
    pub axis: [f64; 3],
    /// The drawn offset, body frame, m.
    pub offset: [f64; 3],
    /// The true `R_link_sensor` (body frame; rows): `R0 Rot(axis, angle)`.
    pub rot_link_sensor: [[f64; 3]; 3],
    /// The true sensor origin, body frame, m.
    pub r_link_sensor: [f64; 3],
}

/// One IMU's soft-tissue artefact as simulated.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SoftTissueReport {
    /// IMU name.
    pub name: String,
    /// The long axis in the (true) sensor frame.
    pub long_axis_sensor: [f64; 3],
    /// The joint it follows.
    pub follows: String,
    /// rad of artefact per rad of that joint.
    pub fraction: f64,
    /// Largest |phi|, rad.
    pub phi_absmax: f64,
    /// Largest |wobble|, rad.
    pub wobble_absmax: f64,
}

/// What `--skin` did (in the report only when something was on).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SkinReport {
    /// The options.
    pub options: SkinOptions,
    /// Wobble natural frequency, Hz, and damping ratio.
    pub wobble: (f64, f64),
    /// The true mountings (`random-mount`), model.toml order.
    pub mounts: Vec<MountReport>,
    /// The artefacts (`soft-tissue`), for the IMUs that have one.
    pub soft_tissue: Vec<SoftTissueReport>,
}

/// `Rot(axis, angle)` (`axis` unit): the estimator's Rodrigues formula.
pub(crate) fn rot_axis(a: [f64; 3], angle: f64) -> Mat3<f64> {
    let (s, c) = angle.sin_cos();
    Mat3::axis_angle(&Vec3(a), s, c)
}

fn unit_vector(rng: &mut Rng) -> [f64; 3] {
    loop {
        let v = [rng.normal(), rng.normal(), rng.normal()];
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n > 1e-6 {
            return [v[0] / n, v[1] / n, v[2] / n];
        }
    }
}

/// The model with every IMU at a random true mounting (drawn per IMU from its own stream),
/// and what was drawn.
pub(crate) fn random_mounts(model: &LoadedModel, seed: u64) -> (LoadedModel, Vec<MountReport>) {
    let mut true_model = model.clone();
    let mut reports = Vec::new();
    for (s, (m, info)) in true_model.imus.iter_mut().zip(&model.imu_info).enumerate() {
        let mut rng = Rng::new(seed, Stream::Mount, s as u64);
        let axis = unit_vector(&mut rng);
        let angle = rng.uniform_in(MOUNT_ANGLE_MIN, MOUNT_ANGLE_MAX);
        let dir = unit_vector(&mut rng);
        let len = rng.uniform_in(MOUNT_OFFSET_MIN, MOUNT_OFFSET_MAX);
        let offset = [len * dir[0], len * dir[1], len * dir[2]];
        m.rot_link_sensor = m.rot_link_sensor.mul_mat(&rot_axis(axis, angle));
        m.r_link_sensor = Vec3([
            m.r_link_sensor.0[0] + offset[0],
            m.r_link_sensor.0[1] + offset[1],
            m.r_link_sensor.0[2] + offset[2],
        ]);
        reports.push(MountReport {
            name: info.name.clone(),
            angle,
            axis,
            offset,
            rot_link_sensor: m.rot_link_sensor.0,
            r_link_sensor: m.r_link_sensor.0,
        });
    }
    (true_model, reports)
}

/// Applies the soft-tissue artefact to the noise-free readings `clean` of the (true) mounts
/// of `true_model`; returns per IMU with an artefact its report and `phi` per sample
/// (`phi[s]` is empty for an IMU without one).
pub(crate) fn apply_soft_tissue(
    model: &LoadedModel,
    true_model: &LoadedModel,
    truth: &Truth,
    clean: &mut [Vec<f64>],
    opts: &SimOptions,
) -> Result<(Vec<SoftTissueReport>, Vec<Vec<f64>>), SimError> {
    let names = model.joint_names();
    let dt = 1.0 / opts.rate;
    let mut reports = Vec::new();
    let mut phis = Vec::new();
    for (s, info) in model.imu_info.iter().enumerate() {
        let Some(st) = &info.soft_tissue else {
            phis.push(Vec::new());
            continue;
        };
        let j =
            names
                .iter()
                .position(|n| *n == st.follows)
                .ok_or_else(|| SimError::InvalidOption {
                    name: "skin",
                    detail: format!(
                        "imu \"{}\": soft_tissue.follows names no joint \"{}\" of the model",
                        info.name, st.follows
                    ),
                })?;
        // the long axis in the true sensor frame: a_s = R^T a_body
        let a = true_model.imus[s]
            .rot_link_sensor
            .transpose()
            .mul_vec(&Vec3(st.long_axis))
            .0;
        let wa: Vec<f64> = clean
            .iter()
            .map(|y| y[6 * s] * a[0] + y[6 * s + 1] * a[1] + y[6 * s + 2] * a[2])
            .collect();
        let alpha = derivative(&wa, dt);
        let (w, wd) = wobble(&alpha, dt);
        let mut phi_series = Vec::with_capacity(clean.len());
        let (mut phi_max, mut w_max) = (0.0f64, 0.0f64);
        for (k, y) in clean.iter_mut().enumerate() {
            let phi = st.fraction * truth.q[k][j] + w[k];
            let phid = st.fraction * truth.qd[k][j] + wd[k];
            let rt = rot_axis(a, -phi);
            let g = rt.mul_vec(&Vec3([y[6 * s], y[6 * s + 1], y[6 * s + 2]])).0;
            let f = rt
                .mul_vec(&Vec3([y[6 * s + 3], y[6 * s + 4], y[6 * s + 5]]))
                .0;
            for i in 0..3 {
                y[6 * s + i] = g[i] + phid * a[i];
                y[6 * s + 3 + i] = f[i];
            }
            phi_max = phi_max.max(phi.abs());
            w_max = w_max.max(w[k].abs());
            phi_series.push(phi);
        }
        reports.push(SoftTissueReport {
            name: info.name.clone(),
            long_axis_sensor: a,
            follows: st.follows.clone(),
            fraction: st.fraction,
            phi_absmax: phi_max,
            wobble_absmax: w_max,
        });
        phis.push(phi_series);
    }
    Ok((reports, phis))
}

/// Central differences (one-sided at the ends).
fn derivative(x: &[f64], dt: f64) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|k| match (k, n) {
            (_, 0 | 1) => 0.0,
            (0, _) => (x[1] - x[0]) / dt,
            (k, n) if k == n - 1 => (x[k] - x[k - 1]) / dt,
            (k, _) => (x[k + 1] - x[k - 1]) / (2.0 * dt),
        })
        .collect()
}

/// The wobble `w, w'` at each sample: `w'' + 2 zeta wn w' + wn^2 w = -alpha`, from rest,
/// RK4 with substeps of at most 0.5 ms, `alpha` linear between samples.
fn wobble(alpha: &[f64], dt: f64) -> (Vec<f64>, Vec<f64>) {
    let wn = 2.0 * PI * WOBBLE_FREQ;
    let z = WOBBLE_DAMPING;
    let sub = (dt / 5e-4).ceil().max(1.0) as usize;
    let h = dt / sub as f64;
    let f = |x: [f64; 2], u: f64| [x[1], -u - 2.0 * z * wn * x[1] - wn * wn * x[0]];
    let mut x = [0.0f64; 2];
    let (mut w, mut wd) = (
        Vec::with_capacity(alpha.len()),
        Vec::with_capacity(alpha.len()),
    );
    for k in 0..alpha.len() {
        w.push(x[0]);
        wd.push(x[1]);
        let Some(&next) = alpha.get(k + 1) else { break };
        let u = |t: f64| alpha[k] + (next - alpha[k]) * t / dt;
        for i in 0..sub {
            let t = i as f64 * h;
            let add = |x: [f64; 2], d: [f64; 2], c: f64| [x[0] + c * d[0], x[1] + c * d[1]];
            let k1 = f(x, u(t));
            let k2 = f(add(x, k1, h / 2.0), u(t + h / 2.0));
            let k3 = f(add(x, k2, h / 2.0), u(t + h / 2.0));
            let k4 = f(add(x, k3, h), u(t + h));
            for c in 0..2 {
                x[c] += h / 6.0 * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c]);
            }
        }
    }
    (w, wd)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::{parse_skin, SensorModel};

    #[test]
    fn skin_items_parse() {
        assert_eq!(parse_skin("none").unwrap(), SkinOptions::default());
        let o = parse_skin("soft-tissue,icm42688").unwrap();
        assert!(o.soft_tissue && !o.random_mount);
        assert_eq!(o.sensor_model, SensorModel::Icm42688);
        assert!(parse_skin("soft-tissue,wet").unwrap_err().contains("'wet'"));
    }

    #[test]
    fn wobble_settles_at_the_static_gain() {
        let wn = 2.0 * PI * WOBBLE_FREQ;
        let (w, _) = wobble(&vec![1.0; 200], 0.01);
        assert!((w[199] + 1.0 / (wn * wn)).abs() < 1e-9, "{}", w[199]);
    }

    #[test]
    fn rodrigues_is_a_rotation_about_its_axis() {
        let a = [0.0, 0.6, 0.8];
        let r = rot_axis(a, 0.7);
        let ra = r.mul_vec(&Vec3(a)).0;
        for i in 0..3 {
            assert!((ra[i] - a[i]).abs() < 1e-15);
        }
        let rz = rot_axis([0.0, 0.0, 1.0], 0.5)
            .mul_vec(&Vec3([1.0, 0.0, 0.0]))
            .0;
        assert!((rz[0] - 0.5f64.cos()).abs() < 1e-15 && (rz[1] - 0.5f64.sin()).abs() < 1e-15);
    }
}

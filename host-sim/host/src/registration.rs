//! Registration geometry shared by the start-pose fit ([`crate::init`]), calibration
//! ([`crate::calibrate`]) and the filter setup ([`crate::pipeline`]): the static start of a
//! trial (mean accelerometer readings at rest), the registration twists that the model's
//! structure leaves undetermined, and the turn of a twist to match the static readings.
//!
//! It depends on neither calibration nor the pipeline, so that both can use it.

use crate::io::{ImuField, Trial};
use dynamocap_codegen::{HostModel, LoadedModel};
use dynamocap_estimator::{BodyRef, DynamicsModel, Mat3, Vec3};

/// Longest static interval used, s.
const STATIC_WINDOW_S: f64 = 0.5;
/// Gyro norm above which the system is taken to be moving, rad/s.
const MOVING_GYRO: f64 = 0.1;

/// Predicted and mean measured static accelerometer readings per IMU.
pub type StaticReadings = (Vec<[f64; 3]>, Vec<[f64; 3]>);

/// The largest start-pose uncertainty (rad) from which registration directions are taken.
pub const MAX_POSE_STD_FOR_REGISTRATION: f64 = 0.005;

/// Mean accelerometer reading of every IMU over the static interval at the start of the
/// trial (until any gyroscope exceeds 0.1 rad/s, at most 0.5 s), with the sample count per
/// IMU; an error if no sample is static.
pub fn static_accelerometer_means(
    model: &LoadedModel,
    trial: &Trial,
) -> Result<(Vec<[f64; 3]>, Vec<usize>), String> {
    let nimu = model.imus.len();
    let t = trial.t();
    let mut mean = vec![[0.0f64; 3]; nimu];
    let mut count = vec![0usize; nimu];
    let t0 = t.first().copied().unwrap_or(0.0);
    for k in 0..t.len() {
        if t[k] - t0 > STATIC_WINDOW_S {
            break;
        }
        let mut moving = false;
        for (i, s) in model.imu_info.iter().enumerate() {
            // a missing column reads as NaN: never moving, never a static sample
            let reading = |fields: [ImuField; 3]| {
                fields.map(|f| {
                    trial
                        .imu_column(&s.name, f)
                        .map(|c| c[k])
                        .unwrap_or(f64::NAN)
                })
            };
            let g = reading(ImuField::GYRO);
            let a = reading(ImuField::ACC);
            let gn = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
            if gn > MOVING_GYRO {
                moving = true;
            }
            if a.iter().all(|v| v.is_finite()) && !moving {
                for ax in 0..3 {
                    mean[i][ax] += a[ax];
                }
                count[i] += 1;
            }
        }
        if moving && k > 0 {
            break;
        }
    }
    if count.iter().all(|&c| c == 0) {
        return Err("no static samples at the start of the trial".into());
    }
    for i in 0..nimu {
        if count[i] > 0 {
            for ax in 0..3 {
                mean[i][ax] /= count[i] as f64;
            }
        }
    }
    Ok((mean, count))
}

/// The static start of a trial: per IMU the accelerometer reading predicted at pose `q`
/// (model registration, at rest) and the mean measured one over the static samples at the
/// start; `None` unless every IMU has at least 10 static samples.
pub fn static_start_readings(
    model: &LoadedModel,
    trial: &Trial,
    q: &[f64],
) -> Option<StaticReadings> {
    let (meas, count) = static_accelerometer_means(model, trial).ok()?;
    if count.iter().any(|&c| c < 10) || q.len() != model.dof() {
        return None;
    }
    let mut hm = HostModel::<f64>::from_loaded(model);
    let z = vec![0.0; q.len()];
    let mut y = vec![0.0; 6 * model.imus.len() + 3 * model.markers.len()];
    hm.sensors(q, &z, &z, &mut y).ok()?;
    let pred = (0..model.imus.len())
        .map(|i| [y[6 * i + 3], y[6 * i + 4], y[6 * i + 5]])
        .collect();
    Some((pred, meas))
}

/// Turns registration correction `corr` about the unit sensor axis `u` so that the static
/// accelerometer reading predicted at the start pose (`pred`, model registration) matches the
/// mean measured one (`meas`) about that axis. Readings are `C^T f`, so `C' = C Exp(theta u)`
/// maps the prediction `p` to `Exp(-theta u) p`.
pub fn with_static_twist(
    corr: &Mat3<f64>,
    pred: &[f64; 3],
    meas: &[f64; 3],
    u: &[f64; 3],
) -> Mat3<f64> {
    let p = corr.tr_mul_vec(&Vec3(*pred));
    let m = Vec3(*meas);
    let uu = Vec3(*u);
    let pp = p - uu.scale(uu.dot(&p));
    let mp = m - uu.scale(uu.dot(&m));
    let theta = mp.cross(&pp).dot(&uu).atan2(mp.dot(&pp));
    corr.mul_mat(&Mat3::from_rotation_vector(&uu.scale(theta)))
}

/// Which structural twist a registration cannot take from the data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TwistKind {
    /// About the IMU's own joint axis, with no distal IMU behind a non-parallel joint: it
    /// trades one-for-one with that joint's angle offset.
    JointAxis,
    /// About a vertical first joint at a fixed base: gravity does not observe it.
    VerticalAxis,
}

/// A registration direction that the model's structure leaves undetermined.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StructuralTwist {
    /// Which kind.
    pub kind: TwistKind,
    /// The joint it trades with.
    pub joint: usize,
    /// Unit axis in the sensor frame (of the model's registration).
    pub axis_sensor: [f64; 3],
}

/// The directions of IMU `k`'s registration that no data can determine, from the model's
/// structure alone (the gravity direction and the joint axes at the zero pose).
pub fn structural_twists(model: &LoadedModel, k: usize) -> Vec<StructuralTwist> {
    let mut out = Vec::new();
    let mount = &model.imus[k];
    let BodyRef::Joint(j) = mount.body else {
        return out;
    };
    let axis_s = mount.rot_link_sensor.tr_mul_vec(&model.joints[j].axis);
    // The twist about the own joint axis trades with that joint's angle offset unless a
    // distal IMU sits behind a joint whose axis is not parallel to this one (in a planar
    // chain, offsetting q_j and -q_(j+1) leaves every distal reading alone).
    let axis_w = model.joints[j].axis;
    let disambiguated = (0..model.imus.len()).any(|o| {
        o != k
            && model.imus[o].body != mount.body
            && is_descendant_or_self(model, model.imus[o].body, j)
            && {
                let mut b = model.imus[o].body;
                let mut nonparallel = false;
                while let BodyRef::Joint(i) = b {
                    if i == j {
                        break;
                    }
                    // axis of joint i expressed in body j's frame
                    let a = axis_in_body(model, i, j);
                    if a.dot(&axis_w).abs() < 0.999 {
                        nonparallel = true;
                    }
                    b = model.joints[i].parent;
                }
                nonparallel
            }
    });
    // reported by the state coordinate that moves tree joint j
    let coordinate = model.joint_coordinate(j);
    if !disambiguated {
        out.push(StructuralTwist {
            kind: TwistKind::JointAxis,
            joint: coordinate,
            axis_sensor: axis_s.0,
        });
    }
    if is_vertical_root_joint(model, j) {
        out.push(StructuralTwist {
            kind: TwistKind::VerticalAxis,
            joint: coordinate,
            axis_sensor: axis_s.0,
        });
    }
    out
}

/// Whether tree joint `j` (index into `model.joints`) sits at the fixed base with its axis along gravity (within 2.6 deg):
/// gravity never observes its angle, which is a choice of heading.
pub fn is_vertical_root_joint(model: &LoadedModel, j: usize) -> bool {
    let joint = &model.joints[j];
    if joint.parent != BodyRef::Root {
        return false;
    }
    let a_w = joint.rot_parent_joint.mul_vec(&joint.axis);
    let g = Vec3(model.gravity);
    (a_w.dot(&g) / g.norm()).abs() > 0.999
}

/// Axis of joint `i` in the frame of body `j` (an ancestor of `i`), at the zero pose.
fn axis_in_body(model: &LoadedModel, i: usize, j: usize) -> Vec3<f64> {
    let mut v = model.joints[i].axis;
    let mut b = i;
    loop {
        // joint frame of b in its parent body frame
        v = model.joints[b].rot_parent_joint.mul_vec(&v);
        match model.joints[b].parent {
            BodyRef::Joint(p) if p == j => return v,
            BodyRef::Joint(p) => b = p,
            BodyRef::Root => return v,
        }
    }
}

fn is_descendant_or_self(model: &LoadedModel, body: BodyRef, j: usize) -> bool {
    let mut b = body;
    loop {
        match b {
            BodyRef::Root => return false,
            BodyRef::Joint(i) if i == j => return true,
            BodyRef::Joint(i) => b = model.joints[i].parent,
        }
    }
}

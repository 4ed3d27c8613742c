//! The sensors of `model.toml` re-expressed on the bodies that carry them.

use super::error::{err, vec3, LoadError, LoadErrorKind};
use super::inertia::Pose;
use super::model_toml::{ImuToml, ModelToml};
use super::tree::Tree;
use crate::model::SensorInfo;
use dynamocap_estimator::{BodyRef, ImuMount, MarkerMount, Mat3, Vec3};
use std::collections::HashSet;
use std::path::Path;

/// The IMUs and markers, model.toml order, on their bodies.
pub(super) struct Sensors {
    /// IMU mounts.
    pub(super) imus: Vec<ImuMount<f64>>,
    /// IMU names and placement.
    pub(super) imu_info: Vec<SensorInfo>,
    /// Marker mounts.
    pub(super) markers: Vec<MarkerMount<f64>>,
    /// Marker names and placement.
    pub(super) marker_info: Vec<SensorInfo>,
}

/// Where one sensor sits: its body, its position there and its link's pose in that body.
struct Placed {
    /// The body the sensor's link is part of.
    body: BodyRef,
    /// The sensor's origin in the body frame.
    position: Vec3<f64>,
    /// The pose of the sensor's link in the body frame.
    link_pose: Pose,
    /// Its names (`rotation_std` not yet read).
    info: SensorInfo,
}

/// Places the sensors of `mt` (read from `toml_path`) on the bodies of `tree`.
pub(super) fn place_sensors(
    mt: &ModelToml,
    tree: &Tree<'_>,
    toml_path: &Path,
) -> Result<Sensors, LoadError> {
    // IMUs and markers share one name space
    let mut names_seen = HashSet::new();
    let mut place = |kind: &str, name: &str, link: &str, xyz: &[f64]| {
        place_one(tree, toml_path, &mut names_seen, kind, name, link, xyz)
    };
    let mut imus = Vec::new();
    let mut imu_info = Vec::new();
    for s in &mt.imu {
        let p = place("imu", &s.name, &s.link, &s.xyz)?;
        let rot = imu_rotation(s, toml_path)?;
        imus.push(ImuMount {
            body: p.body,
            r_link_sensor: p.position,
            rot_link_sensor: p.link_pose.rot.mul_mat(&rot),
        });
        let rotation_std = match s.rotation_std_deg {
            Some(v) if !(v.is_finite() && v > 0.0) => {
                return Err(err(
                    toml_path,
                    LoadErrorKind::BadValue(format!(
                    "imu \"{}\": rotation_std_deg must be a positive number of degrees, got {v}",
                    s.name
                )),
                ))
            }
            v => v.map(f64::to_radians),
        };
        imu_info.push(SensorInfo {
            rotation_std,
            ..p.info
        });
    }
    let mut markers = Vec::new();
    let mut marker_info = Vec::new();
    for s in &mt.marker {
        let p = place("marker", &s.name, &s.link, &s.xyz)?;
        markers.push(MarkerMount {
            body: p.body,
            r_link_marker: p.position,
        });
        marker_info.push(p.info);
    }
    Ok(Sensors {
        imus,
        imu_info,
        markers,
        marker_info,
    })
}

/// Checks that the sensor `kind` `name` is the first of its name, finds its `link` in the
/// tree and reads its position `xyz` on that link.
fn place_one(
    tree: &Tree<'_>,
    toml_path: &Path,
    names_seen: &mut HashSet<String>,
    kind: &str,
    name: &str,
    link: &str,
    xyz: &[f64],
) -> Result<Placed, LoadError> {
    if !names_seen.insert(name.to_string()) {
        return Err(err(
            toml_path,
            LoadErrorKind::DuplicateName {
                element: "sensor",
                name: name.to_string(),
            },
        ));
    }
    let li = *tree.link_index.get(link).ok_or_else(|| {
        err(
            toml_path,
            LoadErrorKind::UnknownName {
                context: format!("{kind} \"{name}\""),
                name: link.to_string(),
            },
        )
    })?;
    let (body, link_pose) = tree.link_place[li].expect("every link placed");
    let body_link = match body {
        BodyRef::Root => tree.root_link.clone(),
        BodyRef::Joint(k) => tree.joint_info[k].child_link.clone(),
    };
    let xyz = vec3(toml_path, &format!("{kind} \"{name}\" xyz"), xyz)?;
    Ok(Placed {
        body,
        position: link_pose.trans + link_pose.rot.mul_vec(&Vec3(xyz)),
        link_pose,
        info: SensorInfo {
            name: name.to_string(),
            link: link.to_string(),
            body_link,
            rotation_std: None,
        },
    })
}

/// An IMU's rotation on its link: `rotation` (checked to be a rotation), `rpy`, or none.
fn imu_rotation(s: &ImuToml, toml_path: &Path) -> Result<Mat3<f64>, LoadError> {
    let rot = match (&s.rotation, &s.rpy) {
        (Some(_), Some(_)) => {
            return Err(err(
                toml_path,
                LoadErrorKind::BadValue(format!(
                    "imu \"{}\": give either rotation or rpy, not both",
                    s.name
                )),
            ))
        }
        (Some(r), None) => {
            if r.len() != 3 || r.iter().any(|row| row.len() != 3) {
                return Err(err(
                    toml_path,
                    LoadErrorKind::BadRotation {
                        sensor: s.name.clone(),
                        detail: "expected 3 rows of 3 numbers".into(),
                    },
                ));
            }
            let m = Mat3([
                [r[0][0], r[0][1], r[0][2]],
                [r[1][0], r[1][1], r[1][2]],
                [r[2][0], r[2][1], r[2][2]],
            ]);
            check_rotation(toml_path, &s.name, &m)?;
            m
        }
        (None, Some(rpy)) => {
            let v = vec3(toml_path, &format!("imu \"{}\" rpy", s.name), rpy)?;
            Mat3::from_rpy(v[0], v[1], v[2])
        }
        (None, None) => Mat3::identity(),
    };
    Ok(rot)
}

/// Checks that `m` is a proper rotation (orthonormal to 1e-6, determinant +1).
fn check_rotation(file: &Path, sensor: &str, m: &Mat3<f64>) -> Result<(), LoadError> {
    if m.0.iter().flatten().any(|x| !x.is_finite()) {
        return Err(err(
            file,
            LoadErrorKind::BadRotation {
                sensor: sensor.into(),
                detail: "entries are not finite".into(),
            },
        ));
    }
    let p = m.transpose().mul_mat(m);
    let mut dev = 0.0f64;
    for i in 0..3 {
        for j in 0..3 {
            let e = p.0[i][j] - if i == j { 1.0 } else { 0.0 };
            dev = dev.max(e.abs());
        }
    }
    let r = &m.0;
    let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
    if dev >= 1e-6 || !dev.is_finite() {
        return Err(err(
            file,
            LoadErrorKind::BadRotation {
                sensor: sensor.into(),
                detail: format!("R^T R deviates from I by {dev:.2e}"),
            },
        ));
    }
    if det < 0.0 {
        return Err(err(
            file,
            LoadErrorKind::BadRotation {
                sensor: sensor.into(),
                detail: "determinant is -1 (a reflection)".into(),
            },
        ));
    }
    Ok(())
}

//! The sensors of `model.toml` re-expressed on the bodies that carry them.

use super::error::{err, vec3, LoadError, LoadErrorKind};
use super::inertia::Pose;
use super::model_toml::{ImuToml, ModelToml};
use super::tree::Tree;
use crate::model::{SensorInfo, SoftTissue};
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
    tree: &Tree,
    toml_path: &Path,
) -> Result<Sensors, LoadError> {
    // IMUs and markers share one name space
    let mut names_seen = HashSet::new();
    let mut imus = Vec::new();
    let mut imu_info = Vec::new();
    for s in &mt.imu {
        first_of_name(&mut names_seen, &s.name, toml_path)?;
        let p = place_imu(tree, toml_path, s)?;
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
        let soft_tissue = soft_tissue(s, &p.link_pose, toml_path)?;
        imu_info.push(SensorInfo {
            rotation_std,
            soft_tissue,
            ..p.info
        });
    }
    let mut markers = Vec::new();
    let mut marker_info = Vec::new();
    for s in &mt.marker {
        first_of_name(&mut names_seen, &s.name, toml_path)?;
        let p = match (&s.link, &s.xyz) {
            (Some(link), Some(xyz)) if s.marker.is_none() => {
                place_one(tree, toml_path, "marker", &s.name, link, xyz)?
            }
            (None, None) => {
                let mut p = file_marker(tree, toml_path, s.marker.as_deref().unwrap_or(&s.name))?;
                p.info.name = s.name.clone();
                p
            }
            _ => {
                return Err(err(
                    toml_path,
                    LoadErrorKind::BadValue(format!(
                        "marker \"{}\": give link and xyz together, or neither to take the \
                         marker of that name (or of the name `marker` gives) from the .osim's \
                         MarkerSet",
                        s.name
                    )),
                ))
            }
        };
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

/// Checks that no sensor before has the name `name` (IMUs and markers share one name space).
fn first_of_name(
    names_seen: &mut HashSet<String>,
    name: &str,
    toml_path: &Path,
) -> Result<(), LoadError> {
    if !names_seen.insert(name.to_string()) {
        return Err(err(
            toml_path,
            LoadErrorKind::DuplicateName {
                element: "sensor",
                name: name.to_string(),
            },
        ));
    }
    Ok(())
}

/// Where the IMU `s` sits: on its `link` at `xyz`, or on its `frame` (an `.osim` frame) at
/// `xyz` in that frame (default its origin); the frame's rotation goes into `link_pose`.
fn place_imu(tree: &Tree, toml_path: &Path, s: &ImuToml) -> Result<Placed, LoadError> {
    let bad = |d: String| {
        err(
            toml_path,
            LoadErrorKind::BadValue(format!("imu \"{}\": {d}", s.name)),
        )
    };
    match (&s.link, &s.frame, &s.xyz) {
        (Some(link), None, Some(xyz)) => place_one(tree, toml_path, "imu", &s.name, link, xyz),
        (Some(_), None, None) => Err(bad(
            "link needs xyz (the sensor origin in the link frame, m)".into(),
        )),
        (None, Some(frame), xyz) => {
            let f = tree.frames.get(frame.as_str()).ok_or_else(|| {
                let similar: Vec<&str> = tree
                    .frame_paths
                    .iter()
                    .filter(|p| p.rsplit('/').next() == Some(frame.as_str()))
                    .map(String::as_str)
                    .collect();
                bad(if similar.len() > 1 {
                    format!(
                        "frame \"{frame}\" is ambiguous, name one by its path: {}",
                        similar.join(", ")
                    )
                } else if tree.frame_paths.is_empty() {
                    format!(
                        "frame \"{frame}\": this model has no named frames (frames come from an \
                         .osim's PhysicalOffsetFrames); give link and xyz"
                    )
                } else {
                    format!("frame \"{frame}\" is not a frame of the model")
                })
            })?;
            let xyz = match xyz {
                Some(v) => vec3(toml_path, &format!("imu \"{}\" xyz", s.name), v)?,
                None => [0.0; 3],
            };
            Ok(Placed {
                body: f.body,
                position: f.pose.trans + f.pose.rot.mul_vec(&Vec3(xyz)),
                link_pose: f.pose,
                info: SensorInfo {
                    name: s.name.clone(),
                    link: frame.clone(),
                    body_link: body_link(tree, f.body),
                    rotation_std: None,
                    soft_tissue: None,
                },
            })
        }
        (Some(_), Some(_), _) => Err(bad("give link or frame, not both".into())),
        (None, None, _) => Err(bad("give link (with xyz) or frame".into())),
    }
}

/// The marker `name` of the model file's own marker set (an `.osim`'s MarkerSet).
fn file_marker(tree: &Tree, toml_path: &Path, name: &str) -> Result<Placed, LoadError> {
    let m = tree.file_markers.get(name).ok_or_else(|| {
        err(
            toml_path,
            LoadErrorKind::BadValue(if tree.frame_paths.is_empty() {
                format!("marker \"{name}\": give link and xyz (only an .osim model has markers of its own)")
            } else {
                format!("marker \"{name}\": no link given and the .osim's MarkerSet has no marker of that name")
            }),
        )
    })?;
    Ok(Placed {
        body: m.body,
        position: m.pose.trans,
        link_pose: m.pose,
        info: SensorInfo {
            name: name.to_string(),
            link: m.on.clone(),
            body_link: body_link(tree, m.body),
            rotation_std: None,
            soft_tissue: None,
        },
    })
}

/// The name of the link that is the frame of `body`.
fn body_link(tree: &Tree, body: BodyRef) -> String {
    match body {
        BodyRef::Root => tree.root_link.clone(),
        BodyRef::Joint(k) => tree.joint_info[k].child_link.clone(),
    }
}

/// Finds the sensor's `link` in the tree and reads its position `xyz` on that link.
fn place_one(
    tree: &Tree,
    toml_path: &Path,
    kind: &str,
    name: &str,
    link: &str,
    xyz: &[f64],
) -> Result<Placed, LoadError> {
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
    let body_link = body_link(tree, body);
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
            soft_tissue: None,
        },
    })
}

/// An IMU's `[imu.soft_tissue]`, its long axis turned from the link into the body frame.
fn soft_tissue(
    s: &ImuToml,
    link_pose: &Pose,
    toml_path: &Path,
) -> Result<Option<SoftTissue>, LoadError> {
    let Some(st) = &s.soft_tissue else {
        return Ok(None);
    };
    let bad = |m: String| {
        err(
            toml_path,
            LoadErrorKind::BadValue(format!("imu \"{}\": soft_tissue.{m}", s.name)),
        )
    };
    let a = vec3(
        toml_path,
        &format!("imu \"{}\" soft_tissue.long_axis", s.name),
        &st.long_axis,
    )?;
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    if !(n.is_finite() && n > 1e-9) {
        return Err(bad("long_axis must be a non-zero vector".into()));
    }
    // a rotation of the skin by more than the joint itself is not an artefact
    if !(st.fraction.is_finite() && st.fraction.abs() <= 1.0) {
        return Err(bad(format!(
            "fraction must be within [-1, 1], got {}",
            st.fraction
        )));
    }
    let b = link_pose.rot.mul_vec(&Vec3([a[0] / n, a[1] / n, a[2] / n]));
    Ok(Some(SoftTissue {
        long_axis: b.0,
        follows: st.follows.clone(),
        fraction: st.fraction,
    }))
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

//! The human-readable summary of a loaded model printed by `dynamocap model show`:
//! the joint tree (type, axis, limits), each moving body (mass, centre of mass, the URDF
//! links merged into it), locked joints, sensors and where they were re-attached, gravity
//! and the loader's warnings.

use crate::model::{LoadedModel, SensorInfo};
use dynamocap_estimator::{BodyRef, JointKind, Mat3};
use std::fmt::Write;

/// Formats a number compactly: up to 6 decimals, trailing zeros removed, `-0` as `0`.
fn num(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.').to_string();
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

fn vec3(v: &[f64; 3]) -> String {
    format!("[{}, {}, {}]", num(v[0]), num(v[1]), num(v[2]))
}

/// URDF roll-pitch-yaw of a rotation `R = Rz(y) Ry(p) Rx(r)`.
fn rpy(m: &Mat3<f64>) -> [f64; 3] {
    let r = &m.0;
    let pitch = (-r[2][0]).clamp(-1.0, 1.0).asin();
    if r[2][0].abs() < 1.0 - 1e-12 {
        [r[2][1].atan2(r[2][2]), pitch, r[1][0].atan2(r[0][0])]
    } else {
        // gimbal lock: put everything into yaw
        [0.0, pitch, (-r[0][1]).atan2(r[1][1])]
    }
}

fn list(names: &[String]) -> String {
    if names.is_empty() {
        "-".into()
    } else {
        names.join(", ")
    }
}

fn body_name(model: &LoadedModel, b: BodyRef) -> String {
    match b {
        BodyRef::Root => format!("root link \"{}\"", model.root_link),
        BodyRef::Joint(i) => match model.joint_info.get(i) {
            Some(j) => format!("link \"{}\" (body of joint \"{}\")", j.child_link, j.name),
            None => format!("body of joint #{i}"),
        },
    }
}

fn attachment(model: &LoadedModel, info: &SensorInfo, body: BodyRef) -> String {
    if info.link == info.body_link {
        format!("on {}", body_name(model, body))
    } else {
        format!(
            "on link \"{}\", re-attached to {}",
            info.link,
            body_name(model, body)
        )
    }
}

/// The lines of one kind of sensor: `title (count):`, then per sensor its name, where it
/// hangs and `pose`, its placement in the body frame.
fn sensor_section<'a>(
    s: &mut String,
    model: &LoadedModel,
    title: &str,
    count: usize,
    sensors: impl Iterator<Item = (&'a SensorInfo, BodyRef, String)>,
) {
    let _ = writeln!(s, "{title} ({count}):");
    for (info, body, pose) in sensors {
        let _ = writeln!(
            s,
            "  \"{}\" {}: {pose} (in the body frame)",
            info.name,
            attachment(model, info, body)
        );
    }
}

/// The `dynamocap model show` text for a loaded model. Lengths in m, angles in rad,
/// masses in kg; positions and rotations of sensors are in the frame of the body that
/// carries them (after merging).
pub fn describe(model: &LoadedModel) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "model \"{}\" ({})",
        model.name,
        model.urdf_path.display()
    );
    let _ = writeln!(
        s,
        "gravity: {} m/s^2 (world = root link frame; an .osim's ground)",
        vec3(&model.gravity)
    );
    let _ = writeln!(
        s,
        "root link: \"{}\"; links merged into the root: {}",
        model.root_link,
        list(&model.root_merged_links)
    );
    let total: f64 = model.joints.iter().map(|j| j.mass).sum();
    let _ = writeln!(
        s,
        "{} moving joints (tool order: depth-first from the root), moving mass {} kg:",
        model.joints.len(),
        num(total)
    );
    let mut depth = vec![0usize; model.joints.len()];
    for (i, (j, info)) in model.joints.iter().zip(&model.joint_info).enumerate() {
        depth[i] = match j.parent {
            BodyRef::Root => 0,
            BodyRef::Joint(p) => depth.get(p).map_or(0, |d| d + 1),
        };
        let ind = "  ".repeat(depth[i] + 1);
        let unit = match j.kind {
            JointKind::Revolute => "rad",
            JointKind::Prismatic => "m",
        };
        let limits = match info.limits {
            Some((lo, hi)) => format!("limits [{}, {}] {unit}", num(lo), num(hi)),
            None => "no limits".into(),
        };
        let axis = if info.axis_urdf == j.axis.0 {
            vec3(&j.axis.0)
        } else {
            format!(
                "{} (URDF {}, normalized)",
                vec3(&j.axis.0),
                vec3(&info.axis_urdf)
            )
        };
        let _ = writeln!(
            s,
            "{ind}[{i}] joint \"{}\" {}: \"{}\" -> \"{}\", axis {axis}, {limits}",
            info.name, info.urdf_type, info.parent_link, info.child_link
        );
        if let Some(c) = &model.coupling {
            let by = &c.coordinates[c.coordinate[i]].name;
            let _ = writeln!(
                s,
                "{ind}    moved by coordinate \"{by}\" x {} ({unit} per unit of it)",
                num(c.gain[i])
            );
        }
        let _ = writeln!(
            s,
            "{ind}    origin xyz {} rpy {} (in the parent body frame)",
            vec3(&j.r_parent_joint.0),
            vec3(&rpy(&j.rot_parent_joint))
        );
        let ic = &j.inertia_com.0;
        let _ = writeln!(
            s,
            "{ind}    body \"{}\": mass {} kg, COM {} m, inertia about COM (xx yy zz xy xz yz) {} {} {} {} {} {} kg m^2",
            info.child_link,
            num(j.mass),
            vec3(&j.com.0),
            num(ic[0][0]),
            num(ic[1][1]),
            num(ic[2][2]),
            num(ic[0][1]),
            num(ic[0][2]),
            num(ic[1][2])
        );
        if !info.merged_links.is_empty() {
            let _ = writeln!(
                s,
                "{ind}    merged into it (fixed or locked joints): {}",
                list(&info.merged_links)
            );
        }
    }
    if let Some(c) = &model.coupling {
        let _ = writeln!(
            s,
            "{} coordinates (the state; slopes and couplers make them differ from the joints): {}",
            c.coordinates.len(),
            c.coordinates
                .iter()
                .map(|j| format!("\"{}\"", j.name))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if model.locked.is_empty() {
        let _ = writeln!(s, "locked joints: none");
    } else {
        let _ = writeln!(
            s,
            "locked joints ([locked] in model.toml, or an .osim's locked or prescribed \
             coordinates; merged like fixed joints):"
        );
        for (name, v) in &model.locked {
            let _ = writeln!(s, "  \"{name}\" = {}", num(*v));
        }
    }
    sensor_section(
        &mut s,
        model,
        "IMUs",
        model.imus.len(),
        model.imu_info.iter().zip(&model.imus).map(|(info, m)| {
            let pose = format!(
                "xyz {} m, rpy {} rad",
                vec3(&m.r_link_sensor.0),
                vec3(&rpy(&m.rot_link_sensor))
            );
            (info, m.body, pose)
        }),
    );
    sensor_section(
        &mut s,
        model,
        "markers",
        model.markers.len(),
        model
            .marker_info
            .iter()
            .zip(&model.markers)
            .map(|(info, m)| (info, m.body, format!("xyz {} m", vec3(&m.r_link_marker.0)))),
    );
    if !model.ignored.is_empty() {
        let _ = writeln!(s, "ignored (in the model file, not modelled):");
        for i in &model.ignored {
            let _ = writeln!(s, "  {i}");
        }
    }
    if model.warnings.is_empty() {
        let _ = writeln!(s, "warnings: none");
    } else {
        let _ = writeln!(s, "warnings ({}):", model.warnings.len());
        for w in &model.warnings {
            let _ = writeln!(s, "  {w}");
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_compact() {
        assert_eq!(num(0.0), "0");
        assert_eq!(num(-0.0), "0");
        assert_eq!(num(-1e-9), "0");
        assert_eq!(num(2.5), "2.5");
        assert_eq!(num(-9.81), "-9.81");
        assert_eq!(num(f64::INFINITY), "inf");
    }

    #[test]
    fn rpy_round_trip() {
        for v in [[0.3, -0.6, 1.1], [0.0, 0.0, 0.0], [-2.0, 1.2, 3.0]] {
            let r = rpy(&Mat3::from_rpy(v[0], v[1], v[2]));
            for k in 0..3 {
                assert!((r[k] - v[k]).abs() < 1e-12, "{v:?} -> {r:?}");
            }
        }
    }
}

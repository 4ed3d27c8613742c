//! The URDF and model.toml text of a [`Body`].

use std::fmt::Write;

use super::body::Body;
use super::{Person, Sex};

/// A number as Rust prints it (shortest exact), without a negative zero.
fn num(x: f64) -> String {
    format!("{}", x + 0.0)
}

fn vec(v: &[f64; 3], sep: &str) -> String {
    v.iter().map(|&x| num(x)).collect::<Vec<_>>().join(sep)
}

fn sex_name(s: Sex) -> &'static str {
    match s {
        Sex::Male => "male",
        Sex::Female => "female",
    }
}

/// The URDF of `b`, a model of `p`.
pub(super) fn urdf(b: &Body, p: &Person) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>");
    let _ = writeln!(
        s,
        "<!-- Written by `dynamocap model human-arm` for height {} m, mass {} kg, {}, {} side:\n     \
         a seated person's trunk and {} arm. Segments: de Leva 1996 (J Biomech 29:1223), \
         Table 4 ({}),\n     scaled by height and mass. Limits: AAOS normal range of motion. \
         Frames at q = 0: x anterior,\n     y to the person's left, z up; the pelvis (root) \
         origin at mid-hip. -->",
        num(p.height),
        num(p.mass),
        sex_name(p.sex),
        p.side.name(),
        p.side.name(),
        sex_name(p.sex)
    );
    let _ = writeln!(s, "<robot name=\"human_arm_{}\">", p.side.name());
    for l in &b.links {
        let _ = writeln!(s, "  <!-- {} -->", l.what);
        if l.mass > 0.0 {
            let _ = writeln!(
                s,
                "  <link name=\"{}\">\n    <inertial>\n      <origin xyz=\"{}\" rpy=\"0 0 0\"/>\n      \
                 <mass value=\"{}\"/>\n      <inertia ixx=\"{}\" ixy=\"0\" ixz=\"0\" iyy=\"{}\" \
                 iyz=\"0\" izz=\"{}\"/>\n    </inertial>\n  </link>",
                l.name,
                vec(&l.com, " "),
                num(l.mass),
                num(l.inertia[0]),
                num(l.inertia[1]),
                num(l.inertia[2])
            );
        } else {
            let _ = writeln!(s, "  <link name=\"{}\"/>", l.name);
        }
    }
    for j in &b.joints {
        let ty = if j.limits.is_some() {
            "revolute"
        } else {
            "fixed"
        };
        let _ = writeln!(
            s,
            "  <joint name=\"{}\" type=\"{ty}\">\n    <parent link=\"{}\"/>\n    <child link=\"{}\"/>\n    \
             <origin xyz=\"{}\" rpy=\"0 0 0\"/>",
            j.name,
            j.parent,
            j.child,
            vec(&j.xyz, " ")
        );
        if let Some([lo, hi, effort, velocity]) = j.limits {
            let _ = writeln!(
                s,
                "    <axis xyz=\"{}\"/>\n    <limit lower=\"{}\" upper=\"{}\" effort=\"{}\" velocity=\"{}\"/>",
                vec(&j.axis, " "),
                num(lo),
                num(hi),
                num(effort),
                num(velocity)
            );
        }
        let _ = writeln!(s, "  </joint>");
    }
    let _ = writeln!(s, "</robot>");
    s
}

/// The model.toml of `b`, a model of `p`, naming `model.urdf`.
pub(super) fn model_toml(b: &Body, p: &Person) -> String {
    let mut s = format!(
        "# A seated person's trunk and {} arm ({}, {} m, {} kg), written by `dynamocap model \
         human-arm`.\n# The URDF root link `pelvis` (on the chair) is the world: x anterior, y to \
         the person's left, z up.\nurdf = \"model.urdf\"\ngravity = [0.0, 0.0, -9.81]\n\n\
         # Strap positions; rotation = R_link_sensor (rows; v_link = R v_sensor). Limb sensors: \
         x distal,\n# z out of the skin; sternum: x up, z out of the chest.\n",
        p.side.name(),
        sex_name(p.sex),
        num(p.height),
        num(p.mass)
    );
    for imu in &b.imus {
        let rows: Vec<String> = imu
            .rot
            .iter()
            .map(|r| format!("[{}]", vec(r, ", ")))
            .collect();
        let _ = write!(
            s,
            "\n[[imu]]\nname = \"{}\"\nlink = \"{}\"\nxyz = [{}]\nrotation = [{}]\n",
            imu.name,
            imu.link,
            vec(&imu.xyz, ", "),
            rows.join(", ")
        );
        let joint = SOFT_TISSUE.iter().find(|t| t.0 == imu.name).and_then(|t| {
            let j = b.joints.iter().find(|j| j.name == t.1)?;
            Some((j, t.2))
        });
        if let Some((j, fraction)) = joint {
            // the long axis is the axial joint's axis (child link frame = joint frame)
            let _ = write!(
                s,
                "[imu.soft_tissue]\nlong_axis = [{}]\nfollows = \"{}\"\nfraction = {}\n",
                vec(&j.axis, ", "),
                j.name,
                num(fraction)
            );
        }
    }
    s
}

/// The soft-tissue artefact the generator writes (`[imu.soft_tissue]`; only `dynamocap
/// simulate --skin soft-tissue` reads it): IMU, the axial joint it follows, and rad of
/// sensor rotation on the bone per rad of that joint (negative: the skin lags the bone).
/// Upper arm: skin sensors see only part of the humerus's axial rotation; errors approaching
/// 30 deg at the end of a ~90 deg internal/external rotation were measured against bone pins
/// (Hamming et al. 2012, J Biomech 45:1161, surface humeral cuff; Cutti et al. 2005, Gait
/// Posture 21:341, report the same kind of underestimation), i.e. about a third: -0.3.
/// Forearm: -0.15, an assumption (the strap sits near the wrist, where the skin is thin over
/// the radius and ulna), not a measured value.
const SOFT_TISSUE: [(&str, &str, f64); 2] = [
    ("imu_upper_arm", "shoulder_rotation", -0.3),
    ("imu_forearm", "forearm_pronation", -0.15),
];

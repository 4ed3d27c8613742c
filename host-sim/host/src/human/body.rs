//! The seated person as links, joints and IMUs: de Leva's segments scaled to the person and
//! placed in the pelvis frame, built for the right arm and mirrored for the left.
//!
//! Frames: every link frame is parallel to the pelvis frame at q = 0 (x anterior, y to the
//! person's left, z up), the arm hanging at the side with the elbow extended, the forearm in
//! neutral rotation (thumb forward, palm facing the thigh) and the wrist straight. The trunk's
//! landmarks (mid-hip, omphalion, xiphoid, suprasternale) lie on the pelvis z axis.

use super::deleva::{Segment, Table};
use super::Side;

/// One URDF link: its mass and its centre of mass and principal inertia in the link frame.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Link {
    /// Its URDF name.
    pub(crate) name: &'static str,
    /// What it is (a URDF comment).
    pub(crate) what: &'static str,
    /// Mass, kg.
    pub(crate) mass: f64,
    /// Centre of mass in the link frame, m.
    pub(crate) com: [f64; 3],
    /// Principal moments about the centre of mass along the link's x, y, z, kg m^2.
    pub(crate) inertia: [f64; 3],
}

/// One URDF joint (`limits: None`: fixed).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Joint {
    /// Its URDF name.
    pub(crate) name: &'static str,
    /// Parent link.
    pub(crate) parent: &'static str,
    /// Child link.
    pub(crate) child: &'static str,
    /// Origin in the parent link frame, m (every origin's rotation is the identity).
    pub(crate) xyz: [f64; 3],
    /// Axis in the joint frame (unit).
    pub(crate) axis: [f64; 3],
    /// Lower and upper limit, rad, effort N m and velocity rad/s.
    pub(crate) limits: Option<[f64; 4]>,
}

/// One IMU: its link, its position there and `R_link_sensor`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Imu {
    /// Its model.toml name.
    pub(crate) name: &'static str,
    /// The link it is strapped to.
    pub(crate) link: &'static str,
    /// Position in the link frame, m.
    pub(crate) xyz: [f64; 3],
    /// `R_link_sensor`.
    pub(crate) rot: [[f64; 3]; 3],
}

/// The whole model.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Body {
    /// Links, the root first.
    pub(crate) links: Vec<Link>,
    /// Joints, parents before children.
    pub(crate) joints: Vec<Joint>,
    /// IMUs, model.toml order.
    pub(crate) imus: Vec<Imu>,
}

/// Lengths that de Leva's table does not give, as fractions of height (approximations of
/// adult means; the dynamics depend on them only through where the arm hangs).
mod proportion {
    /// Lateral distance of the shoulder joint centre from the midline: half the distance
    /// between the glenohumeral centres, about 0.35 m at 1.75 m.
    pub(super) const SHOULDER_HALF_WIDTH: f64 = 0.10;
    /// Mid-gonion above the suprasternale (the neck between de Leva's head and trunk).
    pub(super) const NECK: f64 = 0.04;
    /// The sternum's skin in front of the trunk axis (half the chest depth).
    pub(super) const CHEST_HALF_DEPTH: f64 = 0.06;
    /// The lateral skin of the upper arm at mid-segment, from the segment axis.
    pub(super) const UPPER_ARM_RADIUS: f64 = 0.025;
    /// The dorsal skin of the distal forearm, from the segment axis.
    pub(super) const WRIST_RADIUS: f64 = 0.018;
    /// The dorsum of the hand, from the segment axis.
    pub(super) const HAND_HALF_THICKNESS: f64 = 0.012;
}

/// Normal range of motion of healthy adults, deg (AAOS: Greene & Heckman 1994, "The
/// Clinical Measurement of Joint Motion", American Academy of Orthopaedic Surgeons):
/// (lower, upper) in this model's signs, then the nominal effort, N m, and velocity, rad/s
/// (not from a source; no dynamocap computation reads them).
const LIMITS: [(&str, f64, f64, f64, f64); 10] = [
    // thoracolumbar: extension 25, flexion 80
    ("trunk_flexion", -25.0, 80.0, 150.0, 5.0),
    // lateral flexion 35 either way
    ("trunk_lateral_bending", -35.0, 35.0, 150.0, 5.0),
    // rotation 45 either way
    ("trunk_rotation", -45.0, 45.0, 100.0, 5.0),
    // extension 60, flexion 180
    ("shoulder_flexion", -60.0, 180.0, 80.0, 15.0),
    // adduction 50 (across the body), abduction 180
    ("shoulder_abduction", -50.0, 180.0, 80.0, 15.0),
    // external rotation 90, internal rotation 70
    ("shoulder_rotation", -90.0, 70.0, 40.0, 15.0),
    // flexion 0-150
    ("elbow_flexion", 0.0, 150.0, 70.0, 15.0),
    // supination 80, pronation 80 (from the thumb-up neutral)
    ("forearm_pronation", -80.0, 80.0, 10.0, 15.0),
    // extension 70, flexion 80
    ("wrist_flexion", -70.0, 80.0, 15.0, 15.0),
    // radial deviation 20, ulnar deviation 30
    ("wrist_deviation", -20.0, 30.0, 15.0, 15.0),
];

/// Limits of the joint `name` from [`LIMITS`], in radians.
fn limits(name: &str) -> Option<[f64; 4]> {
    LIMITS
        .iter()
        .find(|l| l.0 == name)
        .map(|l| [l.1.to_radians(), l.2.to_radians(), l.3, l.4])
}

/// A segment of `mass` kg and `length` m with its centre of mass at `com` in the link frame
/// and its principal moments from de Leva's radii: `swap` exchanges the sagittal and
/// transverse axes (forearm and hand, whose q = 0 is the thumb-forward neutral, a quarter
/// turn from the anatomical position de Leva's radii are given in).
fn segment(
    name: &'static str,
    what: &'static str,
    s: &Segment,
    scale: f64,
    body_mass: f64,
    com: [f64; 3],
    swap: bool,
) -> Link {
    let (m, l) = (s.mass * body_mass, s.length * scale);
    let i = |r: f64| m * (r * l) * (r * l);
    let (ix, iy) = (i(s.r_sagittal), i(s.r_transverse));
    let (ix, iy) = if swap { (iy, ix) } else { (ix, iy) };
    Link {
        name,
        what,
        mass: m,
        com,
        inertia: [ix, iy, i(s.r_longitudinal)],
    }
}

/// A link with no mass of its own: the frame between two rotations of one anatomical joint.
fn frame(name: &'static str) -> Link {
    Link {
        name,
        what: "massless: between two rotations of one joint",
        mass: 0.0,
        com: [0.0; 3],
        inertia: [0.0; 3],
    }
}

/// A revolute joint with its [`LIMITS`].
fn moving(
    name: &'static str,
    parent: &'static str,
    child: &'static str,
    xyz: [f64; 3],
    axis: [f64; 3],
) -> Joint {
    Joint {
        name,
        parent,
        child,
        xyz,
        axis,
        limits: limits(name),
    }
}

/// A fixed joint (a link rigidly part of its parent's body).
fn fixed(name: &'static str, parent: &'static str, child: &'static str, xyz: [f64; 3]) -> Joint {
    Joint {
        name,
        parent,
        child,
        xyz,
        axis: [1.0, 0.0, 0.0],
        limits: None,
    }
}

/// Sternum IMU: sensor x up, z out of the chest (anterior), y to the person's right.
const R_STERNUM: [[f64; 3]; 3] = [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]];
/// Limb IMUs on the right arm: sensor x distal, z out of the skin (lateral), y anterior.
const R_LIMB: [[f64; 3]; 3] = [[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]];

/// The right-arm model of a person `height` m tall weighing `mass` kg, by the table `t`.
fn right_arm(t: &Table, height: f64, mass: f64) -> Body {
    use proportion::*;
    let k = height / t.stature;
    let len = |s: &Segment| s.length * k;
    let (l_lpt, l_mpt, l_upt) = (
        len(&t.lower_trunk),
        len(&t.middle_trunk),
        len(&t.upper_trunk),
    );
    let (l_ua, l_fa, l_hand) = (len(&t.upper_arm), len(&t.forearm), len(&t.hand));
    let z_supr = l_mpt + l_upt;
    let seg = |name, what, s: &Segment, com, swap| segment(name, what, s, k, mass, com, swap);
    let links = vec![
        // root: origin at mid-hip; de Leva's lower trunk runs from the omphalion down
        seg(
            "pelvis",
            "the chair-fixed pelvis: de Leva's lower trunk (omphalion to mid-hip)",
            &t.lower_trunk,
            [0.0, 0.0, l_lpt * (1.0 - t.lower_trunk.com)],
            false,
        ),
        frame("trunk_flexion_link"),
        frame("trunk_bending_link"),
        seg(
            "thorax",
            "de Leva's upper trunk (suprasternale to xiphoid); origin at the omphalion",
            &t.upper_trunk,
            [0.0, 0.0, z_supr - t.upper_trunk.com * l_upt],
            false,
        ),
        seg(
            "abdomen",
            "de Leva's middle trunk (xiphoid to omphalion), rigid with the thorax",
            &t.middle_trunk,
            [0.0, 0.0, l_mpt * (1.0 - t.middle_trunk.com)],
            false,
        ),
        seg(
            "head",
            "de Leva's head and neck (vertex to mid-gonion), rigid with the thorax",
            &t.head,
            [0.0, 0.0, NECK * height + len(&t.head) * (1.0 - t.head.com)],
            false,
        ),
        frame("shoulder_flexion_link"),
        frame("shoulder_abduction_link"),
        seg(
            "upper_arm",
            "de Leva's upper arm (shoulder to elbow joint centre)",
            &t.upper_arm,
            [0.0, 0.0, -t.upper_arm.com * l_ua],
            false,
        ),
        frame("elbow_link"),
        seg(
            "forearm",
            "de Leva's forearm (elbow to wrist joint centre)",
            &t.forearm,
            [0.0, 0.0, -t.forearm.com * l_fa],
            true,
        ),
        frame("wrist_link"),
        seg(
            "hand",
            "de Leva's hand (wrist joint centre to third metacarpale)",
            &t.hand,
            [0.0, 0.0, -t.hand.com * l_hand],
            true,
        ),
    ];
    let (x, y, z, o) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0; 3]);
    let (mx, my) = ([-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]);
    let shoulder = [0.0, -SHOULDER_HALF_WIDTH * height, z_supr];
    let joints = vec![
        // trunk at the omphalion: flexion (about y: the chest forward), lateral bending (about
        // x: toward the arm's side), axial rotation (about z: the chest toward the other side)
        moving(
            "trunk_flexion",
            "pelvis",
            "trunk_flexion_link",
            [0.0, 0.0, l_lpt],
            y,
        ),
        moving(
            "trunk_lateral_bending",
            "trunk_flexion_link",
            "trunk_bending_link",
            o,
            x,
        ),
        moving("trunk_rotation", "trunk_bending_link", "thorax", o, z),
        fixed("abdomen_joint", "thorax", "abdomen", o),
        fixed("neck_joint", "thorax", "head", [0.0, 0.0, z_supr]),
        // shoulder Z-X-Y (see the module `human`): flexion, abduction, internal rotation
        moving(
            "shoulder_flexion",
            "thorax",
            "shoulder_flexion_link",
            shoulder,
            my,
        ),
        moving(
            "shoulder_abduction",
            "shoulder_flexion_link",
            "shoulder_abduction_link",
            o,
            mx,
        ),
        moving(
            "shoulder_rotation",
            "shoulder_abduction_link",
            "upper_arm",
            o,
            z,
        ),
        moving(
            "elbow_flexion",
            "upper_arm",
            "elbow_link",
            [0.0, 0.0, -l_ua],
            my,
        ),
        moving("forearm_pronation", "elbow_link", "forearm", o, z),
        moving(
            "wrist_flexion",
            "forearm",
            "wrist_link",
            [0.0, 0.0, -l_fa],
            x,
        ),
        moving("wrist_deviation", "wrist_link", "hand", o, y),
    ];
    let limb = |name, link, xyz| Imu {
        name,
        link,
        xyz,
        rot: R_LIMB,
    };
    let imus = vec![
        Imu {
            name: "imu_sternum",
            link: "thorax",
            xyz: [CHEST_HALF_DEPTH * height, 0.0, l_mpt + 0.5 * l_upt],
            rot: R_STERNUM,
        },
        limb(
            "imu_upper_arm",
            "upper_arm",
            [0.0, -UPPER_ARM_RADIUS * height, -0.5 * l_ua],
        ),
        limb(
            "imu_forearm",
            "forearm",
            [0.0, -WRIST_RADIUS * height, -0.8 * l_fa],
        ),
        limb(
            "imu_hand",
            "hand",
            [0.0, -HAND_HALF_THICKNESS * height, -0.45 * l_hand],
        ),
    ];
    Body {
        links,
        joints,
        imus,
    }
}

/// The mirror image through the sagittal plane (y -> -y). A mirror is not a rotation: points
/// flip their y, frames are conjugated (`M R M`, still right-handed), and a joint axis, an
/// axial vector, becomes `-M a` so that a positive angle is the same anatomical motion on
/// both sides.
fn mirrored(b: &Body) -> Body {
    let m = |v: [f64; 3]| [v[0], -v[1], v[2]];
    let sign = [1.0, -1.0, 1.0];
    let mut out = b.clone();
    for l in &mut out.links {
        l.com = m(l.com);
    }
    for j in &mut out.joints {
        j.xyz = m(j.xyz);
        if j.limits.is_some() {
            let a = m(j.axis);
            j.axis = [-a[0], -a[1], -a[2]];
        }
    }
    for s in &mut out.imus {
        s.xyz = m(s.xyz);
        for (r, row) in s.rot.iter_mut().enumerate() {
            for (c, x) in row.iter_mut().enumerate() {
                *x *= sign[r] * sign[c];
            }
        }
    }
    out
}

/// The model of the person's `side` arm.
pub(crate) fn build(t: &Table, height: f64, mass: f64, side: Side) -> Body {
    let right = right_arm(t, height, mass);
    match side {
        Side::Right => right,
        Side::Left => mirrored(&right),
    }
}

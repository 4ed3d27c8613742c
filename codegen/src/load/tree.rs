//! The URDF's kinematic tree: link and joint names, the single root, `[locked]` joints and
//! mimics, the depth-first walk that orders the moving joints and merges fixed and locked
//! joints into their moving parent, and the lumping of the link inertias into those bodies.

use super::error::{err, warn, LoadError, LoadErrorKind};
use super::inertia::{inertia_warnings, link_inertia_in_body, BodyInertia, Pose};
use super::model_toml::ModelToml;
use crate::model::{Coupling, JointInfo};
use dynamocap_estimator::{BodyRef, Joint, JointKind, Mat3, Vec3};
use std::collections::HashMap;
use std::path::Path;

/// Where a named frame or a model file's marker ended up: its body, its pose in that body's
/// frame, and the link (or OpenSim body) it is fixed on.
pub(super) struct FramePlace {
    /// The body it is part of.
    pub(super) body: BodyRef,
    /// Its pose in the body frame (a marker: its position as the translation).
    pub(super) pose: Pose,
    /// The link or OpenSim body it is fixed on.
    pub(super) on: String,
}

/// The tree of moving joints (tool order) with their inertia, and where every link (URDF
/// link or OpenSim body) ended up.
pub(super) struct Tree {
    /// Index of each link by name.
    pub(super) link_index: HashMap<String, usize>,
    /// Per URDF link: the body it is part of and its pose in that body's frame.
    pub(super) link_place: Vec<Option<(BodyRef, Pose)>>,
    /// The root link's name.
    pub(super) root_link: String,
    /// The moving joints, tool order, with their lumped inertia.
    pub(super) joints: Vec<Joint<f64>>,
    /// Names and URDF data of the moving joints.
    pub(super) joint_info: Vec<JointInfo>,
    /// Links merged into the fixed root.
    pub(super) root_merged: Vec<String>,
    /// The `[locked]` joints (and an `.osim`'s locked coordinates) and their values.
    pub(super) locked: Vec<(String, f64)>,
    /// Named frames besides the links (an `.osim`'s PhysicalOffsetFrames, by path and by
    /// name where that is unique); empty for a URDF.
    pub(super) frames: HashMap<String, FramePlace>,
    /// The full path of every named frame (for messages).
    pub(super) frame_paths: Vec<String>,
    /// Markers of the model file itself (an `.osim`'s MarkerSet) by name.
    pub(super) file_markers: HashMap<String, FramePlace>,
    /// How the coordinates drive the joints when not one to one (an `.osim`'s slopes and
    /// couplers); `None` for a URDF.
    pub(super) coupling: Option<Coupling>,
}

/// The links and joints of a URDF indexed by name, and its single root link.
struct Links<'a> {
    link_index: HashMap<&'a str, usize>,
    joint_index: HashMap<&'a str, usize>,
    /// Per link: the joints whose parent it is, URDF order.
    children: Vec<Vec<usize>>,
    root: usize,
}

/// Indexes the links and joints of `robot` (a URDF read from `up`) and finds the root:
/// names must be unique, every joint must name existing links, and every link but one must
/// be the child of exactly one joint.
fn index_links<'a>(robot: &'a urdf_rs::Robot, up: &Path) -> Result<Links<'a>, LoadError> {
    let link_index = index_by_name(robot.links.iter().map(|l| l.name.as_str()), "link", up)?;
    let joint_index = index_by_name(robot.joints.iter().map(|j| j.name.as_str()), "joint", up)?;
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    for (ji, j) in robot.joints.iter().enumerate() {
        let p = *link_index.get(j.parent.link.as_str()).ok_or_else(|| {
            err(
                up,
                LoadErrorKind::UnknownLink {
                    joint: j.name.clone(),
                    link: j.parent.link.clone(),
                },
            )
        })?;
        let c = *link_index.get(j.child.link.as_str()).ok_or_else(|| {
            err(
                up,
                LoadErrorKind::UnknownLink {
                    joint: j.name.clone(),
                    link: j.child.link.clone(),
                },
            )
        })?;
        if parent_joint[c].is_some() {
            return Err(err(
                up,
                LoadErrorKind::TwoParents {
                    link: j.child.link.clone(),
                },
            ));
        }
        parent_joint[c] = Some(ji);
        children[p].push(ji);
    }
    if robot.links.is_empty() {
        return Err(err(
            up,
            LoadErrorKind::NotATree("the URDF has no links".into()),
        ));
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&i| parent_joint[i].is_none())
        .collect();
    if roots.len() != 1 {
        let names: Vec<&str> = roots
            .iter()
            .map(|&i| robot.links[i].name.as_str())
            .collect();
        return Err(err(
            up,
            LoadErrorKind::NotATree(if roots.is_empty() {
                "every link has a parent joint (a cycle)".into()
            } else {
                format!("more than one root link: {}", names.join(", "))
            }),
        ));
    }
    let root = roots[0];
    Ok(Links {
        link_index,
        joint_index,
        children,
        root,
    })
}

/// The position of each name in `names`, which must be unique (`element`: `link` or
/// `joint`, for the error).
fn index_by_name<'a>(
    names: impl Iterator<Item = &'a str>,
    element: &'static str,
    up: &Path,
) -> Result<HashMap<&'a str, usize>, LoadError> {
    let mut index = HashMap::new();
    for (i, name) in names.enumerate() {
        if index.insert(name, i).is_some() {
            return Err(err(
                up,
                LoadErrorKind::DuplicateName {
                    element,
                    name: name.to_string(),
                },
            ));
        }
    }
    Ok(index)
}

/// The `[locked]` values (each a finite value for an existing joint), after checking that
/// every mimic joint is locked.
fn locked_joints(
    robot: &urdf_rs::Robot,
    mt: &ModelToml,
    links: &Links<'_>,
    toml_path: &Path,
    up: &Path,
) -> Result<Vec<(String, f64)>, LoadError> {
    let joint_index = &links.joint_index;
    check_locked(&mt.locked, "[locked]", toml_path, |n| {
        joint_index.contains_key(n)
    })?;
    let locked: Vec<(String, f64)> = mt.locked.iter().map(|(n, v)| (n.clone(), *v)).collect();
    let mimics: Vec<String> = robot
        .joints
        .iter()
        .filter(|j| j.mimic.is_some() && !mt.locked.contains_key(&j.name))
        .map(|j| j.name.clone())
        .collect();
    if !mimics.is_empty() {
        return Err(err(up, LoadErrorKind::Mimic { joints: mimics }));
    }
    Ok(locked)
}

/// Checks model.toml's `[locked]` table: every name one that `exists` (in the context
/// `context`, for the message), every value finite.
pub(super) fn check_locked(
    locked: &std::collections::BTreeMap<String, f64>,
    context: &str,
    toml_path: &Path,
    exists: impl Fn(&str) -> bool,
) -> Result<(), LoadError> {
    for (name, v) in locked {
        if !exists(name) {
            return Err(err(
                toml_path,
                LoadErrorKind::UnknownName {
                    context: context.into(),
                    name: name.clone(),
                },
            ));
        }
        if !v.is_finite() {
            return Err(err(
                toml_path,
                LoadErrorKind::BadValue(format!("[locked] {name}: value is not finite")),
            ));
        }
    }
    Ok(())
}

/// Walks the tree of `robot` depth-first from the root (children in URDF joint order) and
/// lumps every link's inertia into the body that carries it. Warnings (a normalized axis,
/// an implausible inertia) go to `warnings`, or fail under `strict`.
pub(super) fn walk_tree(
    robot: &urdf_rs::Robot,
    mt: &ModelToml,
    toml_path: &Path,
    up: &Path,
    strict: bool,
    warnings: &mut Vec<String>,
) -> Result<Tree, LoadError> {
    let links = index_links(robot, up)?;
    let locked = locked_joints(robot, mt, &links, toml_path, up)?;
    let Links {
        link_index,
        children,
        root,
        ..
    } = links;
    let mut joints = Vec::new();
    let mut joint_info: Vec<JointInfo> = Vec::new();
    let mut root_merged = Vec::new();
    // per link: (body, pose of link in body frame)
    let mut link_place: Vec<Option<(BodyRef, Pose)>> = vec![None; robot.links.len()];
    link_place[root] = Some((BodyRef::Root, Pose::identity()));
    let mut stack: Vec<usize> = children[root].iter().rev().copied().collect();
    let mut visited = 0usize;
    while let Some(ji) = stack.pop() {
        visited += 1;
        if visited > robot.joints.len() {
            return Err(err(
                up,
                LoadErrorKind::NotATree("a cycle among the joints".into()),
            ));
        }
        let j = &robot.joints[ji];
        let p = link_index[j.parent.link.as_str()];
        let c = link_index[j.child.link.as_str()];
        let (pbody, ppose) = link_place[p].ok_or_else(|| {
            err(
                up,
                LoadErrorKind::NotATree(format!(
                    "link \"{}\" is not reachable from the root",
                    j.parent.link
                )),
            )
        })?;
        let origin = Pose::from_urdf(&j.origin);
        let jt = &j.joint_type;
        let is_moving = matches!(
            jt,
            urdf_rs::JointType::Revolute
                | urdf_rs::JointType::Continuous
                | urdf_rs::JointType::Prismatic
        );
        if !is_moving && !matches!(jt, urdf_rs::JointType::Fixed) {
            return Err(err(
                up,
                LoadErrorKind::UnsupportedJoint {
                    joint: j.name.clone(),
                    joint_type: joint_type_name(jt).into(),
                },
            ));
        }
        let axis_raw = j.axis.xyz.0;
        if axis_raw.iter().any(|x| !x.is_finite()) {
            return Err(err(
                up,
                LoadErrorKind::BadValue(format!(
                    "joint \"{}\": axis {:?} is not finite (NaN or infinite)",
                    j.name, axis_raw
                )),
            ));
        }
        let an =
            (axis_raw[0] * axis_raw[0] + axis_raw[1] * axis_raw[1] + axis_raw[2] * axis_raw[2])
                .sqrt();
        if is_moving && !(an > 1e-12 && an.is_finite()) {
            return Err(err(
                up,
                LoadErrorKind::ZeroAxis {
                    joint: j.name.clone(),
                },
            ));
        }
        let axis = Vec3([axis_raw[0] / an, axis_raw[1] / an, axis_raw[2] / an]);
        if is_moving && (an - 1.0).abs() > 1e-9 {
            let w = format!("joint \"{}\": axis {:?} normalized", j.name, axis_raw);
            warn(strict, up, w, warnings)?;
        }
        let kind = match jt {
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            _ => JointKind::Revolute,
        };
        let lock = mt.locked.get(&j.name).copied();
        if lock.is_some() && !is_moving {
            return Err(err(
                toml_path,
                LoadErrorKind::BadValue(format!(
                    "[locked] {}: joint is {}, only moving joints can be locked",
                    j.name,
                    joint_type_name(jt)
                )),
            ));
        }
        let o = [j.origin.xyz.0, j.origin.rpy.0, j.axis.xyz.0];
        if o.iter().flatten().any(|x| !x.is_finite()) {
            return Err(err(
                up,
                LoadErrorKind::BadValue(format!(
                    "joint \"{}\": origin or axis values are not finite",
                    j.name
                )),
            ));
        }
        let placement = ppose.then(&origin);
        if is_moving && lock.is_none() {
            let idx = joints.len();
            joints.push(Joint {
                parent: pbody,
                kind,
                rot_parent_joint: placement.rot,
                r_parent_joint: placement.trans,
                axis,
                mass: 0.0,
                com: Vec3::zero(),
                inertia_com: Mat3([[0.0; 3]; 3]),
            });
            let limits = match jt {
                urdf_rs::JointType::Continuous => None,
                _ => Some((j.limit.lower, j.limit.upper))
                    .filter(|(l, u)| u > l && l.is_finite() && u.is_finite()),
            };
            joint_info.push(JointInfo {
                name: j.name.clone(),
                urdf_type: joint_type_name(jt).into(),
                parent_link: j.parent.link.clone(),
                child_link: j.child.link.clone(),
                axis_urdf: axis_raw,
                limits,
                merged_links: Vec::new(),
            });
            link_place[c] = Some((BodyRef::Joint(idx), Pose::identity()));
        } else {
            // fixed or locked: the child link is rigidly part of the parent body
            let motion = match (lock, kind) {
                (Some(v), JointKind::Revolute) => Pose {
                    rot: Mat3::axis_angle(&axis, v.sin(), v.cos()),
                    trans: Vec3::zero(),
                },
                (Some(v), JointKind::Prismatic) => Pose {
                    rot: Mat3::identity(),
                    trans: axis.scale(v),
                },
                _ => Pose::identity(),
            };
            link_place[c] = Some((pbody, placement.then(&motion)));
            match pbody {
                BodyRef::Root => root_merged.push(j.child.link.clone()),
                BodyRef::Joint(b) => joint_info[b].merged_links.push(j.child.link.clone()),
            }
        }
        for &cj in children[c].iter().rev() {
            stack.push(cj);
        }
    }
    if visited != robot.joints.len() {
        return Err(err(
            up,
            LoadErrorKind::NotATree("some joints are not reachable from the root (a cycle)".into()),
        ));
    }
    lump_inertia(robot, &link_place, &mut joints, up, strict, warnings)?;
    Ok(Tree {
        link_index: link_index
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect(),
        link_place,
        root_link: robot.links[root].name.clone(),
        joints,
        joint_info,
        root_merged,
        locked,
        frames: HashMap::new(),
        frame_paths: Vec::new(),
        file_markers: HashMap::new(),
        coupling: None,
    })
}

/// Adds every link's inertia (checked: finite, non-negative mass, plausible, else a warning
/// or under `strict` an error) to the body that carries it, `link_place` giving the link's
/// pose in that body.
fn lump_inertia(
    robot: &urdf_rs::Robot,
    link_place: &[Option<(BodyRef, Pose)>],
    joints: &mut [Joint<f64>],
    up: &Path,
    strict: bool,
    warnings: &mut Vec<String>,
) -> Result<(), LoadError> {
    let mut body_inertia = vec![BodyInertia::zero(); joints.len()];
    for (li, l) in robot.links.iter().enumerate() {
        let (i, o) = (&l.inertial.inertia, &l.inertial.origin);
        let v = [
            l.inertial.mass.value,
            i.ixx,
            i.iyy,
            i.izz,
            i.ixy,
            i.ixz,
            i.iyz,
        ];
        if v.iter()
            .chain(&o.xyz.0)
            .chain(&o.rpy.0)
            .any(|x| !x.is_finite())
        {
            return Err(err(
                up,
                LoadErrorKind::BadValue(format!(
                    "link \"{}\": inertial values are not finite",
                    l.name
                )),
            ));
        }
        if l.inertial.mass.value < 0.0 {
            return Err(err(
                up,
                LoadErrorKind::BadValue(format!(
                    "link \"{}\": negative mass {}",
                    l.name, l.inertial.mass.value
                )),
            ));
        }
        if let Some(w) = inertia_warnings(l) {
            warn(strict, up, w, warnings)?;
        }
        let (body, pose) = link_place[li].ok_or_else(|| {
            err(
                up,
                LoadErrorKind::NotATree(format!(
                    "link \"{}\" is not connected to the root",
                    l.name
                )),
            )
        })?;
        if let BodyRef::Joint(b) = body {
            body_inertia[b] = body_inertia[b].add(&link_inertia_in_body(l, &pose));
        }
    }
    for (j, bi) in joints.iter_mut().zip(&body_inertia) {
        j.mass = bi.mass;
        j.com = bi.com;
        j.inertia_com = bi.inertia_com;
    }
    Ok(())
}

/// The URDF spelling of a joint type.
fn joint_type_name(t: &urdf_rs::JointType) -> &'static str {
    use urdf_rs::JointType::*;
    match t {
        Revolute => "revolute",
        Continuous => "continuous",
        Prismatic => "prismatic",
        Fixed => "fixed",
        Floating => "floating",
        Planar => "planar",
        Spherical => "spherical",
    }
}

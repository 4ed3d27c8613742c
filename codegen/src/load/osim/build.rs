//! The `.osim`'s bodies and joints as the project's tree: a depth-first walk from ground
//! (children in JointSet order) that turns each joint's free coordinates into 1-DoF joints
//! through massless intermediate frames, holds locked and prescribed coordinates fixed like
//! `[locked]` joints, re-expresses each body (inertia, frames, markers) in the frame of the
//! joint that moves it, and places every frame and marker on its body.

use super::super::error::{warn, LoadError};
use super::super::inertia::{inertia_problem, BodyInertia, Pose};
use super::super::tree::{check_locked, FramePlace, Tree};
use super::constraints::{coupling, resolve_couplers, Coupler};
use super::frames::{inverse, Base, Frames};
use super::joints::{Drive, JointSpec, Motion};
use super::xml::{component_path, resolve_path, Doc};
use crate::model::JointInfo;
use dynamocap_estimator::{BodyRef, Joint, JointKind, Mat3, Vec3};
use roxmltree::Node;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// Where each OpenSim body ended up: its estimator body and its frame's pose there.
type Places = Vec<Option<(BodyRef, Pose)>>;

/// A joint's two frames: the base and pose of its parent frame F, the child body and the
/// pose of its child frame M in that body.
struct Ends {
    parent: (Base, Pose),
    child: usize,
    child_frame: Pose,
}

/// The tree of `specs` (JointSet order) over the bodies of `frames`; `locked` is
/// model.toml's `[locked]` (read from `toml_path`), which holds coordinates like `<locked>`.
#[allow(clippy::too_many_arguments)] // the reader's parts, each used once
pub(super) fn build_tree(
    d: &Doc<'_, '_>,
    frames: &Frames<'_, '_>,
    specs: &[JointSpec<'_, '_>],
    couplers: &[Coupler<'_, '_>],
    locked: &BTreeMap<String, f64>,
    toml_path: &Path,
    strict: bool,
    warnings: &mut Vec<String>,
) -> Result<(Tree, Places), LoadError> {
    check_coordinate_names(d, specs, locked, toml_path)?;
    let follows = resolve_couplers(d, specs, couplers, locked)?;
    for s in specs.iter().filter(|s| s.kind == "BallJoint") {
        if s.coords
            .iter()
            .any(|c| c.held.is_none() && !locked.contains_key(c.name))
        {
            let w = format!(
                "{} (line {}): mapped to body-fixed X-Y-Z rotations (as a GimbalJoint): its \
                 coordinates are OpenSim's, but its speeds and generalized forces are the angles' \
                 rates and their torques, not OpenSim's angular velocity (Simbody Ball), and it \
                 is singular where the second angle is +-90 deg",
                super::xml::describe(s.node),
                d.line(s.node)
            );
            warn(strict, d.path, w, warnings)?;
        }
    }
    let nb = frames.bodies.len();
    let mut ends = Vec::with_capacity(specs.len());
    let mut moved_by: Vec<Option<usize>> = vec![None; nb];
    for (k, s) in specs.iter().enumerate() {
        let e = joint_ends(d, frames, s)?;
        if let Some(other) = moved_by[e.child] {
            return Err(d.fail(
                s.node,
                format!(
                    "body \"{}\" is already the child of joint \"{}\": a closed loop, which the \
                     estimator's tree cannot hold; remove one of the joints",
                    frames.body_names[e.child], specs[other].name
                ),
            ));
        }
        moved_by[e.child] = Some(k);
        ends.push(e);
    }
    let mut w = Walk {
        d,
        places: vec![None; nb],
        joints: Vec::new(),
        info: Vec::new(),
        root_merged: Vec::new(),
        held: Vec::new(),
        body_names: &frames.body_names,
        follows: &follows,
        held_value: specs
            .iter()
            .flat_map(|s| &s.coords)
            .map(|c| (c.name, locked.get(c.name).copied().or(c.held)))
            .collect(),
        drives: Vec::new(),
    };
    let mut stack: Vec<usize> = (0..specs.len())
        .rev()
        .filter(|&k| ends[k].parent.0 == Base::Ground)
        .collect();
    while let Some(k) = stack.pop() {
        w.add_joint(&specs[k], &ends[k])?;
        let c = ends[k].child;
        stack.extend(
            (0..specs.len())
                .rev()
                .filter(|&k2| ends[k2].parent.0 == Base::Body(c)),
        );
    }
    if let Some(b) = (0..nb).find(|&b| w.places[b].is_none()) {
        let detail = match moved_by[b] {
            None => "is the child of no joint: connect it to the model by a joint".to_string(),
            Some(k) => format!(
                "is not connected to ground: joint \"{}\" hangs it on a body that ground does \
                 not reach (a cycle of joints, or a body without a joint)",
                specs[k].name
            ),
        };
        return Err(d.fail(frames.bodies[b], detail));
    }
    lump_inertia(d, frames, &w.places, &mut w.joints, strict, warnings)?;
    let mut link_index = HashMap::new();
    let mut link_place = vec![Some((BodyRef::Root, Pose::identity()))];
    link_index.insert("ground".to_string(), 0);
    for (b, name) in frames.body_names.iter().enumerate() {
        link_index.insert(name.to_string(), link_place.len());
        link_place.push(w.places[b]);
    }
    let coupling = coupling(specs, &w.drives, &w.info);
    let tree = Tree {
        coupling,
        link_index,
        link_place,
        root_link: "ground".into(),
        joints: w.joints,
        joint_info: w.info,
        root_merged: w.root_merged,
        locked: w.held,
        frames: HashMap::new(),
        frame_paths: Vec::new(),
        file_markers: HashMap::new(),
    };
    Ok((tree, w.places))
}

/// Coordinate names are unique and `[locked]` names only coordinates.
fn check_coordinate_names(
    d: &Doc<'_, '_>,
    specs: &[JointSpec<'_, '_>],
    locked: &BTreeMap<String, f64>,
    toml_path: &Path,
) -> Result<(), LoadError> {
    let mut seen = HashMap::new();
    for c in specs.iter().flat_map(|s| &s.coords) {
        if seen.insert(c.name, ()).is_some() {
            return Err(d.fail(c.node, "a second coordinate of this name"));
        }
    }
    check_locked(
        locked,
        "[locked] (a coordinate of the .osim)",
        toml_path,
        |n| seen.contains_key(n),
    )?;
    Ok(())
}

/// The parent frame and the child body and frame of joint `s`.
fn joint_ends(
    d: &Doc<'_, '_>,
    frames: &Frames<'_, '_>,
    s: &JointSpec<'_, '_>,
) -> Result<Ends, LoadError> {
    let path = component_path(s.node);
    let socket = |tag: &str| -> Result<(String, Node), LoadError> {
        let node = super::xml::child(s.node, tag)
            .filter(|n| !n.text().unwrap_or("").trim().is_empty())
            .ok_or_else(|| d.fail(s.node, format!("has no <{tag}>")))?;
        Ok((resolve_path(&path, node.text().unwrap_or("").trim()), node))
    };
    let (pp, pnode) = socket("socket_parent_frame")?;
    let (cp, cnode) = socket("socket_child_frame")?;
    let parent = frames.locate(d, &pp, pnode, "parent frame")?;
    let (child, child_frame) = match frames.locate(d, &cp, cnode, "child frame")? {
        (Base::Body(b), p) => (b, p),
        (Base::Ground, _) => return Err(d.fail(
            cnode,
            "the child frame is on ground: ground cannot move; swap the parent and child frames",
        )),
    };
    if parent.0 == Base::Body(child) {
        return Err(d.fail(
            s.node,
            "the parent and child frames are on the same body (a cycle)",
        ));
    }
    Ok(Ends {
        parent,
        child,
        child_frame,
    })
}

/// The state of the depth-first walk.
struct Walk<'w, 'a, 'i> {
    d: &'w Doc<'a, 'i>,
    places: Places,
    joints: Vec<Joint<f64>>,
    info: Vec<JointInfo>,
    root_merged: Vec<String>,
    held: Vec<(String, f64)>,
    body_names: &'w [&'a str],
    /// Per dependent coordinate: `(independent, slope, intercept)`, chains resolved.
    follows: &'w HashMap<&'a str, (&'a str, f64, f64)>,
    /// Per coordinate: the value it is held at (locked, prescribed, `[locked]`).
    held_value: HashMap<&'a str, Option<f64>>,
    /// Per moving joint pushed: the independent coordinate that drives it and the gain.
    drives: Vec<(&'a str, f64)>,
}

/// The rigid transform of an elementary motion by `v` about or along the unit `axis`.
fn motion_pose(kind: JointKind, axis: &Vec3<f64>, v: f64) -> Pose {
    match kind {
        JointKind::Revolute => Pose {
            rot: Mat3::axis_angle(axis, v.sin(), v.cos()),
            trans: Vec3::zero(),
        },
        JointKind::Prismatic => Pose {
            rot: Mat3::identity(),
            trans: axis.scale(v),
        },
    }
}

impl<'a, 'i> Walk<'_, 'a, 'i> {
    /// Adds joint `s` (its parent already placed): its free coordinates as moving joints,
    /// everything else as fixed transforms, and places its child body.
    fn add_joint(&mut self, s: &JointSpec<'a, 'i>, e: &Ends) -> Result<(), LoadError> {
        let (mut body, mut pose) = match e.parent.0 {
            Base::Ground => (BodyRef::Root, Pose::identity()),
            Base::Body(p) => self.places[p].expect("parent placed first"),
        };
        pose = pose.then(&e.parent.1);
        let mut parent_link = match body {
            BodyRef::Root => "ground".to_string(),
            BodyRef::Joint(b) => self.info[b].child_link.clone(),
        };
        let first = self.joints.len();
        let held = |n: &str| self.held_value.get(n).copied().flatten();
        for c in &s.coords {
            if let Some(v) = held(c.name) {
                self.held.push((c.name.to_string(), v));
            } else if let Some(v) = self
                .follows
                .get(c.name)
                .and_then(|&(ind, a, b)| held(ind).map(|x| a * x + b))
            {
                // a dependent coordinate of a held one is held too
                self.held.push((c.name.to_string(), v));
            }
        }
        for m in &s.motions {
            let Some(axis) = self.unit_axis(m)? else {
                continue;
            };
            let (index, scale, offset) = match m.drive {
                Drive::Constant(v) => {
                    pose = pose.then(&motion_pose(m.kind, &axis, v));
                    continue;
                }
                Drive::Coordinate {
                    index,
                    scale,
                    offset,
                } => (index, scale, offset),
            };
            let c = &s.coords[index];
            // a dependent coordinate moves the axis by its independent one
            let (by, scale, offset) = match self.follows.get(c.name) {
                Some(&(ind, a, b)) => (ind, scale * a, scale * b + offset),
                None => (c.name, scale, offset),
            };
            if let Some(v) = self.held_value.get(by).copied().flatten() {
                pose = pose.then(&motion_pose(m.kind, &axis, scale * v + offset));
                continue;
            }
            if scale == 0.0 {
                pose = pose.then(&motion_pose(m.kind, &axis, offset));
                continue;
            }
            if offset != 0.0 {
                pose = pose.then(&motion_pose(m.kind, &axis, offset));
            }
            // a negative slope turns the axis: the joint's gain is positive
            self.drives.push((by, scale.abs()));
            let axis = axis.scale(scale.signum());
            self.joints.push(Joint {
                parent: body,
                kind: m.kind,
                rot_parent_joint: pose.rot,
                r_parent_joint: pose.trans,
                axis,
                mass: 0.0,
                com: Vec3::zero(),
                inertia_com: Mat3([[0.0; 3]; 3]),
            });
            let link = format!("{}:{}", s.name, c.name);
            self.info.push(JointInfo {
                name: c.name.to_string(),
                urdf_type: s.kind.to_string(),
                parent_link: parent_link.clone(),
                child_link: link.clone(),
                axis_urdf: m.axis.map(|a| a * scale.signum()),
                limits: c.clamped_range,
                merged_links: Vec::new(),
            });
            parent_link = link;
            body = BodyRef::Joint(self.joints.len() - 1);
            pose = Pose::identity();
        }
        let name = self.body_names[e.child].to_string();
        if self.joints.len() > first {
            self.info.last_mut().expect("a joint was added").child_link = name.clone();
        } else {
            match body {
                BodyRef::Root => self.root_merged.push(name),
                BodyRef::Joint(b) => self.info[b].merged_links.push(name),
            }
        }
        self.places[e.child] = Some((body, pose.then(&inverse(&e.child_frame))));
        Ok(())
    }

    /// The normalized axis of motion `m`, `None` for a constant zero on a zero axis (no
    /// motion); an error for a zero axis that would move.
    fn unit_axis(&self, m: &Motion<'_, '_>) -> Result<Option<Vec3<f64>>, LoadError> {
        let a = Vec3(m.axis);
        // scaled by its largest component first: a huge axis has a norm that overflows
        let big = m.axis.iter().fold(0.0f64, |b, x| b.max(x.abs()));
        if !big.is_finite() {
            return Err(self.d.fail(m.node, "has an axis that is not finite"));
        }
        let n = a.norm();
        if n.is_infinite() {
            let s = a.scale(1.0 / big);
            return Ok(Some(s.scale(1.0 / s.norm())));
        }
        if n > 1e-12 {
            return Ok(Some(a.scale(1.0 / n)));
        }
        match m.drive {
            Drive::Constant(0.0) => Ok(None),
            _ => Err(self.d.fail(m.node, "has a zero axis")),
        }
    }
}

/// Adds each body's inertia (checked: finite, non-negative mass, plausible) to the joint
/// body that carries it; refuses a model whose moving bodies are all massless.
fn lump_inertia(
    d: &Doc<'_, '_>,
    frames: &Frames<'_, '_>,
    places: &Places,
    joints: &mut [Joint<f64>],
    strict: bool,
    warnings: &mut Vec<String>,
) -> Result<(), LoadError> {
    let mut sum = vec![BodyInertia::zero(); joints.len()];
    for (b, node) in frames.bodies.iter().enumerate() {
        let mass = d.number(*node, "mass", Some(0.0))?;
        if mass < 0.0 {
            return Err(d.fail(*node, format!("negative mass {mass}")));
        }
        let c = d.numbers(*node, "mass_center", 3, Some(&[0.0; 3]))?;
        let i = d.numbers(*node, "inertia", 6, Some(&[0.0; 6]))?;
        let m = [[i[0], i[3], i[4]], [i[3], i[1], i[5]], [i[4], i[5], i[2]]];
        if let Some(w) = inertia_problem(&format!("body \"{}\"", frames.body_names[b]), mass, &m) {
            warn(strict, d.path, w, warnings)?;
        }
        if let Some((BodyRef::Joint(k), pose)) = places[b] {
            let own = BodyInertia {
                mass,
                com: Vec3([c[0], c[1], c[2]]),
                inertia_com: Mat3(m),
            };
            sum[k] = sum[k].add(&own.transformed(&pose));
        }
    }
    let massless =
        |s: &BodyInertia| s.mass == 0.0 && s.inertia_com.0.iter().flatten().all(|x| *x == 0.0);
    if !joints.is_empty() && sum.iter().all(massless) {
        let set = frames.bodies[0]
            .parent()
            .and_then(|o| o.parent())
            .unwrap_or(frames.bodies[0]);
        return Err(d.fail(
            set,
            "every moving body is massless (a kinematic-only model): the dynamics the estimator \
             runs on are undefined; give the bodies their mass and inertia",
        ));
    }
    for (j, s) in joints.iter_mut().zip(&sum) {
        j.mass = s.mass;
        j.com = s.com;
        j.inertia_com = s.inertia_com;
    }
    Ok(())
}

/// Places the frame at the absolute `path` (named at `at`) on its estimator body, naming the
/// OpenSim body (or ground) it is fixed on.
pub(super) fn place_frame(
    d: &Doc<'_, '_>,
    frames: &Frames<'_, '_>,
    places: &[Option<(BodyRef, Pose)>],
    path: &str,
    at: Node<'_, '_>,
) -> Result<FramePlace, LoadError> {
    let (base, pose) = frames.locate(d, path, at, "frame")?;
    let ((body, bpose), on) = match base {
        Base::Ground => ((BodyRef::Root, Pose::identity()), "ground".to_string()),
        Base::Body(b) => (
            places[b].expect("every body placed"),
            frames.body_names[b].to_string(),
        ),
    };
    Ok(FramePlace {
        body,
        pose: bpose.then(&pose),
        on,
    })
}

//! Reading an OpenSim model (`.osim`, the format of OpenSim 4) into the same tree the URDF
//! path produces.
//!
//! - The world is OpenSim's ground; each joint's coordinates that move become 1-DoF joints
//!   (`joints`: the elementary motions of its mobilizer), chained through massless
//!   intermediate frames named `<joint>:<coordinate>`; a body's frame is placed in the frame
//!   of the last of them (`build`). Locked coordinates, coordinates prescribed by a
//!   `Constant` and `[locked]` ones are held at their values like `[locked]` URDF joints.
//! - Joint order is the project's: depth-first from ground, children in JointSet order, each
//!   joint's motions in mobilizer order (a CustomJoint's translations before its rotations).
//!   This is the CoordinateSet order whenever the JointSet lists parents before children and
//!   each joint lists its coordinates in that order (all the reference models); the joint
//!   names are the coordinate names either way.
//! - Frames (`frames`): every `PhysicalOffsetFrame` can carry an IMU (`frame = ..` in
//!   model.toml, by its name where that is unique or by its path); markers come from the
//!   MarkerSet by name.
//! - Ignored, and listed in `model show`: forces (muscles, actuators), controllers, probes,
//!   contact geometry, the model's other components, display geometry.
//! - Coupled coordinates: an axis moved by `slope * q` (slope other than +-1), a coordinate
//!   that moves several axes, and an enforced linear `CoordinateCouplerConstraint` (its
//!   dependent coordinate follows the independent one) make the state's coordinates differ
//!   from the tree's joints: the model then carries a [`crate::model::Coupling`], and the
//!   dynamics are those of the independent coordinates (OpenSim's "reduced" ones).
//! - Refused with the element and its line: what the estimator's fixed-base tree of 1-DoF
//!   joints cannot express (an unlocked FreeJoint, a non-linear or multi-coordinate axis or
//!   coupler, any other enforced constraint, a reversed joint, massless bodies only).

mod build;
mod constraints;
mod frames;
mod joints;
mod xml;

use super::error::{err, LoadError, LoadErrorKind};
use super::inertia::Pose;
use super::model_toml::ModelToml;
use super::tree::{FramePlace, Tree};
use build::{build_tree, place_frame};
use constraints::read_constraints;
use dynamocap_estimator::{BodyRef, Mat3, Vec3};
use frames::Frames;
use joints::read_joint;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use xml::{child, component_path, elements, objects, resolve_path, Doc};

/// An `.osim` read into the project's tree.
pub(super) struct OsimModel {
    /// The model's name.
    pub(super) name: String,
    /// The model's gravity in ground.
    pub(super) gravity: [f64; 3],
    /// The tree, with the frames and the MarkerSet placed.
    pub(super) tree: Tree,
    /// What the file has that the estimator does not model, one line each.
    pub(super) ignored: Vec<String>,
}

/// Reads the `.osim` text (from `path`) with model.toml's `[locked]` and `world` (`mt`, from
/// `toml_path`). Warnings go to `warnings` (errors under `strict`).
pub(super) fn read_osim(
    text: &str,
    path: &Path,
    mt: &ModelToml,
    toml_path: &Path,
    strict: bool,
    warnings: &mut Vec<String>,
) -> Result<OsimModel, LoadError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| {
        err(
            path,
            LoadErrorKind::Osim {
                element: "the document".into(),
                line: e.pos().row,
                detail: format!("not a well-formed XML file: {e}"),
            },
        )
    })?;
    let d = Doc { doc: &doc, path };
    let root = doc.root_element();
    if root.tag_name().name() != "OpenSimDocument" {
        return Err(d.fail(
            root,
            "not an OpenSim model: the root element must be <OpenSimDocument>",
        ));
    }
    let version: u32 = root
        .attribute("Version")
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    if version < 40000 {
        return Err(d.fail(
            root,
            format!(
                "Version {version}: only the OpenSim 4 format (Version 40000 and later) is read; \
                 open the model in OpenSim 4 and save it again"
            ),
        ));
    }
    let model = child(root, "Model").ok_or_else(|| d.fail(root, "has no <Model>"))?;
    let body_set = child(model, "BodySet").ok_or_else(|| d.fail(model, "has no <BodySet>"))?;
    let frames = Frames::collect(&d, model, body_set)?;
    if frames.bodies.is_empty() {
        return Err(d.fail(body_set, "has no <Body>: the model has nothing that moves"));
    }
    let specs = match child(model, "JointSet") {
        Some(js) => objects(js)
            .into_iter()
            .map(|j| read_joint(&d, j))
            .collect::<Result<Vec<_>, _>>()?,
        None => Vec::new(),
    };
    let mut ignored = Vec::new();
    let couplers = read_constraints(&d, model, &mut ignored)?;
    let (mut tree, places) = build_tree(
        &d, &frames, &specs, &couplers, &mt.locked, toml_path, strict, warnings,
    )?;
    let mut by_name: HashMap<String, Vec<String>> = HashMap::new();
    for (p, node) in &frames.offsets {
        let place = place_frame(&d, &frames, &places, p, *node)?;
        let name = node.attribute("name").unwrap_or_default().to_string();
        by_name.entry(name).or_default().push(p.clone());
        tree.frame_paths.push(p.clone());
        tree.frames.insert(p.clone(), place);
    }
    for (name, paths) in by_name {
        if let ([p], false) = (paths.as_slice(), frames.contains(&name)) {
            let place = &tree.frames[p];
            let copy = FramePlace {
                body: place.body,
                pose: place.pose,
                on: place.on.clone(),
            };
            tree.frames.insert(name, copy);
        }
    }
    tree.file_markers = read_markers(&d, model, &frames, &places)?;
    let g = match child(model, "gravity") {
        Some(_) => d.numbers(model, "gravity", 3, None)?,
        None => vec![0.0, -9.80665, 0.0],
    };
    let mut gravity = Vec3([g[0], g[1], g[2]]);
    if let Some(w) = &mt.world {
        gravity = reroot(&mut tree, w, toml_path)?.mul_vec(&gravity);
    }
    list_ignored(model, &mut ignored);
    Ok(OsimModel {
        name: model.attribute("name").unwrap_or("model").to_string(),
        gravity: gravity.0,
        tree,
        ignored,
    })
}

/// Makes the frame of body `world` (fixed to ground) the world: every placement on the
/// root re-expressed in it. Returns `R_world_ground` (gravity's new coordinates).
fn reroot(tree: &mut Tree, world: &str, toml_path: &Path) -> Result<Mat3<f64>, LoadError> {
    let bad = |d: String| {
        err(
            toml_path,
            LoadErrorKind::BadValue(format!("world = \"{world}\": {d}")),
        )
    };
    let at = match tree.link_index.get(world).map(|&i| tree.link_place[i]) {
        Some(Some((BodyRef::Root, pose))) => pose,
        Some(_) => {
            return Err(bad(
                "the body moves: the world must be a body fixed to ground (a WeldJoint, or a \
                 joint whose coordinates are locked)"
                    .into(),
            ))
        }
        None => return Err(bad("not a body of the .osim".into())),
    };
    let to_world = frames::inverse(&at);
    let moved = |p: &Pose| to_world.then(p);
    for (body, pose) in tree.link_place.iter_mut().flatten() {
        if *body == BodyRef::Root {
            *pose = moved(pose);
        }
    }
    for f in tree
        .frames
        .values_mut()
        .chain(tree.file_markers.values_mut())
    {
        if f.body == BodyRef::Root {
            f.pose = moved(&f.pose);
        }
    }
    for j in tree.joints.iter_mut().filter(|j| j.parent == BodyRef::Root) {
        let p = moved(&Pose {
            rot: j.rot_parent_joint,
            trans: j.r_parent_joint,
        });
        (j.rot_parent_joint, j.r_parent_joint) = (p.rot, p.trans);
    }
    tree.root_merged.retain(|b| b != world);
    tree.root_merged.push("ground".into());
    tree.root_link = world.to_string();
    Ok(to_world.rot)
}

/// The MarkerSet's markers, placed on their bodies.
fn read_markers(
    d: &Doc<'_, '_>,
    model: roxmltree::Node<'_, '_>,
    frames: &Frames<'_, '_>,
    places: &[Option<(dynamocap_estimator::BodyRef, Pose)>],
) -> Result<HashMap<String, FramePlace>, LoadError> {
    let mut out = HashMap::new();
    let Some(set) = child(model, "MarkerSet") else {
        return Ok(out);
    };
    for m in objects(set) {
        let name = d.name(m)?;
        let socket = child(m, "socket_parent_frame")
            .ok_or_else(|| d.fail(m, "has no <socket_parent_frame>"))?;
        let path = resolve_path(&component_path(m), socket.text().unwrap_or("").trim());
        let f = place_frame(d, frames, places, &path, socket)?;
        let loc = d.numbers(m, "location", 3, Some(&[0.0; 3]))?;
        let at = Pose {
            rot: Mat3::identity(),
            trans: Vec3([loc[0], loc[1], loc[2]]),
        };
        let placed = FramePlace {
            body: f.body,
            pose: f.pose.then(&at),
            on: f.on,
        };
        if out.insert(name.to_string(), placed).is_some() {
            return Err(d.fail(m, "a second marker of this name"));
        }
    }
    Ok(out)
}

/// One line per set or kind of component the estimator ignores.
fn list_ignored(model: roxmltree::Node<'_, '_>, ignored: &mut Vec<String>) {
    let classes = |nodes: Vec<roxmltree::Node>| {
        let mut count: BTreeMap<&str, usize> = BTreeMap::new();
        for n in &nodes {
            *count.entry(n.tag_name().name()).or_default() += 1;
        }
        let list: Vec<String> = count.iter().map(|(k, v)| format!("{v} {k}")).collect();
        (nodes.len(), list.join(", "))
    };
    for (set, what) in [
        ("ForceSet", "forces (muscles, actuators, springs)"),
        ("ControllerSet", "controllers"),
        ("ProbeSet", "probes"),
        ("ContactGeometrySet", "contact geometry"),
    ] {
        if let Some(s) = child(model, set) {
            let (n, list) = classes(objects(s));
            if n > 0 {
                ignored.push(format!("{set}: {n} {what}: {list}"));
            }
        }
    }
    if let Some(c) = child(model, "components") {
        let (n, list) = classes(elements(c).collect());
        if n > 0 {
            ignored.push(format!("components: {n} ({list})"));
        }
    }
    let geometry = model
        .descendants()
        .filter(|n| n.is_element() && n.tag_name().name() == "attached_geometry")
        .flat_map(elements)
        .count();
    if geometry > 0 {
        ignored.push(format!(
            "display geometry: {geometry} attached_geometry elements"
        ));
    }
}

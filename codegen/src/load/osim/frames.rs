//! The frames of an `.osim`: ground, the bodies, and every `PhysicalOffsetFrame` (in a body,
//! in a joint's `<frames>`, in ground or the model's components), each found by its component
//! path and placed on the body (or ground) it is ultimately fixed to.

use super::super::error::LoadError;
use super::super::inertia::Pose;
use super::xml::{child, component_path, objects, resolve_path, Doc};
use dynamocap_estimator::{Mat3, Vec3};
use roxmltree::Node;
use std::collections::HashMap;

/// What a frame is ultimately fixed to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Base {
    /// The ground (the world).
    Ground,
    /// The body of that index in the BodySet.
    Body(usize),
}

/// One frame of the model.
enum Entry<'a, 'i> {
    /// Ground or a body: a base frame.
    Base(Base),
    /// A `PhysicalOffsetFrame`: its parent's absolute path and its pose there.
    Offset {
        node: Node<'a, 'i>,
        parent: String,
        pose: Pose,
    },
}

/// Every frame of the model by its absolute component path.
pub(super) struct Frames<'a, 'i> {
    by_path: HashMap<String, Entry<'a, 'i>>,
    /// The `<Body>` elements, BodySet order.
    pub(super) bodies: Vec<Node<'a, 'i>>,
    /// Their names.
    pub(super) body_names: Vec<&'a str>,
    /// The `PhysicalOffsetFrame` elements with their paths, document order.
    pub(super) offsets: Vec<(String, Node<'a, 'i>)>,
}

/// `Rx(a) Ry(b) Rz(c)`: OpenSim's `orientation`, a body-fixed X-Y-Z rotation sequence.
pub(super) fn body_fixed_xyz(a: [f64; 3]) -> Mat3<f64> {
    let r = |axis: [f64; 3], t: f64| Mat3::axis_angle(&Vec3(axis), t.sin(), t.cos());
    r([1.0, 0.0, 0.0], a[0])
        .mul_mat(&r([0.0, 1.0, 0.0], a[1]))
        .mul_mat(&r([0.0, 0.0, 1.0], a[2]))
}

/// The inverse of a rigid transform.
pub(super) fn inverse(p: &Pose) -> Pose {
    let rt = p.rot.transpose();
    Pose {
        rot: rt,
        trans: -rt.mul_vec(&p.trans),
    }
}

impl<'a, 'i> Frames<'a, 'i> {
    /// Collects ground (`model`'s `<Ground>`), the bodies of `body_set` and every
    /// `PhysicalOffsetFrame` below `model`.
    pub(super) fn collect(
        d: &Doc<'a, 'i>,
        model: Node<'a, 'i>,
        body_set: Node<'a, 'i>,
    ) -> Result<Self, LoadError> {
        let mut by_path = HashMap::new();
        let ground = child(model, "Ground")
            .map(component_path)
            .unwrap_or_else(|| "/ground".into());
        by_path.insert(ground, Entry::Base(Base::Ground));
        let mut bodies = Vec::new();
        let mut body_names = Vec::new();
        for b in objects(body_set) {
            if b.tag_name().name() != "Body" {
                return Err(d.fail(b, "only <Body> elements are supported in the BodySet"));
            }
            let name = d.name(b)?;
            let path = component_path(b);
            if by_path.contains_key(&path) {
                return Err(d.fail(b, format!("a second body named \"{name}\"")));
            }
            by_path.insert(path, Entry::Base(Base::Body(bodies.len())));
            bodies.push(b);
            body_names.push(name);
        }
        let mut offsets = Vec::new();
        for f in model
            .descendants()
            .filter(|n| n.is_element() && n.tag_name().name() == "PhysicalOffsetFrame")
        {
            d.name(f)?;
            let path = component_path(f);
            let socket = d
                .text(f, "socket_parent")
                .filter(|s| !s.is_empty())
                .ok_or_else(|| {
                    d.fail(f, "has no <socket_parent>: name the frame it is fixed to")
                })?;
            let t = d.numbers(f, "translation", 3, Some(&[0.0; 3]))?;
            let o = d.numbers(f, "orientation", 3, Some(&[0.0; 3]))?;
            let pose = Pose {
                rot: body_fixed_xyz([o[0], o[1], o[2]]),
                trans: Vec3([t[0], t[1], t[2]]),
            };
            let entry = Entry::Offset {
                node: f,
                parent: resolve_path(&path, socket),
                pose,
            };
            if by_path.insert(path.clone(), entry).is_some() {
                return Err(d.fail(f, format!("a second frame with the path {path}")));
            }
            offsets.push((path, f));
        }
        Ok(Frames {
            by_path,
            bodies,
            body_names,
            offsets,
        })
    }

    /// Whether `path` names a frame.
    pub(super) fn contains(&self, path: &str) -> bool {
        self.by_path.contains_key(path)
    }

    /// What the frame at `path` is fixed to and its pose in that base frame; `at` is the
    /// element that names it (for the error when it does not exist).
    pub(super) fn locate(
        &self,
        d: &Doc<'_, '_>,
        path: &str,
        at: Node<'_, '_>,
        what: &str,
    ) -> Result<(Base, Pose), LoadError> {
        let mut pose = Pose::identity();
        let mut cur = path.to_string();
        // a chain longer than the number of frames is a cycle
        for _ in 0..=self.by_path.len() {
            match self.by_path.get(&cur) {
                None if cur == path => {
                    return Err(d.fail(
                        at,
                        format!("{what} \"{path}\" does not name a body or frame of the model"),
                    ))
                }
                None => {
                    return Err(d.fail(
                        at,
                        format!(
                            "{what} \"{path}\" is fixed (through socket_parent) to \"{cur}\", \
                             which is not a body or frame of the model"
                        ),
                    ))
                }
                Some(Entry::Base(b)) => return Ok((*b, pose)),
                Some(Entry::Offset {
                    parent, pose: p, ..
                }) => {
                    pose = p.then(&pose);
                    cur = parent.clone();
                }
            }
        }
        let node = match self.by_path.get(path) {
            Some(Entry::Offset { node, .. }) => *node,
            _ => at,
        };
        Err(d.fail(
            node,
            "its socket_parent chain is a cycle: the frames are fixed to each other",
        ))
    }
}

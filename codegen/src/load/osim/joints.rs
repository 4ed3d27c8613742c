//! One OpenSim joint as the elementary motions of its mobilizer, parent frame F to child
//! frame M, in order: each a rotation about or a translation along a unit axis of the frame
//! reached so far, by a constant or by `scale * q + offset` of one of the joint's coordinates.
//!
//! Conventions (Simbody's mobilizers, which OpenSim's joints are):
//! - `PinJoint`: rotation about F's z; `SliderJoint`: translation along F's x;
//! - `UniversalJoint`: about x, then the new y; `GimbalJoint` and `BallJoint`: body-fixed
//!   X-Y-Z rotations; `FreeJoint`: translation in F, then body-fixed X-Y-Z rotations;
//! - `CustomJoint` (Simbody `FunctionBased`): `p_FM = f4 a4 + f5 a5 + f6 a6` in F, then
//!   `R_FM = Rot(f1, a1) Rot(f2, a2) Rot(f3, a3)` about the normalized axes of
//!   rotation1..3, each after the one before.

use super::super::error::LoadError;
use super::xml::{child, elements, Doc};
use dynamocap_estimator::JointKind;
use roxmltree::Node;

/// One coordinate of a joint as the file gives it.
pub(super) struct Coordinate<'a, 'i> {
    /// Its `<Coordinate>` element.
    pub(super) node: Node<'a, 'i>,
    /// Its name (the project's joint name).
    pub(super) name: &'a str,
    /// `range`, when `clamped` (OpenSim enforces it only then).
    pub(super) clamped_range: Option<(f64, f64)>,
    /// The value it is held at: `locked` (its default) or `prescribed` by a `Constant`.
    pub(super) held: Option<f64>,
}

/// What moves an elementary motion.
#[derive(Clone, Copy)]
pub(super) enum Drive {
    /// A constant value (rad or m).
    Constant(f64),
    /// `scale * q + offset` of the joint's coordinate of that index.
    Coordinate {
        /// Index into the joint's coordinates.
        index: usize,
        /// `scale`.
        scale: f64,
        /// `offset`.
        offset: f64,
    },
}

/// One elementary motion of a joint.
pub(super) struct Motion<'a, 'i> {
    /// Rotation or translation.
    pub(super) kind: JointKind,
    /// The axis as written.
    pub(super) axis: [f64; 3],
    /// What moves it.
    pub(super) drive: Drive,
    /// The element it comes from (a `TransformAxis`, or the joint).
    pub(super) node: Node<'a, 'i>,
}

/// A joint read from the JointSet.
pub(super) struct JointSpec<'a, 'i> {
    /// Its element.
    pub(super) node: Node<'a, 'i>,
    /// Its name.
    pub(super) name: &'a str,
    /// Its type (`PinJoint`, ..).
    pub(super) kind: &'a str,
    /// Its coordinates, file order.
    pub(super) coords: Vec<Coordinate<'a, 'i>>,
    /// Its motions, F to M.
    pub(super) motions: Vec<Motion<'a, 'i>>,
}

const X: [f64; 3] = [1.0, 0.0, 0.0];
const Y: [f64; 3] = [0.0, 1.0, 0.0];
const Z: [f64; 3] = [0.0, 0.0, 1.0];

/// Reads the joint element `j`: its coordinates and motions; refuses what the estimator's
/// fixed-base chain of 1-DoF joints cannot carry (an unlocked FreeJoint, a reversed joint,
/// joint types it does not know).
pub(super) fn read_joint<'a, 'i>(
    d: &Doc<'a, 'i>,
    j: Node<'a, 'i>,
) -> Result<JointSpec<'a, 'i>, LoadError> {
    let name = d.name(j)?;
    let kind = j.tag_name().name();
    if d.flag(j, "reverse")? {
        return Err(d.fail(
            j,
            "a reversed joint (<reverse>true</reverse>) is not supported: swap its parent and \
             child frames",
        ));
    }
    let coords = read_coordinates(d, j)?;
    let rot = |axis, index| (JointKind::Revolute, axis, index);
    let tr = |axis, index| (JointKind::Prismatic, axis, index);
    let standard: Vec<(JointKind, [f64; 3], usize)> = match kind {
        "WeldJoint" => vec![],
        "PinJoint" => vec![rot(Z, 0)],
        "SliderJoint" => vec![tr(X, 0)],
        "UniversalJoint" => vec![rot(X, 0), rot(Y, 1)],
        "GimbalJoint" | "BallJoint" => vec![rot(X, 0), rot(Y, 1), rot(Z, 2)],
        "FreeJoint" => vec![
            tr(X, 3),
            tr(Y, 4),
            tr(Z, 5),
            rot(X, 0),
            rot(Y, 1),
            rot(Z, 2),
        ],
        "CustomJoint" => {
            let motions = custom_motions(d, j, &coords)?;
            return Ok(JointSpec {
                node: j,
                name,
                kind,
                coords,
                motions,
            });
        }
        other => {
            return Err(d.fail(
                j,
                format!(
                    "joint type {other} is not supported (WeldJoint, PinJoint, SliderJoint, \
                     UniversalJoint, GimbalJoint, BallJoint, a locked FreeJoint and CustomJoint \
                     are); express it as a CustomJoint or lock it"
                ),
            ))
        }
    };
    let need = standard.iter().map(|m| m.2 + 1).max().unwrap_or(0);
    if coords.len() != need {
        return Err(d.fail(
            j,
            format!(
                "a {kind} has {need} coordinates, the file gives {}",
                coords.len()
            ),
        ));
    }
    if kind == "FreeJoint" {
        if let Some(c) = coords.iter().find(|c| c.held.is_none()) {
            return Err(d.fail(
                c.node,
                format!(
                    "coordinate of FreeJoint \"{name}\" is not locked: a floating base is not \
                     supported (the estimator's root is fixed); lock all six coordinates \
                     (<locked>true</locked>) at the base's pose"
                ),
            ));
        }
    }
    let motions = standard
        .into_iter()
        .map(|(kind, axis, index)| Motion {
            kind,
            axis,
            drive: Drive::Coordinate {
                index,
                scale: 1.0,
                offset: 0.0,
            },
            node: j,
        })
        .collect();
    Ok(JointSpec {
        node: j,
        name,
        kind,
        coords,
        motions,
    })
}

/// The `<coordinates>` of joint `j`.
fn read_coordinates<'a, 'i>(
    d: &Doc<'a, 'i>,
    j: Node<'a, 'i>,
) -> Result<Vec<Coordinate<'a, 'i>>, LoadError> {
    let Some(list) = child(j, "coordinates") else {
        return Ok(Vec::new());
    };
    let mut out = Vec::new();
    for c in elements(list) {
        if c.tag_name().name() != "Coordinate" {
            return Err(d.fail(c, "expected a <Coordinate>"));
        }
        let name = d.name(c)?;
        let default = d.number(c, "default_value", Some(0.0))?;
        let range = d.numbers(c, "range", 2, Some(&[f64::NEG_INFINITY, f64::INFINITY]))?;
        let clamped_range =
            (d.flag(c, "clamped")? && range[1] > range[0]).then_some((range[0], range[1]));
        let held = if d.flag(c, "locked")? {
            Some(default)
        } else if d.flag(c, "prescribed")? {
            Some(prescribed_value(d, c)?)
        } else {
            None
        };
        out.push(Coordinate {
            node: c,
            name,
            clamped_range,
            held,
        });
    }
    Ok(out)
}

/// The value of a prescribed coordinate `c`, whose `prescribed_function` must be a `Constant`.
fn prescribed_value(d: &Doc<'_, '_>, c: Node<'_, '_>) -> Result<f64, LoadError> {
    let f = child(c, "prescribed_function").and_then(|p| elements(p).next());
    match f {
        Some(f) if f.tag_name().name() == "Constant" => d.number(f, "value", None),
        Some(f) => Err(d.fail(
            f,
            "a coordinate prescribed by a function of time is not supported (only a Constant \
             holds it fixed); lock it, or prescribe a Constant",
        )),
        None => Err(d.fail(c, "prescribed, but has no prescribed_function")),
    }
}

/// The six motions of a CustomJoint's `SpatialTransform`: translation1..3, then rotation1..3.
fn custom_motions<'a, 'i>(
    d: &Doc<'a, 'i>,
    j: Node<'a, 'i>,
    coords: &[Coordinate<'a, 'i>],
) -> Result<Vec<Motion<'a, 'i>>, LoadError> {
    let st = child(j, "SpatialTransform")
        .ok_or_else(|| d.fail(j, "a CustomJoint needs a <SpatialTransform>"))?;
    let axes: Vec<Node> = elements(st)
        .filter(|a| a.tag_name().name() == "TransformAxis")
        .collect();
    let find = |n: &str| {
        axes.iter()
            .copied()
            .find(|a| a.attribute("name") == Some(n))
    };
    let mut used = vec![false; coords.len()];
    let mut motions = Vec::new();
    let names = [
        ("translation1", JointKind::Prismatic),
        ("translation2", JointKind::Prismatic),
        ("translation3", JointKind::Prismatic),
        ("rotation1", JointKind::Revolute),
        ("rotation2", JointKind::Revolute),
        ("rotation3", JointKind::Revolute),
    ];
    for (axis_name, kind) in names {
        // a missing TransformAxis does not move
        let Some(a) = find(axis_name) else { continue };
        let axis = d.numbers(a, "axis", 3, None)?;
        let drive = axis_drive(d, a, coords)?;
        // a coordinate may drive several axes: the model's coupling then maps it
        if let Drive::Coordinate { index, .. } = drive {
            used[index] = true;
        }
        motions.push(Motion {
            kind,
            axis: [axis[0], axis[1], axis[2]],
            drive,
            node: a,
        });
    }
    if let Some(k) = used.iter().position(|u| !u) {
        return Err(d.fail(
            coords[k].node,
            "this coordinate of a CustomJoint drives no TransformAxis (it would move nothing)",
        ));
    }
    Ok(motions)
}

/// What drives the TransformAxis `a`: a Constant, or a LinearFunction (`MultiplierFunction`
/// of one) of one coordinate.
fn axis_drive(
    d: &Doc<'_, '_>,
    a: Node<'_, '_>,
    coords: &[Coordinate<'_, '_>],
) -> Result<Drive, LoadError> {
    let names: Vec<&str> = d
        .text(a, "coordinates")
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let f = elements(a)
        .find(|e| !matches!(e.tag_name().name(), "coordinates" | "axis"))
        .ok_or_else(|| d.fail(a, "has no function"))?;
    let (scale, offset, constant) = function_coefficients(d, f)?;
    if constant {
        return Ok(Drive::Constant(offset));
    }
    let [name] = names.as_slice() else {
        return Err(d.fail(
            a,
            format!(
                "a function of {} coordinates ({}) is not supported: one coordinate per axis",
                names.len(),
                names.join(" ")
            ),
        ));
    };
    let index = coords.iter().position(|c| c.name == *name).ok_or_else(|| {
        d.fail(
            a,
            format!("coordinate \"{name}\" is not a coordinate of this joint"),
        )
    })?;
    Ok(Drive::Coordinate {
        index,
        scale,
        offset,
    })
}

/// `(scale, offset, constant)` of a function element `f`: `Constant` (value as offset),
/// `LinearFunction` (slope, intercept) or a `MultiplierFunction` of one of these.
pub(super) fn function_coefficients(
    d: &Doc<'_, '_>,
    f: Node<'_, '_>,
) -> Result<(f64, f64, bool), LoadError> {
    match f.tag_name().name() {
        "Constant" => Ok((0.0, d.number(f, "value", None)?, true)),
        "LinearFunction" => {
            let c = d.numbers(f, "coefficients", 2, None)?;
            Ok((c[0], c[1], false))
        }
        "MultiplierFunction" => {
            let s = d.number(f, "scale", Some(1.0))?;
            let inner = child(f, "function")
                .and_then(|w| elements(w).next())
                .or_else(|| elements(f).find(|e| e.tag_name().name() != "scale"))
                .ok_or_else(|| d.fail(f, "has no inner function"))?;
            let (a, b, constant) = function_coefficients(d, inner)?;
            Ok((s * a, s * b, constant))
        }
        other => Err(d.fail(
            f,
            format!(
                "a {other} transform function is not supported (Constant, LinearFunction and \
                 MultiplierFunction are): a non-linear axis (e.g. a knee's SimmSpline \
                 translation) needs a joint that the estimator's model has no form for; \
                 replace the function by a Constant (the axis held at one value) or a \
                 LinearFunction of its coordinate"
            ),
        )),
    }
}

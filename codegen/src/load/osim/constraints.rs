//! An `.osim`'s ConstraintSet: the enforced linear `CoordinateCouplerConstraint`s become
//! dependent coordinates; every other enforced constraint is refused.

use super::super::error::LoadError;
use super::joints::{function_coefficients, Coordinate, JointSpec};
use super::xml::{self, child, elements, objects, Doc};
use crate::model::{Coupling, JointInfo};
use std::collections::{BTreeMap, HashMap};

/// An enforced linear `CoordinateCouplerConstraint`: `dependent = slope * independent +
/// intercept` (its `scale_factor` folded in).
pub(super) struct Coupler<'a, 'i> {
    /// Its element.
    pub(super) node: roxmltree::Node<'a, 'i>,
    /// The coordinate that follows.
    pub(super) dependent: &'a str,
    /// The coordinate it follows.
    pub(super) independent: &'a str,
    /// `d dependent / d independent`.
    pub(super) slope: f64,
    /// The dependent's value where the independent is zero.
    pub(super) intercept: f64,
}

/// The enforced linear couplers; refuses every other enforced constraint (the estimator's
/// tree has no constraint forces) and notes the disabled ones as ignored.
pub(super) fn read_constraints<'a, 'i>(
    d: &Doc<'a, 'i>,
    model: roxmltree::Node<'a, 'i>,
    ignored: &mut Vec<String>,
) -> Result<Vec<Coupler<'a, 'i>>, LoadError> {
    let mut out = Vec::new();
    let Some(set) = child(model, "ConstraintSet") else {
        return Ok(out);
    };
    for c in objects(set) {
        let enforced = match d.text(c, "isEnforced") {
            Some(_) => d.flag(c, "isEnforced")?,
            None => !d.flag(c, "isDisabled")?,
        };
        if !enforced {
            ignored.push(format!("constraint {} (not enforced)", xml::describe(c)));
            continue;
        }
        if c.tag_name().name() != "CoordinateCouplerConstraint" {
            return Err(d.fail(
                c,
                "an enforced constraint (a closed loop) is not supported by the estimator's \
                 tree; set <isEnforced>false</isEnforced> or remove it",
            ));
        }
        let dep = d
            .text(c, "dependent_coordinate_name")
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .ok_or_else(|| d.fail(c, "has no <dependent_coordinate_name>"))?;
        let inds: Vec<&str> = d
            .text(c, "independent_coordinate_names")
            .unwrap_or("")
            .split_whitespace()
            .collect();
        let [ind] = inds.as_slice() else {
            return Err(d.fail(
                c,
                format!(
                    "coordinate \"{dep}\" follows {} coordinates ({}): only a function of one \
                     independent coordinate is supported; lock \"{dep}\" and set \
                     <isEnforced>false</isEnforced> on this constraint",
                    inds.len(),
                    inds.join(" ")
                ),
            ));
        };
        let f = child(c, "coupled_coordinates_function")
            .and_then(|f| elements(f).next())
            .ok_or_else(|| d.fail(c, "has no <coupled_coordinates_function>"))?;
        let (slope, intercept, _) = function_coefficients(d, f).map_err(|_| {
            d.fail(
                f,
                format!(
                    "a coupler with a {} function (non-linear) makes coordinate \"{dep}\" \
                     follow \"{ind}\": only a LinearFunction (or a MultiplierFunction of one) \
                     is supported; lock \"{dep}\" and set <isEnforced>false</isEnforced> on \
                     this constraint",
                    f.tag_name().name()
                ),
            )
        })?;
        let scale = d.number(c, "scale_factor", Some(1.0))?;
        if *ind == dep {
            return Err(d.fail(c, format!("coordinate \"{dep}\" follows itself")));
        }
        if out.iter().any(|o: &Coupler| o.dependent == dep) {
            return Err(d.fail(
                c,
                format!("a second enforced coupler for coordinate \"{dep}\""),
            ));
        }
        out.push(Coupler {
            node: c,
            dependent: dep,
            independent: ind,
            slope: scale * slope,
            intercept: scale * intercept,
        });
    }
    Ok(out)
}

/// Per dependent coordinate its `(independent, slope, intercept)`, chains of couplers
/// composed; refuses a coupler naming no coordinate, a held (locked, prescribed or
/// `[locked]`) dependent coordinate, and a cycle.
pub(super) fn resolve_couplers<'a>(
    d: &Doc<'a, '_>,
    specs: &[JointSpec<'a, '_>],
    couplers: &[Coupler<'a, '_>],
    locked: &BTreeMap<String, f64>,
) -> Result<HashMap<&'a str, (&'a str, f64, f64)>, LoadError> {
    let coords: HashMap<&str, &Coordinate> = specs
        .iter()
        .flat_map(|s| &s.coords)
        .map(|c| (c.name, c))
        .collect();
    let direct: HashMap<&str, &Coupler> = couplers.iter().map(|c| (c.dependent, c)).collect();
    for c in couplers {
        for name in [c.dependent, c.independent] {
            if !coords.contains_key(name) {
                return Err(d.fail(
                    c.node,
                    format!("\"{name}\" is not a coordinate of the model"),
                ));
            }
        }
        let dep = coords[c.dependent];
        let how = if locked.contains_key(c.dependent) {
            Some("in model.toml's [locked]")
        } else if dep.held.is_some() {
            Some("locked or prescribed in the file")
        } else {
            None
        };
        if let Some(how) = how {
            return Err(d.fail(
                c.node,
                format!(
                    "coordinate \"{}\" is {how} and also follows \"{}\" by this enforced \
                     coupler: set <isEnforced>false</isEnforced> on the coupler, or free the \
                     coordinate",
                    c.dependent, c.independent
                ),
            ));
        }
    }
    let mut out = HashMap::new();
    for c in couplers {
        let (mut ind, mut a, mut b) = (c.independent, c.slope, c.intercept);
        let mut steps = 0;
        while let Some(next) = direct.get(ind) {
            steps += 1;
            if steps > couplers.len() {
                return Err(d.fail(
                    c.node,
                    format!(
                        "the couplers make coordinate \"{}\" follow itself (a cycle through \
                         \"{ind}\"): remove one of them",
                        c.dependent
                    ),
                ));
            }
            (a, b) = (a * next.slope, a * next.intercept + b);
            ind = next.independent;
        }
        out.insert(c.dependent, (ind, a, b));
    }
    Ok(out)
}

/// The [`Coupling`] of the tree's joints `info` driven as `drives` says (per joint: its
/// independent coordinate and gain); `None` when that is one joint per coordinate at gain 1
/// under the coordinate's own name. The coordinates are ordered by their own joints.
pub(super) fn coupling(
    specs: &[JointSpec<'_, '_>],
    drives: &[(&str, f64)],
    info: &[JointInfo],
) -> Option<Coupling> {
    let mut names: Vec<&str> = Vec::new();
    for (by, _) in drives {
        if !names.contains(by) {
            names.push(by);
        }
    }
    // in the order of each coordinate's own joint (the tree joint of its name; else the
    // first it drives): the tree's depth-first order, as OpenSim orders its mobilities
    let own = |n: &str| {
        (0..drives.len())
            .find(|&j| info[j].name == n)
            .or_else(|| drives.iter().position(|(by, _)| *by == n))
            .expect("every name drives a joint")
    };
    names.sort_by_key(|n| own(n));
    let one_to_one = names.len() == drives.len()
        && drives
            .iter()
            .zip(info)
            .all(|((by, g), j)| *g == 1.0 && j.name == *by);
    if one_to_one {
        return None;
    }
    let range = |n: &str| {
        specs
            .iter()
            .flat_map(|s| &s.coords)
            .find(|c| c.name == n)
            .and_then(|c| c.clamped_range)
    };
    let coordinates = names
        .iter()
        .map(|&n| {
            let j = own(n);
            JointInfo {
                name: n.to_string(),
                limits: range(n),
                ..info[j].clone()
            }
        })
        .collect();
    Some(Coupling {
        coordinate: drives
            .iter()
            .map(|(by, _)| names.iter().position(|n| n == by).expect("listed"))
            .collect(),
        gain: drives.iter().map(|(_, g)| *g).collect(),
        coordinates,
    })
}

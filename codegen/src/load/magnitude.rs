//! The magnitudes a loaded model's numbers may have: far beyond any mechanism the tool
//! estimates, and far inside what the estimator's `f32` arithmetic (the firmware, `run
//! --precision f32`) carries through the dynamics without overflowing. A gravity of 1e300
//! m/s^2 (finite, so accepted before) made the `f32` forward dynamics NaN at rest.

use super::error::{err, LoadError, LoadErrorKind};
use crate::model::LoadedModel;
use dynamocap_estimator::{Mat3, Vec3};
use std::path::Path;

/// Largest gravity component, m/s^2 (100 g).
pub const MAX_GRAVITY: f64 = 1e3;
/// Largest coordinate of a joint origin, centre of mass or sensor in its body's frame, m.
pub const MAX_LENGTH: f64 = 1e3;
/// Largest mass of a (merged) body, kg.
pub const MAX_MASS: f64 = 1e6;
/// Largest entry of a (merged) body's rotational inertia, kg m^2.
pub const MAX_INERTIA: f64 = 1e9;

/// The largest absolute value (NaN when one is NaN; a Euclidean norm would overflow).
fn max_abs<'a>(v: impl IntoIterator<Item = &'a f64>) -> f64 {
    v.into_iter().fold(0.0, |a: f64, x| {
        if a.is_nan() || x.is_nan() {
            f64::NAN
        } else {
            a.max(x.abs())
        }
    })
}

/// Over `max`, or NaN.
fn beyond(v: f64, max: f64) -> bool {
    v.is_nan() || v > max
}

fn norm(v: &Vec3<f64>) -> f64 {
    max_abs(&v.0)
}

fn max_entry(m: &Mat3<f64>) -> f64 {
    max_abs(m.0.iter().flatten())
}

/// The first number of `model` beyond its bound, as an error naming the element: gravity
/// and sensor positions are model.toml's (`toml`), the bodies the URDF's (`urdf`).
pub(super) fn check_magnitudes(
    model: &LoadedModel,
    toml: &Path,
    urdf: &Path,
) -> Result<(), LoadError> {
    let bad = |file: &Path, what: String, v: f64, max: f64, unit: &str| {
        Err(err(
            file,
            LoadErrorKind::BadValue(format!(
                "{what}: {v:e} {unit} is beyond the {max:e} {unit} a model may have (the \
                 estimator's f32 arithmetic must carry it)"
            )),
        ))
    };
    let g = norm(&Vec3(model.gravity));
    if beyond(g, MAX_GRAVITY) {
        return bad(toml, "gravity".into(), g, MAX_GRAVITY, "m/s^2");
    }
    for (j, info) in model.joints.iter().zip(&model.joint_info) {
        let body = format!("joint \"{}\" (link \"{}\")", info.name, info.child_link);
        let checks = [
            ("origin", norm(&j.r_parent_joint), MAX_LENGTH, "m"),
            ("mass", j.mass, MAX_MASS, "kg"),
            ("centre of mass", norm(&j.com), MAX_LENGTH, "m"),
            ("inertia", max_entry(&j.inertia_com), MAX_INERTIA, "kg m^2"),
        ];
        for (what, v, max, unit) in checks {
            if beyond(v, max) {
                return bad(urdf, format!("{body}: {what}"), v, max, unit);
            }
        }
    }
    let imus = model
        .imu_info
        .iter()
        .zip(model.imus.iter().map(|m| &m.r_link_sensor));
    let markers = model
        .marker_info
        .iter()
        .zip(model.markers.iter().map(|m| &m.r_link_marker));
    for (info, r) in imus.chain(markers) {
        if beyond(norm(r), MAX_LENGTH) {
            let what = format!(
                "sensor \"{}\" on link \"{}\": position",
                info.name, info.link
            );
            return bad(toml, what, norm(r), MAX_LENGTH, "m");
        }
    }
    Ok(())
}

//! The tables of `model.toml`.

use serde::Deserialize;
use std::collections::BTreeMap;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
/// `model.toml` as written (format: `shared/data/README.md`).
pub(super) struct ModelToml {
    pub(super) urdf: String,
    pub(super) gravity: Option<Vec<f64>>,
    #[serde(default)]
    pub(super) imu: Vec<ImuToml>,
    #[serde(default)]
    pub(super) marker: Vec<MarkerToml>,
    #[serde(default)]
    pub(super) locked: BTreeMap<String, f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
/// One `[[imu]]` table.
pub(super) struct ImuToml {
    pub(super) name: String,
    pub(super) link: String,
    pub(super) xyz: Vec<f64>,
    pub(super) rotation: Option<Vec<Vec<f64>>>,
    pub(super) rpy: Option<Vec<f64>>,
    pub(super) rotation_std_deg: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
/// One `[[marker]]` table.
pub(super) struct MarkerToml {
    pub(super) name: String,
    pub(super) link: String,
    pub(super) xyz: Vec<f64>,
}

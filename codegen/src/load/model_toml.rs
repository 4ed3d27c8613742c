//! The tables of `model.toml`.

use serde::Deserialize;
use std::collections::BTreeMap;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
/// `model.toml` as written (format: `shared/data/README.md`; an OpenSim model names its
/// `.osim` by `osim` in place of `urdf`).
pub(super) struct ModelToml {
    pub(super) urdf: Option<String>,
    pub(super) osim: Option<String>,
    /// An `.osim` body fixed to ground whose frame is the world (default: ground).
    pub(super) world: Option<String>,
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
/// One `[[imu]]` table: `link` + `xyz` (+ `rotation` or `rpy`) in the link frame, or
/// `frame` naming a frame of an `.osim` (with `xyz`/`rotation` optional, in that frame).
pub(super) struct ImuToml {
    pub(super) name: String,
    pub(super) link: Option<String>,
    pub(super) frame: Option<String>,
    pub(super) xyz: Option<Vec<f64>>,
    pub(super) rotation: Option<Vec<Vec<f64>>>,
    pub(super) rpy: Option<Vec<f64>>,
    pub(super) rotation_std_deg: Option<f64>,
    /// `[imu.soft_tissue]`: the skin's motion under the IMU (for the simulator).
    pub(super) soft_tissue: Option<SoftTissueToml>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
/// One IMU's `[imu.soft_tissue]` table: `long_axis` (link frame), `follows` (a joint name)
/// and `fraction` (rad of artefact per rad of that joint).
pub(super) struct SoftTissueToml {
    pub(super) long_axis: Vec<f64>,
    pub(super) follows: String,
    pub(super) fraction: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
/// One `[[marker]]` table: `link` + `xyz`, or for an `.osim` model a marker of its MarkerSet,
/// `marker` (default: `name`).
pub(super) struct MarkerToml {
    pub(super) name: String,
    pub(super) marker: Option<String>,
    pub(super) link: Option<String>,
    pub(super) xyz: Option<Vec<f64>>,
}

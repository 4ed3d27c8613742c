//! The validated model: the estimator's description of a fixed-base tree of moving joints
//! (tool order) with its sensors, and the names and provenance the tool reports.

use dynamocap_estimator::{ImuMount, Joint, MarkerMount, Multibody, Vec3};
use std::path::PathBuf;

/// What the tool knows about one moving joint beyond the numbers the algorithms use.
#[derive(Clone, Debug, PartialEq)]
pub struct JointInfo {
    /// URDF joint name (an `.osim`'s coordinate name).
    pub name: String,
    /// URDF type (`revolute`, `continuous`, `prismatic`; an `.osim`'s joint type, e.g.
    /// `PinJoint`).
    pub urdf_type: String,
    /// Parent URDF link (OpenSim body, `ground`, or an intermediate frame
    /// `<joint>:<coordinate>` of a joint with several coordinates).
    pub parent_link: String,
    /// Child URDF link (as `parent_link`).
    pub child_link: String,
    /// Axis as written (before normalization).
    pub axis_urdf: [f64; 3],
    /// Position limits, if the URDF gives real ones (`continuous` has none).
    pub limits: Option<(f64, f64)>,
    /// URDF links merged into this joint's body (fixed or locked joints below it).
    pub merged_links: Vec<String>,
}

/// Where a sensor ended up.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorInfo {
    /// Sensor name from model.toml.
    pub name: String,
    /// Link named in model.toml.
    pub link: String,
    /// Name of the moving body (its child link) or root link it was re-attached to.
    pub body_link: String,
    /// Uncertainty of an IMU's rotation on its link (rad, one std per direction), from
    /// model.toml's `rotation_std_deg` (written by `dynamocap calibrate`); `None` when not
    /// given (the filter then uses its configured `initial.imu_rotation_std`). Markers: `None`.
    pub rotation_std: Option<f64>,
}

/// The format of a model's file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelFormat {
    /// A URDF (`urdf = ..` in model.toml).
    Urdf,
    /// An OpenSim 4 model (`osim = ..` in model.toml).
    Osim,
}

impl ModelFormat {
    /// The model.toml key that names the file (`urdf`, `osim`).
    pub fn key(self) -> &'static str {
        match self {
            ModelFormat::Urdf => "urdf",
            ModelFormat::Osim => "osim",
        }
    }
}

/// A validated model, ready for the estimator (f64 description plus names).
#[derive(Clone, Debug)]
pub struct LoadedModel {
    /// URDF robot name (an `.osim`'s model name).
    pub name: String,
    /// The model directory.
    pub dir: PathBuf,
    /// The model file: the URDF, or the `.osim` ([`LoadedModel::format`]).
    pub urdf_path: PathBuf,
    /// The format of the model file.
    pub format: ModelFormat,
    /// What the model file has that the estimator does not model (an `.osim`'s forces,
    /// controllers, geometry, ..), one line each; empty for a URDF.
    pub ignored: Vec<String>,
    /// Root link (world frame).
    pub root_link: String,
    /// Moving joints, tool order.
    pub joint_info: Vec<JointInfo>,
    /// Links merged into the fixed root.
    pub root_merged_links: Vec<String>,
    /// Joints fixed by `[locked]`, with their values.
    pub locked: Vec<(String, f64)>,
    /// Joint description for the algorithms.
    pub joints: Vec<Joint<f64>>,
    /// IMU names and placement, model.toml order.
    pub imu_info: Vec<SensorInfo>,
    /// IMU mounts on their bodies.
    pub imus: Vec<ImuMount<f64>>,
    /// Marker names and placement.
    pub marker_info: Vec<SensorInfo>,
    /// Marker mounts on their bodies.
    pub markers: Vec<MarkerMount<f64>>,
    /// Gravity in the world frame.
    pub gravity: [f64; 3],
    /// Warnings (non-fatal problems), each naming the element.
    pub warnings: Vec<String>,
}

impl LoadedModel {
    /// Joint names in tool order.
    pub fn joint_names(&self) -> Vec<String> {
        self.joint_info.iter().map(|j| j.name.clone()).collect()
    }
    /// IMU names in model.toml order.
    pub fn imu_names(&self) -> Vec<String> {
        self.imu_info.iter().map(|s| s.name.clone()).collect()
    }
    /// Marker names in model.toml order.
    pub fn marker_names(&self) -> Vec<String> {
        self.marker_info.iter().map(|s| s.name.clone()).collect()
    }
    /// The description as the estimator's borrowed view, in f64.
    pub fn multibody(&self) -> Multibody<'_, f64> {
        Multibody {
            joints: &self.joints,
            imus: &self.imus,
            markers: &self.markers,
            gravity: Vec3(self.gravity),
        }
    }
    /// Degrees of freedom.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }
}

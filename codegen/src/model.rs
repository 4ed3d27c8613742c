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
    /// An IMU's soft-tissue artefact, from model.toml's optional `[imu.soft_tissue]` table
    /// (only the simulator reads it; the filter ignores it). Markers: `None`.
    pub soft_tissue: Option<SoftTissue>,
}

/// How the skin under an IMU moves on the bone (`[imu.soft_tissue]` of model.toml): the
/// sensor turns about the segment's long axis by `fraction` times the angle of the joint it
/// `follows` (plus a wobble the simulator adds), `R_link_sensor(t) = R0 Rot(axis, phi(t))`.
#[derive(Clone, Debug, PartialEq)]
pub struct SoftTissue {
    /// The segment's long axis, unit, in the frame of the body that carries the IMU (written
    /// in the IMU's link frame in model.toml).
    pub long_axis: [f64; 3],
    /// The joint (state coordinate) whose angle the artefact follows, e.g. the axial rotation
    /// of the segment.
    pub follows: String,
    /// Artefact rotation per unit of that joint's angle (rad/rad; negative: the skin lags).
    pub fraction: f64,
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

/// How the model's coordinates (the filter's state) drive the tree's joints when that is not
/// one joint per coordinate at unit rate: an `.osim` whose `LinearFunction` moves an axis
/// by `slope * q`, whose coordinate drives several axes, or whose linear
/// `CoordinateCouplerConstraint` makes a dependent coordinate follow an independent one.
/// The joint motions are then `theta = G q` (`G` has one entry per joint row:
/// `gain[j]` in column `coordinate[j]`; constant offsets are in the joint frames), and the
/// dynamics in the coordinates are `G^T M(theta) G qdd + G^T bias(theta, G qd) = tau`
/// (the "reduced" coordinates OpenSim simulates). `None` on [`LoadedModel::coupling`] means
/// `G = I`.
#[derive(Clone, Debug, PartialEq)]
pub struct Coupling {
    /// Per moving joint (tool order): the coordinate that drives it (index into
    /// `coordinates`).
    pub coordinate: Vec<usize>,
    /// Per moving joint: its angle (rad) or displacement (m) per unit of that coordinate.
    /// Positive: a negative slope is folded into the joint's axis.
    pub gain: Vec<f64>,
    /// The independent coordinates, in the order of the first joint each drives: the
    /// state's joints (names, limits, and the links of that first joint).
    pub coordinates: Vec<JointInfo>,
}

impl Coupling {
    /// The joint motions `theta = G q` of the coordinates `q`.
    pub fn joint_motions(&self, q: &[f64]) -> Vec<f64> {
        self.coordinate
            .iter()
            .zip(&self.gain)
            .map(|(&c, &g)| g * q[c])
            .collect()
    }
    /// The first joint (tool order) that coordinate `i` drives.
    pub fn first_joint(&self, i: usize) -> usize {
        self.coordinate
            .iter()
            .position(|&c| c == i)
            .expect("every coordinate drives a joint")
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
    /// How the coordinates drive the joints when that is not one to one
    /// (`joint_info` and `joints` are then the tree's joints, and the state's coordinates are
    /// [`LoadedModel::coordinates`]); `None` for every URDF.
    pub coupling: Option<Coupling>,
}

impl LoadedModel {
    /// The state's joint names (the coordinates), tool order.
    pub fn joint_names(&self) -> Vec<String> {
        self.coordinates().iter().map(|j| j.name.clone()).collect()
    }
    /// The state's joints: the tree's moving joints, or with a [`Coupling`] its
    /// independent coordinates. Everything indexed like `q` uses these.
    pub fn coordinates(&self) -> &[JointInfo] {
        match &self.coupling {
            Some(c) => &c.coordinates,
            None => &self.joint_info,
        }
    }
    /// The tree joint (index into `joints`) that carries the state's coordinate `i`: the
    /// joint of its own name (whose links [`LoadedModel::coordinates`] reports), else the
    /// first it drives; `i` itself without a [`Coupling`].
    pub fn coordinate_joint(&self, i: usize) -> usize {
        match &self.coupling {
            Some(c) => {
                let name = &c.coordinates[i].name;
                (0..self.joints.len())
                    .find(|&j| c.coordinate[j] == i && self.joint_info[j].name == *name)
                    .unwrap_or_else(|| c.first_joint(i))
            }
            None => i,
        }
    }
    /// The state coordinate (index into `q`) that moves tree joint `j`: `j` itself without a
    /// [`Coupling`].
    pub fn joint_coordinate(&self, j: usize) -> usize {
        match &self.coupling {
            Some(c) => c.coordinate[j],
            None => j,
        }
    }
    /// The tree's joint motions at coordinates `q` (`q` itself without a [`Coupling`]).
    pub fn joint_motions(&self, q: &[f64]) -> Vec<f64> {
        match &self.coupling {
            Some(c) => c.joint_motions(q),
            None => q.to_vec(),
        }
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
    /// Degrees of freedom: the number of state coordinates.
    pub fn dof(&self) -> usize {
        self.coordinates().len()
    }
}

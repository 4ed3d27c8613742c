//! Loading and validating a model directory: `model.toml` + the URDF it names.
//!
//! The result, [`LoadedModel`], is a fixed-base tree of moving joints in tool order
//! (depth-first from the root, children in URDF joint order) with fixed and `[locked]`
//! joints merged into their moving parent, and every sensor re-expressed on the body
//! that carries it.

use dynamocap_estimator::{
    BodyRef, ImuMount, Joint, JointKind, MarkerMount, Mat3, Multibody, Vec3,
};
use serde::Deserialize;
use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::path::{Path, PathBuf};

/// Options of [`load_model_dir`].
#[derive(Clone, Copy, Debug, Default)]
pub struct LoadOptions {
    /// Turn warnings (suspicious inertia) into errors.
    pub strict: bool,
}

/// A problem that makes a model unusable. The message names the file and element.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadError {
    /// File the problem is in.
    pub file: PathBuf,
    /// What is wrong.
    pub kind: LoadErrorKind,
}

/// The kinds of [`LoadError`], for tests and callers that react to them.
#[derive(Debug, Clone, PartialEq)]
pub enum LoadErrorKind {
    /// The file could not be read.
    Io(String),
    /// model.toml is not valid TOML or misses required keys.
    Toml(String),
    /// The URDF is not parseable.
    Urdf(String),
    /// Two links or two joints share a name.
    DuplicateName {
        /// `link` or `joint`.
        element: &'static str,
        /// The name.
        name: String,
    },
    /// A joint names a link that does not exist.
    UnknownLink {
        /// Joint name.
        joint: String,
        /// Missing link name.
        link: String,
    },
    /// A link is the child of two joints.
    TwoParents {
        /// Link name.
        link: String,
    },
    /// The joints form a cycle or the tree has no single root.
    NotATree(String),
    /// A joint type the estimator cannot model yet.
    UnsupportedJoint {
        /// Joint name.
        joint: String,
        /// Its type.
        joint_type: String,
    },
    /// A joint axis of zero length.
    ZeroAxis {
        /// Joint name.
        joint: String,
    },
    /// A mimic joint that is not locked.
    Mimic {
        /// Joint names.
        joints: Vec<String>,
    },
    /// model.toml names a link or joint that the URDF does not have.
    UnknownName {
        /// What refers to it (`imu "x"`, `[locked]`).
        context: String,
        /// The unknown name.
        name: String,
    },
    /// A sensor rotation that is not a proper rotation matrix.
    BadRotation {
        /// Sensor name.
        sensor: String,
        /// Why.
        detail: String,
    },
    /// A number that is not finite, or a vector of the wrong length.
    BadValue(String),
    /// The mass matrix is singular: this joint's subtree carries no mass/inertia about its axis.
    Degenerate {
        /// Joint name.
        joint: String,
    },
    /// A warning promoted by `--strict`.
    Strict(String),
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.file.display())?;
        use LoadErrorKind::*;
        match &self.kind {
            Io(e) => write!(f, "cannot read: {e}"),
            Toml(e) => write!(f, "invalid model.toml: {e}"),
            Urdf(e) => write!(f, "invalid URDF: {e}"),
            DuplicateName { element, name } => write!(f, "duplicate {element} name \"{name}\""),
            UnknownLink { joint, link } => write!(f, "joint \"{joint}\" refers to unknown link \"{link}\""),
            TwoParents { link } => write!(f, "link \"{link}\" is the child of more than one joint"),
            NotATree(d) => write!(f, "the joints do not form a tree: {d}"),
            UnsupportedJoint { joint, joint_type } => write!(
                f,
                "joint \"{joint}\" has type {joint_type}, which is not supported yet (only revolute, continuous, prismatic and fixed; a floating base is future work)"
            ),
            ZeroAxis { joint } => write!(f, "joint \"{joint}\" has a zero axis"),
            Mimic { joints } => write!(
                f,
                "mimic joints are not supported: {}; fix them with a [locked] table in model.toml, e.g. `{} = 0.0`",
                joints.join(", "),
                joints.first().map_or("joint_name", String::as_str)
            ),
            UnknownName { context, name } => write!(f, "{context} refers to unknown name \"{name}\""),
            BadRotation { sensor, detail } => write!(f, "rotation of \"{sensor}\" is not a rotation matrix: {detail}"),
            BadValue(d) => write!(f, "{d}"),
            Degenerate { joint } => write!(
                f,
                "degenerate model: the mass matrix is singular at joint \"{joint}\" (its subtree carries no mass or inertia about its axis)"
            ),
            Strict(w) => write!(f, "{w} (error because of --strict)"),
        }
    }
}

impl std::error::Error for LoadError {}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelToml {
    urdf: String,
    gravity: Option<Vec<f64>>,
    #[serde(default)]
    imu: Vec<ImuToml>,
    #[serde(default)]
    marker: Vec<MarkerToml>,
    #[serde(default)]
    locked: BTreeMap<String, f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ImuToml {
    name: String,
    link: String,
    xyz: Vec<f64>,
    rotation: Option<Vec<Vec<f64>>>,
    rpy: Option<Vec<f64>>,
    rotation_std_deg: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MarkerToml {
    name: String,
    link: String,
    xyz: Vec<f64>,
}

/// What the tool knows about one moving joint beyond the numbers the algorithms use.
#[derive(Clone, Debug, PartialEq)]
pub struct JointInfo {
    /// URDF joint name.
    pub name: String,
    /// URDF type (`revolute`, `continuous`, `prismatic`).
    pub urdf_type: String,
    /// Parent URDF link.
    pub parent_link: String,
    /// Child URDF link.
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

/// A validated model, ready for the estimator (f64 description plus names).
#[derive(Clone, Debug)]
pub struct LoadedModel {
    /// URDF robot name.
    pub name: String,
    /// The model directory.
    pub dir: PathBuf,
    /// The URDF file.
    pub urdf_path: PathBuf,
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

fn err(file: &Path, kind: LoadErrorKind) -> LoadError {
    LoadError {
        file: file.to_path_buf(),
        kind,
    }
}

fn vec3(file: &Path, what: &str, v: &[f64]) -> Result<[f64; 3], LoadError> {
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        return Err(err(
            file,
            LoadErrorKind::BadValue(format!("{what}: expected 3 finite numbers, got {v:?}")),
        ));
    }
    Ok([v[0], v[1], v[2]])
}

/// Rigid transform: rotation and translation (`p_a = rot * p_b + trans`).
#[derive(Clone, Copy, Debug)]
struct Pose {
    rot: Mat3<f64>,
    trans: Vec3<f64>,
}

impl Pose {
    fn identity() -> Self {
        Pose {
            rot: Mat3::identity(),
            trans: Vec3::zero(),
        }
    }
    fn from_urdf(p: &urdf_rs::Pose) -> Self {
        Pose {
            rot: Mat3::from_rpy(p.rpy.0[0], p.rpy.0[1], p.rpy.0[2]),
            trans: Vec3(p.xyz.0),
        }
    }
    fn then(&self, o: &Pose) -> Pose {
        Pose {
            rot: self.rot.mul_mat(&o.rot),
            trans: self.trans + self.rot.mul_vec(&o.trans),
        }
    }
}

/// Spatial inertia of a rigid body as mass, centre of mass and inertia about the COM,
/// all in one frame.
#[derive(Clone, Copy, Debug)]
struct BodyInertia {
    mass: f64,
    com: Vec3<f64>,
    inertia_com: Mat3<f64>,
}

impl BodyInertia {
    fn zero() -> Self {
        BodyInertia {
            mass: 0.0,
            com: Vec3::zero(),
            inertia_com: Mat3([[0.0; 3]; 3]),
        }
    }
    /// Adds another body's inertia (parallel-axis theorem).
    fn add(&self, o: &BodyInertia) -> BodyInertia {
        let m = self.mass + o.mass;
        if m <= 0.0 {
            // massless parts may still carry rotational inertia
            let mut i = self.inertia_com;
            for r in 0..3 {
                for c in 0..3 {
                    i.0[r][c] += o.inertia_com.0[r][c];
                }
            }
            return BodyInertia {
                mass: 0.0,
                com: self.com,
                inertia_com: i,
            };
        }
        let com = (self.com.scale(self.mass) + o.com.scale(o.mass)).scale(1.0 / m);
        let shift = |b: &BodyInertia| -> Mat3<f64> {
            let d = b.com - com;
            let dd = d.dot(&d);
            let mut i = b.inertia_com;
            for r in 0..3 {
                for c in 0..3 {
                    let delta = if r == c { dd } else { 0.0 };
                    i.0[r][c] += b.mass * (delta - d.0[r] * d.0[c]);
                }
            }
            i
        };
        let (a, b) = (shift(self), shift(o));
        let mut i = a;
        for r in 0..3 {
            for c in 0..3 {
                i.0[r][c] += b.0[r][c];
            }
        }
        BodyInertia {
            mass: m,
            com,
            inertia_com: i,
        }
    }
    /// Re-expresses an inertia given in frame `b` in frame `a` (`pose` maps b to a).
    fn transformed(&self, pose: &Pose) -> BodyInertia {
        let r = pose.rot;
        let i = r.mul_mat(&self.inertia_com).mul_mat(&r.transpose());
        BodyInertia {
            mass: self.mass,
            com: pose.trans + r.mul_vec(&self.com),
            inertia_com: i,
        }
    }
}

fn inertia_warnings(link: &urdf_rs::Link) -> Option<String> {
    let i = &link.inertial.inertia;
    let m = [
        [i.ixx, i.ixy, i.ixz],
        [i.ixy, i.iyy, i.iyz],
        [i.ixz, i.iyz, i.izz],
    ];
    if link.inertial.mass.value < 0.0 {
        return Some(format!(
            "link \"{}\": negative mass {}",
            link.name, link.inertial.mass.value
        ));
    }
    // principal moments via the characteristic polynomial (closed form for symmetric 3x3)
    let ev = symmetric_eigenvalues(&m);
    let tol = 1e-12 * (1.0 + ev.iter().fold(0.0f64, |a, b| a.max(b.abs())));
    if ev.iter().any(|&e| e < -tol) {
        return Some(format!(
            "link \"{}\": inertia is not positive semi-definite (principal moments {:.3e}, {:.3e}, {:.3e})",
            link.name, ev[0], ev[1], ev[2]
        ));
    }
    let (a, b, c) = (ev[0], ev[1], ev[2]);
    if a + b < c - tol || a + c < b - tol || b + c < a - tol {
        return Some(format!(
            "link \"{}\": inertia violates the triangle inequality (principal moments {:.3e}, {:.3e}, {:.3e})",
            link.name, a, b, c
        ));
    }
    None
}

/// Eigenvalues of a symmetric 3x3 matrix, ascending (trigonometric method).
pub fn symmetric_eigenvalues(a: &[[f64; 3]; 3]) -> [f64; 3] {
    let p1 = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    let q = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
    if p1 <= 1e-30 * (1.0 + q * q) {
        let mut e = [a[0][0], a[1][1], a[2][2]];
        e.sort_by(|x, y| x.total_cmp(y));
        return e;
    }
    let p2 = (a[0][0] - q).powi(2) + (a[1][1] - q).powi(2) + (a[2][2] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let mut b = *a;
    for (i, row) in b.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (a[i][j] - if i == j { q } else { 0.0 }) / p;
        }
    }
    let det = b[0][0] * (b[1][1] * b[2][2] - b[1][2] * b[2][1])
        - b[0][1] * (b[1][0] * b[2][2] - b[1][2] * b[2][0])
        + b[0][2] * (b[1][0] * b[2][1] - b[1][1] * b[2][0]);
    let r = (det / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let e1 = q + 2.0 * p * phi.cos();
    let e3 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos();
    let e2 = 3.0 * q - e1 - e3;
    let mut e = [e1, e2, e3];
    e.sort_by(|x, y| x.total_cmp(y));
    e
}

fn joint_type_name(t: &urdf_rs::JointType) -> &'static str {
    use urdf_rs::JointType::*;
    match t {
        Revolute => "revolute",
        Continuous => "continuous",
        Prismatic => "prismatic",
        Fixed => "fixed",
        Floating => "floating",
        Planar => "planar",
        Spherical => "spherical",
    }
}

/// Loads `DIR/model.toml` and the URDF it names, validates and merges them.
pub fn load_model_dir(dir: &Path, opts: LoadOptions) -> Result<LoadedModel, LoadError> {
    let toml_path = dir.join("model.toml");
    let text = std::fs::read_to_string(&toml_path)
        .map_err(|e| err(&toml_path, LoadErrorKind::Io(e.to_string())))?;
    let mt: ModelToml =
        toml::from_str(&text).map_err(|e| err(&toml_path, LoadErrorKind::Toml(e.to_string())))?;
    let urdf_path = dir.join(&mt.urdf);
    let urdf_text = std::fs::read_to_string(&urdf_path)
        .map_err(|e| err(&urdf_path, LoadErrorKind::Io(e.to_string())))?;
    load_from_strings(dir, &toml_path, mt, &urdf_path, &urdf_text, opts)
}

fn load_from_strings(
    dir: &Path,
    toml_path: &Path,
    mt: ModelToml,
    urdf_path: &Path,
    urdf_text: &str,
    opts: LoadOptions,
) -> Result<LoadedModel, LoadError> {
    let robot = urdf_rs::read_from_string(urdf_text)
        .map_err(|e| err(urdf_path, LoadErrorKind::Urdf(e.to_string())))?;
    let mut warnings = Vec::new();
    let up = urdf_path;

    // names
    let mut link_index: HashMap<&str, usize> = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if link_index.insert(l.name.as_str(), i).is_some() {
            return Err(err(
                up,
                LoadErrorKind::DuplicateName {
                    element: "link",
                    name: l.name.clone(),
                },
            ));
        }
    }
    let mut joint_index: HashMap<&str, usize> = HashMap::new();
    for (i, j) in robot.joints.iter().enumerate() {
        if joint_index.insert(j.name.as_str(), i).is_some() {
            return Err(err(
                up,
                LoadErrorKind::DuplicateName {
                    element: "joint",
                    name: j.name.clone(),
                },
            ));
        }
    }
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    for (ji, j) in robot.joints.iter().enumerate() {
        let p = *link_index.get(j.parent.link.as_str()).ok_or_else(|| {
            err(
                up,
                LoadErrorKind::UnknownLink {
                    joint: j.name.clone(),
                    link: j.parent.link.clone(),
                },
            )
        })?;
        let c = *link_index.get(j.child.link.as_str()).ok_or_else(|| {
            err(
                up,
                LoadErrorKind::UnknownLink {
                    joint: j.name.clone(),
                    link: j.child.link.clone(),
                },
            )
        })?;
        if parent_joint[c].is_some() {
            return Err(err(
                up,
                LoadErrorKind::TwoParents {
                    link: j.child.link.clone(),
                },
            ));
        }
        parent_joint[c] = Some(ji);
        children[p].push(ji);
    }
    if robot.links.is_empty() {
        return Err(err(
            up,
            LoadErrorKind::NotATree("the URDF has no links".into()),
        ));
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&i| parent_joint[i].is_none())
        .collect();
    if roots.len() != 1 {
        let names: Vec<&str> = roots
            .iter()
            .map(|&i| robot.links[i].name.as_str())
            .collect();
        return Err(err(
            up,
            LoadErrorKind::NotATree(if roots.is_empty() {
                "every link has a parent joint (a cycle)".into()
            } else {
                format!("more than one root link: {}", names.join(", "))
            }),
        ));
    }
    let root = roots[0];

    // locked joints and mimics
    let mut locked: Vec<(String, f64)> = Vec::new();
    for (name, v) in &mt.locked {
        if !joint_index.contains_key(name.as_str()) {
            return Err(err(
                toml_path,
                LoadErrorKind::UnknownName {
                    context: "[locked]".into(),
                    name: name.clone(),
                },
            ));
        }
        if !v.is_finite() {
            return Err(err(
                toml_path,
                LoadErrorKind::BadValue(format!("[locked] {name}: value is not finite")),
            ));
        }
        locked.push((name.clone(), *v));
    }
    let mimics: Vec<String> = robot
        .joints
        .iter()
        .filter(|j| j.mimic.is_some() && !mt.locked.contains_key(&j.name))
        .map(|j| j.name.clone())
        .collect();
    if !mimics.is_empty() {
        return Err(err(up, LoadErrorKind::Mimic { joints: mimics }));
    }

    // depth-first walk
    let mut joints = Vec::new();
    let mut joint_info: Vec<JointInfo> = Vec::new();
    let mut body_inertia: Vec<BodyInertia> = Vec::new();
    let mut root_merged = Vec::new();
    // per link: (body, pose of link in body frame)
    let mut link_place: Vec<Option<(BodyRef, Pose)>> = vec![None; robot.links.len()];
    link_place[root] = Some((BodyRef::Root, Pose::identity()));
    let mut stack: Vec<usize> = children[root].iter().rev().copied().collect();
    let mut visited = 0usize;
    while let Some(ji) = stack.pop() {
        visited += 1;
        if visited > robot.joints.len() {
            return Err(err(
                up,
                LoadErrorKind::NotATree("a cycle among the joints".into()),
            ));
        }
        let j = &robot.joints[ji];
        let p = link_index[j.parent.link.as_str()];
        let c = link_index[j.child.link.as_str()];
        let (pbody, ppose) = link_place[p].ok_or_else(|| {
            err(
                up,
                LoadErrorKind::NotATree(format!(
                    "link \"{}\" is not reachable from the root",
                    j.parent.link
                )),
            )
        })?;
        let origin = Pose::from_urdf(&j.origin);
        let jt = &j.joint_type;
        let is_moving = matches!(
            jt,
            urdf_rs::JointType::Revolute
                | urdf_rs::JointType::Continuous
                | urdf_rs::JointType::Prismatic
        );
        if !is_moving && !matches!(jt, urdf_rs::JointType::Fixed) {
            return Err(err(
                up,
                LoadErrorKind::UnsupportedJoint {
                    joint: j.name.clone(),
                    joint_type: joint_type_name(jt).into(),
                },
            ));
        }
        let axis_raw = j.axis.xyz.0;
        let an =
            (axis_raw[0] * axis_raw[0] + axis_raw[1] * axis_raw[1] + axis_raw[2] * axis_raw[2])
                .sqrt();
        if is_moving && !(an > 1e-12 && an.is_finite()) {
            return Err(err(
                up,
                LoadErrorKind::ZeroAxis {
                    joint: j.name.clone(),
                },
            ));
        }
        let axis = Vec3([axis_raw[0] / an, axis_raw[1] / an, axis_raw[2] / an]);
        if is_moving && (an - 1.0).abs() > 1e-9 {
            let w = format!("joint \"{}\": axis {:?} normalized", j.name, axis_raw);
            if opts.strict {
                return Err(err(up, LoadErrorKind::Strict(w)));
            }
            warnings.push(w);
        }
        let kind = match jt {
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            _ => JointKind::Revolute,
        };
        let lock = mt.locked.get(&j.name).copied();
        if lock.is_some() && !is_moving {
            return Err(err(
                toml_path,
                LoadErrorKind::BadValue(format!(
                    "[locked] {}: joint is {}, only moving joints can be locked",
                    j.name,
                    joint_type_name(jt)
                )),
            ));
        }
        let o = [j.origin.xyz.0, j.origin.rpy.0, j.axis.xyz.0];
        if o.iter().flatten().any(|x| !x.is_finite()) {
            return Err(err(
                up,
                LoadErrorKind::BadValue(format!(
                    "joint \"{}\": origin or axis values are not finite",
                    j.name
                )),
            ));
        }
        let placement = ppose.then(&origin);
        if is_moving && lock.is_none() {
            let idx = joints.len();
            joints.push(Joint {
                parent: pbody,
                kind,
                rot_parent_joint: placement.rot,
                r_parent_joint: placement.trans,
                axis,
                mass: 0.0,
                com: Vec3::zero(),
                inertia_com: Mat3([[0.0; 3]; 3]),
            });
            let limits = match jt {
                urdf_rs::JointType::Continuous => None,
                _ => Some((j.limit.lower, j.limit.upper))
                    .filter(|(l, u)| u > l && l.is_finite() && u.is_finite()),
            };
            joint_info.push(JointInfo {
                name: j.name.clone(),
                urdf_type: joint_type_name(jt).into(),
                parent_link: j.parent.link.clone(),
                child_link: j.child.link.clone(),
                axis_urdf: axis_raw,
                limits,
                merged_links: Vec::new(),
            });
            body_inertia.push(BodyInertia::zero());
            link_place[c] = Some((BodyRef::Joint(idx), Pose::identity()));
        } else {
            // fixed or locked: the child link is rigidly part of the parent body
            let motion = match (lock, kind) {
                (Some(v), JointKind::Revolute) => Pose {
                    rot: Mat3::axis_angle(&axis, v.sin(), v.cos()),
                    trans: Vec3::zero(),
                },
                (Some(v), JointKind::Prismatic) => Pose {
                    rot: Mat3::identity(),
                    trans: axis.scale(v),
                },
                _ => Pose::identity(),
            };
            link_place[c] = Some((pbody, placement.then(&motion)));
            match pbody {
                BodyRef::Root => root_merged.push(j.child.link.clone()),
                BodyRef::Joint(b) => joint_info[b].merged_links.push(j.child.link.clone()),
            }
        }
        for &cj in children[c].iter().rev() {
            stack.push(cj);
        }
    }
    if visited != robot.joints.len() {
        return Err(err(
            up,
            LoadErrorKind::NotATree("some joints are not reachable from the root (a cycle)".into()),
        ));
    }

    // inertia lumping
    for (li, l) in robot.links.iter().enumerate() {
        let (i, o) = (&l.inertial.inertia, &l.inertial.origin);
        let v = [
            l.inertial.mass.value,
            i.ixx,
            i.iyy,
            i.izz,
            i.ixy,
            i.ixz,
            i.iyz,
        ];
        if v.iter()
            .chain(&o.xyz.0)
            .chain(&o.rpy.0)
            .any(|x| !x.is_finite())
        {
            return Err(err(
                up,
                LoadErrorKind::BadValue(format!(
                    "link \"{}\": inertial values are not finite",
                    l.name
                )),
            ));
        }
        if l.inertial.mass.value < 0.0 {
            return Err(err(
                up,
                LoadErrorKind::BadValue(format!(
                    "link \"{}\": negative mass {}",
                    l.name, l.inertial.mass.value
                )),
            ));
        }
        if let Some(w) = inertia_warnings(l) {
            if opts.strict {
                return Err(err(up, LoadErrorKind::Strict(w)));
            }
            warnings.push(w);
        }
        let (body, pose) = link_place[li].ok_or_else(|| {
            err(
                up,
                LoadErrorKind::NotATree(format!(
                    "link \"{}\" is not connected to the root",
                    l.name
                )),
            )
        })?;
        if let BodyRef::Joint(b) = body {
            let i = &l.inertial.inertia;
            let bi = BodyInertia {
                mass: l.inertial.mass.value,
                com: Vec3::zero(),
                inertia_com: Mat3([
                    [i.ixx, i.ixy, i.ixz],
                    [i.ixy, i.iyy, i.iyz],
                    [i.ixz, i.iyz, i.izz],
                ]),
            };
            let in_body = bi.transformed(&pose.then(&Pose::from_urdf(&l.inertial.origin)));
            body_inertia[b] = body_inertia[b].add(&in_body);
        }
    }
    for (j, bi) in joints.iter_mut().zip(&body_inertia) {
        j.mass = bi.mass;
        j.com = bi.com;
        j.inertia_com = bi.inertia_com;
    }

    // sensors
    let find_link = |context: String, name: &str| -> Result<(BodyRef, Pose, String), LoadError> {
        let li = *link_index.get(name).ok_or_else(|| {
            err(
                toml_path,
                LoadErrorKind::UnknownName {
                    context,
                    name: name.to_string(),
                },
            )
        })?;
        let (b, p) = link_place[li].expect("every link placed");
        let body_link = match b {
            BodyRef::Root => robot.links[root].name.clone(),
            BodyRef::Joint(k) => joint_info[k].child_link.clone(),
        };
        Ok((b, p, body_link))
    };
    let mut names_seen: HashMap<String, ()> = HashMap::new();
    let mut imus = Vec::new();
    let mut imu_info = Vec::new();
    for s in &mt.imu {
        if names_seen.insert(s.name.clone(), ()).is_some() {
            return Err(err(
                toml_path,
                LoadErrorKind::DuplicateName {
                    element: "sensor",
                    name: s.name.clone(),
                },
            ));
        }
        let (body, pose, body_link) = find_link(format!("imu \"{}\"", s.name), &s.link)?;
        let xyz = vec3(toml_path, &format!("imu \"{}\" xyz", s.name), &s.xyz)?;
        let rot = match (&s.rotation, &s.rpy) {
            (Some(_), Some(_)) => {
                return Err(err(
                    toml_path,
                    LoadErrorKind::BadValue(format!(
                        "imu \"{}\": give either rotation or rpy, not both",
                        s.name
                    )),
                ))
            }
            (Some(r), None) => {
                if r.len() != 3 || r.iter().any(|row| row.len() != 3) {
                    return Err(err(
                        toml_path,
                        LoadErrorKind::BadRotation {
                            sensor: s.name.clone(),
                            detail: "expected 3 rows of 3 numbers".into(),
                        },
                    ));
                }
                let m = Mat3([
                    [r[0][0], r[0][1], r[0][2]],
                    [r[1][0], r[1][1], r[1][2]],
                    [r[2][0], r[2][1], r[2][2]],
                ]);
                check_rotation(toml_path, &s.name, &m)?;
                m
            }
            (None, Some(rpy)) => {
                let v = vec3(toml_path, &format!("imu \"{}\" rpy", s.name), rpy)?;
                Mat3::from_rpy(v[0], v[1], v[2])
            }
            (None, None) => Mat3::identity(),
        };
        imus.push(ImuMount {
            body,
            r_link_sensor: pose.trans + pose.rot.mul_vec(&Vec3(xyz)),
            rot_link_sensor: pose.rot.mul_mat(&rot),
        });
        let rotation_std = match s.rotation_std_deg {
            Some(v) if !(v.is_finite() && v > 0.0) => {
                return Err(err(
                    toml_path,
                    LoadErrorKind::BadValue(format!(
                    "imu \"{}\": rotation_std_deg must be a positive number of degrees, got {v}",
                    s.name
                )),
                ))
            }
            v => v.map(f64::to_radians),
        };
        imu_info.push(SensorInfo {
            name: s.name.clone(),
            link: s.link.clone(),
            body_link,
            rotation_std,
        });
    }
    let mut markers = Vec::new();
    let mut marker_info = Vec::new();
    for s in &mt.marker {
        if names_seen.insert(s.name.clone(), ()).is_some() {
            return Err(err(
                toml_path,
                LoadErrorKind::DuplicateName {
                    element: "sensor",
                    name: s.name.clone(),
                },
            ));
        }
        let (body, pose, body_link) = find_link(format!("marker \"{}\"", s.name), &s.link)?;
        let xyz = vec3(toml_path, &format!("marker \"{}\" xyz", s.name), &s.xyz)?;
        markers.push(MarkerMount {
            body,
            r_link_marker: pose.trans + pose.rot.mul_vec(&Vec3(xyz)),
        });
        marker_info.push(SensorInfo {
            name: s.name.clone(),
            link: s.link.clone(),
            body_link,
            rotation_std: None,
        });
    }
    let gravity = match &mt.gravity {
        Some(g) => vec3(toml_path, "gravity", g)?,
        None => {
            let w = "model.toml has no gravity; using [0, 0, -9.81]".to_string();
            if opts.strict {
                return Err(err(toml_path, LoadErrorKind::Strict(w)));
            }
            warnings.push(w);
            [0.0, 0.0, -9.81]
        }
    };

    let model = LoadedModel {
        name: robot.name.clone(),
        dir: dir.to_path_buf(),
        urdf_path: urdf_path.to_path_buf(),
        root_link: robot.links[root].name.clone(),
        joint_info,
        root_merged_links: root_merged,
        locked,
        joints,
        imu_info,
        imus,
        marker_info,
        markers,
        gravity,
        warnings,
    };
    check_degenerate(&model, up)?;
    Ok(model)
}

fn check_rotation(file: &Path, sensor: &str, m: &Mat3<f64>) -> Result<(), LoadError> {
    if m.0.iter().flatten().any(|x| !x.is_finite()) {
        return Err(err(
            file,
            LoadErrorKind::BadRotation {
                sensor: sensor.into(),
                detail: "entries are not finite".into(),
            },
        ));
    }
    let p = m.transpose().mul_mat(m);
    let mut dev = 0.0f64;
    for i in 0..3 {
        for j in 0..3 {
            let e = p.0[i][j] - if i == j { 1.0 } else { 0.0 };
            dev = dev.max(e.abs());
        }
    }
    let r = &m.0;
    let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
    if dev >= 1e-6 || !dev.is_finite() {
        return Err(err(
            file,
            LoadErrorKind::BadRotation {
                sensor: sensor.into(),
                detail: format!("R^T R deviates from I by {dev:.2e}"),
            },
        ));
    }
    if det < 0.0 {
        return Err(err(
            file,
            LoadErrorKind::BadRotation {
                sensor: sensor.into(),
                detail: "determinant is -1 (a reflection)".into(),
            },
        ));
    }
    Ok(())
}

/// Rejects models whose mass matrix is singular, at a few configurations.
fn check_degenerate(model: &LoadedModel, file: &Path) -> Result<(), LoadError> {
    let n = model.dof();
    if n == 0 {
        return Ok(());
    }
    let mut rt = crate::runtime::HostModel::<f64>::from_loaded(model);
    let mut mm = vec![0.0; n * n];
    for s in 0..3 {
        let q: Vec<f64> = (0..n)
            .map(|i| 0.37 * s as f64 * (1.0 + i as f64).sin())
            .collect();
        if let Err(e) = dynamocap_estimator::DynamicsModel::mass_matrix(&mut rt, &q, &mut mm) {
            return Err(err(
                file,
                LoadErrorKind::BadValue(format!("mass matrix: {e}")),
            ));
        }
        // scale-aware check: a pivot tiny relative to the diagonal means no inertia about that axis
        let dmax = (0..n).map(|i| mm[i * n + i].abs()).fold(0.0f64, f64::max);
        let mut a = mm.clone();
        let tol_ok = dmax > 0.0;
        let res = dynamocap_estimator::linalg::cholesky_in_place(&mut a, n);
        let bad = match res {
            Err(dynamocap_estimator::linalg::FactorError::NotPositiveDefinite { pivot }) => {
                Some(pivot)
            }
            Err(_) => Some(0),
            Ok(()) => (0..n).find(|&i| !tol_ok || a[i * n + i] * a[i * n + i] < 1e-12 * dmax),
        };
        if let Some(p) = bad {
            return Err(err(
                file,
                LoadErrorKind::Degenerate {
                    joint: model.joint_info[p].name.clone(),
                },
            ));
        }
    }
    Ok(())
}

/// Loads a model from in-memory strings (for tests and tools): `toml_text` with its `urdf`
/// key ignored, `urdf_text` the URDF. `dir` is used in messages only.
pub fn load_from_text(
    dir: &Path,
    toml_text: &str,
    urdf_text: &str,
    opts: LoadOptions,
) -> Result<LoadedModel, LoadError> {
    let toml_path = dir.join("model.toml");
    let mt: ModelToml = toml::from_str(toml_text)
        .map_err(|e| err(&toml_path, LoadErrorKind::Toml(e.to_string())))?;
    let urdf_path = dir.join(&mt.urdf);
    load_from_strings(dir, &toml_path, mt, &urdf_path, urdf_text, opts)
}

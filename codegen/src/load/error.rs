//! Why a model directory does not load, and the helpers that build those errors.

use std::fmt;
use std::path::{Path, PathBuf};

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
    /// A problem in an OpenSim `.osim` file, at one element.
    Osim {
        /// The element, as `<PinJoint name="j1">`.
        element: String,
        /// Its line in the file (1-based).
        line: u32,
        /// What is wrong and what to do.
        detail: String,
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
            Osim { element, line, detail } => write!(f, "{element} (line {line}): {detail}"),
            Strict(w) => write!(f, "{w} (error because of --strict)"),
        }
    }
}

impl std::error::Error for LoadError {}

/// The error `kind` in `file`.
pub(super) fn err(file: &Path, kind: LoadErrorKind) -> LoadError {
    LoadError {
        file: file.to_path_buf(),
        kind,
    }
}

/// Three finite numbers `what` from `v`, or a [`LoadErrorKind::BadValue`].
pub(super) fn vec3(file: &Path, what: &str, v: &[f64]) -> Result<[f64; 3], LoadError> {
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        return Err(err(
            file,
            LoadErrorKind::BadValue(format!("{what}: expected 3 finite numbers, got {v:?}")),
        ));
    }
    Ok([v[0], v[1], v[2]])
}

/// Records the warning `w`, or fails with it under `--strict` ([`LoadErrorKind::Strict`]).
pub(super) fn warn(
    strict: bool,
    file: &Path,
    w: String,
    warnings: &mut Vec<String>,
) -> Result<(), LoadError> {
    if strict {
        return Err(err(file, LoadErrorKind::Strict(w)));
    }
    warnings.push(w);
    Ok(())
}

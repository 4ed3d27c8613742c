//! The multibody model description the algorithms run on: a fixed-base kinematic tree
//! of 1-DoF joints with their bodies' inertia, and the sensors attached to the bodies.
//!
//! Storage is borrowed slices, so the same description serves const-sized arrays on the
//! MCU and vectors of any length loaded at run time on the host. Fixed joints are already
//! merged (the `codegen` crate does that and all validation): every joint here moves.

use crate::scalar::Real;
use crate::spatial::{Mat3, Vec3};

/// The kind of a moving joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum JointKind {
    /// Rotation about the axis (URDF `revolute` and `continuous`).
    Revolute,
    /// Translation along the axis (URDF `prismatic`).
    Prismatic,
}

/// Where a sensor or joint hangs: the fixed root body, or the body moved by joint `i`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum BodyRef {
    /// The root link (the world frame).
    Root,
    /// The child body of joint `i` (tool joint order).
    Joint(usize),
}

/// One moving joint and the (merged) body it moves.
///
/// The child body's frame is the joint frame after the joint motion:
/// `T_parent_child(q) = T_parent_joint * T_joint(q)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint<R> {
    /// The body this joint is attached to.
    pub parent: BodyRef,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// `R_parent_joint`: rotation of the joint frame in the parent body frame (URDF origin rpy).
    pub rot_parent_joint: Mat3<R>,
    /// `r_parent_joint`: joint frame origin in the parent body frame, m.
    pub r_parent_joint: Vec3<R>,
    /// Unit joint axis in the joint (= child) frame.
    pub axis: Vec3<R>,
    /// Mass of the child body (with everything rigidly merged into it), kg.
    pub mass: R,
    /// Centre of mass in the child frame, m.
    pub com: Vec3<R>,
    /// Rotational inertia about the centre of mass, in child-frame axes, kg m^2 (symmetric).
    pub inertia_com: Mat3<R>,
}

/// An IMU rigidly attached to a body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuMount<R> {
    /// The body that carries the IMU.
    pub body: BodyRef,
    /// `r_link_sensor`: sensor origin in the body frame, m.
    pub r_link_sensor: Vec3<R>,
    /// `R_link_sensor`: maps sensor coordinates to body coordinates.
    pub rot_link_sensor: Mat3<R>,
}

/// An optical marker rigidly attached to a body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkerMount<R> {
    /// The body that carries the marker.
    pub body: BodyRef,
    /// `r_link_marker`: marker position in the body frame, m.
    pub r_link_marker: Vec3<R>,
}

impl Joint<f64> {
    /// This joint in scalar `R` (every number through [`Real::from_f64`]): the f64
    /// description a loader produces, for the algorithms in `f32` or `f64`.
    pub fn cast<R: Real>(&self) -> Joint<R> {
        Joint {
            parent: self.parent,
            kind: self.kind,
            rot_parent_joint: self.rot_parent_joint.cast(),
            r_parent_joint: self.r_parent_joint.cast(),
            axis: self.axis.cast(),
            mass: R::from_f64(self.mass),
            com: self.com.cast(),
            inertia_com: self.inertia_com.cast(),
        }
    }
}

impl ImuMount<f64> {
    /// This mount in scalar `R`.
    pub fn cast<R: Real>(&self) -> ImuMount<R> {
        ImuMount {
            body: self.body,
            r_link_sensor: self.r_link_sensor.cast(),
            rot_link_sensor: self.rot_link_sensor.cast(),
        }
    }
}

impl MarkerMount<f64> {
    /// This mount in scalar `R`.
    pub fn cast<R: Real>(&self) -> MarkerMount<R> {
        MarkerMount {
            body: self.body,
            r_link_marker: self.r_link_marker.cast(),
        }
    }
}

/// A complete model: joints in tool order (depth-first from the root, so a joint's parent
/// body always precedes it), sensors, and gravity in the world (root) frame.
#[derive(Clone, Copy, Debug)]
pub struct Multibody<'a, R> {
    /// Moving joints, depth-first order.
    pub joints: &'a [Joint<R>],
    /// IMUs in model.toml order.
    pub imus: &'a [ImuMount<R>],
    /// Markers in model.toml order.
    pub markers: &'a [MarkerMount<R>],
    /// Gravity in the world frame, m/s^2.
    pub gravity: Vec3<R>,
}

impl<R: Real> Multibody<'_, R> {
    /// Number of degrees of freedom.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }
    /// Length of the stacked sensor vector: per IMU gyro (3) then accelerometer (3), then
    /// per marker its world position (3).
    pub fn sensor_len(&self) -> usize {
        6 * self.imus.len() + 3 * self.markers.len()
    }
    /// Checks the structural invariants the algorithms rely on (parents precede children,
    /// body references in range, finite numbers). Returns the first violation.
    pub fn check(&self) -> Result<(), ModelError> {
        let n = self.joints.len();
        let in_range = |b: BodyRef, limit: usize| match b {
            BodyRef::Root => true,
            BodyRef::Joint(i) => i < limit,
        };
        for (i, j) in self.joints.iter().enumerate() {
            if !in_range(j.parent, i) {
                return Err(ModelError::ParentOrder { joint: i });
            }
            let norm = j.axis.norm().to_f64();
            if !(norm - 1.0).abs().lt(&1e-6) {
                return Err(ModelError::AxisNotUnit { joint: i });
            }
            if !(j.mass.is_finite() && j.mass >= R::from_f64(0.0)) {
                return Err(ModelError::BadMass { joint: i });
            }
        }
        for (k, s) in self.imus.iter().enumerate() {
            if !in_range(s.body, n) {
                return Err(ModelError::SensorBody { sensor: k });
            }
        }
        for (k, s) in self.markers.iter().enumerate() {
            if !in_range(s.body, n) {
                return Err(ModelError::SensorBody {
                    sensor: self.imus.len() + k,
                });
            }
        }
        Ok(())
    }
}

/// A structural problem found by [`Multibody::check`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ModelError {
    /// A joint's parent body does not precede it.
    ParentOrder {
        /// Joint index.
        joint: usize,
    },
    /// A joint axis is not of unit length.
    AxisNotUnit {
        /// Joint index.
        joint: usize,
    },
    /// A negative or non-finite mass.
    BadMass {
        /// Joint index.
        joint: usize,
    },
    /// A sensor refers to a body that does not exist (IMUs first, then markers).
    SensorBody {
        /// Sensor index.
        sensor: usize,
    },
}

impl core::fmt::Display for ModelError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ModelError::ParentOrder { joint } => {
                write!(f, "joint {joint}: parent body does not precede it")
            }
            ModelError::AxisNotUnit { joint } => {
                write!(f, "joint {joint}: axis is not a unit vector")
            }
            ModelError::BadMass { joint } => {
                write!(f, "joint {joint}: mass is negative or not finite")
            }
            ModelError::SensorBody { sensor } => {
                write!(f, "sensor {sensor}: body index out of range")
            }
        }
    }
}

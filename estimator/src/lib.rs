//! dynamocap estimator: `no_std`, heap-free multibody dynamics with exact derivatives,
//! IMU/marker sensor models, and an iterated extended Kalman filter over the state
//! `x = [q, qd, tau]`.
//!
//! Layout (after Pinocchio's model/data split): [`model`] holds the immutable description,
//! [`dynamics`] the algorithms and the [`dynamics::DynamicsModel`] interface, [`linalg`]
//! the small dense kernels.
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod dynamics;
pub mod filter;
pub mod linalg;
pub mod model;
pub mod scalar;
pub mod spatial;

pub use dynamics::{Derivatives, DynamicsError, DynamicsModel, GenericModel, GenericScratch};
pub use filter::{FilterConfig, FilterDims, Iekf, Measurements, StepDiagnostics};
pub use model::{BodyRef, ImuMount, Joint, JointKind, MarkerMount, Multibody};
pub use scalar::{Dual, Real, Scalar};
pub use spatial::{Mat3, Vec3};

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
// Index loops mirror the matrix algebra they implement (row/column subscripts), and the
// negated comparisons are deliberate: `!(x > tol)` is also true for NaN, which is the point.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod dynamics;
pub mod filter;
pub mod linalg;
pub mod model;
pub mod scalar;
pub mod smoother;
pub mod spatial;
pub mod testing;

pub use dynamics::{Derivatives, DynamicsError, DynamicsModel, GenericModel, GenericScratch};
pub use filter::{BlockStatus, FilterConfig, FilterDims, Iekf, Measurements, StepDiagnostics};
pub use model::{BodyRef, ImuMount, Joint, JointKind, MarkerMount, Multibody};
pub use scalar::{Dual, Real, Scalar};
pub use spatial::{Mat3, Vec3};

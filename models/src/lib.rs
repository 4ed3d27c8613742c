//! The project's own models, with dynamics code generated at build time from
//! `models/<name>/model.urdf` + `model.toml` by `dynamocap-codegen` (see `build.rs`).
//!
//! Each module holds a unit struct implementing
//! [`DynamicsModel`](dynamocap_estimator::DynamicsModel) for `f32` and `f64`, plus the
//! joint, link and sensor names of the URDF:
//! - [`pendulum3::Pendulum3`]: a triple pendulum, 3 DoF, 4 IMUs, 8 markers;
//! - [`arm6::Arm6`]: a 6-DoF arm, one IMU per moving link, one marker on the tool.
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

include!(concat!(env!("OUT_DIR"), "/pendulum3.rs"));
include!(concat!(env!("OUT_DIR"), "/arm6.rs"));

/// The model directories shipped with this crate (`models/<name>`), for host tools that
/// want the run-time description of the same model.
pub const MODEL_DIRS: [&str; 2] = ["pendulum3", "arm6"];

/// Models generated from the read-only `../shared` reference data (feature
/// `shared-reference`, only when `../shared` was present at build time).
#[cfg(shared_kuka)]
pub mod shared {
    include!(concat!(env!("OUT_DIR"), "/kuka_iiwa7.rs"));
}

/// Expands its input only when [`shared`] holds the generated KUKA iiwa model (feature
/// `shared-reference` and `../shared` present at build time).
#[cfg(shared_kuka)]
#[macro_export]
macro_rules! if_shared_kuka {
    ($($t:tt)*) => { $($t)* };
}

/// Expands its input only when `shared` holds the generated KUKA iiwa model (feature
/// `shared-reference` and `../shared` present at build time).
#[cfg(not(shared_kuka))]
#[macro_export]
macro_rules! if_shared_kuka {
    ($($t:tt)*) => {};
}

//! Firmware library of the dynamocap IMU hub.
//!
//! Board-agnostic: everything here is written against the embedded-hal 1.0 traits and
//! builds (and is unit-tested) on the host. The pieces:
//!
//! * [`drivers`]: thin register drivers for the ICM-42688-P (SPI) and the LSM6DSOX (I2C),
//!   both behind the common [`imu::Imu`] trait;
//! * [`hub`]: samples several IMUs together, timestamps, calibrates, flags saturation and
//!   keeps going when a sensor drops out;
//! * [`queue`]: the fixed-capacity sample queue between the sampler and the filter;
//! * [`link`]: framed estimate messages to the host (postcard + CRC-32 + COBS);
//! * [`sim`]: a simulated ICM-42688-P that answers the register protocol from recorded
//!   data (used by the QEMU replay binary and by tests);
//! * `replay_config` (feature `replay`): the filter configuration and initial state generated
//!   at build time;
//! * `replay_step` (feature `replay`): the per-sample-set estimator step (the IEKF over
//!   the model generated at build time) used by the binaries;
//! * `replay` (feature `replay`): the replay loop (simulated parts -> drivers -> hub -> queue -> estimator
//!   -> link) shared by the QEMU binary and the host test;
//! * `rt` (target only): QEMU exit codes, icount markers, stack painting.
#![cfg_attr(not(test), no_std)]
#![warn(missing_docs)]
#![deny(unsafe_code)]

pub mod drivers;
pub mod hub;
pub mod imu;
pub mod link;
pub mod queue;
#[cfg(feature = "replay")]
pub mod replay;
#[cfg(feature = "replay")]
pub mod replay_config;
#[cfg(feature = "replay")]
pub mod replay_step;
pub mod sim;

#[cfg(target_os = "none")]
#[allow(unsafe_code)]
pub mod rt;

pub use imu::{BusErrorKind, FullScale, Imu, ImuError, ImuSample};

//! dynamocap host library: everything the `dynamocap` command line does, without the command
//! line. The filter configuration, the filter's setup from a model, a configuration and a
//! trial, the run pipeline and the smoother, calibration of the IMU registration, noise
//! tuning, simulation, trial and estimates input/output, OpenSim export and scoring.
//!
//! No argument parsing and no terminal output live here: the `dynamocap` binary
//! (`host-sim/src`) parses arguments, formats results and draws plots on top of this crate's
//! [`workflow`]s, and prints the warnings and progress they hand to an [`observer::Observer`].
#![warn(missing_docs)]
// Index loops mirror the per-axis / per-joint algebra they implement.
#![allow(clippy::needless_range_loop)]

/// A message error type: `$name(pub String)`, shown as the message, a `std::error::Error`.
macro_rules! message_error {
    ($(#[$meta:meta])* $name:ident) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq)]
        pub struct $name(pub String);

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(&self.0)
            }
        }

        impl std::error::Error for $name {}
    };
}

pub mod bounds;
pub mod calibrate;
pub mod config;
pub mod error;
pub mod evaluate;
pub mod faults;
pub(crate) mod held_out;
pub mod human;
pub mod init;
pub mod inputs;
pub mod io;
pub mod jobs;
pub mod limits;
pub mod observer;
pub mod pipeline;
pub mod reference_numbers;
pub mod registration;
pub mod report;
pub mod score;
pub mod setup;
pub mod shipped;
pub mod simulate;
pub(crate) mod smoother;
pub mod testing;
pub mod torque_floor;
pub mod tune;
pub mod workflow;

//! dynamocap host library: trial input/output, the filter configuration, the run
//! pipeline, scoring, plots and the command-line front end.
#![warn(missing_docs)]
// Index loops mirror the per-axis / per-joint algebra they implement.
#![allow(clippy::needless_range_loop)]

pub mod calibrate;
pub mod cli;
pub use dynamocap_codegen::config;
pub mod init;
pub mod io;
pub mod jobs;
pub mod pipeline;
pub mod plot;
pub mod reference_numbers;
pub mod simulate;
pub mod tune;

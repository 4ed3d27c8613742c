//! File formats of the host tools.
//!
//! - [`trial`]: the trial CSV of `../shared/data/README.md` (IMU readings, markers, ground truth,
//!   flags), read by name, with per-column NaN counts and strict, located errors; plus a writer of
//!   the same format (simulators use it).
//! - [`estimates`]: the per-sample estimates CSV written by `dynamocap run` (joint angles,
//!   velocities, torques, their standard deviations, and diagnostics columns).
//! - [`columns`]: the names of a trial's columns (`<entity>.<field>`), defined once, and the
//!   borrowed blocks that [`Trial`]'s typed accessors return.
//! - [`staged`], [`guard`]: outputs written all or none, never over one of the command's inputs
//!   nor twice.
//! - [`truth`]: a trial's joint ground truth as plots draw it.
//! - [`opensim`]: OpenSim `.mot` (joint angles, degrees) and `.sto` (joint moments) writer and
//!   reader.
//!
//! All readers and writers in this module report failures as a [`TrialError`]: an error value
//! (never a panic) that names the file, the 1-based line and column where the problem is, and has a
//! machine-readable [`ErrorKind`] for tests and callers. Its `Display` is
//! `path:line:col: message` (parts that are unknown are left out, e.g. `path: message`).
//!
//! The CSV dialect shared by trials and estimates: one header row of unique, non-empty column
//! names; comma separated; one row per sample; every row has exactly as many cells as the header;
//! cells are decimal floating point numbers as accepted by Rust's `f64::from_str` (which is an
//! Eisel-Lemire/fast-float style parser, fast enough that no parsing crate is needed: see
//! the `trial_read` benchmark, `cargo bench -p dynamocap-host --bench trial_read`), or `NaN`/`nan`/an empty cell for a missing value.
//! Surrounding ASCII whitespace, a UTF-8 byte order mark, `\r\n` line ends and blank lines are
//! tolerated.

pub mod columns;
mod csv;
mod error;
pub mod estimates;
pub mod estimates_writer;
pub mod guard;
pub mod opensim;
pub mod staged;
pub mod trial;
pub mod truth;

pub use columns::{
    column_name, BlockField, ImuField, JointField, MarkerField, MissingColumn, FREE_SWING_FLAG,
    TRUE_TIME_COLUMN,
};
pub use csv::{CSV_LIMIT, CSV_LINE_LIMIT};
pub use error::{ErrorKind, TrialError};
pub use estimates::EstimatesTable;
pub use estimates_writer::EstimatesWriter;
pub use opensim::OpenSimTable;
pub use trial::{ImuColumns, JointTruth, MarkerColumns, TimeProblem, TimeProblemKind, Trial};

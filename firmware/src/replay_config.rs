//! The build-time filter configuration and initial state (`OUT_DIR/replay_config.rs`,
//! written by `build.rs` from the host library's filter setup): `DIMS`, `X0`, `IMU_NOISE`, `JOINT_LIMITS`,
//! the measurement switches and `filter_config()`. The generated code names the estimator's
//! types by their paths and [`ZeroTorque`] from here, so it needs nothing from the modules
//! that use it.

/// When the zero-torque pseudo-measurements apply (from the configuration's
/// `measurements.zero_torque`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ZeroTorque {
    /// Never.
    Never,
    /// At every sample.
    Always,
    /// Within `[from, to]` seconds of the trial.
    Window(f64, f64),
}

include!(concat!(env!("OUT_DIR"), "/replay_config.rs"));

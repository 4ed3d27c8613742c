//! Why a simulation could not be made.

use std::fmt;

use dynamocap_estimator::DynamicsError;

use super::options::{suggested_sim_rate, MAX_SAMPLES};
use crate::io::TrialError;

/// Why a simulation could not be made.
#[derive(Debug, Clone)]
pub enum SimError {
    /// An option is out of range: its flag name and why.
    InvalidOption {
        /// Flag name without dashes' prefix (e.g. `duration`).
        name: &'static str,
        /// What is wrong.
        detail: String,
    },
    /// The integration rate is not an integer multiple of the output rate.
    SimRateNotMultiple {
        /// Output rate, Hz.
        rate: f64,
        /// Integration rate, Hz.
        sim_rate: f64,
    },
    /// The model has no IMU to simulate.
    NoImus {
        /// Model name.
        model: String,
    },
    /// The model has no moving joint.
    NoJoints {
        /// Model name.
        model: String,
    },
    /// The release pose has the wrong length, is not finite or is outside a joint's limits.
    ReleasePose(String),
    /// More samples than [`MAX_SAMPLES`].
    TooManySamples {
        /// Samples requested.
        samples: f64,
    },
    /// A dynamics evaluation failed at time `t`.
    Dynamics {
        /// Simulation time, s.
        t: f64,
        /// The failure.
        error: DynamicsError,
    },
    /// The integrated state became non-finite (unstable motion or step too large).
    Diverged {
        /// Simulation time, s.
        t: f64,
        /// Joint whose state is not finite.
        joint: String,
    },
    /// Building the trial table failed (should not happen; names come from a validated model).
    Trial(TrialError),
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::InvalidOption { name, detail } => write!(f, "--{name}: {detail}"),
            SimError::SimRateNotMultiple { rate, sim_rate } => write!(
                f,
                "--sim-rate {sim_rate} Hz is not an integer multiple of --rate {rate} Hz \
                 (the IMU samples must fall on integration steps; e.g. --sim-rate {})",
                suggested_sim_rate(*rate)
            ),
            SimError::NoImus { model } => write!(
                f,
                "model \"{model}\" has no IMU ([[imu]] in model.toml): nothing to simulate"
            ),
            SimError::NoJoints { model } => {
                write!(
                    f,
                    "model \"{model}\" has no moving joint: nothing to simulate"
                )
            }
            SimError::ReleasePose(d) => write!(f, "--release-pose: {d}"),
            SimError::TooManySamples { samples } => write!(
                f,
                "--duration x --rate gives {samples:.0} samples, more than the limit {MAX_SAMPLES}"
            ),
            SimError::Dynamics { t, error } => {
                write!(f, "dynamics evaluation failed at t = {t} s: {error}")
            }
            SimError::Diverged { t, joint } => write!(
                f,
                "the simulation diverged at t = {t} s (joint \"{joint}\" not finite); \
                 lower --track-bandwidth or raise --sim-rate"
            ),
            SimError::Trial(e) => write!(f, "building the trial: {e}"),
        }
    }
}

impl std::error::Error for SimError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SimError::Trial(e) => Some(e),
            _ => None,
        }
    }
}

/// Maps a dynamics failure at time `t` to [`SimError::Dynamics`].
pub(crate) fn dyn_err(t: f64) -> impl Fn(DynamicsError) -> SimError {
    move |error| SimError::Dynamics { t, error }
}

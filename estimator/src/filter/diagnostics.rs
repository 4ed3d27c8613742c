//! What a step reports: health flags, per-step diagnostics, lifetime counters, block
//! status and the construction/stepping errors.

/// Health flags of a step (bit set).
pub mod health {
    /// The prior covariance needed a diagonal boost to factor.
    pub const PRIOR_REPAIRED: u16 = 1 << 0;
    /// The information matrix failed to factor; the update was abandoned (prior kept).
    pub const UPDATE_FAILED: u16 = 1 << 1;
    /// The dynamics failed (singular mass matrix or non-finite state); prediction held.
    pub const DYNAMICS_FAILED: u16 = 1 << 2;
    /// The timestamp did not increase; no prediction was made.
    pub const TIME_NOT_INCREASING: u16 = 1 << 3;
    /// The interval exceeded `max_substeps * max_substep`.
    pub const LONG_GAP: u16 = 1 << 4;
    /// The state went non-finite and was restored from the prior.
    pub const STATE_RESTORED: u16 = 1 << 5;
    /// The line search could not decrease the cost; the last good iterate was kept.
    pub const LINE_SEARCH_STALLED: u16 = 1 << 6;
    /// At least one block was rejected by the gate.
    pub const BLOCK_REJECTED: u16 = 1 << 7;
    /// The motion is lost ([`crate::filter::MonitorConfig`]): a blackout or a gap longer
    /// than `monitor.hold`, or a divergence; the motion states are held with raised
    /// standard deviations until measurements re-acquire them.
    pub const MOTION_LOST: u16 = 1 << 8;
    /// This step's measurements re-acquired the lost motion (a reset of the pose).
    pub const REACQUIRED: u16 = 1 << 9;
    /// The health monitor found the state or covariance implausible (non-finite, a speed
    /// or angle out of bounds, most IMU blocks rejected over its window); the motion was
    /// lost and is re-acquired from the next measurements.
    pub const DIVERGED: u16 = 1 << 10;
    /// At least one sensor block was skipped as stuck or dead.
    pub const SENSOR_STUCK: u16 = 1 << 11;
    /// The sample interval was longer than `monitor.hold`: not integrated (with
    /// [`MOTION_LOST`]).
    pub const TIME_GAP: u16 = 1 << 12;
    /// A stuck or dead accelerometer leaves some joint angles undetermined: no other
    /// accelerometer's gravity direction gives them ([`crate::filter::Iekf::angle_undetermined`]);
    /// their reported standard deviation is at least `monitor.lost_q_std`.
    pub const ANGLE_UNDETERMINED: u16 = 1 << 13;
}

/// What happened in one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepDiagnostics<R> {
    /// Gauss-Newton iterations used.
    pub iterations: u8,
    /// Cost `J` at the prior.
    pub cost_before: R,
    /// Cost `J` at the posterior.
    pub cost_after: R,
    /// Blocks used in the update.
    pub blocks_used: u16,
    /// Blocks skipped (absent, NaN, saturated).
    pub blocks_skipped: u16,
    /// Blocks rejected by the gate.
    pub blocks_rejected: u16,
    /// Blocks skipped as stuck or dead (also counted in `blocks_skipped`).
    pub blocks_stuck: u16,
    /// Health flags ([`health`]).
    pub health: u16,
    /// The interval integrated, s.
    pub dt: R,
}

/// Totals over the filter's life.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FilterCounters {
    /// Steps taken.
    pub steps: u64,
    /// Blocks skipped.
    pub skipped_blocks: u64,
    /// Blocks rejected by the gate.
    pub rejected_blocks: u64,
    /// Steps whose time did not increase.
    pub time_anomalies: u64,
    /// Steps with any recovery flag (repaired prior, failed update, failed dynamics, restored state).
    pub recoveries: u64,
    /// Sample intervals longer than `monitor.hold` (not integrated).
    pub time_gaps: u64,
    /// Steps in which some joint angle was undetermined ([`health::ANGLE_UNDETERMINED`]).
    pub undetermined_steps: u64,
    /// Times the motion was lost (blackout, gap or divergence).
    pub motion_lost: u64,
    /// Re-acquisitions of the lost motion from the measurements.
    pub reacquisitions: u64,
    /// Divergence episodes found by the health monitor.
    pub divergences: u64,
    /// Blocks skipped as stuck or dead, summed over the steps.
    pub stuck_blocks: u64,
    /// Episodes of a block turning stuck or dead.
    pub stuck_episodes: u64,
}

/// State of a block in the last step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
// `Absent` first: discriminant zero, so a static array of statuses that starts absent is
// zero-initialized (.bss, not an initializer in flash).
pub enum BlockStatus {
    /// Not given this step.
    Absent,
    /// Used.
    Used,
    /// NaN or saturated: skipped.
    Skipped,
    /// Failed the gate.
    Rejected,
    /// Reading repeated bit for bit while its prediction moved, or dead (all zero):
    /// skipped until the reading changes.
    Stuck,
}

/// Errors of filter construction and stepping (dimension problems; data problems are
/// never errors, they are skipped and counted).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FilterError {
    /// The storage slice is too short: needed, given.
    Storage {
        /// Needed length.
        needed: usize,
        /// Given length.
        given: usize,
    },
    /// The block-status slice is too short: needed, given.
    BlockStorage {
        /// Needed length.
        needed: usize,
        /// Given length.
        given: usize,
    },
    /// The dims do not match the model.
    ModelMismatch,
    /// A measurement slice has the wrong length.
    Dimension {
        /// Which argument.
        what: &'static str,
        /// Expected length (or 0 for absent).
        expected: usize,
        /// Given length.
        actual: usize,
    },
    /// An initial state that is not finite or has the wrong length.
    BadInitialState,
    /// A configuration value out of range or NaN (the field, see
    /// [`crate::filter::FilterConfig::validate`]).
    BadConfig(&'static str),
}

impl core::fmt::Display for FilterError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FilterError::Storage { needed, given } => {
                write!(f, "filter storage too small: need {needed}, got {given}")
            }
            FilterError::BlockStorage { needed, given } => {
                write!(
                    f,
                    "filter block storage too small: need {needed}, got {given}"
                )
            }
            FilterError::ModelMismatch => write!(f, "filter dimensions do not match the model"),
            FilterError::Dimension {
                what,
                expected,
                actual,
            } => {
                write!(f, "{what}: expected 0 or {expected} entries, got {actual}")
            }
            FilterError::BadInitialState => {
                write!(f, "initial state has the wrong length or is not finite")
            }
            FilterError::BadConfig(field) => {
                write!(f, "filter configuration: {field} is out of range or NaN")
            }
        }
    }
}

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
        }
    }
}

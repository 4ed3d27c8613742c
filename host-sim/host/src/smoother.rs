//! What a filter run records for the offline smoother (see
//! `RunOptions::smooth` of [`crate::pipeline::run_trial_with_progress`]), and the call into the estimator's no_std
//! Rauch-Tung-Striebel smoother ([`dynamocap_estimator::smoother`]).

use crate::setup::RunError;

/// What the smoother needs per step, in f64, flat (step after step; see
/// [`dynamocap_estimator::smoother::FilterRecord`]).
#[derive(Default)]
pub(crate) struct SmootherRecord {
    /// State length.
    pub(crate) nx: usize,
    /// Rows of the transition that are not identity (2n: angles and rates).
    pub(crate) n2: usize,
    /// Posterior states (smoothed in place).
    pub(crate) x: Vec<f64>,
    /// Posterior covariances (smoothed in place).
    pub(crate) p: Vec<f64>,
    /// Prior states of the steps.
    pub(crate) xp: Vec<f64>,
    /// Prior covariances of the steps.
    pub(crate) pp: Vec<f64>,
    /// First 2n rows of the transition into each step.
    pub(crate) tr: Vec<f64>,
}

/// The estimator's Rauch-Tung-Striebel smoother over the record, in place.
pub(crate) fn rts_smooth(rec: &mut SmootherRecord) -> Result<(), RunError> {
    use dynamocap_estimator::smoother::{self, FilterRecord};
    let mut scratch = vec![0.0; smoother::scratch_len(rec.nx)];
    let filtered = FilterRecord {
        nx: rec.nx,
        rows: rec.n2,
        x: &mut rec.x,
        p: &mut rec.p,
        x_prior: &rec.xp,
        p_prior: &rec.pp,
        transition: &rec.tr,
    };
    smoother::rts_smooth(filtered, &mut scratch).map_err(|e| RunError(e.to_string()))
}

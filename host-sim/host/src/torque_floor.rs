//! The torque error of the model itself on a recorded trial: the inverse dynamics of the
//! ground-truth motion (q, qd; qdd by central differences of qd) against the trial's `tau`
//! columns. An estimate built on this model reaches below it on a joint only where its own
//! errors happen to cancel the model's. `dynamocap model torque-floor` prints it; the
//! accuracy tests and `scripts/torque-floor` / `scripts/model-limits` use it.

use crate::error::{Error, Result};
use crate::io::Trial;
use dynamocap_codegen::{HostModel, LoadedModel};
use dynamocap_estimator::DynamicsModel;

/// Samples on each side of the central difference that gives qdd, by default.
pub const DEFAULT_WINDOW: usize = 5;

/// The model's torque error along a trial's ground-truth motion.
#[derive(Clone, Debug, PartialEq)]
pub struct TorqueErrors {
    /// The model's joints, tool order.
    pub joints: Vec<String>,
    /// The trial's sample indices used (those at or after the start time with a full window
    /// on each side).
    pub samples: Vec<usize>,
    /// Per joint, per used sample: inverse dynamics minus the trial's torque, N m.
    pub error: Vec<Vec<f64>>,
    /// Per joint, per used sample: the model's gravity torque G(q), N m.
    pub gravity: Vec<Vec<f64>>,
    /// Per joint: the RMS of the trial's torque over every sample, N m.
    pub torque_rms: Vec<f64>,
}

impl TorqueErrors {
    /// Per joint: the RMS of the error, N m (the model's torque floor).
    pub fn rms(&self) -> Vec<f64> {
        let n = self.samples.len() as f64;
        self.error
            .iter()
            .map(|e| (e.iter().map(|x| x * x).sum::<f64>() / n).sqrt())
            .collect()
    }

    /// Per joint: the mean of the error, N m.
    pub fn mean(&self) -> Vec<f64> {
        let n = self.samples.len() as f64;
        self.error
            .iter()
            .map(|e| e.iter().sum::<f64>() / n)
            .collect()
    }
}

/// The model's torque error along `trial`'s ground truth over the samples at or after
/// `t_from` (s from the trial's start), qdd by central differences of qd over `+-window`
/// samples. Bad input when the trial lacks a joint's `q`, `qd` or `tau` column.
pub fn torque_errors(
    loaded: &LoadedModel,
    trial: &Trial,
    t_from: f64,
    window: usize,
) -> Result<TorqueErrors> {
    let joints = loaded.joint_names();
    let label = crate::score::trial_label(trial);
    let mut truth = Vec::new();
    for j in &joints {
        let t = trial
            .joint_truth(j)
            .map_err(|e| Error::bad(e.to_string()))?;
        truth.push(t.ok_or_else(|| {
            Error::bad(format!(
                "{label}: no ground-truth columns {j}.q, {j}.qd, {j}.tau"
            ))
        })?);
    }
    let n = joints.len();
    let t = trial.t();
    let mut model = HostModel::<f64>::from_loaded(loaded);
    let zero = vec![0.0; n];
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut tau, mut g) = (vec![0.0; n], vec![0.0; n]);
    let mut errors = TorqueErrors {
        joints: joints.clone(),
        samples: Vec::new(),
        error: vec![Vec::new(); n],
        gravity: vec![Vec::new(); n],
        torque_rms: truth
            .iter()
            .map(|j| (j.tau.iter().map(|x| x * x).sum::<f64>() / t.len() as f64).sqrt())
            .collect(),
    };
    let dyn_error = |e: dynamocap_estimator::DynamicsError| Error::bad(format!("{label}: {e}"));
    for k in window..t.len().saturating_sub(window) {
        if t[k] < t[0] + t_from {
            continue;
        }
        let dt = t[k + window] - t[k - window];
        for (i, j) in truth.iter().enumerate() {
            q[i] = j.q[k];
            qd[i] = j.qd[k];
            qdd[i] = (j.qd[k + window] - j.qd[k - window]) / dt;
        }
        model
            .inverse_dynamics(&q, &qd, &qdd, &mut tau)
            .map_err(dyn_error)?;
        model
            .inverse_dynamics(&q, &zero, &zero, &mut g)
            .map_err(dyn_error)?;
        for (i, j) in truth.iter().enumerate() {
            errors.error[i].push(tau[i] - j.tau[k]);
            errors.gravity[i].push(g[i]);
        }
        errors.samples.push(k);
    }
    Ok(errors)
}

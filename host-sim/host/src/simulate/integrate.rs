//! The true motion's time series and its fixed-step RK4 integration under a torque held per
//! step.

use dynamocap_codegen::{HostModel, LoadedModel};
use dynamocap_estimator::{DynamicsError, DynamicsModel};

use super::error::{dyn_err, SimError};
use super::options::SimOptions;
use super::validate::Timing;

/// Time series of the true motion, sample-major.
pub(crate) struct Truth {
    /// Angles per sample.
    pub(crate) q: Vec<Vec<f64>>,
    /// Velocities per sample.
    pub(crate) qd: Vec<Vec<f64>>,
    /// Accelerations per sample.
    pub(crate) qdd: Vec<Vec<f64>>,
    /// Actuator torques per sample.
    pub(crate) tau: Vec<Vec<f64>>,
    /// 1 where the motion is passive (release), else 0; `None` for other motions.
    pub(crate) free_swing: Option<Vec<f64>>,
}

impl Truth {
    /// An empty series with room for `samples`.
    pub(crate) fn with_capacity(samples: usize) -> Self {
        Truth {
            q: Vec::with_capacity(samples),
            qd: Vec::with_capacity(samples),
            qdd: Vec::with_capacity(samples),
            tau: Vec::with_capacity(samples),
            free_swing: None,
        }
    }
    /// Appends one sample.
    pub(crate) fn push(&mut self, q: &[f64], qd: &[f64], qdd: &[f64], tau: &[f64]) {
        self.q.push(q.to_vec());
        self.qd.push(qd.to_vec());
        self.qdd.push(qdd.to_vec());
        self.tau.push(tau.to_vec());
    }
}

/// Buffers of one RK4 step.
pub(crate) struct Rk4 {
    k_q: [Vec<f64>; 4],
    k_qd: [Vec<f64>; 4],
    q: Vec<f64>,
    qd: Vec<f64>,
    force: Vec<f64>,
}

impl Rk4 {
    /// Buffers for `n` joints.
    pub(crate) fn new(n: usize) -> Self {
        let z = || vec![0.0; n];
        Rk4 {
            k_q: [z(), z(), z(), z()],
            k_qd: [z(), z(), z(), z()],
            q: z(),
            qd: z(),
            force: z(),
        }
    }

    /// Accelerations under actuator torque `tau` plus damping `-d qd`.
    pub(crate) fn accel(
        host: &mut HostModel<f64>,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        damping: f64,
        force: &mut [f64],
        qdd: &mut [f64],
    ) -> Result<(), DynamicsError> {
        for i in 0..force.len() {
            force[i] = tau[i] - damping * qd[i];
        }
        host.forward_dynamics(q, qd, force, qdd)
    }

    /// One step of length `h` with `tau` held; `qdd0` is the acceleration at the start (the
    /// first stage, already evaluated by the caller). Updates `q`, `qd` in place.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn step(
        &mut self,
        host: &mut HostModel<f64>,
        q: &mut [f64],
        qd: &mut [f64],
        qdd0: &[f64],
        tau: &[f64],
        damping: f64,
        h: f64,
    ) -> Result<(), DynamicsError> {
        let n = q.len();
        self.k_q[0].copy_from_slice(qd);
        self.k_qd[0].copy_from_slice(qdd0);
        for s in 1..4 {
            let c = if s == 3 { h } else { 0.5 * h };
            for i in 0..n {
                self.q[i] = q[i] + c * self.k_q[s - 1][i];
                self.qd[i] = qd[i] + c * self.k_qd[s - 1][i];
            }
            self.k_q[s].copy_from_slice(&self.qd);
            Self::accel(
                host,
                &self.q,
                &self.qd,
                tau,
                damping,
                &mut self.force,
                &mut self.k_qd[s],
            )?;
        }
        for i in 0..n {
            q[i] += h / 6.0
                * (self.k_q[0][i] + 2.0 * self.k_q[1][i] + 2.0 * self.k_q[2][i] + self.k_q[3][i]);
            qd[i] += h / 6.0
                * (self.k_qd[0][i]
                    + 2.0 * self.k_qd[1][i]
                    + 2.0 * self.k_qd[2][i]
                    + self.k_qd[3][i]);
        }
        Ok(())
    }
}

/// A [`SimError::Diverged`] naming the first joint whose state is not finite.
pub(crate) fn check_finite(
    model: &LoadedModel,
    t: f64,
    q: &[f64],
    qd: &[f64],
) -> Result<(), SimError> {
    for i in 0..q.len() {
        if !(q[i].is_finite() && qd[i].is_finite()) {
            return Err(SimError::Diverged {
                t,
                joint: model.coordinates()[i].name.clone(),
            });
        }
    }
    Ok(())
}

/// RK4 under the torque that `torque(j, t, host, q, qd, tau)` sets at integration step `j`
/// (time `t`, state `q`, `qd`), held over that step; the truth recorded at every sample.
pub(crate) fn integrate_under_torque(
    model: &LoadedModel,
    host: &mut HostModel<f64>,
    (q0, qd0): (&[f64], &[f64]),
    opts: &SimOptions,
    timing: &Timing,
    mut torque: impl FnMut(
        usize,
        f64,
        &mut HostModel<f64>,
        &[f64],
        &[f64],
        &mut [f64],
    ) -> Result<(), SimError>,
) -> Result<Truth, SimError> {
    let n = model.dof();
    let h = 1.0 / timing.sim_rate;
    let (mut q, mut qd) = (q0.to_vec(), qd0.to_vec());
    let (mut tau, mut qdd, mut force) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut rk = Rk4::new(n);
    let mut truth = Truth::with_capacity(timing.samples);
    let steps = (timing.samples - 1) * timing.substeps;
    for j in 0..=steps {
        let t = j as f64 / timing.sim_rate;
        torque(j, t, host, &q, &qd, &mut tau)?;
        Rk4::accel(host, &q, &qd, &tau, opts.damping, &mut force, &mut qdd).map_err(dyn_err(t))?;
        if j % timing.substeps == 0 {
            truth.push(&q, &qd, &qdd, &tau);
        }
        if j == steps {
            break;
        }
        rk.step(host, &mut q, &mut qd, &qdd, &tau, opts.damping, h)
            .map_err(dyn_err(t))?;
        check_finite(model, t + h, &q, &qd)?;
    }
    Ok(truth)
}

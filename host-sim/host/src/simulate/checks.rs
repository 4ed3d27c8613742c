//! The simulation's own checks: the clean readings re-predicted from the truth columns, the
//! energy of a passive swing, and the range of the motion against the joint limits.

use dynamocap_codegen::{HostModel, LoadedModel};
use dynamocap_estimator::dynamics::kinematics::{positions, LinkState};
use dynamocap_estimator::{DynamicsError, DynamicsModel, Multibody};

use super::error::{dyn_err, SimError};
use super::integrate::Truth;
use super::options::{SimOptions, ENERGY_DRIFT_WARN};
use super::report::{EnergyCheck, MotionRanges};

/// Kinetic and gravitational potential energy at `(q, qd)`.
fn energy(
    model: &LoadedModel,
    host: &mut HostModel<f64>,
    links: &mut [LinkState<f64>],
    mass: &mut [f64],
    q: &[f64],
    qd: &[f64],
) -> Result<(f64, f64), DynamicsError> {
    let n = q.len();
    host.mass_matrix(q, mass)?;
    let mut kin = 0.0;
    for r in 0..n {
        for c in 0..n {
            kin += 0.5 * qd[r] * mass[r * n + c] * qd[c];
        }
    }
    let mb: Multibody<'_, f64> = model.multibody();
    // the tree's joint motions (the coordinates themselves unless the model couples them)
    positions(&mb, &model.joint_motions(q), links);
    let g = model.gravity;
    let mut pot = 0.0;
    for (j, l) in model.joints.iter().zip(links.iter()) {
        let rc = l.rot_world.0;
        let c = j.com.0;
        let mut p = l.p_world.0;
        for (a, pa) in p.iter_mut().enumerate() {
            *pa += rc[a][0] * c[0] + rc[a][1] * c[1] + rc[a][2] * c[2];
        }
        pot -= j.mass * (g[0] * p[0] + g[1] * p[1] + g[2] * p[2]);
    }
    Ok((kin, pot))
}

/// The largest difference between `clean` and the readings re-predicted from the truth.
pub(crate) fn clean_check(
    host: &mut HostModel<f64>,
    truth: &Truth,
    clean: &[Vec<f64>],
    t_true: &[f64],
) -> Result<f64, SimError> {
    let samples = t_true.len();
    let ny = clean.first().map_or(0, Vec::len);
    let mut clean_check_max_err = 0.0f64;
    {
        let mut y = vec![0.0; ny];
        for k in 0..samples {
            host.sensors(&truth.q[k], &truth.qd[k], &truth.qdd[k], &mut y)
                .map_err(dyn_err(t_true[k]))?;
            for (a, b) in y.iter().zip(&clean[k]) {
                clean_check_max_err = clean_check_max_err.max((a - b).abs());
            }
        }
    }
    Ok(clean_check_max_err)
}

/// The energy bookkeeping of the passive phase, when the motion has one (release); a drift
/// beyond [`ENERGY_DRIFT_WARN`] without damping adds a warning.
pub(crate) fn energy_check(
    model: &LoadedModel,
    host: &mut HostModel<f64>,
    truth: &Truth,
    t_true: &[f64],
    opts: &SimOptions,
    warnings: &mut Vec<String>,
) -> Result<Option<EnergyCheck>, SimError> {
    let n = model.dof();
    let samples = t_true.len();
    let mut energy_check = None;
    if let Some(free) = &truth.free_swing {
        let mut links = vec![LinkState::<f64>::new(); model.joints.len()];
        let mut mass = vec![0.0; n * n];
        let mut e0 = None;
        let (mut max_drift, mut max_kin, mut last) = (0.0f64, 0.0f64, 0.0);
        for k in 0..samples {
            if free[k] == 0.0 {
                continue;
            }
            let (kin, pot) = energy(
                model,
                host,
                &mut links,
                &mut mass,
                &truth.q[k],
                &truth.qd[k],
            )
            .map_err(dyn_err(t_true[k]))?;
            let e = kin + pot;
            let e0v = *e0.get_or_insert(e);
            max_drift = max_drift.max((e - e0v).abs());
            max_kin = max_kin.max(kin);
            last = e;
        }
        if let Some(e0v) = e0 {
            let rel = if max_kin > 0.0 {
                max_drift / max_kin
            } else {
                0.0
            };
            if opts.damping == 0.0 && rel > ENERGY_DRIFT_WARN {
                warnings.push(format!(
                    "release: relative energy drift {rel:.2e} without damping (integration \
                     too coarse? raise --sim-rate)"
                ));
            }
            energy_check = Some(EnergyCheck {
                initial: e0v,
                last,
                max_abs_drift: max_drift,
                max_kinetic: max_kin,
                rel_drift: rel,
            });
        }
    }

    Ok(energy_check)
}

/// The range of the true motion; a joint that leaves its limits adds a warning.
pub(crate) fn motion_ranges(
    model: &LoadedModel,
    truth: &Truth,
    warnings: &mut Vec<String>,
) -> MotionRanges {
    let n = model.dof();
    let samples = truth.q.len();
    let mut q_min = vec![f64::INFINITY; n];
    let mut q_max = vec![f64::NEG_INFINITY; n];
    let mut qd_absmax = vec![0.0f64; n];
    let mut tau_absmax = vec![0.0f64; n];
    for k in 0..samples {
        for i in 0..n {
            q_min[i] = q_min[i].min(truth.q[k][i]);
            q_max[i] = q_max[i].max(truth.q[k][i]);
            qd_absmax[i] = qd_absmax[i].max(truth.qd[k][i].abs());
            tau_absmax[i] = tau_absmax[i].max(truth.tau[k][i].abs());
        }
    }
    for (i, j) in model.coordinates().iter().enumerate() {
        if let Some((lo, hi)) = j.limits {
            if q_min[i] < lo || q_max[i] > hi {
                warnings.push(format!(
                    "joint \"{}\" leaves its limits [{lo}, {hi}]: q in [{:.4}, {:.4}] \
                     (limits are not enforced by the simulator)",
                    j.name, q_min[i], q_max[i]
                ));
            }
        }
    }

    MotionRanges {
        q_min,
        q_max,
        qd_absmax,
        tau_absmax,
    }
}

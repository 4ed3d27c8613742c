//! The base's tilt: the gravity direction in the root frame, estimated by maximum likelihood
//! over calibration passes (`estimate.gravity_tilt`).

use super::eigen::symmetric_eigen2;
use crate::config::RunConfig;
use crate::io::Trial;
use crate::pipeline::{run_trial, RunError, RunOptions};
use dynamocap_codegen::LoadedModel;
use dynamocap_estimator::{Mat3, Vec3};

/// The largest base tilt (deg) calibrate accepts: beyond it model.toml's gravity is kept and
/// said so (a mounting that far off is a modelling error, not a calibration).
pub const MAX_TILT_DEG: f64 = 5.0;
/// A tilt direction whose standard deviation exceeds this (deg) is undetermined: kept from
/// model.toml.
pub const MAX_TILT_STD_DEG: f64 = 0.5;
/// Stencil spacing (deg) of the first tilt search step; later steps halve it down to a
/// quarter.
const TILT_GRID_DEG: f64 = 1.0;
/// Newton steps of the tilt search at most.
const TILT_SEARCH_STEPS: usize = 8;

/// The gravity direction in the root frame estimated by [`calibrate`](crate::calibrate::calibrate): the base's tilt.
#[derive(Clone, Debug)]
pub struct GravityCalibration {
    /// model.toml's gravity, m/s^2.
    pub given: [f64; 3],
    /// The estimated gravity (same magnitude), m/s^2: written to the calibrated model.toml.
    pub gravity: [f64; 3],
    /// Angle between the two, degrees.
    pub tilt_deg: f64,
    /// Standard deviations (deg) of the tilt about `axes` (root frame, perpendicular to
    /// gravity): the principal directions of its covariance.
    pub std_deg: [f64; 2],
    /// The principal directions, unit vectors in the root frame.
    pub axes: [[f64; 3]; 2],
    /// Which principal directions were determined (the others are kept from model.toml).
    pub determined: [bool; 2],
    /// Calibration passes the search ran.
    pub passes: usize,
    /// Why the estimate was not used, when it was not (the search did not converge, or the
    /// tilt exceeded [`MAX_TILT_DEG`]); model.toml's gravity is kept then.
    pub rejected: Option<String>,
}

/// Two unit vectors perpendicular to `g` and to each other (the tilt axes).
fn tilt_axes(g: &[f64; 3]) -> [Vec3<f64>; 2] {
    let z = Vec3(*g).scale(1.0 / Vec3(*g).norm());
    // the root axis least aligned with gravity seeds the first tilt axis
    let seed = if z.0[0].abs() < 0.9 {
        Vec3([1.0, 0.0, 0.0])
    } else {
        Vec3([0.0, 1.0, 0.0])
    };
    let e1 = seed - z.scale(z.dot(&seed));
    let e1 = e1.scale(1.0 / e1.norm());
    [e1, z.cross(&e1)]
}

/// A calibration pass's innovations, summed over its samples and blocks.
#[derive(Clone, Copy, Debug, Default)]
struct InnovationCost {
    /// The normalized innovations squared.
    nis: f64,
    /// Block updates summed.
    blocks: usize,
}

/// The innovations of a calibration pass with gravity `g`.
fn innovation_cost(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    q0: &[f64],
    g: [f64; 3],
) -> Result<InnovationCost, RunError> {
    let mut m = model.clone();
    m.gravity = g;
    let out = run_trial(
        &m,
        trial,
        cfg,
        &RunOptions {
            q0: Some(q0.to_vec()),
            ..RunOptions::default()
        },
    )?;
    let mut c = InnovationCost::default();
    // the first sample has no prediction: its innovation is the prior's
    for row in out.step_nis.iter().skip(1) {
        for v in row.iter().filter(|v| v.is_finite()) {
            c.nis += v;
            c.blocks += 1;
        }
    }
    Ok(c)
}

/// [`innovation_cost`] at several gravity vectors, on the machine's cores.
fn innovation_costs(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    q0: &[f64],
    gs: &[[f64; 3]],
) -> Result<Vec<InnovationCost>, RunError> {
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let results = crate::jobs::run_jobs(
        gs.len(),
        threads,
        |i| innovation_cost(model, trial, cfg, q0, gs[i]),
        &|_, _| {},
    );
    // a pass that panicked (a bug) leaves its slot empty: an error, not a crash
    results
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err(RunError("a calibration pass failed".into()))))
        .collect()
}

/// Estimates the gravity direction (the base's tilt) by maximum likelihood: the sum of the
/// calibration pass's normalized innovations squared over its blocks and samples (minus twice
/// the log-likelihood up to `ln det S`, which barely moves with a degree of tilt; the blocks
/// summed as a composite likelihood) is minimized over the two tilt angles by
/// Newton steps on quadratics through six passes each (1 deg spacing, halved each step down
/// to 0.25 deg), until a step gains less than 0.01 in the scaled log-likelihood. The
/// covariance is twice the inverse curvature, scaled by the mean NIS per degree of freedom
/// (the configured noise need not be the true one, as in least squares). Directions
/// with a standard deviation above [`MAX_TILT_STD_DEG`] keep model.toml's gravity; a search
/// that does not converge in eight steps, or a tilt beyond [`MAX_TILT_DEG`], is rejected
/// (model.toml's gravity kept) and said so.
pub fn estimate_gravity(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    q0: &[f64],
) -> Result<GravityCalibration, RunError> {
    let given = model.gravity;
    let gnorm = Vec3(given).norm();
    if !gnorm.is_finite() || gnorm <= 0.0 {
        return Err(RunError(
            "estimate.gravity_tilt: model.toml's gravity is zero; there is no direction to estimate".into(),
        ));
    }
    let mut c = cfg.clone();
    c.filter.block_nis = true;
    let axes = tilt_axes(&given);
    let gravity_at = |d: [f64; 2]| -> [f64; 3] {
        let rv = axes[0].scale(d[0]) + axes[1].scale(d[1]);
        Mat3::from_rotation_vector(&rv).mul_vec(&Vec3(given)).0
    };
    let mut center = [0.0f64; 2];
    let mut h = TILT_GRID_DEG.to_radians();
    let mut passes = 0;
    // the last fit: Hessian (rad^-2), innovation degrees of freedom, mean NIS per degree
    let mut hess = [[0.0; 2]; 2];
    let mut dof = 0usize;
    let mut nis_per_dof = 1.0;
    let mut converged = false;
    let mut last_step_deg = 0.0;
    for _ in 0..TILT_SEARCH_STEPS {
        // six passes fix a quadratic exactly: the centre, +-1 along each axis, one diagonal
        let pts: [[f64; 2]; 6] = [
            [0.0, 0.0],
            [1.0, 0.0],
            [-1.0, 0.0],
            [0.0, 1.0],
            [0.0, -1.0],
            [1.0, 1.0],
        ];
        let gs: Vec<[f64; 3]> = pts
            .iter()
            .map(|p| gravity_at([center[0] + h * p[0], center[1] + h * p[1]]))
            .collect();
        let costs = innovation_costs(model, trial, &c, q0, &gs)?;
        passes += gs.len();
        // the NIS only: ln det S barely moves with the tilt, and adding it made the two KUKA
        // trials' estimates disagree more (development runs), so it is left out
        let j: Vec<f64> = costs.iter().map(|c| c.nis).collect();
        // the calibration pass uses IMU blocks only: three degrees of freedom each
        dof = 3 * costs[0].blocks;
        nis_per_dof = costs[0].nis / dof.max(1) as f64;
        // cost ~ j0 + g.u + u^T H u / 2 in grid units
        let (g1, g2) = ((j[1] - j[2]) / 2.0, (j[3] - j[4]) / 2.0);
        let (h11, h22) = (j[1] + j[2] - 2.0 * j[0], j[3] + j[4] - 2.0 * j[0]);
        let h12 = j[5] - j[0] - g1 - g2 - 0.5 * (h11 + h22);
        let hu = [[h11, h12], [h12, h22]];
        let det = hu[0][0] * hu[1][1] - hu[0][1] * hu[1][0];
        let convex = hu[0][0] > 0.0 && det > 0.0;
        let step = if convex {
            let s = [
                -(hu[1][1] * g1 - hu[0][1] * g2) / det,
                -(-hu[1][0] * g1 + hu[0][0] * g2) / det,
            ];
            let n = (s[0] * s[0] + s[1] * s[1]).sqrt();
            // trust region: at most two grid spacings per step
            let k = if n > 2.0 { 2.0 / n } else { 1.0 };
            [s[0] * k, s[1] * k]
        } else {
            // not convex here: a grid spacing downhill
            let n = (g1 * g1 + g2 * g2).sqrt().max(1e-300);
            [-g1 / n, -g2 / n]
        };
        let pred = j[0]
            + g1 * step[0]
            + g2 * step[1]
            + 0.5
                * (hu[0][0] * step[0] * step[0]
                    + 2.0 * hu[0][1] * step[0] * step[1]
                    + hu[1][1] * step[1] * step[1]);
        hess = [
            [hu[0][0] / (h * h), hu[0][1] / (h * h)],
            [hu[1][0] / (h * h), hu[1][1] / (h * h)],
        ];
        center = [center[0] + h * step[0], center[1] + h * step[1]];
        last_step_deg = h.to_degrees() * (step[0] * step[0] + step[1] * step[1]).sqrt();
        // converged when the step gains less than a hundredth of a unit of the (scaled)
        // log-likelihood
        let gain = (j[0] - pred) / nis_per_dof.max(1e-12);
        if convex && gain < 0.01 {
            converged = true;
            break;
        }
        h = (h * 0.5).max(0.25 * TILT_GRID_DEG.to_radians());
    }
    // covariance: 2 H^-1 scaled by the mean NIS per degree of freedom
    let scale = if dof > 0 { nis_per_dof.max(1e-12) } else { 1.0 };
    let (evals, evecs) = symmetric_eigen2(&hess);
    let mut std_deg = [0.0; 2];
    let mut determined = [false; 2];
    let mut axes_out = [[0.0; 3]; 2];
    let mut kept = [0.0f64; 2];
    for i in 0..2 {
        let e = evecs[i];
        axes_out[i] = (axes[0].scale(e[0]) + axes[1].scale(e[1])).0;
        if evals[i] > 0.0 {
            std_deg[i] = (2.0 * scale / evals[i]).sqrt().to_degrees();
            determined[i] = std_deg[i] <= MAX_TILT_STD_DEG;
        } else {
            std_deg[i] = f64::INFINITY;
        }
        if determined[i] {
            let along = center[0] * e[0] + center[1] * e[1];
            kept[0] += along * e[0];
            kept[1] += along * e[1];
        }
    }
    let mut gravity = gravity_at(kept);
    let mut tilt_deg = (kept[0] * kept[0] + kept[1] * kept[1]).sqrt().to_degrees();
    let mut rejected = None;
    if !converged {
        rejected = Some(format!(
            "the tilt search did not converge in {TILT_SEARCH_STEPS} steps (at {tilt_deg:.2} deg, last step {last_step_deg:.3} deg): model.toml's gravity kept (a base this far off level, or too little motion to tell)"
        ));
    } else if tilt_deg > MAX_TILT_DEG {
        rejected = Some(format!(
            "the estimated tilt is {tilt_deg:.2} deg, beyond the {MAX_TILT_DEG} deg a base can plausibly be off: model.toml's gravity kept (check the model's base frame)"
        ));
    }
    if rejected.is_some() {
        gravity = given;
        tilt_deg = 0.0;
    }
    // keep the given magnitude exactly
    let n = Vec3(gravity).norm();
    let gravity = Vec3(gravity).scale(gnorm / n).0;
    Ok(GravityCalibration {
        given,
        gravity,
        tilt_deg,
        std_deg,
        axes: axes_out,
        determined,
        passes,
        rejected,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tilt_axes_are_orthonormal_and_horizontal() {
        for g in [
            [0.0, 0.0, -9.81],
            [9.81, 0.0, 0.0],
            [0.3, -0.2, -9.8],
            [0.0, -9.81, 0.0],
        ] {
            let [a, b] = tilt_axes(&g);
            let gv = Vec3(g);
            for (x, y) in [(a, a), (b, b)] {
                assert!((x.dot(&y) - 1.0).abs() < 1e-12);
            }
            assert!(a.dot(&b).abs() < 1e-12);
            assert!(
                a.dot(&gv).abs() < 1e-12 && b.dot(&gv).abs() < 1e-12,
                "{g:?}"
            );
        }
    }
}

//! Initial pose from a static interval: the joint angles whose predicted gravity
//! directions best match the mean accelerometer readings of the first samples.
//!
//! Damped Gauss-Newton (Levenberg-Marquardt) with a weak prior towards zero, so that
//! directions gravity does not observe (a vertical first joint) stay at zero instead of
//! wandering.

use crate::io::Trial;
/// Re-exported from [`crate::registration`], where calibration and the filter setup share it.
pub use crate::registration::static_accelerometer_means;
use dynamocap_codegen::{DerivativeBuffers, HostModel, LoadedModel};
use dynamocap_estimator::DynamicsModel;

/// Estimates the start pose from the accelerometers of the first samples (at rest); an error
/// naming the joints that the static accelerometers do not determine (other than a vertical
/// first joint, whose angle is a choice of heading and stays at zero).
pub fn static_pose(model: &LoadedModel, trial: &Trial) -> Result<Vec<f64>, String> {
    let n = model.dof();
    let nimu = model.imus.len();
    if nimu == 0 {
        return Err("initial.pose = \"static\" needs IMUs".into());
    }
    let (mean, count) = static_accelerometer_means(model, trial)
        .map_err(|e| format!("{e} for initial.pose = \"static\""))?;
    let ny = model.imus.len() * 6 + model.markers.len() * 3;
    let mut hm = HostModel::<f64>::from_loaded(model);
    let mut buf = DerivativeBuffers::<f64>::new(n, ny);
    let mut q = vec![0.0; n];
    let zero = vec![0.0; n];
    let mut lambda = 1e-3;
    let prior_w = 1e-4;
    let mut mm = vec![0.0; n * n];
    let cost = |hm: &mut HostModel<f64>, q: &[f64]| -> f64 {
        let mut y = vec![0.0; ny];
        if hm
            .sensors(q, &vec![0.0; q.len()], &vec![0.0; q.len()], &mut y)
            .is_err()
        {
            return f64::INFINITY;
        }
        let mut c = 0.0;
        for i in 0..nimu {
            if count[i] == 0 {
                continue;
            }
            for ax in 0..3 {
                let e = mean[i][ax] - y[6 * i + 3 + ax];
                c += e * e;
            }
        }
        c + prior_w * q.iter().map(|v| v * v).sum::<f64>()
    };
    let mut c_cur = cost(&mut hm, &q);
    let jacobian = |hm: &mut HostModel<f64>,
                    buf: &mut DerivativeBuffers<f64>,
                    mm: &mut [f64],
                    q: &[f64]|
     -> Result<(Vec<f64>, Vec<f64>), String> {
        let mut tau = vec![0.0; n];
        hm.inverse_dynamics(q, &zero, &zero, &mut tau)
            .map_err(|e| e.to_string())?;
        hm.derivatives(q, &zero, &tau, &mut buf.view())
            .map_err(|e| e.to_string())?;
        hm.mass_matrix(q, mm).map_err(|e| e.to_string())?;
        // d y / d q at fixed qdd = total - (dy/dtau M) dqdd/dq
        let mut jac = vec![0.0; 3 * nimu * n];
        let mut res = vec![0.0; 3 * nimu];
        for i in 0..nimu {
            for ax in 0..3 {
                let r = 6 * i + 3 + ax;
                let row = 3 * i + ax;
                if count[i] == 0 {
                    continue;
                }
                res[row] = mean[i][ax] - buf.y[r];
                for c in 0..n {
                    let mut dyqdd_dqdd = 0.0;
                    for k in 0..n {
                        let mut dyqdd_k = 0.0;
                        for l in 0..n {
                            dyqdd_k += buf.dy_dtau[r * n + l] * mm[l * n + k];
                        }
                        dyqdd_dqdd += dyqdd_k * buf.dqdd_dq[k * n + c];
                    }
                    jac[row * n + c] = buf.dy_dq[r * n + c] - dyqdd_dqdd;
                }
            }
        }
        Ok((jac, res))
    };
    for _ in 0..50 {
        let (jac, res) = jacobian(&mut hm, &mut buf, &mut mm, &q)?;
        let mut a = normal_matrix(&jac, n);
        let mut g = vec![0.0; n];
        for i in 0..n {
            a[i * n + i] += prior_w + lambda * (1.0 + a[i * n + i]);
            g[i] = (0..3 * nimu).map(|r| jac[r * n + i] * res[r]).sum::<f64>() - prior_w * q[i];
        }
        if dynamocap_estimator::linalg::cholesky_in_place(&mut a, n).is_err() {
            return Err("static pose fit: singular normal equations".into());
        }
        dynamocap_estimator::linalg::cholesky_solve(&a, n, &mut g);
        let trial_q: Vec<f64> = q.iter().zip(&g).map(|(a, b)| a + b).collect();
        let c_new = cost(&mut hm, &trial_q);
        if c_new < c_cur {
            let done = (c_cur - c_new) < 1e-12 * (1.0 + c_cur);
            q = trial_q;
            c_cur = c_new;
            lambda = (lambda * 0.3).max(1e-9);
            if done {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e6 {
                break;
            }
        }
    }
    // which joints the static accelerometers determine: marginal std of each angle from the
    // information J^T J / STATIC_POSE_ACC_STD^2 at the fit (a joint whose axis is vertical at
    // rest, or lines up with another joint's, is not observed by gravity and would wander).
    // A fixed error scale, not noise.acc: the filter's noise may be inflated for model error
    // in motion, which a static mean does not have.
    let (jac, _) = jacobian(&mut hm, &mut buf, &mut mm, &q)?;
    let sigma2 = STATIC_POSE_ACC_STD * STATIC_POSE_ACC_STD;
    let mut info = normal_matrix(&jac, n);
    for (ij, v) in info.iter_mut().enumerate() {
        *v /= sigma2;
        if ij % (n + 1) == 0 {
            *v += UNOBSERVED_INFO;
        }
    }
    let mut inv = vec![0.0; n * n];
    let mut col = vec![0.0; n];
    if dynamocap_estimator::linalg::cholesky_in_place(&mut info, n).is_err() {
        return Err("static pose fit: singular information matrix".into());
    }
    dynamocap_estimator::linalg::cholesky_inverse(&info, n, &mut inv, &mut col);
    let undetermined: Vec<String> = (0..n)
        .filter(|&j| {
            inv[j * n + j].sqrt() > MAX_STATIC_POSE_STD
                && !crate::registration::is_vertical_root_joint(model, model.coordinate_joint(j))
        })
        .map(|j| model.coordinates()[j].name.clone())
        .collect();
    if !undetermined.is_empty() {
        return Err(format!(
            "initial.pose = \"static\": the accelerometers at rest do not determine {} (std above {MAX_STATIC_POSE_STD} rad: at this pose their axes are vertical or line up with another joint's, so gravity does not see them); give the start pose (calibrate --q0, or initial.pose = [..])",
            undetermined.join(", ")
        ));
    }
    Ok(q)
}

/// The largest standard deviation (rad) of a start-pose angle fitted to static accelerometers.
pub const MAX_STATIC_POSE_STD: f64 = 0.1;
/// The error (m/s^2 per axis) of a static accelerometer mean that the start-pose check assumes:
/// a few degrees of registration error (0.3 m/s^2 is 1.8 deg of tilt), far above the sensor
/// noise of a mean over the static interval.
pub const STATIC_POSE_ACC_STD: f64 = 0.3;
/// Information (rad^-2) added to every angle so that unobserved ones show a large but finite
/// standard deviation (1000 rad).
const UNOBSERVED_INFO: f64 = 1e-6;

/// `J^T J` of a row-major Jacobian with `n` columns.
fn normal_matrix(jac: &[f64], n: usize) -> Vec<f64> {
    let rows = jac.len() / n;
    let mut a = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            a[i * n + j] = (0..rows)
                .map(|r| jac[r * n + i] * jac[r * n + j])
                .sum::<f64>();
        }
    }
    a
}

//! The fixed-interval Rauch-Tung-Striebel smoother over a filter run's recorded posteriors,
//! priors and transition Jacobians (see [`crate::pipeline::run_trial_smoothed`]).

/// What the smoother needs per step, in f64.
#[derive(Default)]
pub(crate) struct SmootherRecord {
    pub(crate) nx: usize,
    pub(crate) n2: usize,
    /// Posterior state (smoothed in place).
    pub(crate) x: Vec<Vec<f64>>,
    /// Posterior covariance (smoothed in place).
    pub(crate) p: Vec<Vec<f64>>,
    /// Prior state of the step.
    pub(crate) xp: Vec<Vec<f64>>,
    /// Prior covariance of the step.
    pub(crate) pp: Vec<Vec<f64>>,
    /// First 2n rows of the transition into this step.
    pub(crate) tr: Vec<Vec<f64>>,
}

/// `x_k += C (xs_{k+1} - xp_{k+1})`, `P_k += C (Ps_{k+1} - Pp_{k+1}) C^T` with
/// `C = P_k F^T Pp_{k+1}^-1`, backwards from the last step.
pub(crate) fn rts_smooth(rec: &mut SmootherRecord) {
    let nx = rec.nx;
    let n2 = rec.n2;
    let steps = rec.x.len();
    if steps < 2 {
        return;
    }
    let mut fp = vec![0.0; nx * nx];
    let mut c = vec![0.0; nx * nx];
    let mut col = vec![0.0; nx];
    let mut scale = vec![0.0; nx];
    let mut lf = vec![0.0; nx * nx];
    let mut dp = vec![0.0; nx * nx];
    let mut tmp = vec![0.0; nx * nx];
    for k in (0..steps - 1).rev() {
        let tr = &rec.tr[k + 1];
        let pk = &rec.p[k];
        // F P_k: rows < n2 from the transition, the rest identity
        for r in 0..nx {
            for j in 0..nx {
                fp[r * nx + j] = if r < n2 {
                    (0..nx).map(|m| tr[r * nx + m] * pk[m * nx + j]).sum()
                } else {
                    pk[r * nx + j]
                };
            }
        }
        lf.copy_from_slice(&rec.pp[k + 1]);
        if dynamocap_estimator::linalg::factor_equilibrated(&mut lf, nx, &mut scale).is_err() {
            continue; // keep the filtered estimate at this step
        }
        // Pp C^T = F P_k, solved column by column
        for j in 0..nx {
            for i in 0..nx {
                col[i] = fp[i * nx + j];
            }
            dynamocap_estimator::linalg::solve_equilibrated(&lf, nx, &scale, &mut col);
            for i in 0..nx {
                c[j * nx + i] = col[i];
            }
        }
        let (head, tail) = rec.x.split_at_mut(k + 1);
        let xs_next = &tail[0];
        let xk = &mut head[k];
        let xp = &rec.xp[k + 1];
        for i in 0..nx {
            let v: f64 = (0..nx).map(|j| c[i * nx + j] * (xs_next[j] - xp[j])).sum();
            xk[i] += v;
        }
        let (ph, pt) = rec.p.split_at_mut(k + 1);
        let ps_next = &pt[0];
        let pp = &rec.pp[k + 1];
        for i in 0..nx * nx {
            dp[i] = ps_next[i] - pp[i];
        }
        for i in 0..nx {
            for j in 0..nx {
                tmp[i * nx + j] = (0..nx).map(|m| c[i * nx + m] * dp[m * nx + j]).sum();
            }
        }
        let pk = &mut ph[k];
        for i in 0..nx {
            for j in 0..nx {
                let v: f64 = (0..nx).map(|m| tmp[i * nx + m] * c[j * nx + m]).sum();
                pk[i * nx + j] += v;
            }
        }
        for i in 0..nx {
            for j in i + 1..nx {
                let v = 0.5 * (pk[i * nx + j] + pk[j * nx + i]);
                pk[i * nx + j] = v;
                pk[j * nx + i] = v;
            }
        }
    }
}

//! What the filter can estimate, checked before a run: a model too large for the dense
//! filter step's time, or whose mass matrix at the start pose the run's arithmetic cannot
//! factor, is refused with a message that names the limit and why, instead of a run that
//! silently holds its start state or takes hours.
//!
//! Measured on a hanging chain of 0.1 m, 0.2 kg rods with an IMU per link
//! ([`crate::testing::chain_model`]; `tests/tests/chains.rs`, BENCHMARKS.md "Large models"):
//!
//! * **Time.** One filter step (prediction and a two-iteration update) costs about
//!   `4e-9 nx^3` s on the reference machine (nx 144, 48 joints: 13 ms; nx 288, 96 joints:
//!   100 ms). [`MAX_STATE_LEN`] = 512 is about 0.6 s per sample, an hour per minute of 100 Hz
//!   data: a longer state is refused ([`check_state_len`]).
//! * **Numerics.** The forward dynamics solve `M qdd = tau - bias` with a Cholesky factor of
//!   the mass matrix `M`, which the estimator refuses (the step then holds the state) when a
//!   pivot falls to `n eps max(diag M)` (`dynamocap_estimator::linalg::cholesky_in_place`).
//!   A chain's mass matrix grows ill-conditioned with its length: its first joint carries
//!   the whole chain's inertia, its last only the last link's, less what the joints above
//!   take up (the chain above: condition number 1.1e4 at 12 joints, 1.5e5 at 24, 2.3e6 at
//!   48). [`check_mass_matrix`] computes the smallest pivot at the start pose in f64 and
//!   refuses a run whose arithmetic would leave less than [`PIVOT_MARGIN`] times the
//!   estimator's own test: in f32 the chain's factor fails outright from 44 joints (every
//!   step held, no update), at 40 joints it passes with 1.15 to spare and the covariance
//!   already needs repairs on most steps; the margin of 2 takes f32 up to 34 joints. f64
//!   reaches [`MAX_STATE_LEN`] first (170 joints: pivot 7e-8 of the diagonal, the test 4e-14).

use crate::setup::RunError;
use dynamocap_codegen::{HostModel, LoadedModel};
use dynamocap_estimator::{DynamicsModel, FilterDims};

/// The longest state (`FilterDims::state_len`) a run takes: the dense filter step costs
/// O(nx^3) time (about 0.6 s per sample at this length on the reference machine).
pub const MAX_STATE_LEN: usize = 512;

/// How far above the estimator's own singularity test (`n eps max(diag M)`) the mass
/// matrix's smallest Cholesky pivot must be at the start pose: room for the change of `M`
/// along the motion and the rounding of the run's own factorization.
pub const PIVOT_MARGIN: f64 = 2.0;

/// The smallest Cholesky pivot of a mass matrix, computed in f64.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MassPivot {
    /// Smallest pivot `L_ii^2` over the largest diagonal entry of `M`: what the estimator's
    /// factorization compares with `n eps`.
    pub ratio: f64,
    /// The joint (model order) of that pivot.
    pub joint: usize,
}

/// The model's mass matrix at `q` (f64, row-major); an error naming the failure.
fn mass_matrix(model: &LoadedModel, q: &[f64]) -> Result<Vec<f64>, RunError> {
    let n = model.dof();
    let mut m = vec![0.0; n * n];
    HostModel::<f64>::from_loaded(model)
        .mass_matrix(q, &mut m)
        .map_err(|e| RunError(format!("mass matrix at the start pose: {e}")))?;
    Ok(m)
}

/// The smallest Cholesky pivot of the model's mass matrix at `q`, in the row order of the
/// estimator's factorization; an error when `M` cannot be evaluated or is not positive
/// definite.
pub fn mass_pivot(model: &LoadedModel, q: &[f64]) -> Result<MassPivot, RunError> {
    let n = model.dof();
    let mut l = mass_matrix(model, q)?;
    let dmax = (0..n).map(|i| l[i * n + i]).fold(0.0f64, f64::max);
    let mut min = MassPivot {
        ratio: f64::INFINITY,
        joint: 0,
    };
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum();
            if j < i {
                l[i * n + j] = (l[i * n + j] - s) / l[j * n + j];
                continue;
            }
            let d = l[i * n + i] - s;
            if d.is_nan() || d <= 0.0 {
                return Err(RunError(format!(
                    "the mass matrix at the start pose is not positive definite (pivot {d:e} at joint \"{}\")",
                    model.coordinates()[i].name
                )));
            }
            if d / dmax < min.ratio {
                min = MassPivot {
                    ratio: d / dmax,
                    joint: i,
                };
            }
            l[i * n + i] = d.sqrt();
        }
    }
    Ok(min)
}

/// The condition number (largest over smallest eigenvalue) of the model's mass matrix at
/// `q`; an error when it cannot be evaluated.
pub fn mass_condition_number(model: &LoadedModel, q: &[f64]) -> Result<f64, RunError> {
    let eig = symmetric_eigenvalues(&mass_matrix(model, q)?, model.dof());
    let (lo, hi) = eig
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
    Ok(hi / lo)
}

/// Refuses a filter state longer than [`MAX_STATE_LEN`] (before anything of its size is
/// allocated).
pub fn check_state_len(dims: &FilterDims) -> Result<(), RunError> {
    let nx = dims.state_len();
    if nx > MAX_STATE_LEN {
        return Err(RunError(format!(
            "the filter's state has {nx} values ({} joints with the configured extra states), \
             more than the {MAX_STATE_LEN} a run takes: the dense filter step costs O(nx^3) time, \
             about 0.6 s per sample at {MAX_STATE_LEN}; leave optional states out \
             (estimate.gyro_bias, estimate.imu_rotation) or lock joints ([locked] in model.toml)",
            dims.dof
        )));
    }
    Ok(())
}

/// Refuses a run in the arithmetic of machine epsilon `eps` (named `precision` in messages)
/// when the mass matrix at the start pose `q0` has a smallest Cholesky pivot below
/// [`PIVOT_MARGIN`]` n eps` of its largest diagonal entry (see the module's notes).
pub fn check_mass_matrix(
    model: &LoadedModel,
    q0: &[f64],
    eps: f64,
    precision: &str,
) -> Result<(), RunError> {
    let p = mass_pivot(model, q0)?;
    let n = model.dof();
    let need = PIVOT_MARGIN * n as f64 * eps;
    if p.ratio >= need {
        return Ok(());
    }
    let cond = mass_condition_number(model, q0)?;
    Err(RunError(format!(
        "the mass matrix at the start pose is too ill-conditioned for {precision}: its smallest \
         Cholesky pivot (joint \"{}\") is {:.2e} of its largest diagonal entry (condition number \
         {cond:.2e}), and {precision}'s forward dynamics need at least {need:.2e} ({PIVOT_MARGIN} \
         x {n} joints x epsilon {eps:.2e}): the distal links are too light next to the whole \
         chain's inertia about its first joint. {}",
        model.coordinates()[p.joint].name,
        p.ratio,
        if eps > f64::EPSILON {
            "Run with --precision f64, or lock joints ([locked] in model.toml)"
        } else {
            "Lock joints ([locked] in model.toml) or merge light links"
        }
    )))
}

/// Eigenvalues of the symmetric `n x n` row-major matrix `a` (cyclic Jacobi; unordered).
fn symmetric_eigenvalues(a: &[f64], n: usize) -> Vec<f64> {
    let mut a = a.to_vec();
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * n + j] * a[i * n + j])
            .sum();
        let diag: f64 = (0..n).map(|i| a[i * n + i] * a[i * n + i]).sum();
        if off <= 1e-30 * diag {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p * n + k], a[q * n + k]);
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
            }
        }
    }
    (0..n).map(|i| a[i * n + i]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_eigenvalues_of_a_known_matrix() {
        // [[2, 1], [1, 2]]: 1 and 3; a diagonal block stays
        let mut e = symmetric_eigenvalues(&[2.0, 1.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0, 5.0], 3);
        e.sort_by(f64::total_cmp);
        for (v, r) in e.iter().zip([1.0, 3.0, 5.0]) {
            assert!((v - r).abs() < 1e-12, "{e:?}");
        }
    }

    #[test]
    fn chain_conditioning_grows_with_its_length() {
        let mut last = f64::INFINITY;
        for n in [3, 12, 24, 48] {
            let model = crate::testing::chain_model(n);
            let q = vec![0.0; n];
            let p = mass_pivot(&model, &q).unwrap();
            let cond = mass_condition_number(&model, &q).unwrap();
            // the smallest pivot is at least the smallest eigenvalue
            assert!(
                p.ratio < last && p.ratio * cond >= 1.0,
                "{n}: {p:?}, {cond}"
            );
            last = p.ratio;
        }
    }
}

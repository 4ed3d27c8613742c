//! The test that a loaded model's mass matrix is regular (every joint's subtree carries
//! mass or inertia about its axis).

use super::error::{err, LoadError, LoadErrorKind};
use crate::model::LoadedModel;
use crate::runtime::HostModel;
use dynamocap_estimator::linalg::{cholesky_in_place, FactorError};
use dynamocap_estimator::DynamicsModel;
use std::path::Path;

/// Rejects models whose mass matrix is singular, at a few configurations.
pub(super) fn check_degenerate(model: &LoadedModel, file: &Path) -> Result<(), LoadError> {
    let n = model.dof();
    if n == 0 {
        return Ok(());
    }
    let mut rt = HostModel::<f64>::from_loaded(model);
    let mut mm = vec![0.0; n * n];
    for s in 0..3 {
        let q: Vec<f64> = (0..n)
            .map(|i| 0.37 * s as f64 * (1.0 + i as f64).sin())
            .collect();
        if let Err(e) = rt.mass_matrix(&q, &mut mm) {
            return Err(err(
                file,
                LoadErrorKind::BadValue(format!("mass matrix: {e}")),
            ));
        }
        // scale-aware check: a pivot tiny relative to the diagonal means no inertia about that axis
        let dmax = (0..n).map(|i| mm[i * n + i].abs()).fold(0.0f64, f64::max);
        let mut a = mm.clone();
        let tol_ok = dmax > 0.0;
        let res = cholesky_in_place(&mut a, n);
        let bad = match res {
            Err(FactorError::NotPositiveDefinite { pivot }) => Some(pivot),
            Err(_) => Some(0),
            Ok(()) => (0..n).find(|&i| !tol_ok || a[i * n + i] * a[i * n + i] < 1e-12 * dmax),
        };
        if let Some(p) = bad {
            return Err(err(
                file,
                LoadErrorKind::Degenerate {
                    joint: model.coordinates()[p].name.clone(),
                },
            ));
        }
    }
    Ok(())
}

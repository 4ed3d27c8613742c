//! Multibody algorithms on a [`Multibody`] description: kinematics, RNEA, mass matrix,
//! forward dynamics through a Cholesky factor of `M`, sensor readings, and their exact
//! derivatives (forward-mode dual numbers, RNEA-derivative route).
//!
//! [`DynamicsModel`] is the interface the filter uses; [`GenericModel`] implements it for
//! any model description, and the code generator emits straight-line implementations.

mod forward;
pub mod kinematics;
pub mod rnea;
pub mod sensors;

use crate::linalg::{cholesky_in_place, cholesky_solve, FactorError};
use crate::model::Multibody;
use crate::scalar::{Dual, Real, Scalar};
use kinematics::LinkState;

/// Why a dynamics evaluation failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum DynamicsError {
    /// A slice has the wrong length: which argument, expected and actual length.
    Dimension {
        /// Argument name.
        what: &'static str,
        /// Required length.
        expected: usize,
        /// Given length.
        actual: usize,
    },
    /// The mass matrix is not positive definite (degenerate model or non-finite state).
    SingularMassMatrix(FactorError),
    /// The scratch storage is too small for this model.
    Scratch,
}

impl core::fmt::Display for DynamicsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DynamicsError::Dimension {
                what,
                expected,
                actual,
            } => {
                write!(f, "{what}: expected length {expected}, got {actual}")
            }
            DynamicsError::SingularMassMatrix(e) => {
                write!(f, "mass matrix not positive definite ({e:?})")
            }
            DynamicsError::Scratch => write!(f, "scratch storage too small for the model"),
        }
    }
}

/// Checks a slice length.
#[inline]
pub fn check_len<T>(what: &'static str, s: &[T], expected: usize) -> Result<(), DynamicsError> {
    if s.len() == expected {
        Ok(())
    } else {
        Err(DynamicsError::Dimension {
            what,
            expected,
            actual: s.len(),
        })
    }
}

/// Checks joint-space vectors, in order, against the length `n` each must have.
#[inline]
fn check_joint_vectors<R>(n: usize, vectors: &[(&'static str, &[R])]) -> Result<(), DynamicsError> {
    for (what, v) in vectors {
        check_len(what, v, n)?;
    }
    Ok(())
}

/// Output of [`DynamicsModel::derivatives`]: forward dynamics, sensor readings and all
/// their first derivatives. Matrices are row-major, `d out[i] / d in[j]` at `[i * cols + j]`.
pub struct Derivatives<'a, R> {
    /// `qdd = M^-1 (tau - bias)`, length n.
    pub qdd: &'a mut [R],
    /// Lower Cholesky factor of `M`, n x n.
    pub mass_chol: &'a mut [R],
    /// `d qdd / d q`, n x n.
    pub dqdd_dq: &'a mut [R],
    /// `d qdd / d qd`, n x n.
    pub dqdd_dqd: &'a mut [R],
    /// `d qdd / d tau = M^-1`, n x n.
    pub dqdd_dtau: &'a mut [R],
    /// Sensor readings at `qdd`, length ny.
    pub y: &'a mut [R],
    /// `d y / d q` (total, through qdd), ny x n.
    pub dy_dq: &'a mut [R],
    /// `d y / d qd` (total), ny x n.
    pub dy_dqd: &'a mut [R],
    /// `d y / d tau`, ny x n.
    pub dy_dtau: &'a mut [R],
}

impl<R> Derivatives<'_, R> {
    /// Checks every slice against a model with `n` joints and `ny` sensor outputs.
    pub fn check(&self, n: usize, ny: usize) -> Result<(), DynamicsError> {
        check_len("qdd", self.qdd, n)?;
        check_len("mass_chol", self.mass_chol, n * n)?;
        check_len("dqdd_dq", self.dqdd_dq, n * n)?;
        check_len("dqdd_dqd", self.dqdd_dqd, n * n)?;
        check_len("dqdd_dtau", self.dqdd_dtau, n * n)?;
        check_len("y", self.y, ny)?;
        check_len("dy_dq", self.dy_dq, ny * n)?;
        check_len("dy_dqd", self.dy_dqd, ny * n)?;
        check_len("dy_dtau", self.dy_dtau, ny * n)
    }
}

/// The dynamics and sensor model of one system, as the filter sees it.
///
/// Implemented by [`GenericModel`] (any description, sizes at run time) and by generated
/// code (sizes and constants folded in). All slices are checked; a wrong length is an
/// error, never a panic.
pub trait DynamicsModel<R: Real> {
    /// Degrees of freedom n.
    fn dof(&self) -> usize;
    /// Number of IMUs.
    fn imu_count(&self) -> usize;
    /// Number of markers.
    fn marker_count(&self) -> usize;
    /// Length of the sensor vector: `6 * imus + 3 * markers`.
    fn sensor_len(&self) -> usize {
        6 * self.imu_count() + 3 * self.marker_count()
    }
    /// Joint-space mass matrix `M(q)`, n x n row-major.
    fn mass_matrix(&mut self, q: &[R], m: &mut [R]) -> Result<(), DynamicsError>;
    /// Inverse dynamics `tau = RNEA(q, qd, qdd)`.
    fn inverse_dynamics(
        &mut self,
        q: &[R],
        qd: &[R],
        qdd: &[R],
        tau: &mut [R],
    ) -> Result<(), DynamicsError>;
    /// Forward dynamics `qdd = M^-1 (tau - bias(q, qd))`.
    fn forward_dynamics(
        &mut self,
        q: &[R],
        qd: &[R],
        tau: &[R],
        qdd: &mut [R],
    ) -> Result<(), DynamicsError>;
    /// Sensor readings at `(q, qd, qdd)`.
    fn sensors(&mut self, q: &[R], qd: &[R], qdd: &[R], y: &mut [R]) -> Result<(), DynamicsError>;
    /// Forward dynamics, sensor readings (at the forward-dynamics `qdd`) and their exact
    /// first derivatives with respect to `(q, qd, tau)`.
    fn derivatives(
        &mut self,
        q: &[R],
        qd: &[R],
        tau: &[R],
        out: &mut Derivatives<'_, R>,
    ) -> Result<(), DynamicsError>;
    /// Forward dynamics and its derivatives only (`qdd`, `mass_chol`, `dqdd_*`); the sensor
    /// fields of `out` are left unspecified. The prediction step needs no more; the default
    /// computes everything.
    fn forward_dynamics_derivatives(
        &mut self,
        q: &[R],
        qd: &[R],
        tau: &[R],
        out: &mut Derivatives<'_, R>,
    ) -> Result<(), DynamicsError> {
        self.derivatives(q, qd, tau, out)
    }
}

/// Scratch storage of [`GenericModel`], borrowed so it can live in a static array on the
/// MCU or in vectors on the host. Sizes: `links` and `dual_links` >= n, `dual_vec` >= 4n + ny,
/// `vec` >= 3n, `mat` >= n*n.
pub struct GenericScratch<'a, R, const W: usize> {
    /// Real link states.
    pub links: &'a mut [LinkState<R>],
    /// Dual link states.
    pub dual_links: &'a mut [LinkState<Dual<R, W>>],
    /// Dual vectors: q, qd, qdd, tau (n each) and y (ny).
    pub dual_vec: &'a mut [Dual<R, W>],
    /// Real vectors.
    pub vec: &'a mut [R],
    /// Real n x n matrix.
    pub mat: &'a mut [R],
}

/// The model-independent implementation of [`DynamicsModel`] over a [`Multibody`]
/// description. `W` is the number of derivative directions per dual pass.
pub struct GenericModel<'a, R, const W: usize> {
    /// The description.
    pub model: Multibody<'a, R>,
    scratch: GenericScratch<'a, R, W>,
}

impl<'a, R: Real, const W: usize> GenericModel<'a, R, W> {
    /// Wraps a description with scratch storage; fails if the scratch is too small or the
    /// description is inconsistent.
    pub fn new(
        model: Multibody<'a, R>,
        scratch: GenericScratch<'a, R, W>,
    ) -> Result<Self, DynamicsError> {
        let n = model.dof();
        let ny = model.sensor_len();
        if model.check().is_err()
            || scratch.links.len() < n
            || scratch.dual_links.len() < n
            || scratch.dual_vec.len() < 4 * n + ny
            || scratch.vec.len() < 3 * n
            || scratch.mat.len() < n * n
            || W == 0
        {
            return Err(DynamicsError::Scratch);
        }
        Ok(GenericModel { model, scratch })
    }

    fn derivatives_impl(
        &mut self,
        q: &[R],
        qd: &[R],
        tau: &[R],
        out: &mut Derivatives<'_, R>,
        with_sensors: bool,
    ) -> Result<(), DynamicsError> {
        let n = self.model.dof();
        let ny = self.model.sensor_len();
        check_joint_vectors(n, &[("q", q), ("qd", qd), ("tau", tau)])?;
        out.check(n, ny)?;
        self.forward_unchecked(q, qd, tau, out.qdd, out.mass_chol)?;

        // Dual passes over all 3n directions (q, qd, qdd), W at a time. Each direction gives
        // a column of d tau / d(.) at fixed qdd and of d y / d(.) at fixed qdd.
        // Columns for q go to dqdd_dq / dy_dq, for qd to dqdd_dqd / dy_dqd; for qdd, the
        // d y / d qdd columns go to dy_dtau (transformed below) and d tau / d qdd = M is not
        // needed (M is already factored).
        let (dq, rest) = self.scratch.dual_vec.split_at_mut(n);
        let (dqd, rest) = rest.split_at_mut(n);
        let (dqdd, rest) = rest.split_at_mut(n);
        let (dtau, rest) = rest.split_at_mut(n);
        let dy = &mut rest[..ny];
        let links = &mut self.scratch.dual_links[..n];
        // without sensors the qdd directions are not needed (d tau / d qdd = M is known)
        let total = if with_sensors { 3 * n } else { 2 * n };
        let mut start = 0;
        while start < total {
            let end = if start + W < total { start + W } else { total };
            for i in 0..n {
                dq[i] = Dual::cst(q[i]);
                dqd[i] = Dual::cst(qd[i]);
                dqdd[i] = Dual::cst(out.qdd[i]);
            }
            for d in start..end {
                let (g, i) = (d / n, d % n);
                let k = d - start;
                match g {
                    0 => dq[i].eps[k] = R::from_f64(1.0),
                    1 => dqd[i].eps[k] = R::from_f64(1.0),
                    _ => dqdd[i].eps[k] = R::from_f64(1.0),
                }
            }
            kinematics::state(&self.model, dq, dqd, dqdd, links);
            rnea::backward(&self.model, links, dtau);
            if with_sensors {
                sensors::readings(&self.model, links, dy);
            }
            for d in start..end {
                let (g, c) = (d / n, d % n);
                let k = d - start;
                let (tmat, ymat) = match g {
                    0 => (Some(&mut *out.dqdd_dq), &mut *out.dy_dq),
                    1 => (Some(&mut *out.dqdd_dqd), &mut *out.dy_dqd),
                    _ => (None, &mut *out.dy_dtau),
                };
                if let Some(t) = tmat {
                    for i in 0..n {
                        t[i * n + c] = dtau[i].eps[k];
                    }
                }
                if with_sensors {
                    for r in 0..ny {
                        ymat[r * n + c] = dy[r].eps[k];
                    }
                }
            }
            start = end;
        }
        if with_sensors {
            for i in 0..ny {
                out.y[i] = dy[i].re;
            }
        }

        // d qdd / d x = -M^-1 d tau / d x   (x = q, qd)
        let col = &mut self.scratch.vec[..n];
        for mat in [&mut *out.dqdd_dq, &mut *out.dqdd_dqd] {
            for c in 0..n {
                for i in 0..n {
                    col[i] = -mat[i * n + c];
                }
                cholesky_solve(out.mass_chol, n, col);
                for i in 0..n {
                    mat[i * n + c] = col[i];
                }
            }
        }
        crate::linalg::cholesky_inverse(out.mass_chol, n, out.dqdd_dtau, col);
        if !with_sensors {
            return Ok(());
        }
        // d y / d x += (d y / d qdd) (d qdd / d x);  d y / d tau = (d y / d qdd) M^-1
        let row = &mut self.scratch.vec[n..2 * n];
        for r in 0..ny {
            row.copy_from_slice(&out.dy_dtau[r * n..(r + 1) * n]);
            if row.iter().all(|v| *v == R::from_f64(0.0)) {
                continue; // gyro and marker rows do not depend on qdd
            }
            for c in 0..n {
                let (mut sq, mut sqd, mut st) =
                    (R::from_f64(0.0), R::from_f64(0.0), R::from_f64(0.0));
                for k in 0..n {
                    sq += row[k] * out.dqdd_dq[k * n + c];
                    sqd += row[k] * out.dqdd_dqd[k * n + c];
                    st += row[k] * out.dqdd_dtau[k * n + c];
                }
                out.dy_dq[r * n + c] += sq;
                out.dy_dqd[r * n + c] += sqd;
                out.dy_dtau[r * n + c] = st;
            }
        }
        Ok(())
    }

    /// The model and its links in the state `(q, qd, qdd)` (positions and motion, with
    /// gravity), for inverse dynamics and the sensor readings.
    fn links_in_state(
        &mut self,
        q: &[R],
        qd: &[R],
        qdd: &[R],
    ) -> (&Multibody<'a, R>, &mut [LinkState<R>]) {
        let links = &mut self.scratch.links[..self.model.dof()];
        kinematics::state(&self.model, q, qd, qdd, links);
        (&self.model, links)
    }

    fn mass_matrix_unchecked(&mut self, q: &[R], m: &mut [R]) {
        // Column j of M is RNEA(q, 0, e_j) without gravity.
        let n = self.model.dof();
        let links = &mut self.scratch.links[..n];
        kinematics::positions(&self.model, q, links);
        let (qdd, rest) = self.scratch.vec.split_at_mut(n);
        let tau = &mut rest[..n];
        for c in 0..n {
            for (i, x) in qdd.iter_mut().enumerate() {
                *x = R::from_f64(if i == c { 1.0 } else { 0.0 });
            }
            kinematics::motion(&self.model, None, qdd, false, links);
            rnea::backward(&self.model, links, tau);
            for i in 0..n {
                m[i * n + c] = tau[i];
            }
        }
        crate::linalg::symmetrize(m, n);
    }

    /// Forward dynamics with the factor of `M` left in `chol`.
    fn forward_unchecked(
        &mut self,
        q: &[R],
        qd: &[R],
        tau: &[R],
        qdd: &mut [R],
        chol: &mut [R],
    ) -> Result<(), DynamicsError> {
        let n = self.model.dof();
        self.mass_matrix_unchecked(q, chol);
        cholesky_in_place(chol, n).map_err(DynamicsError::SingularMassMatrix)?;
        let links = &mut self.scratch.links[..n];
        // positions are still valid from the mass matrix
        for x in qdd.iter_mut() {
            *x = R::from_f64(0.0);
        }
        kinematics::motion(&self.model, Some(qd), qdd, true, links);
        let b = &mut self.scratch.vec[..n];
        rnea::backward(&self.model, links, b);
        for i in 0..n {
            qdd[i] = tau[i] - b[i];
        }
        cholesky_solve(chol, n, qdd);
        Ok(())
    }
}

impl<R: Real, const W: usize> DynamicsModel<R> for GenericModel<'_, R, W> {
    fn dof(&self) -> usize {
        self.model.dof()
    }
    fn imu_count(&self) -> usize {
        self.model.imus.len()
    }
    fn marker_count(&self) -> usize {
        self.model.markers.len()
    }

    fn mass_matrix(&mut self, q: &[R], m: &mut [R]) -> Result<(), DynamicsError> {
        let n = self.model.dof();
        check_len("q", q, n)?;
        check_len("M", m, n * n)?;
        self.mass_matrix_unchecked(q, m);
        Ok(())
    }

    fn inverse_dynamics(
        &mut self,
        q: &[R],
        qd: &[R],
        qdd: &[R],
        tau: &mut [R],
    ) -> Result<(), DynamicsError> {
        let n = self.model.dof();
        check_joint_vectors(n, &[("q", q), ("qd", qd), ("qdd", qdd), ("tau", &*tau)])?;
        let (model, links) = self.links_in_state(q, qd, qdd);
        rnea::backward(model, links, tau);
        Ok(())
    }

    fn forward_dynamics(
        &mut self,
        q: &[R],
        qd: &[R],
        tau: &[R],
        qdd: &mut [R],
    ) -> Result<(), DynamicsError> {
        let n = self.model.dof();
        check_joint_vectors(n, &[("q", q), ("qd", qd), ("tau", tau), ("qdd", &*qdd)])?;
        let chol = core::mem::take(&mut self.scratch.mat);
        let r = self.forward_unchecked(q, qd, tau, qdd, &mut chol[..n * n]);
        self.scratch.mat = chol;
        r
    }

    fn sensors(&mut self, q: &[R], qd: &[R], qdd: &[R], y: &mut [R]) -> Result<(), DynamicsError> {
        let n = self.model.dof();
        check_joint_vectors(n, &[("q", q), ("qd", qd), ("qdd", qdd)])?;
        check_len("y", y, self.model.sensor_len())?;
        let (model, links) = self.links_in_state(q, qd, qdd);
        sensors::readings(model, links, y);
        Ok(())
    }

    fn derivatives(
        &mut self,
        q: &[R],
        qd: &[R],
        tau: &[R],
        out: &mut Derivatives<'_, R>,
    ) -> Result<(), DynamicsError> {
        self.derivatives_impl(q, qd, tau, out, true)
    }

    fn forward_dynamics_derivatives(
        &mut self,
        q: &[R],
        qd: &[R],
        tau: &[R],
        out: &mut Derivatives<'_, R>,
    ) -> Result<(), DynamicsError> {
        self.derivatives_impl(q, qd, tau, out, false)
    }
}

//! The dynamics and sensors of a model in coordinates that drive its joints through a
//! [`Coupling`](crate::model::Coupling): joint motions `theta = G q`, so that
//! `M_q = G^T M(theta) G`, `tau_q = G^T RNEA(theta, G qd, G qdd)`, readings
//! `y(theta, G qd, G qdd)` (the "reduced" coordinates OpenSim simulates; `G` is constant, so
//! `Gdot = 0`).
//!
//! The exact derivatives come from the tree's own ([`GenericModel`]) at the joint torques
//! that produce `theta_dd = G qdd`: with `F = d theta_dd / d theta` there,
//! `d RNEA / d theta = -M F`, and with `Y_tau = d y / d tau_tree`, `d y / d theta_dd =
//! Y_tau M` (the tree's readings are linear in `theta_dd`). The reduced ones follow by the
//! chain rule. Host only (heap scratch); the generated code refuses coupled models.

use crate::derivative_buffers::DerivativeBuffers;
use dynamocap_estimator::linalg::{
    cholesky_in_place, cholesky_inverse, cholesky_solve, cholesky_solve_columns,
};
use dynamocap_estimator::{Derivatives, DynamicsError, DynamicsModel, GenericModel, Real};

/// The map `G` and the scratch the projection needs.
pub(crate) struct Projection<R: Real> {
    /// Per tree joint: the coordinate that drives it.
    coordinate: Vec<usize>,
    /// Per tree joint: its gain.
    gain: Vec<R>,
    /// Number of coordinates.
    pub(crate) nc: usize,
    theta: Vec<R>,
    theta_d: Vec<R>,
    theta_dd: Vec<R>,
    tau_tree: Vec<R>,
    mass_tree: Vec<R>,
    tree: DerivativeBuffers<R>,
    col: Vec<R>,
    /// ny x nj (and nj x nj) products.
    work: Vec<R>,
    work2: Vec<R>,
    /// The factor of `M_q` for [`DynamicsModel::forward_dynamics`] (nc x nc).
    chol: Vec<R>,
    /// `A G` and a product with it (ny x nc each).
    ag: Vec<R>,
    add: Vec<R>,
}

impl<R: Real> Projection<R> {
    /// The projection of a tree of `nj` joints (sensor length `ny`) by `coordinate`/`gain`.
    pub(crate) fn new(coordinate: Vec<usize>, gain: Vec<R>, nc: usize, ny: usize) -> Self {
        let nj = coordinate.len();
        let z = R::from_f64(0.0);
        let big = nj * nj.max(ny).max(nc);
        Projection {
            coordinate,
            gain,
            nc,
            theta: vec![z; nj],
            theta_d: vec![z; nj],
            theta_dd: vec![z; nj],
            tau_tree: vec![z; nj],
            mass_tree: vec![z; nj * nj],
            tree: DerivativeBuffers::new(nj, ny),
            col: vec![z; nj.max(nc)],
            work: vec![z; big],
            work2: vec![z; big],
            chol: vec![z; nc * nc],
            ag: vec![z; ny * nc],
            add: vec![z; ny * nc],
        }
    }

    fn nj(&self) -> usize {
        self.coordinate.len()
    }

    fn check(&self, what: &'static str, v: &[R], len: usize) -> Result<(), DynamicsError> {
        if v.len() == len {
            Ok(())
        } else {
            Err(DynamicsError::Dimension {
                what,
                expected: len,
                actual: v.len(),
            })
        }
    }

    /// `out = G v` (joint motions of coordinate vector `v`).
    fn expand(coordinate: &[usize], gain: &[R], v: &[R], out: &mut [R]) {
        for ((o, &c), &g) in out.iter_mut().zip(coordinate).zip(gain) {
            *o = g * v[c];
        }
    }

    /// `out = G^T t` (coordinate forces of tree forces `t`).
    fn project(&self, t: &[R], out: &mut [R]) {
        out.fill(R::from_f64(0.0));
        for ((&c, &g), &x) in self.coordinate.iter().zip(&self.gain).zip(t) {
            out[c] += g * x;
        }
    }

    /// Joint motions of `q`, `qd` (and `qdd`) into the scratch.
    fn motions(&mut self, q: &[R], qd: &[R], qdd: Option<&[R]>) {
        Self::expand(&self.coordinate, &self.gain, q, &mut self.theta);
        Self::expand(&self.coordinate, &self.gain, qd, &mut self.theta_d);
        match qdd {
            Some(a) => Self::expand(&self.coordinate, &self.gain, a, &mut self.theta_dd),
            None => self.theta_dd.fill(R::from_f64(0.0)),
        }
    }

    /// `M_q` at the scratch's `theta` into `m`.
    fn reduced_mass<const W: usize>(
        &mut self,
        g: &mut GenericModel<'_, R, W>,
        m: &mut [R],
    ) -> Result<(), DynamicsError> {
        g.mass_matrix(&self.theta, &mut self.mass_tree)?;
        let nj = self.nj();
        project_matrix_into(
            &self.coordinate,
            &self.gain,
            &self.mass_tree,
            nj,
            self.nc,
            m,
        );
        Ok(())
    }

    /// `G^T RNEA(theta, theta_d, theta_dd)` into `tau` (scratch motions set).
    fn reduced_rnea<const W: usize>(
        &mut self,
        g: &mut GenericModel<'_, R, W>,
        tau: &mut [R],
    ) -> Result<(), DynamicsError> {
        g.inverse_dynamics(
            &self.theta,
            &self.theta_d,
            &self.theta_dd,
            &mut self.tau_tree,
        )?;
        let t = core::mem::take(&mut self.tau_tree);
        self.project(&t, tau);
        self.tau_tree = t;
        Ok(())
    }

    /// `qdd = M_q^-1 (tau - G^T bias)`, with the factor of `M_q` left in `chol`.
    fn forward<const W: usize>(
        &mut self,
        g: &mut GenericModel<'_, R, W>,
        q: &[R],
        qd: &[R],
        tau: &[R],
        qdd: &mut [R],
        chol: &mut [R],
    ) -> Result<(), DynamicsError> {
        let nc = self.nc;
        for (what, v) in [("q", q), ("qd", qd), ("tau", tau), ("qdd", &*qdd)] {
            self.check(what, v, nc)?;
        }
        self.motions(q, qd, None);
        self.reduced_mass(g, chol)?;
        self.reduced_rnea(g, qdd)?;
        for (a, t) in qdd.iter_mut().zip(tau) {
            *a = *t - *a;
        }
        cholesky_in_place(chol, nc).map_err(DynamicsError::SingularMassMatrix)?;
        cholesky_solve(chol, nc, qdd);
        Ok(())
    }
}

/// A tree model seen through its [`Projection`]: implements [`DynamicsModel`] in the
/// coordinates.
pub(crate) struct Coupled<'g, 'p, R: Real, const W: usize> {
    /// The tree's algorithms.
    pub(crate) tree: GenericModel<'g, R, W>,
    /// The map and its scratch.
    pub(crate) map: &'p mut Projection<R>,
}

impl<R: Real, const W: usize> DynamicsModel<R> for Coupled<'_, '_, R, W> {
    fn dof(&self) -> usize {
        self.map.nc
    }
    fn imu_count(&self) -> usize {
        self.tree.imu_count()
    }
    fn marker_count(&self) -> usize {
        self.tree.marker_count()
    }
    fn mass_matrix(&mut self, q: &[R], m: &mut [R]) -> Result<(), DynamicsError> {
        let nc = self.map.nc;
        self.map.check("q", q, nc)?;
        self.map.check("m", m, nc * nc)?;
        Projection::expand(&self.map.coordinate, &self.map.gain, q, &mut self.map.theta);
        self.map.reduced_mass(&mut self.tree, m)
    }
    fn inverse_dynamics(
        &mut self,
        q: &[R],
        qd: &[R],
        qdd: &[R],
        tau: &mut [R],
    ) -> Result<(), DynamicsError> {
        let nc = self.map.nc;
        for (what, v) in [("q", q), ("qd", qd), ("qdd", qdd), ("tau", &*tau)] {
            self.map.check(what, v, nc)?;
        }
        self.map.motions(q, qd, Some(qdd));
        self.map.reduced_rnea(&mut self.tree, tau)
    }
    fn forward_dynamics(
        &mut self,
        q: &[R],
        qd: &[R],
        tau: &[R],
        qdd: &mut [R],
    ) -> Result<(), DynamicsError> {
        // the factor's scratch, lent out while `forward` borrows the map
        let mut chol = core::mem::take(&mut self.map.chol);
        let r = self.map.forward(&mut self.tree, q, qd, tau, qdd, &mut chol);
        self.map.chol = chol;
        r
    }
    fn sensors(&mut self, q: &[R], qd: &[R], qdd: &[R], y: &mut [R]) -> Result<(), DynamicsError> {
        let nc = self.map.nc;
        for (what, v) in [("q", q), ("qd", qd), ("qdd", qdd)] {
            self.map.check(what, v, nc)?;
        }
        self.map.motions(q, qd, Some(qdd));
        let m = &mut *self.map;
        self.tree.sensors(&m.theta, &m.theta_d, &m.theta_dd, y)
    }
    fn derivatives(
        &mut self,
        q: &[R],
        qd: &[R],
        tau: &[R],
        out: &mut Derivatives<'_, R>,
    ) -> Result<(), DynamicsError> {
        let (nc, nj, ny) = (self.map.nc, self.map.nj(), self.tree.sensor_len());
        out.check(nc, ny)?;
        let m = &mut *self.map;
        m.forward(&mut self.tree, q, qd, tau, out.qdd, out.mass_chol)?;
        // The tree at the torques that give theta_dd = G qdd: its derivatives there.
        Projection::expand(&m.coordinate, &m.gain, out.qdd, &mut m.theta_dd);
        self.tree
            .inverse_dynamics(&m.theta, &m.theta_d, &m.theta_dd, &mut m.tau_tree)?;
        self.tree.mass_matrix(&m.theta, &mut m.mass_tree)?;
        let mut t = m.tree.view();
        self.tree
            .derivatives(&m.theta, &m.theta_d, &m.tau_tree, &mut t)?;
        out.y.copy_from_slice(t.y);
        cholesky_inverse(out.mass_chol, nc, out.dqdd_dtau, &mut m.col);
        // A = d y / d theta_dd = Y_tau M (ny x nj), kept in `work`.
        let mt = &m.mass_tree;
        let a = &mut m.work[..ny * nj];
        product(t.dy_dtau, mt, a, ny, nj, nj);
        // A G (ny x nc): the readings' response to the coordinates' accelerations
        let (coordinate, gain) = (&m.coordinate, &m.gain);
        right_multiply_into(coordinate, gain, &m.work[..ny * nj], ny, nj, nc, &mut m.ag);
        // Per (dqdd, dy) pair of q and qd: d tau_q / d(.) at fixed qdd = -G^T (M F) G, so
        // dqdd = M_q^-1 G^T M F G; dy = (Y - A F) G + A G dqdd.
        for (f, yv, dqdd, dy) in [
            (&*t.dqdd_dq, &*t.dy_dq, &mut *out.dqdd_dq, &mut *out.dy_dq),
            (
                &*t.dqdd_dqd,
                &*t.dy_dqd,
                &mut *out.dqdd_dqd,
                &mut *out.dy_dqd,
            ),
        ] {
            let mf = &mut m.work2[..nj * nj];
            product(mt, f, mf, nj, nj, nj);
            project_matrix_into(&m.coordinate, &m.gain, mf, nj, nc, dqdd);
            cholesky_solve_columns(out.mass_chol, nc, dqdd, nc, &mut m.col);
            // partial = Y - A F (ny x nj), into work2
            let part = &mut m.work2[..ny * nj];
            product(&m.work[..ny * nj], f, part, ny, nj, nj);
            for (p, y) in part.iter_mut().zip(yv) {
                *p = *y - *p;
            }
            right_multiply_into(&m.coordinate, &m.gain, part, ny, nj, nc, dy);
            product(&m.ag, dqdd, &mut m.add, ny, nc, nc);
            for (d, x) in dy.iter_mut().zip(&m.add) {
                *d += *x;
            }
        }
        product(&m.ag, out.dqdd_dtau, out.dy_dtau, ny, nc, nc);
        Ok(())
    }
}

/// `out = a b` for row-major `a` (`r x k`) and `b` (`k x c`).
fn product<R: Real>(a: &[R], b: &[R], out: &mut [R], r: usize, k: usize, c: usize) {
    for i in 0..r {
        for j in 0..c {
            let mut s = R::from_f64(0.0);
            for l in 0..k {
                s += a[i * k + l] * b[l * c + j];
            }
            out[i * c + j] = s;
        }
    }
}

/// `out = G^T m G` for the tree's `nj x nj` matrix `m`.
fn project_matrix_into<R: Real>(
    coordinate: &[usize],
    gain: &[R],
    m: &[R],
    nj: usize,
    nc: usize,
    out: &mut [R],
) {
    out[..nc * nc].fill(R::from_f64(0.0));
    for i in 0..nj {
        for j in 0..nj {
            out[coordinate[i] * nc + coordinate[j]] += gain[i] * gain[j] * m[i * nj + j];
        }
    }
}

/// `out = x G` for the `rows x nj` matrix `x`.
fn right_multiply_into<R: Real>(
    coordinate: &[usize],
    gain: &[R],
    x: &[R],
    rows: usize,
    nj: usize,
    nc: usize,
    out: &mut [R],
) {
    out[..rows * nc].fill(R::from_f64(0.0));
    for r in 0..rows {
        for j in 0..nj {
            out[r * nc + coordinate[j]] += x[r * nj + j] * gain[j];
        }
    }
}

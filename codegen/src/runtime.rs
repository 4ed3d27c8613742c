//! Host-side owner of a model description and the scratch storage of the generic
//! algorithms, for models loaded at run time (any number of joints, no rebuild).

use crate::coupled::{Coupled, Projection};
pub use crate::derivative_buffers::DerivativeBuffers;
use crate::model::LoadedModel;
use dynamocap_estimator::dynamics::kinematics::LinkState;
use dynamocap_estimator::Scalar;
use dynamocap_estimator::{
    Derivatives, Dual, DynamicsError, DynamicsModel, GenericModel, GenericScratch, ImuMount, Joint,
    MarkerMount, Multibody, Real, Vec3,
};

/// Directions per dual pass on the host.
pub const HOST_DUAL_WIDTH: usize = 9;

/// A model description in scalar `R` with owned scratch; implements [`DynamicsModel`].
pub struct HostModel<R: Real> {
    /// Joints.
    pub joints: Vec<Joint<R>>,
    /// IMUs.
    pub imus: Vec<ImuMount<R>>,
    /// Markers.
    pub markers: Vec<MarkerMount<R>>,
    /// Gravity.
    pub gravity: Vec3<R>,
    links: Vec<LinkState<R>>,
    dual_links: Vec<LinkState<Dual<R, HOST_DUAL_WIDTH>>>,
    dual_vec: Vec<Dual<R, HOST_DUAL_WIDTH>>,
    vec: Vec<R>,
    mat: Vec<R>,
    /// The coordinates' map onto the joints ([`crate::model::Coupling`]), when not one to one.
    coupling: Option<Box<Projection<R>>>,
}

impl<R: Real> HostModel<R> {
    /// Converts a loaded (f64) model to scalar `R` and allocates scratch. A model with a
    /// [`Coupling`](crate::model::Coupling) computes in its coordinates ([`DynamicsModel::dof`]
    /// is their number); [`HostModel::multibody`] stays the tree.
    pub fn from_loaded(m: &LoadedModel) -> Self {
        let mut h = Self::new(
            m.joints.iter().map(Joint::cast).collect(),
            m.imus.iter().map(ImuMount::cast).collect(),
            m.markers.iter().map(MarkerMount::cast).collect(),
            Vec3(m.gravity).cast(),
        );
        if let Some(c) = &m.coupling {
            let ny = 6 * h.imus.len() + 3 * h.markers.len();
            h.coupling = Some(Box::new(Projection::new(
                c.coordinate.clone(),
                c.gain.iter().map(|&g| R::from_f64(g)).collect(),
                c.coordinates.len(),
                ny,
            )));
        }
        h
    }

    /// The same model without its coupling: the tree's own joints as coordinates.
    pub fn tree_of(m: &LoadedModel) -> Self {
        Self::new(
            m.joints.iter().map(Joint::cast).collect(),
            m.imus.iter().map(ImuMount::cast).collect(),
            m.markers.iter().map(MarkerMount::cast).collect(),
            Vec3(m.gravity).cast(),
        )
    }

    /// Builds from description parts.
    pub fn new(
        joints: Vec<Joint<R>>,
        imus: Vec<ImuMount<R>>,
        markers: Vec<MarkerMount<R>>,
        gravity: Vec3<R>,
    ) -> Self {
        let n = joints.len();
        let ny = 6 * imus.len() + 3 * markers.len();
        HostModel {
            joints,
            imus,
            markers,
            gravity,
            links: vec![LinkState::new(); n],
            dual_links: vec![LinkState::new(); n],
            dual_vec: vec![Dual::cst(R::from_f64(0.0)); 4 * n + ny],
            vec: vec![R::from_f64(0.0); 3 * n],
            mat: vec![R::from_f64(0.0); n * n],
            coupling: None,
        }
    }

    /// The borrowed description.
    pub fn multibody(&self) -> Multibody<'_, R> {
        Multibody {
            joints: &self.joints,
            imus: &self.imus,
            markers: &self.markers,
            gravity: self.gravity,
        }
    }

    /// The tree's algorithms over the description and scratch, and the coupling's map.
    fn parts(
        &mut self,
    ) -> (
        GenericModel<'_, R, HOST_DUAL_WIDTH>,
        Option<&mut Projection<R>>,
    ) {
        // Destructured: the description is lent shared and the scratch mutably at once.
        let HostModel {
            joints,
            imus,
            markers,
            gravity,
            links,
            dual_links,
            dual_vec,
            vec,
            mat,
            coupling,
        } = self;
        let mb = Multibody {
            joints,
            imus,
            markers,
            gravity: *gravity,
        };
        let scratch = GenericScratch {
            links,
            dual_links,
            dual_vec,
            vec,
            mat,
        };
        let g =
            GenericModel::new(mb, scratch).expect("HostModel scratch is sized for its description");
        (g, coupling.as_deref_mut())
    }
}

/// One [`DynamicsModel`] method of [`HostModel`]: on the tree's algorithms, or through the
/// coupling's projection.
macro_rules! host_method {
    ($m:ident($($a:ident: $t:ty),*)) => {
        fn $m(&mut self, $($a: $t),*) -> Result<(), DynamicsError> {
            match self.parts() {
                (mut g, None) => g.$m($($a),*),
                (tree, Some(map)) => Coupled { tree, map }.$m($($a),*),
            }
        }
    };
}

impl<R: Real> DynamicsModel<R> for HostModel<R> {
    fn dof(&self) -> usize {
        match &self.coupling {
            Some(c) => c.nc,
            None => self.joints.len(),
        }
    }
    fn imu_count(&self) -> usize {
        self.imus.len()
    }
    fn marker_count(&self) -> usize {
        self.markers.len()
    }
    host_method!(mass_matrix(q: &[R], m: &mut [R]));
    host_method!(inverse_dynamics(q: &[R], qd: &[R], qdd: &[R], tau: &mut [R]));
    host_method!(forward_dynamics(q: &[R], qd: &[R], tau: &[R], qdd: &mut [R]));
    host_method!(sensors(q: &[R], qd: &[R], qdd: &[R], y: &mut [R]));
    host_method!(derivatives(q: &[R], qd: &[R], tau: &[R], out: &mut Derivatives<'_, R>));
    host_method!(forward_dynamics_derivatives(
        q: &[R],
        qd: &[R],
        tau: &[R],
        out: &mut Derivatives<'_, R>
    ));
}

/// Joint velocities that best explain one sample of gyroscope readings at the pose `q0`: a
/// gyroscope reads `J_k(q0) qd` (linear in `qd`), so `qd0` is a linear least-squares fit.
/// `gyro[k]` is IMU `k`'s reading in rad/s (`None` or non-finite: not used). `None` when the
/// usable readings do not determine every joint velocity (fewer rows than joints, or a joint
/// that no gyroscope sees): the caller then starts at rest.
pub fn velocity_from_gyros(
    model: &LoadedModel,
    q0: &[f64],
    gyro: &[Option<[f64; 3]>],
) -> Option<Vec<f64>> {
    let n = model.dof();
    let ny = 6 * model.imu_info.len() + 3 * model.marker_info.len();
    if q0.len() != n || gyro.len() != model.imu_info.len() {
        return None;
    }
    let mut hm = HostModel::<f64>::from_loaded(model);
    let mut buf = DerivativeBuffers::<f64>::new(n, ny);
    let zeros = vec![0.0; n];
    hm.derivatives(q0, &zeros, &zeros, &mut buf.view()).ok()?;
    // normal equations A^T A qd = A^T b over the usable gyro rows
    let mut ata = vec![0.0; n * n];
    let mut atb = vec![0.0; n];
    let mut rows = 0;
    for (k, g) in gyro.iter().enumerate() {
        let Some(g) = g.filter(|g| g.iter().all(|v| v.is_finite())) else {
            continue;
        };
        for (r, &gr) in g.iter().enumerate() {
            let row = &buf.dy_dqd[(6 * k + r) * n..(6 * k + r + 1) * n];
            for i in 0..n {
                atb[i] += row[i] * gr;
                for j in 0..n {
                    ata[i * n + j] += row[i] * row[j];
                }
            }
            rows += 1;
        }
    }
    if rows < n {
        return None;
    }
    dynamocap_estimator::linalg::cholesky_in_place(&mut ata, n).ok()?;
    dynamocap_estimator::linalg::cholesky_solve(&ata, n, &mut atb);
    atb.iter().all(|v| v.is_finite()).then_some(atb)
}

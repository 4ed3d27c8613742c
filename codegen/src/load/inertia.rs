//! Rigid placements and the lumping of link inertias into the bodies that carry them, and
//! the plausibility test of a link's inertia.

use dynamocap_estimator::{Mat3, Vec3};

/// Rigid transform: rotation and translation (`p_a = rot * p_b + trans`).
#[derive(Clone, Copy, Debug)]
pub(super) struct Pose {
    /// Rotation.
    pub(super) rot: Mat3<f64>,
    /// Translation.
    pub(super) trans: Vec3<f64>,
}

impl Pose {
    /// No motion.
    pub(super) fn identity() -> Self {
        Pose {
            rot: Mat3::identity(),
            trans: Vec3::zero(),
        }
    }
    /// A URDF `<origin>`.
    pub(super) fn from_urdf(p: &urdf_rs::Pose) -> Self {
        Pose {
            rot: Mat3::from_rpy(p.rpy.0[0], p.rpy.0[1], p.rpy.0[2]),
            trans: Vec3(p.xyz.0),
        }
    }
    /// `self` followed by `o` (`o` given in `self`'s target frame).
    pub(super) fn then(&self, o: &Pose) -> Pose {
        Pose {
            rot: self.rot.mul_mat(&o.rot),
            trans: self.trans + self.rot.mul_vec(&o.trans),
        }
    }
}

/// Spatial inertia of a rigid body as mass, centre of mass and inertia about the COM,
/// all in one frame.
#[derive(Clone, Copy, Debug)]
pub(super) struct BodyInertia {
    /// Mass (kg).
    pub(super) mass: f64,
    /// Centre of mass.
    pub(super) com: Vec3<f64>,
    /// Inertia about the centre of mass.
    pub(super) inertia_com: Mat3<f64>,
}

impl BodyInertia {
    /// Nothing (the start of a sum).
    pub(super) fn zero() -> Self {
        BodyInertia {
            mass: 0.0,
            com: Vec3::zero(),
            inertia_com: Mat3([[0.0; 3]; 3]),
        }
    }
    /// Adds another body's inertia (parallel-axis theorem).
    pub(super) fn add(&self, o: &BodyInertia) -> BodyInertia {
        let m = self.mass + o.mass;
        if m <= 0.0 {
            // massless parts may still carry rotational inertia
            let mut i = self.inertia_com;
            for r in 0..3 {
                for c in 0..3 {
                    i.0[r][c] += o.inertia_com.0[r][c];
                }
            }
            return BodyInertia {
                mass: 0.0,
                com: self.com,
                inertia_com: i,
            };
        }
        let com = (self.com.scale(self.mass) + o.com.scale(o.mass)).scale(1.0 / m);
        let shift = |b: &BodyInertia| -> Mat3<f64> {
            let d = b.com - com;
            let dd = d.dot(&d);
            let mut i = b.inertia_com;
            for r in 0..3 {
                for c in 0..3 {
                    let delta = if r == c { dd } else { 0.0 };
                    i.0[r][c] += b.mass * (delta - d.0[r] * d.0[c]);
                }
            }
            i
        };
        let (a, b) = (shift(self), shift(o));
        let mut i = a;
        for r in 0..3 {
            for c in 0..3 {
                i.0[r][c] += b.0[r][c];
            }
        }
        BodyInertia {
            mass: m,
            com,
            inertia_com: i,
        }
    }
    /// Re-expresses an inertia given in frame `b` in frame `a` (`pose` maps b to a).
    pub(super) fn transformed(&self, pose: &Pose) -> BodyInertia {
        let r = pose.rot;
        let i = r.mul_mat(&self.inertia_com).mul_mat(&r.transpose());
        BodyInertia {
            mass: self.mass,
            com: pose.trans + r.mul_vec(&self.com),
            inertia_com: i,
        }
    }
}

/// A link's inertia matrix (about its COM, in its inertial frame) from the URDF's six
/// numbers.
fn inertia_matrix(link: &urdf_rs::Link) -> [[f64; 3]; 3] {
    let i = &link.inertial.inertia;
    [
        [i.ixx, i.ixy, i.ixz],
        [i.ixy, i.iyy, i.iyz],
        [i.ixz, i.iyz, i.izz],
    ]
}

/// A link's inertia placed in its body: `pose` is the link's pose in the body frame.
pub(super) fn link_inertia_in_body(link: &urdf_rs::Link, pose: &Pose) -> BodyInertia {
    let own = BodyInertia {
        mass: link.inertial.mass.value,
        com: Vec3::zero(),
        inertia_com: Mat3(inertia_matrix(link)),
    };
    own.transformed(&pose.then(&Pose::from_urdf(&link.inertial.origin)))
}

/// Why a link's mass or inertia is physically implausible (negative mass, not positive
/// semi-definite, violates the triangle inequality), if it is.
pub(super) fn inertia_warnings(link: &urdf_rs::Link) -> Option<String> {
    inertia_problem(
        &format!("link \"{}\"", link.name),
        link.inertial.mass.value,
        &inertia_matrix(link),
    )
}

/// Why the mass `mass` and inertia `m` (about the centre of mass) of `what` (`link "x"`,
/// `body "x"`) are physically implausible, if they are.
pub(super) fn inertia_problem(what: &str, mass: f64, m: &[[f64; 3]; 3]) -> Option<String> {
    if mass < 0.0 {
        return Some(format!("{what}: negative mass {mass}"));
    }
    // principal moments via the characteristic polynomial (closed form for symmetric 3x3)
    let ev = symmetric_eigenvalues(m);
    let tol = 1e-12 * (1.0 + ev.iter().fold(0.0f64, |a, b| a.max(b.abs())));
    if ev.iter().any(|&e| e < -tol) {
        return Some(format!(
            "{what}: inertia is not positive semi-definite: a negative principal moment is not physical (principal moments {:.3e}, {:.3e}, {:.3e})",
            ev[0], ev[1], ev[2]
        ));
    }
    let (a, b, c) = (ev[0], ev[1], ev[2]);
    if a + b < c - tol || a + c < b - tol || b + c < a - tol {
        return Some(format!(
            "{what}: inertia violates the triangle inequality (principal moments {:.3e}, {:.3e}, {:.3e})",
            a, b, c
        ));
    }
    None
}

/// Eigenvalues of a symmetric 3x3 matrix, ascending (trigonometric method).
pub fn symmetric_eigenvalues(a: &[[f64; 3]; 3]) -> [f64; 3] {
    let p1 = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    let q = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
    if p1 <= 1e-30 * (1.0 + q * q) {
        let mut e = [a[0][0], a[1][1], a[2][2]];
        e.sort_by(|x, y| x.total_cmp(y));
        return e;
    }
    let p2 = (a[0][0] - q).powi(2) + (a[1][1] - q).powi(2) + (a[2][2] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let mut b = *a;
    for (i, row) in b.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (a[i][j] - if i == j { q } else { 0.0 }) / p;
        }
    }
    let det = b[0][0] * (b[1][1] * b[2][2] - b[1][2] * b[2][1])
        - b[0][1] * (b[1][0] * b[2][2] - b[1][2] * b[2][0])
        + b[0][2] * (b[1][0] * b[2][1] - b[1][1] * b[2][0]);
    let r = (det / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let e1 = q + 2.0 * p * phi.cos();
    let e3 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos();
    let e2 = 3.0 * q - e1 - e3;
    let mut e = [e1, e2, e3];
    e.sort_by(|x, y| x.total_cmp(y));
    e
}

//! Small fixed-size 3-vectors and 3x3 matrices, generic over [`Scalar`].
//!
//! Hand-written rather than nalgebra so the same code runs with the no_std dual number
//! and compiles to straight-line arithmetic without temporaries on the stack.

use crate::scalar::{Real, Scalar};
use core::ops::{Add, Neg, Sub};

/// A 3-vector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vec3<S>(pub [S; 3]);

/// A 3x3 matrix, row-major: `m.0[row][col]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mat3<S>(pub [[S; 3]; 3]);

impl<S: Scalar> Vec3<S> {
    /// The zero vector.
    #[inline(always)]
    pub fn zero() -> Self {
        Vec3([S::zero(); 3])
    }
    /// Builds from components.
    #[inline(always)]
    pub fn new(x: S, y: S, z: S) -> Self {
        Vec3([x, y, z])
    }
    /// Lifts a real vector to constants of `S`.
    #[inline(always)]
    pub fn cst(v: Vec3<S::Real>) -> Self {
        Vec3([S::cst(v.0[0]), S::cst(v.0[1]), S::cst(v.0[2])])
    }
    /// Primal part.
    #[inline(always)]
    pub fn re(&self) -> Vec3<S::Real> {
        Vec3([self.0[0].re(), self.0[1].re(), self.0[2].re()])
    }
    /// Dot product.
    #[inline(always)]
    pub fn dot(&self, o: &Self) -> S {
        self.0[0] * o.0[0] + self.0[1] * o.0[1] + self.0[2] * o.0[2]
    }
    /// Dot product with a real (constant) vector.
    #[inline(always)]
    pub fn dot_real(&self, o: &Vec3<S::Real>) -> S {
        self.0[0].scale(o.0[0]) + self.0[1].scale(o.0[1]) + self.0[2].scale(o.0[2])
    }
    /// Cross product `self x o`.
    #[inline(always)]
    pub fn cross(&self, o: &Self) -> Self {
        let (a, b) = (&self.0, &o.0);
        Vec3([
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ])
    }
    /// Cross product with a real (constant) vector: `self x c`.
    #[inline(always)]
    pub fn cross_real(&self, c: &Vec3<S::Real>) -> Self {
        let (a, b) = (&self.0, &c.0);
        Vec3([
            a[1].scale(b[2]) - a[2].scale(b[1]),
            a[2].scale(b[0]) - a[0].scale(b[2]),
            a[0].scale(b[1]) - a[1].scale(b[0]),
        ])
    }
    /// Scales by a scalar.
    #[inline(always)]
    pub fn mul_s(&self, s: S) -> Self {
        Vec3([self.0[0] * s, self.0[1] * s, self.0[2] * s])
    }
    /// Scales by a real constant.
    #[inline(always)]
    pub fn scale(&self, r: S::Real) -> Self {
        Vec3([self.0[0].scale(r), self.0[1].scale(r), self.0[2].scale(r)])
    }
    /// Adds a real constant vector.
    #[inline(always)]
    pub fn add_real(&self, c: &Vec3<S::Real>) -> Self {
        Vec3([
            self.0[0] + S::cst(c.0[0]),
            self.0[1] + S::cst(c.0[1]),
            self.0[2] + S::cst(c.0[2]),
        ])
    }
}

impl<R: Real> Vec3<R> {
    /// Real vector times a scalar of any type: `c * s`.
    #[inline(always)]
    pub fn times<S: Scalar<Real = R>>(&self, s: S) -> Vec3<S> {
        Vec3([s.scale(self.0[0]), s.scale(self.0[1]), s.scale(self.0[2])])
    }
    /// Euclidean norm.
    pub fn norm(&self) -> R {
        self.dot(self).sqrt()
    }
}

impl<S: Scalar> Add for Vec3<S> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Vec3([self.0[0] + o.0[0], self.0[1] + o.0[1], self.0[2] + o.0[2]])
    }
}
impl<S: Scalar> Sub for Vec3<S> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Vec3([self.0[0] - o.0[0], self.0[1] - o.0[1], self.0[2] - o.0[2]])
    }
}
impl<S: Scalar> Neg for Vec3<S> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Vec3([-self.0[0], -self.0[1], -self.0[2]])
    }
}

impl<S: Scalar> Mat3<S> {
    /// The identity.
    pub fn identity() -> Self {
        let (o, z) = (S::one(), S::zero());
        Mat3([[o, z, z], [z, o, z], [z, z, o]])
    }
    /// Lifts a real matrix to constants of `S`.
    #[inline(always)]
    pub fn cst(m: &Mat3<S::Real>) -> Self {
        let mut r = [[S::zero(); 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] = S::cst(m.0[i][j]);
            }
        }
        Mat3(r)
    }
    /// Primal part.
    pub fn re(&self) -> Mat3<S::Real> {
        let mut r = [[<S::Real as Scalar>::zero(); 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] = self.0[i][j].re();
            }
        }
        Mat3(r)
    }
    /// `self * v`.
    #[inline(always)]
    pub fn mul_vec(&self, v: &Vec3<S>) -> Vec3<S> {
        let m = &self.0;
        let v = &v.0;
        Vec3([
            m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
            m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
        ])
    }
    /// `self^T * v`.
    #[inline(always)]
    pub fn tr_mul_vec(&self, v: &Vec3<S>) -> Vec3<S> {
        // The same products summed in the same order as written out: bit-identical.
        self.transpose().mul_vec(v)
    }
    /// `self * o`.
    #[inline(always)]
    pub fn mul_mat(&self, o: &Self) -> Self {
        let mut r = [[S::zero(); 3]; 3];
        for (i, row) in r.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = self.0[i][0] * o.0[0][j] + self.0[i][1] * o.0[1][j] + self.0[i][2] * o.0[2][j];
            }
        }
        Mat3(r)
    }
    /// `self * c` with a real constant matrix `c`.
    #[inline(always)]
    pub fn mul_real_mat(&self, c: &Mat3<S::Real>) -> Self {
        let mut r = [[S::zero(); 3]; 3];
        for (i, row) in r.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = self.0[i][0].scale(c.0[0][j])
                    + self.0[i][1].scale(c.0[1][j])
                    + self.0[i][2].scale(c.0[2][j]);
            }
        }
        Mat3(r)
    }
    /// The transpose.
    pub fn transpose(&self) -> Self {
        let m = &self.0;
        Mat3([
            [m[0][0], m[1][0], m[2][0]],
            [m[0][1], m[1][1], m[2][1]],
            [m[0][2], m[1][2], m[2][2]],
        ])
    }
}

impl Vec3<f64> {
    /// This vector in scalar `R` (each component through [`Real::from_f64`]).
    pub fn cast<R: Real>(&self) -> Vec3<R> {
        Vec3(self.0.map(R::from_f64))
    }
}

impl Mat3<f64> {
    /// This matrix in scalar `R` (each entry through [`Real::from_f64`]).
    pub fn cast<R: Real>(&self) -> Mat3<R> {
        Mat3(self.0.map(|row| row.map(R::from_f64)))
    }
}

impl<R: Real> Mat3<R> {
    /// Real matrix times a vector of any scalar type.
    #[inline(always)]
    pub fn apply<S: Scalar<Real = R>>(&self, v: &Vec3<S>) -> Vec3<S> {
        let m = &self.0;
        let v = &v.0;
        Vec3([
            v[0].scale(m[0][0]) + v[1].scale(m[0][1]) + v[2].scale(m[0][2]),
            v[0].scale(m[1][0]) + v[1].scale(m[1][1]) + v[2].scale(m[1][2]),
            v[0].scale(m[2][0]) + v[1].scale(m[2][1]) + v[2].scale(m[2][2]),
        ])
    }
    /// Real matrix transposed times a vector of any scalar type.
    #[inline(always)]
    pub fn apply_tr<S: Scalar<Real = R>>(&self, v: &Vec3<S>) -> Vec3<S> {
        // The same products summed in the same order as written out: bit-identical.
        self.transpose().apply(v)
    }
    /// Real matrix times a matrix of any scalar type: `self * o`.
    #[inline(always)]
    pub fn mul_mat_s<S: Scalar<Real = R>>(&self, o: &Mat3<S>) -> Mat3<S> {
        let mut r = [[S::zero(); 3]; 3];
        for (i, row) in r.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = o.0[0][j].scale(self.0[i][0])
                    + o.0[1][j].scale(self.0[i][1])
                    + o.0[2][j].scale(self.0[i][2]);
            }
        }
        Mat3(r)
    }
    /// Rotation about the unit axis `a` by the angle whose sine and cosine are given
    /// (Rodrigues): `R = c I + s [a]x + (1 - c) a a^T`.
    #[inline(always)]
    pub fn axis_angle<S: Scalar<Real = R>>(a: &Vec3<R>, s: S, c: S) -> Mat3<S> {
        let one_c = S::one() - c;
        let [x, y, z] = a.0;
        let mut r = [[S::zero(); 3]; 3];
        r[0][0] = c + one_c.scale(x * x);
        r[0][1] = one_c.scale(x * y) - s.scale(z);
        r[0][2] = one_c.scale(x * z) + s.scale(y);
        r[1][0] = one_c.scale(y * x) + s.scale(z);
        r[1][1] = c + one_c.scale(y * y);
        r[1][2] = one_c.scale(y * z) - s.scale(x);
        r[2][0] = one_c.scale(z * x) - s.scale(y);
        r[2][1] = one_c.scale(z * y) + s.scale(x);
        r[2][2] = c + one_c.scale(z * z);
        Mat3(r)
    }
    /// URDF fixed-axis roll-pitch-yaw: `R = Rz(yaw) Ry(pitch) Rx(roll)`.
    pub fn from_rpy(roll: R, pitch: R, yaw: R) -> Self {
        let (sr, cr) = (roll.sin(), roll.cos());
        let (sp, cp) = (pitch.sin(), pitch.cos());
        let (sy, cy) = (yaw.sin(), yaw.cos());
        Mat3([
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ])
    }
    /// The rotation `exp([w]x)` of a rotation vector `w` (axis times angle).
    pub fn from_rotation_vector(w: &Vec3<R>) -> Self {
        let th = w.norm();
        if th < R::from_f64(1e-12) {
            let mut m = Self::identity();
            m.0[0][1] = -w.0[2];
            m.0[0][2] = w.0[1];
            m.0[1][0] = w.0[2];
            m.0[1][2] = -w.0[0];
            m.0[2][0] = -w.0[1];
            m.0[2][1] = w.0[0];
            return m;
        }
        let a = w.scale(R::from_f64(1.0) / th);
        Self::axis_angle(&a, th.sin(), th.cos())
    }
    /// The rotation vector (axis times angle, angle in [0, pi]) of a rotation matrix.
    pub fn to_rotation_vector(&self) -> Vec3<R> {
        let m = &self.0;
        let one = R::from_f64(1.0);
        let half = R::from_f64(0.5);
        let tr = m[0][0] + m[1][1] + m[2][2];
        let v = Vec3([m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1]]);
        let s = v.norm() * half;
        let c = (tr - one) * half;
        let th = s.atan2(c);
        if s < R::from_f64(1e-9) {
            if c > R::from_f64(0.0) {
                return v.scale(half);
            }
            // angle near pi: axis from the diagonal of (R + I)/2
            let mut best = 0;
            for i in 1..3 {
                if m[i][i] > m[best][best] {
                    best = i;
                }
            }
            let mut a = Vec3([R::from_f64(0.0); 3]);
            let d = ((m[best][best] + one) * half).sqrt();
            for i in 0..3 {
                a.0[i] = if i == best {
                    d
                } else {
                    (m[i][best] + m[best][i]) * R::from_f64(0.25) / d
                };
            }
            return a.scale(th);
        }
        v.scale(half * th / s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_vector_round_trip() {
        for w in [
            [0.1, -0.2, 0.3],
            [1.0, 2.0, -0.5],
            [0.0, 0.0, 3.1],
            [1e-14, 0.0, 0.0],
        ] {
            let w = Vec3(w);
            let r = Mat3::<f64>::from_rotation_vector(&w);
            let back = r.to_rotation_vector();
            for i in 0..3 {
                assert!((back.0[i] - w.0[i]).abs() < 1e-9, "{:?} vs {:?}", back, w);
            }
        }
    }

    #[test]
    fn rpy_matches_axis_products() {
        let r = Mat3::<f64>::from_rpy(0.3, -0.6, 1.1);
        let z = Vec3([0.0, 0.0, 1.0]);
        let y = Vec3([0.0, 1.0, 0.0]);
        let x = Vec3([1.0, 0.0, 0.0]);
        let rz = Mat3::axis_angle(&z, 1.1f64.sin(), 1.1f64.cos());
        let ry = Mat3::axis_angle(&y, (-0.6f64).sin(), (-0.6f64).cos());
        let rx = Mat3::axis_angle(&x, 0.3f64.sin(), 0.3f64.cos());
        let p = rz.mul_mat(&ry).mul_mat(&rx);
        for i in 0..3 {
            for j in 0..3 {
                assert!((p.0[i][j] - r.0[i][j]).abs() < 1e-14);
            }
        }
    }
}

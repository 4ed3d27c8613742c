//! Scalar types the multibody algorithms are generic over: `f32`, `f64` and the
//! forward-mode dual number [`Dual`].
//!
//! All transcendental functions go through the pure-Rust `libm`, so the host and the
//! Cortex-M4F give bit-identical `f32` results.

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A real floating-point type (`f32` or `f64`): the primal type of a model.
pub trait Real: Scalar<Real = Self> + PartialOrd + Debug + Default + Send + Sync + 'static {
    /// Converts from `f64` (rounding to nearest for `f32`).
    fn from_f64(x: f64) -> Self;
    /// Converts to `f64` exactly.
    fn to_f64(self) -> f64;
    /// Absolute value.
    fn abs(self) -> Self;
    /// `true` unless NaN or infinite.
    fn is_finite(self) -> bool;
    /// Two-argument arctangent.
    fn atan2(self, x: Self) -> Self;
    /// Arcsine.
    fn asin(self) -> Self;
    /// Natural exponential.
    fn exp(self) -> Self;
    /// Machine epsilon.
    const EPSILON: Self;
}

/// Arithmetic a multibody algorithm needs. Implemented by `f32`, `f64` and [`Dual`].
pub trait Scalar:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// The primal real type.
    type Real: Real;
    /// A constant (derivative part zero).
    fn cst(r: Self::Real) -> Self;
    /// The primal value.
    fn re(self) -> Self::Real;
    /// Multiplication by a constant, cheaper than `self * Self::cst(r)` for duals.
    fn scale(self, r: Self::Real) -> Self;
    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// Sine and cosine together.
    fn sin_cos(self) -> (Self, Self) {
        (self.sin(), self.cos())
    }
    /// Square root.
    fn sqrt(self) -> Self;
    /// Zero.
    fn zero() -> Self {
        Self::cst(<Self::Real as Real>::from_f64(0.0))
    }
    /// One.
    fn one() -> Self {
        Self::cst(<Self::Real as Real>::from_f64(1.0))
    }
}

/// `#[inline(always)] fn name(self) -> $t { f(self) }` for each `name => f`: the trait
/// methods that are one libm function.
macro_rules! unary_methods {
    ($t:ty; $($name:ident => $f:path),*) => {
        $(
            #[inline(always)]
            fn $name(self) -> $t {
                $f(self)
            }
        )*
    };
}

macro_rules! impl_real {
    ($t:ty, $sin:path, $cos:path, $sqrt:path, $atan2:path, $asin:path, $exp:path, $abs:path) => {
        impl Scalar for $t {
            type Real = $t;
            #[inline(always)]
            fn cst(r: $t) -> $t {
                r
            }
            #[inline(always)]
            fn re(self) -> $t {
                self
            }
            #[inline(always)]
            fn scale(self, r: $t) -> $t {
                self * r
            }
            unary_methods!($t; sin => $sin, cos => $cos, sqrt => $sqrt);
        }
        impl Real for $t {
            #[inline(always)]
            fn from_f64(x: f64) -> $t {
                x as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            unary_methods!($t; abs => $abs, asin => $asin, exp => $exp);
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
            #[inline(always)]
            fn atan2(self, x: $t) -> $t {
                $atan2(self, x)
            }
            const EPSILON: $t = <$t>::EPSILON;
        }
    };
}

impl_real!(
    f64,
    libm::sin,
    libm::cos,
    libm::sqrt,
    libm::atan2,
    libm::asin,
    libm::exp,
    libm::fabs
);
/// Reduction of an `f32` angle to `[-pi/4, pi/4]`: `(r, j)` with `x = r + j pi/2`, `j`
/// taken mod 4. Cody-Waite with the three-part pi/2 of Cephes (exact products for
/// `|x| <= 8192`); `None` beyond that or for non-finite `x`.
#[inline(always)]
fn reduce_f32(x: f32) -> Option<(f32, u32)> {
    if !(x.abs() <= 8192.0) {
        return None;
    }
    let j = libm::roundf(x * core::f32::consts::FRAC_2_PI);
    // pi/2 = P1 + P2 + P3, P1 and P2 with trailing zero bits so that j * P1, j * P2 are exact
    const P1: f32 = 1.5703125;
    const P2: f32 = 4.837_513e-4;
    const P3: f32 = 7.549_79e-8;
    let r = ((x - j * P1) - j * P2) - j * P3;
    Some((r, (j as i32 as u32) & 3))
}

/// `sin r`, `cos r` on `[-pi/4, pi/4]`: the Cephes single-precision minimax polynomials.
#[inline(always)]
fn sin_cos_kernel_f32(r: f32) -> (f32, f32) {
    let z = r * r;
    let s = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * r + r;
    let c = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
    (s, c)
}

/// Single-precision sine without `libm::sinf`'s double-precision arithmetic (soft-float,
/// about 1000 instructions on a Cortex-M4F): within 2 ulp of the correctly rounded value for
/// `|x| <= 8192` (the estimator's angles), `libm::sinf` beyond.
// not inlined: the generated kernels call it at many sites (flash)
#[inline(never)]
pub fn sin_f32(x: f32) -> f32 {
    match reduce_f32(x) {
        Some((r, j)) => sin_quadrant_f32(r, j),
        None => libm::sinf(x),
    }
}

/// `sin(r + j pi/2)` for `r` on `[-pi/4, pi/4]` (`j` taken mod 4): `sin r`, `cos r`, `-sin r`
/// or `-cos r`.
#[inline(always)]
fn sin_quadrant_f32(r: f32, j: u32) -> f32 {
    let (s, c) = sin_cos_kernel_f32(r);
    match j & 3 {
        0 => s,
        1 => c,
        2 => -s,
        _ => -c,
    }
}

/// Single-precision cosine, as [`sin_f32`].
#[inline(never)]
pub fn cos_f32(x: f32) -> f32 {
    match reduce_f32(x) {
        // cos x = sin(x + pi/2)
        Some((r, j)) => sin_quadrant_f32(r, j + 1),
        None => libm::cosf(x),
    }
}

impl_real!(
    f32,
    sin_f32,
    cos_f32,
    libm::sqrtf,
    libm::atan2f,
    libm::asinf,
    libm::expf,
    libm::fabsf
);

/// Forward-mode dual number with `N` directional derivatives: `re + sum_k eps[k] e_k`.
///
/// `no_std`, no heap: the derivative directions are a fixed-size array. Used to
/// compute exact Jacobians of the dynamics and sensor models, `N` directions per pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<R, const N: usize> {
    /// Primal value.
    pub re: R,
    /// Directional derivatives.
    pub eps: [R; N],
}

impl<R: Real, const N: usize> Dual<R, N> {
    /// A variable seeded with unit derivative in direction `k` (none if `k >= N`).
    pub fn seeded(re: R, k: usize) -> Self {
        let mut eps = [R::from_f64(0.0); N];
        if k < N {
            eps[k] = R::from_f64(1.0);
        }
        Dual { re, eps }
    }
    #[inline(always)]
    fn chain(self, f: R, df: R) -> Self {
        let mut eps = self.eps;
        for e in eps.iter_mut() {
            *e *= df;
        }
        Dual { re: f, eps }
    }
}

impl<R: Real, const N: usize> Add for Dual<R, N> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: Self) -> Self {
        self.re += o.re;
        for k in 0..N {
            self.eps[k] += o.eps[k];
        }
        self
    }
}
impl<R: Real, const N: usize> Sub for Dual<R, N> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: Self) -> Self {
        self.re -= o.re;
        for k in 0..N {
            self.eps[k] -= o.eps[k];
        }
        self
    }
}
impl<R: Real, const N: usize> Mul for Dual<R, N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut eps = [R::from_f64(0.0); N];
        for k in 0..N {
            eps[k] = self.eps[k] * o.re + self.re * o.eps[k];
        }
        Dual {
            re: self.re * o.re,
            eps,
        }
    }
}
impl<R: Real, const N: usize> Div for Dual<R, N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let inv = R::from_f64(1.0) / o.re;
        let re = self.re * inv;
        let mut eps = [R::from_f64(0.0); N];
        for k in 0..N {
            eps[k] = (self.eps[k] - re * o.eps[k]) * inv;
        }
        Dual { re, eps }
    }
}
impl<R: Real, const N: usize> Neg for Dual<R, N> {
    type Output = Self;
    #[inline(always)]
    fn neg(mut self) -> Self {
        self.re = -self.re;
        for e in self.eps.iter_mut() {
            *e = -*e;
        }
        self
    }
}
impl<R: Real, const N: usize> AddAssign for Dual<R, N> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl<R: Real, const N: usize> SubAssign for Dual<R, N> {
    #[inline(always)]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}
impl<R: Real, const N: usize> MulAssign for Dual<R, N> {
    #[inline(always)]
    fn mul_assign(&mut self, o: Self) {
        *self = *self * o;
    }
}

impl<R: Real, const N: usize> Scalar for Dual<R, N> {
    type Real = R;
    #[inline(always)]
    fn cst(r: R) -> Self {
        Dual {
            re: r,
            eps: [R::from_f64(0.0); N],
        }
    }
    #[inline(always)]
    fn re(self) -> R {
        self.re
    }
    #[inline(always)]
    fn scale(mut self, r: R) -> Self {
        self.re *= r;
        for e in self.eps.iter_mut() {
            *e *= r;
        }
        self
    }
    fn sin(self) -> Self {
        let (s, c) = (self.re.sin(), self.re.cos());
        self.chain(s, c)
    }
    fn cos(self) -> Self {
        let (s, c) = (self.re.sin(), self.re.cos());
        self.chain(c, -s)
    }
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = (self.re.sin(), self.re.cos());
        (self.chain(s, c), self.chain(c, -s))
    }
    fn sqrt(self) -> Self {
        let r = self.re.sqrt();
        let d = if r > R::from_f64(0.0) {
            R::from_f64(0.5) / r
        } else {
            R::from_f64(0.0)
        };
        self.chain(r, d)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn single_precision_trig_is_within_two_ulp() {
        let ulp = |v: f64| (v.abs().max(1e-30) as f32).to_bits();
        let mut worst = 0u32;
        let mut x = -100.0f32;
        while x < 100.0 {
            for (got, want) in [
                (super::sin_f32(x), (x as f64).sin()),
                (super::cos_f32(x), (x as f64).cos()),
            ] {
                let want32 = want as f32;
                let d = (got.to_bits() as i64 - want32.to_bits() as i64).unsigned_abs() as u32;
                // near zero crossings compare absolutely (one ulp of 1e-7 at |v| ~ 1)
                if (got as f64 - want).abs() > 6e-8 && ulp(want) > 0 {
                    worst = worst.max(d);
                }
            }
            x += 0.000_731;
        }
        assert!(worst <= 2, "worst {worst} ulp");
        assert!(super::sin_f32(f32::NAN).is_nan() && super::cos_f32(f32::INFINITY).is_nan());
        assert_eq!(super::sin_f32(1e6), libm::sinf(1e6));
        assert_eq!(super::sin_f32(0.0), 0.0);
        assert_eq!(super::cos_f32(0.0), 1.0);
    }

    use super::*;

    #[test]
    fn dual_matches_central_differences() {
        let f = |x: Dual<f64, 2>, y: Dual<f64, 2>| (x * y).sin() + (x / y).sqrt() - x.cos() * y;
        let (x0, y0) = (0.7, 1.3);
        let d = f(Dual::seeded(x0, 0), Dual::seeded(y0, 1));
        let g = |x: f64, y: f64| (x * y).sin() + (x / y).sqrt() - x.cos() * y;
        let h = 1e-6;
        let dx = (g(x0 + h, y0) - g(x0 - h, y0)) / (2.0 * h);
        let dy = (g(x0, y0 + h) - g(x0, y0 - h)) / (2.0 * h);
        assert!((d.re - g(x0, y0)).abs() < 1e-15);
        assert!((d.eps[0] - dx).abs() < 1e-8, "{} vs {}", d.eps[0], dx);
        assert!((d.eps[1] - dy).abs() < 1e-8);
    }
}

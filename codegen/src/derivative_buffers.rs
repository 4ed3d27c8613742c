//! Owned buffers for the estimator's borrowed [`Derivatives`] view (host only).

use dynamocap_estimator::{Derivatives, Real};

/// Declares [`DerivativeBuffers`] from one list of the fields of [`Derivatives`], each with
/// its length in the joint count `$n` and the sensor-vector length `$ny`: the struct (a `Vec`
/// per field), `new` (zeroed at those lengths) and `view` (the borrowed [`Derivatives`]).
macro_rules! derivative_buffers {
    (|$n:ident, $ny:ident| $($field:ident: $len:expr),* $(,)?) => {
        /// Owned buffers for [`Derivatives`].
        #[derive(Clone, Debug)]
        pub struct DerivativeBuffers<R> {
            $(
                #[doc = concat!("See [`Derivatives::", stringify!($field), "`].")]
                pub $field: Vec<R>,
            )*
        }

        impl<R: Real> DerivativeBuffers<R> {
            /// Zeroed buffers for `n` joints and `ny` sensor outputs.
            pub fn new($n: usize, $ny: usize) -> Self {
                let z = R::from_f64(0.0);
                DerivativeBuffers {
                    $($field: vec![z; $len],)*
                }
            }
            /// The borrowed view the algorithms write into.
            pub fn view(&mut self) -> Derivatives<'_, R> {
                Derivatives {
                    $($field: &mut self.$field,)*
                }
            }
        }
    };
}

derivative_buffers! {
    |n, ny|
    qdd: n,
    mass_chol: n * n,
    dqdd_dq: n * n,
    dqdd_dqd: n * n,
    dqdd_dtau: n * n,
    y: ny,
    dy_dq: ny * n,
    dy_dqd: ny * n,
    dy_dtau: ny * n,
}

//! [`forward_dynamics_methods!`](crate::forward_dynamics_methods): the computing methods of a
//! [`DynamicsModel`](crate::DynamicsModel) implementation that hands each call to another
//! model (the host's owner of a description and scratch, a benchmark's clonable wrapper, the
//! firmware profile's icount windows), so the trait's signatures are written once, here.

/// Writes, inside an `impl DynamicsModel<R> for ...` block, the computing methods as calls of
/// the same [`DynamicsModel`](crate::DynamicsModel) method on `target`, an expression of
/// `self` (`|self| self.0`, `|self| self.generic()`):
///
/// - `forward_dynamics_methods!(required R, |self| self.0)`: the trait's required ones
///   (`mass_matrix`, `inverse_dynamics`, `forward_dynamics`, `sensors`, `derivatives`); the
///   provided `forward_dynamics_derivatives` keeps its default (through `derivatives`).
/// - `all` instead of `required`: also `forward_dynamics_derivatives`, forwarded.
/// - `, around f` after the target: each call as `f("method", || call)`, e.g. a
///   measurement window per call.
///
/// The counts (`dof`, ...) are the implementor's own: they take `&self`, and a target such
/// as `self.generic()` needs `&mut self`.
#[macro_export]
macro_rules! forward_dynamics_methods {
    (required $r:ty, |$s:ident| $target:expr $(, around $wrap:expr)?) => {
        $crate::forward_dynamics_methods!(@each [$r] [$s] [$target] [$($wrap)?]
            mass_matrix(q: &[$r], m: &mut [$r]);
            inverse_dynamics(q: &[$r], qd: &[$r], qdd: &[$r], tau: &mut [$r]);
            forward_dynamics(q: &[$r], qd: &[$r], tau: &[$r], qdd: &mut [$r]);
            sensors(q: &[$r], qd: &[$r], qdd: &[$r], y: &mut [$r]);
            derivatives(q: &[$r], qd: &[$r], tau: &[$r], out: &mut $crate::Derivatives<'_, $r>);
        );
    };
    (all $r:ty, |$s:ident| $target:expr $(, around $wrap:expr)?) => {
        $crate::forward_dynamics_methods!(required $r, |$s| $target $(, around $wrap)?);
        $crate::forward_dynamics_methods!(@each [$r] [$s] [$target] [$($wrap)?]
            forward_dynamics_derivatives(
                q: &[$r], qd: &[$r], tau: &[$r], out: &mut $crate::Derivatives<'_, $r>
            );
        );
    };
    (@each $r:tt $s:tt $target:tt $wrap:tt $($m:ident($($a:ident: $t:ty),*);)*) => {
        $($crate::forward_dynamics_methods!(@one $r $s $target $wrap $m($($a: $t),*));)*
    };
    (@one [$r:ty] [$s:ident] [$target:expr] [] $m:ident($($a:ident: $t:ty),*)) => {
        fn $m(&mut $s, $($a: $t),*) -> Result<(), $crate::DynamicsError> {
            $crate::DynamicsModel::<$r>::$m(&mut $target, $($a),*)
        }
    };
    (@one [$r:ty] [$s:ident] [$target:expr] [$wrap:expr] $m:ident($($a:ident: $t:ty),*)) => {
        fn $m(&mut $s, $($a: $t),*) -> Result<(), $crate::DynamicsError> {
            $wrap(stringify!($m), || $crate::DynamicsModel::<$r>::$m(&mut $target, $($a),*))
        }
    };
}

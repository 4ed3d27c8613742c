//! Emits straight-line Rust dynamics code for one validated model (RobCoGen style).
//!
//! The generator runs the estimator's own generic algorithms (kinematics, RNEA, sensors) on
//! a *symbolic* scalar [`Sym`]: every arithmetic operation records a node in a hash-consed
//! expression graph instead of computing a number. Constants of the model are folded,
//! structural zeros and ones are pruned (exact comparisons only), common subexpressions are
//! shared, and only what the outputs need is emitted. The symbolic scalar also carries
//! sparse forward-mode derivatives, so the exact Jacobians are emitted as plain code too
//! (no dual numbers at run time, and directions that are structurally zero cost nothing).
//!
//! The emitted module is `no_std`, heap-free, generic over the scalar (`S: Scalar`, so
//! `f32`, `f64` or a dual number), and implements [`dynamocap_estimator::DynamicsModel`]
//! for a unit struct:
//! - `mass_matrix`: the generic core's unit-acceleration RNEA columns, folded; the lower
//!   triangle is emitted and mirrored;
//! - `forward_dynamics`: `M`, the bias `RNEA(q, qd, 0)`, an unrolled Cholesky factor and the
//!   two triangular solves, fused into one function;
//! - `forward_dynamics_derivatives` (what Pinocchio's `computeABADerivatives` computes): the
//!   forward dynamics above, `M^-1 = L^-T L^-1` unrolled, then `d tau/d(q, qd)` of RNEA
//!   (the RNEA-derivative route: `d qdd/dx = -M^-1 d tau/dx`) as short loops over the
//!   derivative directions, link by link, whose loop-invariant coefficients are straight-line
//!   code before the loops (see `sym_rnea_derivative_sections`), and the dense product with
//!   `-M^-1` as a loop;
//! - `derivatives`: the same, plus the sensor readings and their partials in the `3n`
//!   directions `(q, qd, qdd)` by the same loops (motion tangents in the qdd directions too,
//!   pose tangents for markers), and the same assembly as `GenericModel::derivatives`
//!   (`d y/dx += d y/d qdd d qdd/dx`, `d y/d tau = d y/d qdd M^-1`) as a loop.
//!
//! Straight-line kernels are emitted depth-first from the outputs (each value shortly before
//! its first use); the kernels with loops in creation order (see `render`). Fully unrolled
//! derivative code is large (about 100 KB of x86 code for a 6-DoF arm with dense joint
//! rotations), runs from outside the instruction cache and costs flash on the MCU; the loops
//! keep the per-direction work small and cached.
//!
//! The parts, each using only those listed before it: `graph` (the hash-consed expression
//! graph and its folding rules), `symbolic` (the scalar [`Sym`] over it), `names`
//! (identifiers), `hash` (the input files' SHA-256), `render` (one function body as Rust
//! statements), `algorithms` (mass matrix, Cholesky factor and forward dynamics run on
//! [`Sym`]), `derivatives` (the RNEA derivative loops), `kernels` (the six kernel bodies of
//! a model) and `template` (the module text around them).

mod algorithms;
mod derivatives;
mod graph;
mod hash;
mod kernels;
mod names;
mod render;
mod symbolic;
mod template;

pub use hash::sha256_hex;
pub use names::{module_name_for, type_name_for};
pub use symbolic::Sym;
pub use template::{emit_rust, UnsupportedModel};

use crate::load::{load_model_dir, LoadOptions};
use std::path::Path;

/// Loads `model_dir` and writes the generated module for it to `out` (type name from the
/// directory name, see [`type_name_for`]). Returns the type name.
pub fn generate_file(
    model_dir: &Path,
    out: &Path,
    type_name: Option<&str>,
) -> Result<String, Box<dyn std::error::Error>> {
    let model = load_model_dir(model_dir, LoadOptions::default())?;
    let ty = match type_name {
        Some(t) => t.to_string(),
        None => type_name_for(
            &model_dir
                .canonicalize()?
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| model.name.clone()),
        ),
    };
    let code = emit_rust(&model, &ty)?;
    if std::fs::read_to_string(out).ok().as_deref() != Some(code.as_str()) {
        std::fs::write(out, code)?;
    }
    Ok(ty)
}

/// [`generate_file`] for a build script: first the `cargo:rerun-if-changed` lines of the
/// model's `model.toml` and the URDF or `.osim` it names, then the file, and a failure as a
/// panic naming the directory (a build script reports errors no other way). Returns the
/// type name.
pub fn generate_for_build_script(model_dir: &Path, out: &Path, type_name: Option<&str>) -> String {
    println!(
        "cargo:rerun-if-changed={}",
        model_dir.join("model.toml").display()
    );
    let model_file = load_model_dir(model_dir, LoadOptions::default())
        .map_or_else(|_| model_dir.join("model.urdf"), |m| m.urdf_path);
    println!("cargo:rerun-if-changed={}", model_file.display());
    generate_file(model_dir, out, type_name)
        .unwrap_or_else(|e| panic!("generating {}: {e}", model_dir.display()))
}

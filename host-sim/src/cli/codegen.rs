//! `dynamocap codegen`: straight-line Rust dynamics code for a model.

use std::path::PathBuf;

use super::terminal::Stderr;
use dynamocap_host::error::Result;
use dynamocap_host::workflow::emit::emit_to_file;

/// Shown at the end of `dynamocap codegen --help`.
pub const AFTER_HELP: &str = "\
Example:
  dynamocap codegen --model-dir models/arm6 --out /tmp/arm6.rs --type-name Arm6

The file is a `no_std` module implementing dynamocap_estimator::DynamicsModel for
`pub struct <NAME>;`, with the model's constants folded in; `include!` it in a crate that
depends on dynamocap-estimator.";

/// Flags of `dynamocap codegen`.
#[derive(clap::Args, Debug, Clone)]
pub struct CodegenArgs {
    /// Model directory (model.toml + URDF).
    #[arg(long, value_name = "DIR")]
    pub model_dir: PathBuf,
    /// Output Rust file.
    #[arg(long, value_name = "FILE.rs")]
    pub out: PathBuf,
    /// Rust type name [default: from the directory name, e.g. kuka_iiwa7 -> KukaIiwa7].
    #[arg(long, value_name = "NAME")]
    pub type_name: Option<String>,
}

/// `dynamocap codegen`.
pub fn codegen(a: &CodegenArgs, stderr: &mut Stderr) -> Result {
    let (model, type_name) = emit_to_file(&a.model_dir, a.type_name.as_deref(), &a.out, stderr)?;
    println!(
        "wrote {} (type {type_name}, {} joints, {} sensor outputs)",
        a.out.display(),
        model.dof(),
        6 * model.imus.len() + 3 * model.markers.len()
    );
    Ok(())
}

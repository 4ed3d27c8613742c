//! `dynamocap codegen`: straight-line Rust dynamics code for a model.

use std::path::PathBuf;

use super::{load_model, CliError, CliResult, Staged};

/// Shown at the end of `dynamocap codegen --help`.
pub const AFTER_HELP: &str = "\
Example:
  dynamocap codegen --model-dir models/arm6 --out arm6.rs --type-name Arm6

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
pub fn codegen(a: &CodegenArgs) -> CliResult {
    let model = load_model(&a.model_dir, false)?;
    let type_name = match &a.type_name {
        Some(t) => {
            let ok = t.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
                && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
            if !ok {
                return Err(CliError::bad(format!("--type-name {t:?}: not a Rust type name (letters, digits, _; starting with a letter)")));
            }
            t.clone()
        }
        None => {
            let dir = a
                .model_dir
                .canonicalize()
                .unwrap_or_else(|_| a.model_dir.clone());
            let name = dir
                .file_name()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default();
            dynamocap_codegen::emit::type_name_for(&name)
        }
    };
    let code = dynamocap_codegen::emit::emit_rust(&model, &type_name);
    let mut staged = Staged::new();
    let tmp = staged.stage(&a.out)?;
    std::fs::write(&tmp, code).map_err(|e| CliError::bad(format!("{}: {e}", a.out.display())))?;
    staged.commit()?;
    println!(
        "wrote {} (type {type_name}, {} joints, {} sensor outputs)",
        a.out.display(),
        model.dof(),
        6 * model.imus.len() + 3 * model.markers.len()
    );
    Ok(())
}

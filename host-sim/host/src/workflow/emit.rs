//! `dynamocap codegen`'s workflow: straight-line Rust dynamics code for a model directory,
//! written to a file.

use std::path::Path;

use crate::error::{Error, Result};
use crate::inputs::dir_name;
use crate::observer::Observer;
use dynamocap_codegen::LoadedModel;

/// Writes the generated code of the model in `model_dir` to `out` as the type `type_name`
/// (checked to be a Rust type name; default: from the directory name, `kuka_iiwa7` ->
/// `KukaIiwa7`). The model and the type name.
pub fn emit_to_file(
    model_dir: &Path,
    type_name: Option<&str>,
    out: &Path,
    observer: &mut dyn Observer,
) -> Result<(LoadedModel, String)> {
    let (model, mut staged) = super::model_with_outputs(model_dir, &[("--out", out)], observer)?;
    let type_name = match type_name {
        Some(t) => {
            let ok = t.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
                && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
            if !ok {
                return Err(Error::bad(format!("--type-name {t:?}: not a Rust type name (letters, digits, _; starting with a letter)")));
            }
            t.to_string()
        }
        None => dynamocap_codegen::emit::type_name_for(&dir_name(model_dir)),
    };
    let code = dynamocap_codegen::emit::emit_rust(&model, &type_name)
        .map_err(|e| Error::bad(e.to_string()))?;
    staged.write_file(out, |tmp| {
        std::fs::write(tmp, code).map_err(|e| e.to_string())
    })?;
    staged.commit()?;
    Ok((model, type_name))
}

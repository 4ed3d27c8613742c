//! `dynamocap codegen`'s workflow: straight-line Rust dynamics code for a model directory,
//! written to a file.

use std::path::Path;

use crate::error::{Error, Result};
use crate::inputs::{dir_name, load_model};
use crate::io::guard::{check_outputs, InputFiles};
use crate::io::staged::Staged;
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
    let model = load_model(model_dir, false, observer)?;
    let mut inputs = InputFiles::new();
    inputs.add_model(&model);
    check_outputs(&inputs, &[("--out", out)])?;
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
    let code = dynamocap_codegen::emit::emit_rust(&model, &type_name);
    let mut staged = Staged::guarded(&inputs);
    staged.write_file(out, |tmp| {
        std::fs::write(tmp, code).map_err(|e| e.to_string())
    })?;
    staged.commit()?;
    Ok((model, type_name))
}

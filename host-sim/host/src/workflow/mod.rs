//! The command line's workflows without the command line: each reads its inputs, does the
//! work and writes its files (atomically, see [`crate::io::staged`]), hands warnings and
//! progress to an [`crate::observer::Observer`] and returns what the `dynamocap` binary
//! formats and prints. `evaluate`'s workflow is [`crate::evaluate`].

pub mod calibrate;
pub mod decode;
pub mod demo;
pub mod derive_config;
pub mod emit;
pub mod faults;
pub mod human_arm;
pub mod model_eval;
pub mod run;
pub mod simulate;
pub mod starting_config;
pub mod tune;

use std::path::Path;

use crate::error::Result;
use crate::inputs::load_model;
use crate::io::guard::{check_outputs, InputFiles};
use crate::io::staged::Staged;
use crate::observer::Observer;
use dynamocap_codegen::LoadedModel;

/// Loads the model in `model_dir` (its warnings to `observer`) for a workflow that reads
/// only the model: refuses an output (named by its flag) that is one of the model's files or
/// another output, and gives the model and a [`Staged`] set guarded by those files.
fn model_with_outputs(
    model_dir: &Path,
    outputs: &[(&str, &Path)],
    observer: &mut dyn Observer,
) -> Result<(LoadedModel, Staged)> {
    let model = load_model(model_dir, false, observer)?;
    let mut inputs = InputFiles::new();
    inputs.add_model(&model);
    check_outputs(&inputs, outputs)?;
    let staged = Staged::guarded(&inputs);
    Ok((model, staged))
}

//! `dynamocap simulate`'s workflow: a synthetic trial for a model directory written with its
//! report and its noise-free twin.

use std::path::Path;

use crate::error::{Error, Result};
use crate::observer::Observer;
use crate::simulate::{simulate_full, SimError, SimOptions, SimOutput};
use dynamocap_codegen::LoadedModel;

/// A simulation error as a workflow error: a trial that cannot be built is internal, the
/// rest (options, model) bad input.
pub fn sim_error(e: SimError) -> Error {
    match e {
        SimError::Trial(t) => Error::internal(format!("simulate: {t}")),
        other => Error::bad(other.to_string()),
    }
}

/// Where a simulation's files go.
pub struct SimFiles<'a> {
    /// The trial CSV.
    pub out: &'a Path,
    /// The report as JSON, if wanted.
    pub meta: Option<&'a Path>,
    /// The noise-free twin of the trial, if wanted.
    pub clean: Option<&'a Path>,
}

/// Simulates a trial of the model in `model_dir` and writes `files` (all or none); the
/// report's warnings go to `observer`. The model and the simulation's output.
pub fn simulate_to_files(
    model_dir: &Path,
    opts: &SimOptions,
    files: &SimFiles,
    observer: &mut dyn Observer,
) -> Result<(LoadedModel, SimOutput)> {
    let outputs = [
        ("--out", Some(files.out)),
        ("--meta", files.meta),
        ("--clean", files.clean),
    ];
    let given: Vec<(&str, &Path)> = outputs
        .iter()
        .filter_map(|(f, p)| p.map(|p| (*f, p)))
        .collect();
    let (model, mut staged) = super::model_with_outputs(model_dir, &given, observer)?;
    let out = simulate_full(&model, opts).map_err(sim_error)?;
    for w in &out.report.warnings {
        observer.warning(w);
    }
    staged.write_file(files.out, |tmp| {
        out.trial.write_csv(tmp).map_err(|e| e.message)
    })?;
    if let Some(p) = files.meta {
        staged.write_file(p, |tmp| {
            std::fs::write(tmp, out.report.to_json()).map_err(|e| e.to_string())
        })?;
    }
    if let Some(p) = files.clean {
        staged.write_file(p, |tmp| out.clean.write_csv(tmp).map_err(|e| e.message))?;
    }
    staged.commit()?;
    Ok((model, out))
}

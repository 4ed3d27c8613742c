//! `dynamocap config`'s workflow: a starting filter configuration (commented TOML) for a
//! model directory.

use std::path::Path;

use crate::error::Result;
use crate::inputs::{dir_name, load_model};
use crate::observer::Observer;
use crate::shipped::{commented_config, parse_shipped, shipped_config};

/// The shipped configuration for the name of `model_dir`, commented, with a header that
/// says which model and file it is for and how to use it.
pub fn starting_config(model_dir: &Path, observer: &mut dyn Observer) -> Result<String> {
    let model = load_model(model_dir, false, observer)?;
    let name = dir_name(model_dir);
    let (_, shipped_name) = shipped_config(&name);
    let cfg = parse_shipped(&name)?;
    let header = format!(
        "Filter configuration for model \"{}\" ({}), from {shipped_name}.\n\
         Use with: dynamocap run --model-dir {} --trial TRIAL.csv --config THIS.toml",
        model.name,
        model_dir.display(),
        model_dir.display()
    );
    Ok(commented_config(&cfg, &model.imu_names(), &header))
}

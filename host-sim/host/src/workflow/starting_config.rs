//! `dynamocap config`'s workflow: a starting filter configuration (commented TOML) for a
//! model directory, shipped or derived from trials.

use std::path::Path;

use crate::error::Result;
use crate::inputs::{check_model_matches_trial, dir_name, load_model, read_trial};
use crate::observer::Observer;
use crate::shipped::{commented_config, parse_shipped, shipped_config};
use crate::workflow::derive_config::derive_config;

/// Without `trials`, the shipped configuration for the name of `model_dir`; with them, the
/// configuration derived from their IMU columns ([`derive_config`]). Commented, with a header
/// that says which model and source it is for and how to use it.
pub fn starting_config(
    model_dir: &Path,
    trials: &[&Path],
    observer: &mut dyn Observer,
) -> Result<String> {
    let model = load_model(model_dir, false, observer)?;
    let use_with = format!(
        "Use with: dynamocap run --model-dir {} --trial TRIAL.csv --config THIS.toml",
        model_dir.display()
    );
    if !trials.is_empty() {
        let imu_only =
            crate::calibrate::imu_measurements_only(&crate::config::RunConfig::default());
        let mut read = Vec::new();
        for p in trials {
            let t = read_trial(p, false, observer)?;
            check_model_matches_trial(&model, &t, p, &imu_only, None)?;
            read.push((p.display().to_string(), t));
        }
        let named: Vec<(String, &crate::io::Trial)> =
            read.iter().map(|(n, t)| (n.clone(), t)).collect();
        let d = derive_config(&model, &named)?;
        let header = format!(
            "Filter configuration for model \"{}\" ({}), derived by `dynamocap config --trial` from\n{}.\n{use_with}",
            model.name,
            model_dir.display(),
            trials.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
        );
        return Ok(d.commented(&model, &header));
    }
    let name = dir_name(model_dir);
    let (_, shipped_name) = shipped_config(&name);
    let cfg = parse_shipped(&name)?;
    let header = format!(
        "Filter configuration for model \"{}\" ({}), from {shipped_name}.\n{use_with}",
        model.name,
        model_dir.display(),
    );
    Ok(commented_config(&cfg, &model.imu_names(), &header))
}

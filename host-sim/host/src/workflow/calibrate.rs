//! `dynamocap calibrate`'s workflow: the IMU registration from a trial's IMU columns alone,
//! written as a calibrated model directory (model.toml, a copy of the URDF, and the
//! configuration used as filter.toml).

use std::path::Path;

use super::run::RunInputs;
use crate::calibrate::{calibrate, imu_only, write_calibrated_model, Calibration};
use crate::error::{Error, Result};
use crate::io::guard::{same_file, InputFiles};
use crate::io::staged::{Staged, StagingDir};
use crate::observer::Observer;
use crate::shipped::commented_config;

/// What `calibrate` is asked to do.
pub struct CalibrateRequest<'a> {
    /// The model directory.
    pub model_dir: &'a Path,
    /// The trial (only `t` and the model's IMU columns are read).
    pub trial: &'a Path,
    /// The calibrated model directory to write (created if needed).
    pub out: &'a Path,
    /// A known start pose, rad, tool joint order.
    pub q0: Option<&'a [f64]>,
    /// The configuration [default: the model directory's].
    pub config: Option<&'a Path>,
    /// Refuse a trial whose time stamps do not strictly increase.
    pub strict_time: bool,
    /// Replace the files of an existing `out` that calibrate writes (never in the model
    /// directory itself, never an input).
    pub force: bool,
}

/// A calibration written to its directory.
pub struct Calibrated {
    /// The calibration.
    pub calibration: Calibration,
    /// Samples of the trial.
    pub samples: usize,
}

/// Calibrates the registration of `req.model_dir` from `req.trial` and writes the
/// calibrated model directory `req.out`, all its files or none: written into a temporary
/// directory beside it (same parent), which becomes `req.out` when that does not exist, or
/// whose files replace those in `req.out` as one set (see [`Staged::commit`]). Refused before
/// any work: `req.out` being the model directory, a file it would replace being an input,
/// and (without `req.force`) an existing `req.out` holding any of the files it writes.
pub fn calibrate_to_dir(req: &CalibrateRequest, observer: &mut dyn Observer) -> Result<Calibrated> {
    // the configuration as given: calibrate uses its IMU measurements only, and it is written
    // beside the calibrated model.toml
    let inputs = RunInputs::read(
        req.model_dir,
        req.trial,
        req.config,
        req.strict_time,
        true,
        observer,
    )?;
    let RunInputs {
        model,
        trial: full,
        cfg,
        files: inputs_files,
    } = inputs;
    let trial = imu_only(&full, &model.imu_names())?;
    drop(full);
    if let Some(q) = req.q0 {
        if q.len() != model.dof() {
            return Err(Error::bad(format!(
                "--q0 has {} values, the model has {} joints ({})",
                q.len(),
                model.dof(),
                model.joint_names().join(", ")
            )));
        }
    }
    let files = output_files(&model, req, &inputs_files)?;
    let cal = calibrate(&model, &trial, &cfg, req.q0)
        .map_err(|e| Error::bad(format!("{}: {e}", req.trial.display())))?;
    let header = format!(
        "Filter configuration written by `dynamocap calibrate` with this calibrated model\n(from {}); `dynamocap run --model-dir` on this directory uses it by default.",
        match req.config {
            Some(p) => p.display().to_string(),
            None => format!("the default for {}", req.model_dir.display()),
        }
    );
    let text = commented_config(&cfg, &model.imu_names(), &header);
    let staging = StagingDir::beside(req.out, "calibrate")?;
    write_calibrated_model(&model, &cal, &staging.0).map_err(|e| Error::bad(e.to_string()))?;
    let dst = staging.0.join(crate::inputs::MODEL_DIR_CONFIG);
    std::fs::write(&dst, text).map_err(|e| Error::bad(format!("{}: {e}", dst.display())))?;
    if req.out.exists() {
        // replace the files in the existing directory as one set (put back on a failure)
        let mut staged = Staged::guarded(&inputs_files);
        for name in &files {
            staged.adopt(staging.0.join(name), &req.out.join(name))?;
        }
        staged.commit()?;
    } else {
        // a new directory appears whole or not at all
        std::fs::rename(&staging.0, req.out)
            .map_err(|e| Error::bad(format!("{}: cannot create: {e}", req.out.display())))?;
    }
    Ok(Calibrated {
        calibration: cal,
        samples: trial.len(),
    })
}

/// The names of the files calibrate writes into `req.out` (model.toml, the URDF's copy,
/// filter.toml), checked: `req.out` is not the model directory, holds none of them unless
/// `req.force`, and none of them is an input.
fn output_files(
    model: &dynamocap_codegen::LoadedModel,
    req: &CalibrateRequest,
    inputs: &InputFiles,
) -> Result<Vec<String>> {
    let out = req.out;
    if out.exists() && !out.is_dir() {
        return Err(Error::bad(format!(
            "--out {}: exists and is not a directory",
            out.display()
        )));
    }
    if same_file(out, &model.dir) || same_file(out, req.model_dir) {
        return Err(Error::bad(format!(
            "--out {} is the model directory {}: calibrate never replaces the model it reads \
             (not even with --force); choose another directory",
            out.display(),
            req.model_dir.display()
        )));
    }
    let urdf = model
        .urdf_path
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "model.urdf".into());
    let names = vec![
        "model.toml".to_string(),
        urdf,
        crate::inputs::MODEL_DIR_CONFIG.to_string(),
    ];
    for n in &names {
        let dest = out.join(n);
        if let Some((what, p)) = inputs.find(&dest) {
            return Err(Error::bad(format!(
                "--out {}: calibrate would replace {} which is {what} {}: a command never \
                 writes over one of its inputs; choose another directory",
                out.display(),
                dest.display(),
                p.display()
            )));
        }
    }
    let existing: Vec<&String> = names.iter().filter(|n| out.join(n).exists()).collect();
    if !existing.is_empty() && !req.force {
        return Err(Error::bad(format!(
            "--out {} already holds {}, which calibrate would replace; use --force to replace \
             them, or choose a new directory",
            out.display(),
            existing
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    Ok(names)
}

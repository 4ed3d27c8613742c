//! `dynamocap calibrate`'s workflow: the IMU registration from a trial's IMU columns alone,
//! written as a calibrated model directory (model.toml, a copy of the URDF, and the
//! configuration used as filter.toml).

use std::path::Path;

use super::run::RunInputs;
use crate::calibrate::{calibrate, imu_only, write_calibrated_model, Calibration};
use crate::error::{Error, Result};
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
}

/// A calibration written to its directory.
pub struct Calibrated {
    /// The calibration.
    pub calibration: Calibration,
    /// Samples of the trial.
    pub samples: usize,
}

/// Calibrates the registration of `req.model_dir` from `req.trial` and writes the
/// calibrated model directory `req.out`: files written into a temporary directory inside it
/// and moved into place only when all are written.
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
    let out = req.out;
    if out.exists() && !out.is_dir() {
        return Err(Error::bad(format!(
            "--out {}: exists and is not a directory",
            out.display()
        )));
    }
    let cal = calibrate(&model, &trial, &cfg, req.q0)
        .map_err(|e| Error::bad(format!("{}: {e}", req.trial.display())))?;
    std::fs::create_dir_all(out).map_err(|e| Error::bad(format!("{}: {e}", out.display())))?;
    let tmp = out.join(format!(".calibrate.{}.tmp", std::process::id()));
    let result = (|| -> Result {
        write_calibrated_model(&model, &cal, &tmp).map_err(|e| Error::bad(e.to_string()))?;
        let header = format!(
            "Filter configuration written by `dynamocap calibrate` with this calibrated model\n(from {}); `dynamocap run --model-dir` on this directory uses it by default.",
            match req.config {
                Some(p) => p.display().to_string(),
                None => format!("the default for {}", req.model_dir.display()),
            }
        );
        let text = commented_config(&cfg, &model.imu_names(), &header);
        let dst = tmp.join(crate::inputs::MODEL_DIR_CONFIG);
        std::fs::write(&dst, text).map_err(|e| Error::bad(format!("{}: {e}", dst.display())))?;
        let entries = std::fs::read_dir(&tmp)
            .map_err(|e| Error::internal(format!("{}: {e}", tmp.display())))?;
        for e in entries.flatten() {
            let dest = out.join(e.file_name());
            std::fs::rename(e.path(), &dest)
                .map_err(|err| Error::bad(format!("{}: {err}", dest.display())))?;
        }
        Ok(())
    })();
    let _ = std::fs::remove_dir_all(&tmp);
    result?;
    Ok(Calibrated {
        calibration: cal,
        samples: trial.len(),
    })
}

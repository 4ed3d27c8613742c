//! Reading a workflow's inputs with errors that name the file, line and column: model
//! directories, trials, filter configurations, and the check that a trial carries every
//! column the model and configuration need.

use std::path::Path;

use crate::config::RunConfig;
use crate::error::{Error, Result};
use crate::io::Trial;
use crate::observer::Observer;
use dynamocap_codegen::{load_model_dir, LoadOptions, LoadedModel};

/// The name of a directory (after resolving `.` and `..`), e.g. `kuka_iiwa7`.
pub fn dir_name(dir: &Path) -> String {
    let d = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
    d.file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default()
}

/// Loads a model directory; load problems are bad input, load warnings (suspicious inertia,
/// ..) go to `observer` prefixed with the directory.
pub fn load_model(dir: &Path, strict: bool, observer: &mut dyn Observer) -> Result<LoadedModel> {
    let m = load_model_dir(dir, LoadOptions { strict }).map_err(|e| Error::bad(e.to_string()))?;
    for w in &m.warnings {
        observer.warning(&format!("{}: {w}", dir.display()));
    }
    Ok(m)
}

/// Reads a trial CSV; a located error on failure. Time stamps that do not increase are a
/// warning to `observer` listing their lines (the estimator counts them as time anomalies),
/// or an error with `strict_time`.
pub fn read_trial(path: &Path, strict_time: bool, observer: &mut dyn Observer) -> Result<Trial> {
    let trial = Trial::read(path).map_err(|e| Error::bad(locate_header(e)))?;
    let problems = trial.check_time();
    if !problems.is_empty() {
        if strict_time {
            return Err(Error::bad(
                trial
                    .require_monotonic_time()
                    .err()
                    .map(|e| e.to_string())
                    .unwrap_or_else(|| format!("{}: time does not increase", path.display())),
            ));
        }
        let shown: Vec<String> = problems
            .iter()
            .take(10)
            .map(|p| p.line.to_string())
            .collect();
        let more = if problems.len() > 10 {
            format!(" and {} more", problems.len() - 10)
        } else {
            String::new()
        };
        observer.warning(&format!(
            "{}: {} time stamp{} not after the previous one, on line{} {}{more}; the estimator \
             counts them as time anomalies (use --strict-time to refuse such a trial)",
            path.display(),
            problems.len(),
            if problems.len() == 1 { " is" } else { "s are" },
            if problems.len() == 1 { "" } else { "s" },
            shown.join(", ")
        ));
    }
    Ok(trial)
}

/// The `Display` of a reader error, located at line 1 when the problem is in the header
/// (missing or partial column blocks) and the reader gave no line.
pub fn locate_header(e: crate::io::TrialError) -> String {
    use crate::io::ErrorKind as k;
    let header_kind = matches!(
        e.kind,
        k::MissingColumn | k::PartialBlock | k::EmptyFile | k::MissingTimeColumn
    );
    if e.line.is_none() && header_kind {
        format!("{}:1: {}", e.path.display(), e.message)
    } else {
        e.to_string()
    }
}

/// The file name of a model directory's own filter configuration (calibrate writes it).
pub const MODEL_DIR_CONFIG: &str = "filter.toml";

/// The configuration a command uses without `--config`: `<model dir>/filter.toml` when the
/// directory has one (calibrate writes the configuration it used beside its model.toml, so a
/// calibrated directory keeps its system's settings whatever it is called), else the shipped
/// one for the directory's name. (`run` and `calibrate` derive one from the trial instead when
/// the name has no shipped file: `workflow::derive_config::derives_for`.)
pub fn default_config(model_dir: &Path) -> Result<RunConfig> {
    let p = model_dir.join(MODEL_DIR_CONFIG);
    if p.is_file() {
        return read_config(Some(&p));
    }
    crate::shipped::parse_shipped(&dir_name(model_dir))
}

/// The configuration of `config` when given, else the model directory's default (see
/// [`default_config`]).
pub fn config_or_default(config: Option<&Path>, model_dir: &Path) -> Result<RunConfig> {
    match config {
        Some(p) => read_config(Some(p)),
        None => default_config(model_dir),
    }
}

/// Reads a filter configuration file (`None`: the built-in defaults).
pub fn read_config(path: Option<&Path>) -> Result<RunConfig> {
    match path {
        Some(p) => RunConfig::read(p).map_err(|e| Error::bad(e.to_string())),
        None => Ok(RunConfig::default()),
    }
}

/// Checks that `trial` carries every column the model and configuration need, with a
/// message naming the trial (line 1, the header), the model.toml and the names that differ.
pub fn check_model_matches_trial(
    model: &LoadedModel,
    trial: &Trial,
    trial_path: &Path,
    cfg: &RunConfig,
    cfg_path: Option<&Path>,
) -> Result {
    let model_toml = model.dir.join("model.toml");
    let trial_imus = trial.imu_names();
    let unknown: Vec<&String> = trial_imus
        .iter()
        .filter(|n| !model.imu_info.iter().any(|s| &s.name == *n))
        .collect();
    for s in &model.imu_info {
        match trial.imu_block(&s.name) {
            Ok(Some(_)) => {}
            Ok(None) => {
                let hint = if unknown.is_empty() {
                    String::new()
                } else {
                    let col = unknown
                        .first()
                        .and_then(|u| first_column_of(trial, u))
                        .map(|c| format!(" (first at column {c})"))
                        .unwrap_or_default();
                    format!(
                        "; the trial has IMU{} {} that {} not in the model{col}",
                        if unknown.len() == 1 { "" } else { "s" },
                        unknown
                            .iter()
                            .map(|u| format!("\"{u}\""))
                            .collect::<Vec<_>>()
                            .join(", "),
                        if unknown.len() == 1 { "is" } else { "are" }
                    )
                };
                return Err(Error::bad(format!(
                    "{}:1: the model {} has IMU \"{}\" but the trial has no column \"{}.gyr_x\" (nor the rest of its block){hint}; \
                     use the model directory the trial was recorded with",
                    trial_path.display(),
                    model_toml.display(),
                    s.name,
                    s.name
                )));
            }
            Err(e) => return Err(Error::bad(locate_header(e))),
        }
    }
    if cfg.measurements.markers {
        for s in &model.marker_info {
            match trial.marker(&s.name) {
                Ok(Some(_)) => {}
                Ok(None) => {
                    return Err(Error::bad(format!(
                        "{}:1: measurements.markers = true, but the trial has no column \"{}.x\" for marker \"{}\" of {}",
                        trial_path.display(),
                        s.name,
                        s.name,
                        model_toml.display()
                    )))
                }
                Err(e) => return Err(Error::bad(locate_header(e))),
            }
        }
    }
    if cfg.measurements.encoders {
        for j in model.coordinates() {
            let c = format!("{}.q", j.name);
            if !trial.has_column(&c) {
                return Err(Error::bad(format!(
                    "{}:1: measurements.encoders = true, but the trial has no column \"{c}\" (joint of {})",
                    trial_path.display(),
                    model_toml.display()
                )));
            }
        }
    }
    if let crate::config::ZeroTorqueMode::Flag(c) = &cfg.measurements.zero_torque {
        trial.flag(c).map_err(|e| Error::bad(e.to_string()))?.ok_or_else(|| {
            Error::bad(format!(
                "{}:1: measurements.zero_torque = \"flag:{c}\", but the trial has no column \"{c}\"",
                trial_path.display()
            ))
        })?;
    }
    for name in cfg.noise.imu.keys() {
        if !model.imu_info.iter().any(|s| &s.name == name) {
            let loc = cfg_path
                .map(|p| locate_in_toml(p, &format!("noise.imu.{name}")))
                .unwrap_or_else(|| "configuration".into());
            return Err(Error::bad(format!(
                "{loc}: [noise.imu.{name}]: the model {} has no IMU \"{name}\" (its IMUs: {})",
                model_toml.display(),
                model.imu_names().join(", ")
            )));
        }
    }
    Ok(())
}

/// 1-based file column of the first column named `<prefix>.*`.
fn first_column_of(trial: &Trial, prefix: &str) -> Option<usize> {
    let p = format!("{prefix}.");
    // `t` is one of the file's columns but not of `columns()`; it is normally first
    trial
        .columns()
        .iter()
        .position(|c| c.starts_with(&p))
        .map(|i| i + 2)
}

/// `path:line:col` of the first line of a TOML file that mentions `key` (a dotted table
/// name), or `path` alone.
pub fn locate_in_toml(path: &Path, key: &str) -> String {
    let last = key.rsplit('.').next().unwrap_or(key);
    let capped = dynamocap_codegen::files::read_text_capped(
        path,
        crate::config::CONFIG_LIMIT,
        "configuration",
    );
    if let Ok(text) = capped {
        for (i, line) in text.lines().enumerate() {
            let l = line.trim_start();
            if l.starts_with('#') {
                continue;
            }
            if l.contains(key) || (l.starts_with('[') && l.contains(last)) {
                let col = line.find(last).map(|c| c + 1).unwrap_or(1);
                return format!("{}:{}:{col}", path.display(), i + 1);
            }
        }
    }
    path.display().to_string()
}

//! Evaluation over a data directory: every trial of every model directory, every measurement
//! set the trial supports, the registration as given and as calibrated from the trial's own
//! IMU data, each run scored against the ground truth (what `dynamocap evaluate` prints and
//! BENCHMARKS.md reports).

use std::path::{Path, PathBuf};

use crate::config::RunConfig;
use crate::error::{Error, Result};
use crate::inputs::{check_model_matches_trial, load_model, read_trial};
use crate::io::Trial;
use crate::observer::{Observer, Quiet};
use crate::pipeline::{first_sample_pose, Precision, RunOptions};
use crate::report::Events;
use crate::score::{run_with_progress, RmsdSet};
use dynamocap_codegen::LoadedModel;

/// The measurement sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeasurementSet {
    /// Gyroscopes and accelerometers.
    Imu,
    /// IMU + optical markers.
    ImuMarkers,
    /// IMU + markers + zero-torque pseudo-measurements in the free swing.
    ImuMarkersZeroTorque,
}

impl MeasurementSet {
    /// The name in the JSON output and the table.
    pub fn name(self) -> &'static str {
        match self {
            MeasurementSet::Imu => "imu",
            MeasurementSet::ImuMarkers => "imu+markers",
            MeasurementSet::ImuMarkersZeroTorque => "imu+markers+zero_torque",
        }
    }
}

/// One evaluated run.
#[derive(Clone, Debug)]
pub struct Entry {
    /// Model directory name.
    pub model: String,
    /// Trial number.
    pub trial: u32,
    /// Measurement set.
    pub measurements: MeasurementSet,
    /// `true`: registration calibrated from the trial's IMU data.
    pub calibrated: bool,
    /// The scores.
    pub rmsd: RmsdSet,
    /// The base tilt (deg) calibrate estimated and used (`estimate.gravity_tilt`), else `None`.
    pub gravity_tilt_deg: Option<f64>,
    /// Why this run failed (a trial that does not read or match the model, a calibration
    /// that stops): the other runs go on, and `evaluate` exits with status 2 at the end.
    pub error: Option<String>,
    /// What the filter reported about the run (gaps, lost motion, rejected blocks, ...).
    pub events: Option<crate::report::Events>,
}

impl Entry {
    /// The entry of one run: its scores and base tilt, or why it failed (said as a warning
    /// to `observer`).
    pub fn new(
        model: &str,
        trial: u32,
        set: MeasurementSet,
        calibrated: bool,
        result: Result<(RmsdSet, Option<f64>)>,
        observer: &mut dyn Observer,
    ) -> Self {
        let (rmsd, gravity_tilt_deg, error) = match result {
            Ok((rmsd, tilt)) => (rmsd, tilt, None),
            Err(e) => {
                observer.warning(&format!("{e}; the other runs go on"));
                let none = RmsdSet {
                    whole: None,
                    after_1s: None,
                    free_swing: None,
                };
                (none, None, Some(e.to_string()))
            }
        };
        Entry {
            model: model.to_string(),
            trial,
            measurements: set,
            calibrated,
            rmsd,
            gravity_tilt_deg,
            error,
            events: None,
        }
    }

    /// The entry with the events of the run it scores.
    pub fn with_events(mut self, events: Option<crate::report::Events>) -> Self {
        self.events = events;
        self
    }
}

/// The model directories under a data directory (the subdirectories holding a
/// `model.toml`), sorted; none is bad input.
pub fn model_dirs(data: &Path) -> Result<Vec<PathBuf>> {
    let rd = std::fs::read_dir(data).map_err(|e| Error::bad(format!("{}: {e}", data.display())))?;
    let mut dirs: Vec<PathBuf> = rd
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.join("model.toml").is_file())
        .collect();
    dirs.sort();
    if dirs.is_empty() {
        return Err(Error::bad(format!(
            "{}: no model directory (<model>/model.toml) found",
            data.display()
        )));
    }
    Ok(dirs)
}

/// Trial files `trial_N.csv` of a directory, sorted by N.
pub fn trial_files(dir: &Path) -> Result<Vec<(u32, PathBuf)>> {
    let rd = std::fs::read_dir(dir).map_err(|e| Error::bad(format!("{}: {e}", dir.display())))?;
    let mut v = Vec::new();
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        if let Some(n) = name
            .strip_prefix("trial_")
            .and_then(|s| s.strip_suffix(".csv"))
            .and_then(|s| s.parse::<u32>().ok())
        {
            v.push((n, e.path()));
        }
    }
    v.sort();
    Ok(v)
}

/// The configuration for a model directory name: `<config_dir>/<name>.toml`, else (with a
/// warning to `observer` when `config_dir` is given) the shipped one.
pub fn model_config(
    config_dir: Option<&Path>,
    name: &str,
    observer: &mut dyn Observer,
) -> Result<RunConfig> {
    if let Some(d) = config_dir {
        let p = d.join(format!("{name}.toml"));
        if p.is_file() {
            return RunConfig::read(&p).map_err(|e| Error::bad(e.to_string()));
        }
        observer.warning(&format!(
            "{}: not found; using the shipped configuration for \"{name}\"",
            p.display()
        ));
    }
    crate::shipped::parse_shipped(name)
}

/// The sets the trial supports.
fn measurement_sets(model: &LoadedModel, trial: &Trial) -> Vec<MeasurementSet> {
    let mut v = vec![MeasurementSet::Imu];
    let markers = !model.marker_info.is_empty()
        && model
            .marker_info
            .iter()
            .all(|s| matches!(trial.marker(&s.name), Ok(Some(_))));
    if markers {
        v.push(MeasurementSet::ImuMarkers);
        if matches!(trial.flag("free_swing"), Ok(Some(_))) {
            v.push(MeasurementSet::ImuMarkersZeroTorque);
        }
    }
    v
}

fn config_for(base: &RunConfig, set: MeasurementSet) -> RunConfig {
    let mut c = base.clone();
    match set {
        MeasurementSet::Imu => {}
        MeasurementSet::ImuMarkers => c.measurements.markers = true,
        MeasurementSet::ImuMarkersZeroTorque => {
            c.measurements.markers = true;
            c.measurements.zero_torque = crate::config::ZeroTorqueMode::Flag("free_swing".into());
        }
    }
    c
}

/// Evaluates every model and trial under `data` (its warnings and progress are dropped: see
/// [`evaluate_all_reporting`]).
pub fn evaluate_all(
    data: &Path,
    config_dir: Option<&Path>,
    precision: Precision,
) -> Result<Vec<Entry>> {
    evaluate_all_reporting(data, config_dir, precision, &mut Quiet)
}

/// [`evaluate_all`] with its warnings (a run that failed, a missing configuration or trial)
/// and its progress (one step per trial, as the task `evaluate`) going to `observer`.
pub fn evaluate_all_reporting(
    data: &Path,
    config_dir: Option<&Path>,
    precision: Precision,
    observer: &mut dyn Observer,
) -> Result<Vec<Entry>> {
    let models = model_dirs(data)?;
    let mut jobs = Vec::new();
    for dir in &models {
        let name = dir
            .file_name()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let trials = trial_files(dir)?;
        if trials.is_empty() {
            observer.warning(&format!("{}: no trial_N.csv", dir.display()));
            continue;
        }
        jobs.push((dir.clone(), name, trials));
    }
    let total: usize = jobs.iter().map(|j| j.2.len()).sum();
    let progress = |observer: &mut dyn Observer, done| {
        if total > 0 {
            observer.progress("evaluate", done, total)
        }
    };
    let mut done = 0;
    let mut entries = Vec::new();
    for (dir, name, trials) in jobs {
        let model = load_model(&dir, false, observer)?;
        let base = model_config(config_dir, &name, observer)?;
        for (n, path) in trials {
            progress(observer, done);
            match read_trial(&path, false, observer).and_then(|trial| {
                check_model_matches_trial(&model, &trial, &path, &base, None)?;
                Ok(trial)
            }) {
                Ok(trial) => entries.extend(evaluate_trial(
                    &model, &name, n, &path, &trial, &base, precision, observer,
                )),
                Err(e) => entries.push(Entry::new(
                    &name,
                    n,
                    MeasurementSet::Imu,
                    false,
                    Err(e),
                    observer,
                )),
            }
            done += 1;
        }
    }
    progress(observer, total);
    Ok(entries)
}

/// Every run of one trial (see [`evaluate_all`]); a run that fails is an entry with its
/// error, and the trial's other runs go on.
#[allow(clippy::too_many_arguments)]
fn evaluate_trial(
    model: &LoadedModel,
    name: &str,
    n: u32,
    path: &Path,
    trial: &Trial,
    base: &RunConfig,
    precision: Precision,
    observer: &mut dyn Observer,
) -> Vec<Entry> {
    let opts = RunOptions {
        precision,
        ..RunOptions::default()
    };
    let mut entries = Vec::new();
    for set in measurement_sets(model, trial) {
        let cfg = config_for(base, set);
        let mut events = None;
        let given = run_with_progress(model, trial, &cfg, &opts, "", observer).map(|out| {
            events = Some(Events::of(&out));
            (RmsdSet::of(model, trial, &out), None)
        });
        entries.push(Entry::new(name, n, set, false, given, observer).with_events(events));
        if set == MeasurementSet::Imu {
            // the registration from this trial's IMU data, started at its first-sample pose
            let mut cal_events = None;
            let mut calibrated = || {
                let q0 = first_sample_pose(model, trial, &cfg);
                let cal = crate::calibrate::calibrate(model, trial, &cfg, q0.as_deref())
                    .map_err(|e| Error::bad(format!("{}: calibrate: {e}", path.display())))?;
                let out =
                    run_with_progress(&cal.apply(model), trial, &cfg, &opts, "", &mut *observer)?;
                let tilt = cal.accepted_gravity().map(|g| g.tilt_deg);
                cal_events = Some(Events::of(&out));
                Ok((RmsdSet::of(model, trial, &out), tilt))
            };
            let calibrated = calibrated();
            entries
                .push(Entry::new(name, n, set, true, calibrated, observer).with_events(cal_events));
        }
    }
    entries
}

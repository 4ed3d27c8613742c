//! `dynamocap tune`'s workflow: the grid (or a coordinate search over it) scored by the
//! cross-trial consistency of the calibrated registration (see [`crate::tune`]), the best
//! setting checked for lying at the end of its axis and written as a configuration.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::calibrate::{imu_measurements_only, imu_only};
use crate::error::{Error, Result};
use crate::inputs::{check_model_matches_trial, config_or_default, load_model, read_trial};
use crate::io::guard::{check_outputs, InputFiles};
use crate::io::staged::Staged;
use crate::observer::Observer;
use crate::pipeline::first_sample_pose;
use crate::shipped::commented_config;
use crate::tune::{
    coordinate_search, settings, start_indices, tune, GridAxis, Setting, SettingScore,
};

/// Where each trial's start pose comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StartPose {
    /// The trial's first-sample `<joint>.q` columns where present.
    FirstSample,
    /// What `calibrate` uses without a start pose (the configuration's pose or a static fit).
    Config,
}

/// How the grid is searched.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SearchMode {
    /// Every combination of the axes' values.
    Grid,
    /// One axis at a time from the base configuration's values, see
    /// [`crate::tune::coordinate_search`].
    Coordinate,
}

/// What `tune` is asked to do.
pub struct TuneRequest<'a> {
    /// The model directory.
    pub model_dir: &'a Path,
    /// Two or more trials of one sensor mounting.
    pub trials: &'a [PathBuf],
    /// The base configuration [default: the model directory's].
    pub config: Option<&'a Path>,
    /// The grid axes, `section.key=v1,v2,..`.
    pub grid: &'a [String],
    /// Start pose of each trial.
    pub start: StartPose,
    /// Write the base configuration with the best setting here.
    pub out: Option<&'a Path>,
    /// How the grid is searched.
    pub search: SearchMode,
    /// Calibrations run at once [default: the machine's cores].
    pub threads: Option<usize>,
}

/// The ranking `tune` found.
pub struct Tuned {
    /// The grid's axes.
    pub axes: Vec<GridAxis>,
    /// Every setting of the grid.
    pub grid: Vec<Setting>,
    /// The scores of the settings searched, best first (the first is finite).
    pub scores: Vec<SettingScore>,
    /// Sweeps of the coordinate search (`None` for the whole grid).
    pub sweeps: Option<usize>,
    /// What was searched, for the ranking's title and the written configuration.
    pub searched: String,
    /// Number of trials.
    pub trials: usize,
}

impl Tuned {
    /// The best setting's score.
    pub fn best(&self) -> &SettingScore {
        &self.scores[0]
    }

    /// `key = value` of the best setting, per axis.
    pub fn best_values(&self) -> Vec<String> {
        self.axes
            .iter()
            .zip(&self.best().labels)
            .map(|(ax, l)| format!("{} = {l}", ax.key))
            .collect()
    }
}

/// Runs `tune`: reads the inputs, searches, warns (to `observer`) where the best value is at
/// the end of its axis, writes `req.out`; progress as the task `tune`.
pub fn tune_grid(req: &TuneRequest, observer: &mut dyn Observer) -> Result<Tuned> {
    let model = load_model(req.model_dir, false, observer)?;
    let base = config_or_default(req.config, req.model_dir)?;
    let mut inputs = InputFiles::new();
    inputs.add_model(&model);
    for p in req.trials {
        inputs.add("the trial --trial", p);
    }
    if let Some(c) = req.config {
        inputs.add("the configuration --config", c);
    }
    if let Some(out) = req.out {
        check_outputs(&inputs, &[("--out", out)])?;
    }
    let axes: Vec<GridAxis> = req
        .grid
        .iter()
        .map(|g| GridAxis::parse(g).map_err(Error::bad))
        .collect::<Result<_>>()?;
    for (i, ax) in axes.iter().enumerate() {
        if axes[..i].iter().any(|b| b.key == ax.key) {
            return Err(Error::bad(format!("--grid {}: given twice", ax.key)));
        }
    }
    // the settings are the base as given with the grid's values (what --out writes);
    // calibrate uses their IMU measurements only
    let grid = settings(&base, &axes).map_err(|e| Error::bad(format!("--grid {e}")))?;
    let imu_base = imu_measurements_only(&base);
    let mut trials = Vec::new();
    let mut q0 = Vec::new();
    for p in req.trials {
        let full = read_trial(p, false, observer)?;
        check_model_matches_trial(&model, &full, p, &imu_base, req.config)?;
        q0.push(match req.start {
            StartPose::FirstSample => first_sample_pose(&model, &full, &base),
            StartPose::Config => None,
        });
        trials.push(imu_only(&full, &model.imu_names())?);
    }
    let threads = req.threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    if threads == 0 {
        return Err(Error::bad("--threads must be at least 1"));
    }
    let total = grid.len() * trials.len();
    // the calibrations report from several threads
    let shared = Mutex::new(&mut *observer);
    let report = |d: usize, t: usize| {
        if let (true, Ok(mut o)) = (total > 0, shared.lock()) {
            o.progress("tune", d, t);
        }
    };
    let (scores, sweeps) = match req.search {
        SearchMode::Grid => (
            tune(&model, &trials, &q0, &grid, threads, &report)
                .map_err(|e| Error::bad(e.to_string()))?,
            None,
        ),
        SearchMode::Coordinate => {
            let start = start_indices(&base, &axes);
            let r = coordinate_search(&model, &trials, &q0, &axes, &grid, &start, threads, &report)
                .map_err(|e| Error::bad(e.to_string()))?;
            (r.scores, Some(r.sweeps))
        }
    };
    let searched = match sweeps {
        None => format!("the whole grid of {} settings", grid.len()),
        Some(k) => format!(
            "a coordinate search: {} of the grid's {} settings in {k} sweeps",
            scores.len(),
            grid.len()
        ),
    };
    let best = scores
        .first()
        .filter(|s| s.score_deg.is_finite())
        .ok_or_else(|| {
            let why = scores
                .first()
                .and_then(|s| s.error.clone())
                .unwrap_or_default();
            Error::bad(format!(
                "no setting could be calibrated on every trial ({why})"
            ))
        })?;
    // a best value at the end of its axis may lie beyond the grid
    for (ax, label) in axes.iter().zip(&best.labels) {
        let n = ax.values.len();
        if n >= 3 && (ax.values[0].to_string() == *label || ax.values[n - 1].to_string() == *label)
        {
            observer.warning(&format!(
                "the best {} = {label} is at the end of its grid: the optimum may lie beyond it, extend the grid",
                ax.key
            ));
        }
    }
    let tuned = Tuned {
        axes,
        grid,
        scores,
        sweeps,
        searched,
        trials: trials.len(),
    };
    if let Some(out) = req.out {
        write_tuned(req, &tuned, &model.imu_names(), out, &inputs)?;
    }
    Ok(tuned)
}

/// Writes the base configuration with the best setting to `out`, commented with how it was
/// chosen.
fn write_tuned(
    req: &TuneRequest,
    tuned: &Tuned,
    imu_names: &[String],
    out: &Path,
    inputs: &InputFiles,
) -> Result {
    let best = tuned.best();
    let header = format!(
        "Filter configuration chosen by `dynamocap tune` for {}:\n{}\n(registration consistency {:.3} deg RMS across the trials {})\nover the grid {} ({}).",
        req.model_dir.display(),
        tuned.best_values().join(", "),
        best.score_deg,
        req.trials
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", "),
        req.grid.join(" "),
        tuned.searched
    );
    let text = commented_config(&tuned.grid[best.setting].cfg, imu_names, &header);
    let mut staged = Staged::guarded(inputs);
    staged.write_file(out, |tmp| {
        std::fs::write(tmp, text).map_err(|e| e.to_string())
    })?;
    staged.commit()
}

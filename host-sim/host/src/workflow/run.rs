//! `dynamocap run`'s workflow: a model, a trial and a configuration read and checked against
//! each other, one run (optionally smoothed) scored against the trial's ground truth, and
//! the estimates written as CSV and OpenSim files.

use std::path::Path;

use crate::config::RunConfig;
use crate::error::{Error, Result};
use crate::inputs::{check_model_matches_trial, config_or_default, load_model, read_trial};
use crate::io::guard::{check_outputs, InputFiles};
use crate::io::staged::Staged;
use crate::io::{EstimatesTable, Trial};
use crate::observer::Observer;
use crate::pipeline::{RunOptions, RunOutput};
use crate::score::{estimates_table, run_with_progress, RmsdSet};
use crate::workflow::derive_config::{derived_for_trial, derives_for};
use dynamocap_codegen::LoadedModel;

/// A model, a trial and the configuration to run it with, checked to fit together.
pub struct RunInputs {
    /// The model.
    pub model: LoadedModel,
    /// The trial.
    pub trial: Trial,
    /// The configuration as given (or the model directory's default).
    pub cfg: RunConfig,
    /// The files read (the trial, the configuration, the model's files), which no output
    /// may replace.
    pub files: InputFiles,
}

impl RunInputs {
    /// Reads the model directory, the trial and the configuration (`config`, else the model
    /// directory's default) and checks that the trial has every column they need; with
    /// `imu_only` only the IMU columns are checked (calibration and tuning use no others).
    pub fn read(
        model_dir: &Path,
        trial: &Path,
        config: Option<&Path>,
        strict_time: bool,
        imu_only: bool,
        observer: &mut dyn Observer,
    ) -> Result<Self> {
        let model = load_model(model_dir, false, observer)?;
        let full = read_trial(trial, strict_time, observer)?;
        let cfg = config_or_default(config, model_dir)?;
        let checked = if imu_only {
            crate::calibrate::imu_measurements_only(&cfg)
        } else {
            cfg.clone()
        };
        check_model_matches_trial(&model, &full, trial, &checked, config)?;
        let cfg = if config.is_none() && derives_for(model_dir) {
            derived_for_trial(&model, &full, trial, observer)?
        } else {
            cfg
        };
        let mut files = InputFiles::new();
        files.add("the trial --trial", trial).add_model(&model);
        if let Some(c) = config {
            files.add("the configuration --config", c);
        }
        Ok(RunInputs {
            model,
            trial: full,
            cfg,
            files,
        })
    }

    /// Checks the outputs of `run` before any work: the estimates CSV `out`, the OpenSim
    /// angles `mot` (and its `.sto` torques) and the `plot` must be neither one of the inputs
    /// nor each other; the outputs' [`Staged`], which refuses the inputs again.
    pub fn guard_outputs(
        &self,
        out: Option<&Path>,
        mot: Option<&Path>,
        plot: Option<&Path>,
    ) -> Result<Staged> {
        let sto = mot.map(|m| m.with_extension("sto"));
        let all = [
            ("--out", out),
            ("--mot", mot),
            ("--mot's torques (.sto)", sto.as_deref()),
            ("--plot", plot),
        ];
        let given: Vec<(&str, &Path)> =
            all.iter().filter_map(|(f, p)| p.map(|p| (*f, p))).collect();
        check_outputs(&self.files, &given)?;
        Ok(Staged::guarded(&self.files))
    }
}

/// What one run gives: the filter's output, its estimates table, its scores and the NaN
/// measurement cells it treated as missing.
pub struct RunResult {
    /// The filter's (or smoother's) output.
    pub out: RunOutput,
    /// The estimates table with the per-step diagnostics.
    pub table: EstimatesTable,
    /// RMSD against the trial's ground truth.
    pub rmsd: RmsdSet,
    /// NaN measurement cells over the whole trial.
    pub nan_cells: f64,
}

/// Runs the trial of `inputs` (followed by the smoother with `opts.smooth`), progress as
/// the task `run`.
pub fn run(
    inputs: &RunInputs,
    opts: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunResult> {
    if opts.smooth && !opts.hold_out.is_empty() {
        return Err(Error::bad(
            "--hold-out scores the filter's own estimates; it does not go with --smooth",
        ));
    }
    let RunInputs {
        model, trial, cfg, ..
    } = inputs;
    let out = run_with_progress(model, trial, cfg, opts, "run", observer)?;
    if let Some(w) = crate::report::run_warning(&out) {
        observer.warning(&w);
    }
    let table = estimates_table(model, trial, cfg, &out);
    let rmsd = RmsdSet::of(model, trial, &out);
    let nan_cells = table
        .diagnostic("nan_cells")
        .map(|c| c.iter().sum())
        .unwrap_or(0.0);
    Ok(RunResult {
        out,
        table,
        rmsd,
        nan_cells,
    })
}

/// Stages the estimates CSV (`out`) and the OpenSim angles (`mot`, with the torques next to
/// it as `.sto`; in the units of [`coordinate_units`]) of `table` in `staged` (committed by the caller).
pub fn write_estimates(
    staged: &mut Staged,
    table: &EstimatesTable,
    out: Option<&Path>,
    mot: Option<(&Path, &CoordinateUnits)>,
) -> Result {
    if let Some(p) = out {
        staged.write_file(p, |tmp| table.write_csv(tmp).map_err(|e| e.message))?;
    }
    if let Some((p, units)) = mot {
        staged.write_file(p, |tmp| {
            crate::io::opensim::write_mot_angles(tmp, table, &units.as_is).map_err(|e| e.message)
        })?;
        staged.write_file(&p.with_extension("sto"), |tmp| {
            crate::io::opensim::write_sto_moments(tmp, table, &units.translational)
                .map_err(|e| e.message)
        })?;
    }
    Ok(())
}

/// How the state's coordinates go into OpenSim files.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CoordinateUnits {
    /// Per coordinate: what OpenSim calls translational (a prismatic axis at unit slope):
    /// metres in a `.mot`, a `<coord>_force` in a `.sto` (else `<coord>_moment`).
    pub translational: Vec<bool>,
    /// Per coordinate: written in its own unit, not degrees: a prismatic one, or what
    /// OpenSim calls a "coupled" coordinate (one that moves several axes of its joint, or one
    /// axis with a slope other than +-1), whose `.mot` values OpenSim does not convert from
    /// degrees.
    pub as_is: Vec<bool>,
}

/// [`CoordinateUnits`] of `model`'s coordinates.
pub fn coordinate_units(model: &LoadedModel) -> CoordinateUnits {
    let prismatic: Vec<bool> = (0..model.dof())
        .map(|i| {
            model.joints[model.coordinate_joint(i)].kind
                == dynamocap_estimator::JointKind::Prismatic
        })
        .collect();
    let coupled: Vec<bool> = model
        .coordinates()
        .iter()
        .map(|c| {
            model.coupling.as_ref().is_some_and(|k| {
                // the coordinate's own axes: the tree joints of its name
                let own: Vec<usize> = (0..model.joints.len())
                    .filter(|&j| model.joint_info[j].name == c.name)
                    .collect();
                own.len() != 1 || own.iter().any(|&j| k.gain[j] != 1.0)
            })
        })
        .collect();
    CoordinateUnits {
        translational: prismatic
            .iter()
            .zip(&coupled)
            .map(|(p, c)| *p && !c)
            .collect(),
        as_is: prismatic
            .iter()
            .zip(&coupled)
            .map(|(p, c)| *p || *c)
            .collect(),
    }
}

//! A run's results for its outputs: RMSD against the trial's ground truth over the scoring
//! windows, the estimates table with its per-step diagnostics, the trial's duration; and one
//! run reporting its progress.

use crate::config::RunConfig;
use crate::error::{Error, Result};
use crate::io::{EstimatesTable, Trial};
use crate::observer::Observer;
use crate::pipeline::{rmsd, run_trial_with_progress, JointRmsd, RunOptions, RunOutput};
use dynamocap_codegen::LoadedModel;

/// RMSD per joint over the whole trial, without its first second, and over the
/// `free_swing` phase (when the trial has that flag); `None` without ground truth.
#[derive(Clone, Debug, PartialEq)]
pub struct RmsdSet {
    /// Whole trial.
    pub whole: Option<Vec<JointRmsd>>,
    /// From `t[0] + 1 s`.
    pub after_1s: Option<Vec<JointRmsd>>,
    /// Where `free_swing` is 1.
    pub free_swing: Option<Vec<JointRmsd>>,
}

impl RmsdSet {
    /// Scores `out` against the truth columns of `trial`.
    pub fn of(model: &LoadedModel, trial: &Trial, out: &RunOutput) -> Self {
        let t0 = trial.t().first().copied().unwrap_or(0.0);
        let whole = rmsd(model, trial, out, f64::NEG_INFINITY, None);
        let after_1s = rmsd(model, trial, out, t0 + 1.0, None);
        let free_swing = trial
            .column("free_swing")
            .and_then(|m| rmsd(model, trial, out, f64::NEG_INFINITY, Some(m)));
        RmsdSet {
            whole,
            after_1s,
            free_swing,
        }
    }
}

/// The estimates table of a run, with the per-step diagnostics and the NaN measurement cells
/// per row.
pub fn estimates_table(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    out: &RunOutput,
) -> EstimatesTable {
    let n = out.estimates.len();
    let mut table = out.estimates.clone();
    let d = &out.diagnostics;
    let col = |f: &dyn Fn(usize) -> f64| (0..n).map(f).collect::<Vec<f64>>();
    table.diagnostics = vec![
        ("iterations".into(), col(&|k| d[k].iterations as f64)),
        ("cost_before".into(), col(&|k| d[k].cost_before)),
        ("cost_after".into(), col(&|k| d[k].cost_after)),
        ("blocks_used".into(), col(&|k| d[k].blocks_used as f64)),
        (
            "blocks_skipped".into(),
            col(&|k| d[k].blocks_skipped as f64),
        ),
        (
            "blocks_rejected".into(),
            col(&|k| d[k].blocks_rejected as f64),
        ),
        ("health".into(), col(&|k| d[k].health as f64)),
        ("dt".into(), col(&|k| d[k].dt)),
        ("nan_cells".into(), nan_cells_per_row(model, trial, cfg)),
    ];
    // the consistency diagnostic per block, when computed
    if cfg.filter.block_nis {
        for (b, (name, _, _)) in out.block_nis.iter().enumerate() {
            table
                .diagnostics
                .push((format!("{name}.nis"), col(&|k| out.step_nis[k][b])));
            table.diagnostics.push((
                format!("{name}.log_det_s"),
                col(&|k| out.step_log_det_s[k][b]),
            ));
        }
    }
    for h in &out.held_out {
        for (a, axis) in ["x", "y", "z"].iter().enumerate() {
            table.diagnostics.push((
                format!("{}.held_out_{axis}", h.name),
                col(&|k| h.residual[k][a]),
            ));
        }
    }
    table
}

/// NaN cells per row in the measurement columns the run uses (IMUs, and markers when
/// configured).
pub fn nan_cells_per_row(model: &LoadedModel, trial: &Trial, cfg: &RunConfig) -> Vec<f64> {
    let mut cols: Vec<&[f64]> = Vec::new();
    for s in &model.imu_info {
        for f in crate::io::trial::IMU_FIELDS {
            if let Some(c) = trial.column(&format!("{}.{f}", s.name)) {
                cols.push(c);
            }
        }
    }
    if cfg.measurements.markers {
        for s in &model.marker_info {
            for f in crate::io::trial::MARKER_FIELDS {
                if let Some(c) = trial.column(&format!("{}.{f}", s.name)) {
                    cols.push(c);
                }
            }
        }
    }
    (0..trial.len())
        .map(|k| cols.iter().filter(|c| c[k].is_nan()).count() as f64)
        .collect()
}

/// Trials shorter than this (samples) report no progress: they take a moment.
pub const RUN_PROGRESS_MIN_SAMPLES: usize = 20_000;

/// Runs one trial (followed by the fixed-interval smoother with `opts.smooth`), reporting the
/// progress of a long trial to `observer` as the task `label`.
pub fn run_with_progress(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    opts: &RunOptions,
    label: &str,
    observer: &mut dyn Observer,
) -> Result<RunOutput> {
    let shown = trial.len() >= RUN_PROGRESS_MIN_SAMPLES;
    let mut progress = |done, total| {
        if shown {
            observer.progress(label, done, total)
        }
    };
    run_trial_with_progress(model, trial, cfg, opts, &mut progress)
        .map_err(|e| Error::bad(format!("{}: {e}", trial_label(trial))))
}

/// The trial's path for messages, or "trial" for one made in memory.
pub fn trial_label(trial: &Trial) -> String {
    trial
        .path()
        .map(|p| p.display().to_string())
        .unwrap_or_else(|| "trial".into())
}

/// Trial duration, s.
pub fn duration(out: &RunOutput) -> f64 {
    match (out.estimates.t.first(), out.estimates.t.last()) {
        (Some(a), Some(b)) => b - a,
        _ => 0.0,
    }
}

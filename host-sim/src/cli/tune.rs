//! `dynamocap tune`: filter noise chosen without ground truth, by the cross-trial consistency
//! of the calibrated registration (see [`dynamocap_host::tune`]).

use std::path::PathBuf;

use serde_json::{json, Map, Value};

use super::terminal::Stderr;
use super::Format;
use dynamocap_host::error::Result;
use dynamocap_host::tune::{GridAxis, Setting};
use dynamocap_host::workflow::tune::{self as workflow, tune_grid, TuneRequest};

/// Shown at the end of `dynamocap tune --help`.
pub const AFTER_HELP: &str = "\
Example:
  dynamocap tune --model-dir ../shared/data/pendulum3 \\
      --trial ../shared/data/pendulum3/trial_1.csv --trial ../shared/data/pendulum3/trial_3.csv \\
      --trial ../shared/data/pendulum3/trial_5.csv \\
      --grid process.tau=0.3,0.5,1,2 --grid process.tau_accel=1,2,3,5,10 --out /tmp/tuned.toml

For every combination of the grid's values it runs `calibrate` on every trial (IMU columns
only) and scores the setting by how well the trials agree on what is constant across them:
each IMU's rotation on its link (IMUs on moving links) and, with estimate.gravity_tilt, the
gravity direction. Score: the RMS over trial pairs and those constants of the angle between
two trials' estimates, in degrees; lower is better. Needs two or more trials of one sensor
mounting; reads no ground truth. The start pose of each trial is its first-sample joint
angles where it has `<joint>.q` columns (--start first-sample, as `evaluate` does: a robot's
encoders at the start), else what `calibrate` uses without --q0.

A velocity noise (process.qd) that is too large leaves the registration consistent while the
angles degrade: keep it at its a-priori value (0: the dynamics carry the velocity) rather than
on the grid. --out writes the base configuration with the best setting, commented.

--format json prints {\"scores\": [{\"setting\": {\"<key>\": value}, \"score_deg\", \"per_imu_deg\":
{\"<imu>\": deg}, \"gravity_deg\": deg | null, \"error\": text | null}, ..] (best first; with
--search coordinate the settings it visited), \"best\": {\"<key>\": value}, \"grid_size\": settings
in the grid, \"sweeps\": sweeps of the coordinate search | null}.

--search coordinate scores one axis at a time, from the base configuration's own values (an
axis's middle value where the base's is not on it), and when no axis alone improves, one step
along two axes at once, until neither improves: about the sum of the axes' lengths per sweep
instead of their product, at the risk of stopping at a local best.";

/// Where each trial's start pose comes from ([`workflow::StartPose`]).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum StartPose {
    /// The trial's first-sample `<joint>.q` columns where present.
    FirstSample,
    /// What `calibrate` uses without --q0 (the configuration's pose or a static fit).
    Config,
}

/// How the grid is searched ([`workflow::SearchMode`]).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SearchMode {
    /// Every combination of the axes' values.
    Grid,
    /// One axis at a time from the base configuration's values (the middle value where the
    /// base's is not on the axis), plus one step along two axes at once when no axis alone
    /// improves, until neither improves: about the sum of the axes' lengths per sweep
    /// instead of their product.
    Coordinate,
}

/// Flags of `dynamocap tune`.
#[derive(clap::Args, Debug, Clone)]
pub struct TuneArgs {
    /// Model directory (model.toml + URDF).
    #[arg(long, value_name = "DIR")]
    pub model_dir: PathBuf,
    /// Trial CSV with the model's IMU columns (two or more, one sensor mounting; repeat the
    /// flag).
    #[arg(long, value_name = "TRIAL.csv", required = true)]
    pub trial: Vec<PathBuf>,
    /// Base filter configuration [default: the model directory's filter.toml if it has one,
    /// else the shipped one for the directory's name].
    #[arg(long, value_name = "F")]
    pub config: Option<PathBuf>,
    /// A grid axis, `section.key=v1,v2,..` (TOML values; repeat for more axes).
    #[arg(long, value_name = "KEY=V1,V2,..", required = true)]
    pub grid: Vec<String>,
    /// Start pose of each trial.
    #[arg(long, value_enum, default_value_t = StartPose::FirstSample)]
    pub start: StartPose,
    /// Write the base configuration with the best setting here (commented TOML).
    #[arg(long, value_name = "TUNED.toml")]
    pub out: Option<PathBuf>,
    /// Output format of the ranking on stdout.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    pub format: Format,
    /// How the grid is searched.
    #[arg(long, value_enum, default_value_t = SearchMode::Grid)]
    pub search: SearchMode,
    /// Calibrations run at once [default: the machine's cores].
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

/// The setting as `{"<key>": value}` with the grid's TOML values as JSON values.
fn setting_json(axes: &[GridAxis], s: &Setting) -> Value {
    let mut m = Map::new();
    for (a, v) in axes.iter().zip(&s.values) {
        m.insert(
            a.key.clone(),
            serde_json::to_value(v).unwrap_or_else(|_| json!(v.to_string())),
        );
    }
    Value::Object(m)
}

/// `dynamocap tune`.
pub fn tune(a: &TuneArgs, stderr: &mut Stderr) -> Result {
    let req = TuneRequest {
        model_dir: &a.model_dir,
        trials: &a.trial,
        config: a.config.as_deref(),
        grid: &a.grid,
        start: match a.start {
            StartPose::FirstSample => workflow::StartPose::FirstSample,
            StartPose::Config => workflow::StartPose::Config,
        },
        out: a.out.as_deref(),
        search: match a.search {
            SearchMode::Grid => workflow::SearchMode::Grid,
            SearchMode::Coordinate => workflow::SearchMode::Coordinate,
        },
        threads: a.threads,
    };
    let tuned = tune_grid(&req, stderr)?;
    let (axes, grid, scores, best) = (&tuned.axes, &tuned.grid, &tuned.scores, tuned.best());
    let searched = &tuned.searched;
    match a.format {
        Format::Json => {
            let list: Vec<Value> = scores
                .iter()
                .map(|s| {
                    let per: Map<String, Value> = s
                        .per_imu
                        .iter()
                        .map(|(n, v)| (n.clone(), json!(v)))
                        .collect();
                    json!({
                        "setting": setting_json(axes, &grid[s.setting]),
                        "score_deg": if s.score_deg.is_finite() { json!(s.score_deg) } else { Value::Null },
                        "per_imu_deg": per,
                        "gravity_deg": s.gravity_deg,
                        "error": s.error,
                    })
                })
                .collect();
            let v = json!({
                "scores": list,
                "best": setting_json(axes, &grid[best.setting]),
                "grid_size": grid.len(),
                "sweeps": tuned.sweeps,
            });
            println!("{}", super::to_json_pretty(&v));
        }
        Format::Table => {
            println!(
                "registration consistency across {} trials (RMS angle between trials' estimates, deg; lower is better), {searched}",
                tuned.trials
            );
            let imus: Vec<String> = best.per_imu.iter().map(|(n, _)| n.clone()).collect();
            let grav = scores.iter().any(|s| s.gravity_deg.is_some());
            let mut head: Vec<String> = axes.iter().map(|a| a.key.clone()).collect();
            head.push("score".into());
            head.extend(imus.iter().cloned());
            if grav {
                head.push("gravity".into());
            }
            println!("| {} |", head.join(" | "));
            println!(
                "|{}",
                head.iter()
                    .enumerate()
                    .map(|(i, _)| if i < axes.len() { "---|" } else { "---:|" })
                    .collect::<String>()
            );
            for s in scores {
                let mut row = s.labels.clone();
                match &s.error {
                    Some(e) => row.push(format!("failed: {e}")),
                    None => {
                        row.push(format!("{:.3}", s.score_deg));
                        row.extend(s.per_imu.iter().map(|(_, v)| format!("{v:.3}")));
                        if grav {
                            row.push(s.gravity_deg.map(|g| format!("{g:.3}")).unwrap_or_default());
                        }
                    }
                }
                println!("| {} |", row.join(" | "));
            }
            let chosen = tuned.best_values().join(", ");
            println!("best: {chosen} ({:.3} deg)", best.score_deg);
            if let Some(out) = &a.out {
                println!("wrote {}", out.display());
            }
        }
    }
    Ok(())
}

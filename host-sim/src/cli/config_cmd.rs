//! `dynamocap config`: a starting filter configuration (commented TOML) for a model, from
//! the configurations shipped in `host-sim/configs/`.

use std::path::PathBuf;

use super::terminal::Stderr;
use dynamocap_host::error::Result;
use dynamocap_host::workflow::starting_config::starting_config;

/// Shown at the end of `dynamocap config --help`.
pub const AFTER_HELP: &str = "\
Example:
  dynamocap config --model-dir ../shared/data/kuka_iiwa7 > /tmp/kuka.toml
  dynamocap run --model-dir ../shared/data/kuka_iiwa7 --trial ../shared/data/kuka_iiwa7/trial_1.csv --config /tmp/kuka.toml

  dynamocap config --model-dir ../shared/data/kuka_iiwa7 --trial ../shared/sim/kuka_iiwa7_track.csv > /tmp/derived.toml
  dynamocap run --model-dir ../shared/data/kuka_iiwa7 --trial ../shared/sim/kuka_iiwa7_track.csv --config /tmp/derived.toml

Without --trial: the shipped configuration for the model directory's name (host-sim/configs/).
With --trial: derived from the trials' IMU columns alone (no ground truth): sensor noise from
static intervals (or the residual of a local quadratic fit where there are none), gyroscope and
accelerometer bias states when the data show a bias, process noise from the motion's spectrum
(a probe run of the filter gives the joint angles); every derived value has a `# derived:`
comment saying where it came from (the procedure: dynamocap_host::config::derive). `run`,
`calibrate` and `evaluate` derive it the same way for a model directory with neither a
filter.toml nor a shipped configuration. To compare settings on two or more trials of one
mounting without ground truth, see `dynamocap tune`.";

/// Flags of `dynamocap config`.
#[derive(clap::Args, Debug, Clone)]
pub struct ConfigArgs {
    /// Model directory (model.toml + URDF).
    #[arg(long, value_name = "DIR")]
    pub model_dir: PathBuf,
    /// A trial to derive the configuration from (repeatable; its IMU columns only): sensor
    /// noise, bias states and process noise from the recordings instead of the shipped file.
    #[arg(long, value_name = "TRIAL.csv")]
    pub trial: Vec<PathBuf>,
}

/// `dynamocap config`.
pub fn config(a: &ConfigArgs, stderr: &mut Stderr) -> Result {
    let trials: Vec<&std::path::Path> = a.trial.iter().map(PathBuf::as_path).collect();
    print!("{}", starting_config(&a.model_dir, &trials, stderr)?);
    Ok(())
}

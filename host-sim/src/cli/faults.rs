//! `dynamocap faults`: fault injection over recorded trials (the library's
//! `workflow::faults`); exit status 3 when a fault fails its bound.

use std::path::PathBuf;

use super::terminal::Stderr;
use super::{to_json_pretty, Format};
use dynamocap_host::error::{Error, Result};
use dynamocap_host::workflow::faults::faults_over_data;

/// Shown at the end of `dynamocap faults --help`.
pub const AFTER_HELP: &str = "\
Example:
  dynamocap faults --data ../shared/data/pendulum3

--data ../shared/data injects the faults into every system's trials (the KUKA's take a minute).

Per trial: the clean run; blackouts of 0.3, 1, 3 s (IMU cells NaN; rows missing); a 1000 s
time jump; per IMU a 30 rad/s gyro sample, a 150 m/s^2 accelerometer sample, the accelerometer
x3 for 1 s, the IMU stuck for 1.5 s, the IMU dead (zero). Bound from 2 s after a fault (1.5 s
on trials under 20 s): mean q RMSD <= 1.25 x clean + 0.1 deg (dead: 2 x clean), finite, the
event reported. Exit status 3 when a fault fails (see dynamocap_host::faults).";

/// Flags of `dynamocap faults`.
#[derive(clap::Args, Debug, Clone)]
pub struct FaultsArgs {
    /// Data directory: `<model>/model.toml` and `<model>/trial_N.csv` with ground truth, or one model directory.
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// Configurations per model: `<CONFIGS>/<model dir name>.toml` (default: the shipped ones).
    #[arg(long, value_name = "CONFIGS")]
    pub config_dir: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value = "table")]
    pub format: Format,
}

/// `dynamocap faults`.
pub fn faults(a: &FaultsArgs, stderr: &mut Stderr) -> Result {
    let report = faults_over_data(&a.data, a.config_dir.as_deref(), stderr)?;
    match a.format {
        Format::Table => print!("{}", report.markdown()),
        Format::Json => println!("{}", to_json_pretty(&report.json())),
    }
    let failed = report.failures();
    if failed.is_empty() {
        return Ok(());
    }
    Err(Error::failed(format!(
        "{} faults failed:\n  {}",
        failed.len(),
        failed.join("\n  ")
    )))
}

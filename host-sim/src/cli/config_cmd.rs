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

To choose the noise values for your own recordings without ground truth, see `dynamocap tune`.";

/// Flags of `dynamocap config`.
#[derive(clap::Args, Debug, Clone)]
pub struct ConfigArgs {
    /// Model directory (model.toml + URDF).
    #[arg(long, value_name = "DIR")]
    pub model_dir: PathBuf,
}

/// `dynamocap config`.
pub fn config(a: &ConfigArgs, stderr: &mut Stderr) -> Result {
    print!("{}", starting_config(&a.model_dir, stderr)?);
    Ok(())
}

//! `dynamocap config`: a starting filter configuration (commented TOML) for a model; and
//! the configurations shipped in `host-sim/configs/`.

use std::path::PathBuf;

use super::{load_model, CliResult};
pub use dynamocap_host::shipped::{commented_config, parse_shipped, shipped_config};

/// Shown at the end of `dynamocap config --help`.
pub const AFTER_HELP: &str = "\
Example:
  dynamocap config --model-dir ../shared/data/kuka_iiwa7 > kuka.toml
  dynamocap run --model-dir ../shared/data/kuka_iiwa7 --trial trial_1.csv --config kuka.toml

To choose the noise values for your own recordings without ground truth, see `dynamocap tune`.";

/// Flags of `dynamocap config`.
#[derive(clap::Args, Debug, Clone)]
pub struct ConfigArgs {
    /// Model directory (model.toml + URDF).
    #[arg(long, value_name = "DIR")]
    pub model_dir: PathBuf,
}

/// `dynamocap config`.
pub fn config(a: &ConfigArgs) -> CliResult {
    let model = load_model(&a.model_dir, false)?;
    let dir_name = super::dir_name(&a.model_dir);
    let (_, shipped_name) = shipped_config(&dir_name);
    let cfg = parse_shipped(&dir_name)?;
    let header = format!(
        "Filter configuration for model \"{}\" ({}), from {shipped_name}.\n\
         Use with: dynamocap run --model-dir {} --trial TRIAL.csv --config THIS.toml",
        model.name,
        a.model_dir.display(),
        a.model_dir.display()
    );
    print!("{}", commented_config(&cfg, &model.imu_names(), &header));
    Ok(())
}

//! `dynamocap simulate`: a synthetic trial (IMU readings with sensor errors, markers, ground
//! truth) for a model, in the trial CSV format.

use std::path::PathBuf;

use super::{load_model, warn, CliError, CliResult, Staged};
use crate::simulate::{simulate_full, SimError, SimOptions, SimulateArgs};

/// Shown at the end of `dynamocap simulate --help`.
pub const AFTER_HELP: &str = "\
Example:
  dynamocap simulate --model-dir models/arm6 --motion track --duration 20 --rate 100 --seed 1 \\
      --out sim.csv --meta sim.meta.json
  dynamocap run --model-dir models/arm6 --trial sim.csv

The filter's own process model (for checking consistency: white noise only, the filter told
process.tau_accel = 0.5, process.qd = 0, filter.jerk_step = true):
  dynamocap simulate --model-dir models/pendulum3 --motion walk --torque-walk-accel 0.5 --seed 1 \
      --gyro-bias 0 --acc-bias 0 --gyro-bias-walk 0 --acc-bias-walk 0 --scale-error 0 \
      --misalignment 0 --gyro-lsb 0 --acc-lsb 0 --gyro-range 0 --acc-range 0 --out walk.csv
A chain under a torque walk can pick up energy and spin; the report's qd_absmax tells.";

/// Flags of `dynamocap simulate`.
#[derive(clap::Args, Debug, Clone)]
pub struct SimulateCmd {
    /// Model directory (model.toml + URDF).
    #[arg(long, value_name = "DIR")]
    pub model_dir: PathBuf,
    /// Motion, timing, seed and sensor errors.
    #[command(flatten)]
    pub sim: SimulateArgs,
    /// Trial CSV to write.
    #[arg(long, value_name = "TRIAL.csv")]
    pub out: PathBuf,
    /// Also write the report (drawn parameters, checks) as JSON here.
    #[arg(long, value_name = "META.json")]
    pub meta: Option<PathBuf>,
    /// Also write the noise-free twin of the trial here.
    #[arg(long, value_name = "CLEAN.csv")]
    pub clean: Option<PathBuf>,
}

/// A simulation error as a command-line error.
pub fn sim_error(e: SimError) -> CliError {
    match e {
        SimError::Trial(t) => CliError::internal(format!("simulate: {t}")),
        other => CliError::bad(other.to_string()),
    }
}

/// `dynamocap simulate`.
pub fn simulate(a: &SimulateCmd) -> CliResult {
    let model = load_model(&a.model_dir, false)?;
    let opts = SimOptions::from_args(&a.sim);
    let out = simulate_full(&model, &opts).map_err(sim_error)?;
    for w in &out.report.warnings {
        warn(w);
    }
    let mut staged = Staged::new();
    let tmp = staged.stage(&a.out)?;
    out.trial
        .write_csv(&tmp)
        .map_err(|e| CliError::bad(format!("{}: {}", a.out.display(), e.message)))?;
    if let Some(p) = &a.meta {
        let tmp = staged.stage(p)?;
        std::fs::write(&tmp, out.report.to_json())
            .map_err(|e| CliError::bad(format!("{}: {e}", p.display())))?;
    }
    if let Some(p) = &a.clean {
        let tmp = staged.stage(p)?;
        out.clean
            .write_csv(&tmp)
            .map_err(|e| CliError::bad(format!("{}: {}", p.display(), e.message)))?;
    }
    staged.commit()?;
    println!(
        "simulated {} ({}, {} s at {} Hz, seed {}): {} samples",
        model.name,
        out.report.motion,
        out.report.duration,
        out.report.rate,
        out.report.seed,
        out.report.samples
    );
    println!("wrote {}", a.out.display());
    for p in [&a.meta, &a.clean].into_iter().flatten() {
        println!("wrote {}", p.display());
    }
    Ok(())
}

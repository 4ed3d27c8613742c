//! `dynamocap demo`: simulate a trial of a built-in model, estimate, print the RMSD table
//! and where the outputs went. Needs nothing but the binary.

use std::path::{Path, PathBuf};

use super::run::{
    estimates_table, rmsd_table_text, run_with_progress, speed_text, write_outputs, RmsdSet,
};
use super::{CliError, CliResult, Staged};
use dynamocap_codegen::{load_from_text, LoadOptions, LoadedModel};
use dynamocap_host::pipeline::{Precision, RunOptions};
use dynamocap_host::simulate::{simulate_full, Motion, SimOptions};

/// Shown at the end of `dynamocap demo --help`.
pub const AFTER_HELP: &str = "\
Example:
  dynamocap demo
  dynamocap demo --model pendulum3 --out-dir /tmp/demo --seed 3

Writes OUT_DIR/trial.csv (simulated IMU readings and ground truth), OUT_DIR/estimates.csv and
OUT_DIR/estimates.png (estimates, +-2 sigma, and the truth), and prints the RMSD table.";

/// The built-in models.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BuiltinModel {
    /// A 6-DoF arm, one IMU per link; tracked sums of sines.
    Arm6,
    /// A 3-link pendulum; held, then released to swing freely.
    Pendulum3,
}

impl BuiltinModel {
    /// Directory name in `models/`.
    pub fn name(self) -> &'static str {
        match self {
            BuiltinModel::Arm6 => "arm6",
            BuiltinModel::Pendulum3 => "pendulum3",
        }
    }

    /// `(model.toml, model.urdf)` text, embedded at build time.
    pub fn texts(self) -> (&'static str, &'static str) {
        match self {
            BuiltinModel::Arm6 => (
                include_str!("../../../models/arm6/model.toml"),
                include_str!("../../../models/arm6/model.urdf"),
            ),
            BuiltinModel::Pendulum3 => (
                include_str!("../../../models/pendulum3/model.toml"),
                include_str!("../../../models/pendulum3/model.urdf"),
            ),
        }
    }

    /// The loaded model.
    pub fn load(self) -> CliResult<LoadedModel> {
        let (toml, urdf) = self.texts();
        let dir = PathBuf::from(format!("<built-in>/models/{}", self.name()));
        load_from_text(&dir, toml, urdf, LoadOptions::default())
            .map_err(|e| CliError::internal(format!("built-in model: {e}")))
    }
}

/// Flags of `dynamocap demo`.
#[derive(clap::Args, Debug, Clone)]
pub struct DemoArgs {
    /// Output directory (created if needed).
    #[arg(long, value_name = "DIR", default_value = "dynamocap-demo")]
    pub out_dir: PathBuf,
    /// Built-in model.
    #[arg(long, value_enum, default_value_t = BuiltinModel::Arm6)]
    pub model: BuiltinModel,
    /// Trial length, s.
    #[arg(long, default_value_t = 20.0)]
    pub duration: f64,
    /// Seed of the simulation.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// `dynamocap demo`.
pub fn demo(a: &DemoArgs) -> CliResult {
    let model = a.model.load()?;
    let motion = match a.model {
        BuiltinModel::Arm6 => Motion::Track,
        BuiltinModel::Pendulum3 => Motion::Release,
    };
    let sim = SimOptions {
        motion,
        duration: a.duration,
        rate: 100.0,
        seed: a.seed,
        ..SimOptions::default()
    };
    println!(
        "demo: simulating {} s of the built-in model \"{}\" ({} joints, {} IMUs; motion {motion}, seed {})",
        a.duration,
        a.model.name(),
        model.dof(),
        model.imus.len(),
        a.seed
    );
    let simulated = simulate_full(&model, &sim).map_err(super::simulate::sim_error)?;
    let trial = simulated.trial;
    std::fs::create_dir_all(&a.out_dir)
        .map_err(|e| CliError::bad(format!("{}: {e}", a.out_dir.display())))?;
    let mut cfg = super::config_cmd::parse_shipped(a.model.name())?;
    // the simulated IMUs are consumer MEMS parts with gyroscope biases: estimate them
    cfg.estimate.gyro_bias = true;
    let opts = RunOptions::default();
    let out = run_with_progress(&model, &trial, &cfg, &opts, "demo")?;
    let table = estimates_table(&model, &trial, &cfg, &out);
    let p = |n: &str| -> PathBuf { a.out_dir.join(n) };
    let (trial_p, est_p, plot_p) = (p("trial.csv"), p("estimates.csv"), p("estimates.png"));
    let mut staged = Staged::new();
    let tmp = staged.stage(&trial_p)?;
    trial
        .write_csv(&tmp)
        .map_err(|e| CliError::bad(format!("{}: {}", trial_p.display(), e.message)))?;
    write_outputs(
        &mut staged,
        &table,
        &trial,
        Some(&est_p),
        None,
        Some(&plot_p),
    )?;
    staged.commit()?;
    print!("{}", rmsd_table_text(&RmsdSet::of(&model, &trial, &out)));
    println!("{}", speed_text(&out, Precision::F64));
    let show = |p: &Path| {
        std::path::absolute(p)
            .unwrap_or_else(|_| p.to_path_buf())
            .display()
            .to_string()
    };
    println!("trial:     {}", show(&trial_p));
    println!("estimates: {}", show(&est_p));
    println!("plot:      {}", show(&plot_p));
    println!(
        "next: dynamocap run --model-dir <your model dir> --trial <your trial.csv> --plot est.png  (see dynamocap --help)"
    );
    Ok(())
}

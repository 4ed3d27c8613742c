//! `dynamocap demo`: simulate a trial of a built-in model, estimate, print the RMSD table
//! and where the outputs went. Needs nothing but the binary.

use std::path::{Path, PathBuf};

use super::run::{rmsd_table_text, write_outputs};
use super::terminal::Stderr;
use dynamocap_host::error::Result;
use dynamocap_host::pipeline::Precision;
use dynamocap_host::report::speed_text;
use dynamocap_host::workflow::demo::{BuiltinModel, Demo};

/// Shown at the end of `dynamocap demo --help`.
pub const AFTER_HELP: &str = "\
Example:
  dynamocap demo
  dynamocap demo --model pendulum3 --out-dir /tmp/demo --seed 3
  dynamocap demo --model human-arm --out-dir /tmp/demo-human-arm

Writes OUT_DIR/trial.csv (simulated IMU readings and ground truth), OUT_DIR/estimates.csv and
OUT_DIR/estimates.png (estimates, +-2 sigma, and the truth), and prints the RMSD table. The
filter configuration is the model's models/<model>/filter.toml (embedded), which `dynamocap run
--model-dir models/<model>` also takes: the `run` command the demo prints gives its numbers.";

/// The built-in models ([`BuiltinModel`]).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum DemoModel {
    /// A 6-DoF arm, one IMU per link; tracked sums of sines.
    Arm6,
    /// A 3-link pendulum; held, then released to swing freely.
    Pendulum3,
    /// A seated person's trunk and right arm (1.75 m, 75 kg); reaching for a cup, drinking.
    HumanArm,
}

/// Flags of `dynamocap demo`.
#[derive(clap::Args, Debug, Clone)]
pub struct DemoArgs {
    /// Output directory (created if needed).
    #[arg(long, value_name = "DIR", default_value = "dynamocap-demo")]
    pub out_dir: PathBuf,
    /// Built-in model.
    #[arg(long, value_enum, default_value_t = DemoModel::Arm6)]
    pub model: DemoModel,
    /// Trial length, s.
    #[arg(long, default_value_t = 20.0)]
    pub duration: f64,
    /// Seed of the simulation.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// `dynamocap demo`.
pub fn demo(a: &DemoArgs, stderr: &mut Stderr) -> Result {
    let builtin = match a.model {
        DemoModel::Arm6 => BuiltinModel::Arm6,
        DemoModel::Pendulum3 => BuiltinModel::Pendulum3,
        DemoModel::HumanArm => BuiltinModel::HumanArm,
    };
    let demo = Demo::new(builtin, a.duration, a.seed)?;
    let model = &demo.model;
    println!(
        "demo: simulating {} s of the built-in model \"{}\" ({} joints, {} IMUs; motion {}, seed {})",
        a.duration,
        builtin.name(),
        model.dof(),
        model.imus.len(),
        demo.sim.motion,
        a.seed
    );
    let units = dynamocap_host::workflow::run::coordinate_units(&demo.model);
    let mut run = demo.run(&a.out_dir, stderr)?;
    let plot_p: PathBuf = a.out_dir.join("estimates.png");
    write_outputs(
        &mut run.staged,
        &run.table,
        &run.trial,
        [None, None, Some(&plot_p)],
        &units,
    )?;
    run.staged.commit()?;
    print!("{}", rmsd_table_text(&run.rmsd));
    println!("{}", speed_text(&run.out, Precision::F64));
    let show = |p: &Path| {
        std::path::absolute(p)
            .unwrap_or_else(|_| p.to_path_buf())
            .display()
            .to_string()
    };
    println!("trial:     {}", show(&run.trial_path));
    println!("estimates: {}", show(&run.estimates_path));
    println!("plot:      {}", show(&plot_p));
    println!(
        "config:    models/{name}/filter.toml (built in)\nsame run:  dynamocap run --model-dir models/{name} --trial {}  (from the repository root)",
        a.out_dir.join("trial.csv").display(),
        name = builtin.name()
    );
    println!(
        "next: dynamocap run --model-dir <your model dir> --trial <your trial.csv> --plot est.png  (see dynamocap --help)"
    );
    Ok(())
}

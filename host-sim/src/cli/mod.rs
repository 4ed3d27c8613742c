//! The `dynamocap` command line: clap types, dispatch, error and exit-code policy, and the
//! formatting helpers the commands share; the work itself is the `dynamocap_host` library's
//! (its `workflow` modules), whose warnings and progress [`terminal::Stderr`] prints.
//!
//! Policy (see `--help`): results go to stdout, messages and warnings to stderr as
//! `error: ...` / `warning: ...`; exit status 0 on success, 2 for bad input (files, flags,
//! data), 1 for an internal failure. Every output file is written to a temporary file in
//! its destination directory and renamed only when everything succeeded, so a failure
//! leaves no half-written file.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use dynamocap_host::error::Result;
use terminal::Stderr;

pub mod calibrate;
pub mod codegen;
pub mod config_cmd;
pub mod decode;
pub mod demo;
pub mod evaluate;
pub mod faults;
pub mod model;
pub mod run;
pub mod simulate;
pub mod terminal;
pub mod tune;

/// Shown at the end of `dynamocap --help`.
const TOP_AFTER_HELP: &str = "\
Examples (from the repository root; ../shared is the project's shared data):
  dynamocap demo
  dynamocap run --model-dir ../shared/data/kuka_iiwa7 --trial ../shared/data/kuka_iiwa7/trial_1.csv --out /tmp/est.csv --plot /tmp/est.png
  dynamocap evaluate --data ../shared/data/pendulum3 --format markdown
  dynamocap simulate --model-dir models/arm6 --motion track --duration 20 --rate 100 --seed 1 --out /tmp/sim.csv
  dynamocap run --model-dir models/arm6 --trial /tmp/sim.csv
  dynamocap calibrate --model-dir ../shared/data/pendulum3 --trial ../shared/data/pendulum3/trial_1.csv --out /tmp/calibrated/
  dynamocap tune --model-dir ../shared/data/pendulum3 --trial ../shared/data/pendulum3/trial_1.csv --trial ../shared/data/pendulum3/trial_3.csv --grid process.tau=0.3,1,2
  dynamocap config --model-dir ../shared/data/kuka_iiwa7 > /tmp/kuka.toml
  dynamocap model show --model-dir ../shared/data/pendulum3
  dynamocap model eval --model-dir models/pendulum3 --states models/pendulum3/states.json
  dynamocap codegen --model-dir models/arm6 --out /tmp/arm6.rs
  dynamocap decode --input host-sim/tests/data/link_capture.bin --out /tmp/est.csv --joints j1,j2,j3
  dynamocap faults --data ../shared/data/pendulum3

Safety: no command writes over one of its inputs or twice to one file; outputs appear all or
none. Inputs must be regular files (or pipes) within limits: trial CSV 2 GiB (lines 1 MiB),
URDF 256 MiB, model.toml and configurations 16 MiB; README.md lists them all.

Exit status:
  0  success
  2  bad input: unreadable or malformed file (the message gives file:line:column), a model
     that does not match the trial, an invalid option value, an output that is an input
  1  internal error (a bug: please report it)
  3  a check the command makes failed (`faults`: a fault over its bound)";

/// `dynamocap`: joint angles, velocities and torques of a multibody system from body-worn
/// IMUs with a tightly coupled iterated EKF.
#[derive(Parser, Debug)]
#[command(name = "dynamocap", version, about, after_help = TOP_AFTER_HELP)]
pub struct Cli {
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run the estimator on a trial; write estimates; print RMSD against ground truth.
    #[command(after_help = run::AFTER_HELP)]
    Run(run::RunArgs),
    /// Run every trial under a data directory with every supported measurement set; one table.
    #[command(after_help = evaluate::AFTER_HELP)]
    Evaluate(evaluate::EvaluateArgs),
    /// Simulate a trial (IMU readings and ground truth) for a model.
    #[command(after_help = simulate::AFTER_HELP)]
    Simulate(Box<simulate::SimulateCmd>),
    /// Simulate, estimate and plot with a built-in model: needs nothing else.
    #[command(after_help = demo::AFTER_HELP)]
    Demo(demo::DemoArgs),
    /// Print a starting filter configuration (commented TOML) for a model.
    #[command(after_help = config_cmd::AFTER_HELP)]
    Config(config_cmd::ConfigArgs),
    /// Inspect a model: `show` its structure, `eval` its dynamics and sensors at given states.
    #[command(subcommand)]
    Model(model::ModelCommand),
    /// Generate straight-line Rust dynamics code for a model.
    #[command(after_help = codegen::AFTER_HELP)]
    Codegen(codegen::CodegenArgs),
    /// Estimate the IMU registration (rotation on its link) from a trial's IMU data.
    #[command(after_help = calibrate::AFTER_HELP)]
    Calibrate(calibrate::CalibrateArgs),
    /// Choose filter noise without ground truth: the grid setting under which trials agree
    /// best on their calibrated registration.
    #[command(after_help = tune::AFTER_HELP)]
    Tune(tune::TuneArgs),
    /// Decode a hub's link byte stream (file or serial device) into an estimates CSV.
    #[command(after_help = decode::AFTER_HELP)]
    Decode(decode::DecodeArgs),
    /// Inject faults (blackouts, a time jump, spikes, stuck and dead IMUs) into recorded
    /// trials and score each run against the clean one.
    #[command(after_help = faults::AFTER_HELP)]
    Faults(faults::FaultsArgs),
}

/// Parses the process arguments, runs the command, prints errors; the process exit status.
pub fn main() -> ExitCode {
    main_with_args(std::env::args_os())
}

/// [`main`] for given arguments (the first is the program name).
pub fn main_with_args<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            // clap's usage errors are bad input (2); --help and --version are success
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    match dispatch(cli.command, &mut Stderr::new()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", e.message());
            ExitCode::from(e.exit_code())
        }
    }
}

/// Runs one parsed command; warnings and progress go to `stderr`.
pub fn dispatch(cmd: Command, stderr: &mut Stderr) -> Result {
    match cmd {
        Command::Run(a) => run::run(&a, stderr),
        Command::Evaluate(a) => evaluate::evaluate(&a, stderr),
        Command::Simulate(a) => simulate::simulate(&a, stderr),
        Command::Demo(a) => demo::demo(&a, stderr),
        Command::Config(a) => config_cmd::config(&a, stderr),
        Command::Model(m) => model::model(&m, stderr),
        Command::Codegen(a) => codegen::codegen(&a, stderr),
        Command::Calibrate(a) => calibrate::calibrate(&a, stderr),
        Command::Tune(a) => tune::tune(&a, stderr),
        Command::Decode(a) => decode::decode(&a),
        Command::Faults(a) => faults::faults(&a, stderr),
    }
}

/// Output format of commands that print a result.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Human-readable text table.
    Table,
    /// A JSON document (the layout is documented in the command's help).
    Json,
}

/// The joint-name suffix `-s`-style helper: `"1 joint"`, `"3 joints"`.
pub fn plural(n: usize, what: &str) -> String {
    format!("{n} {what}{}", if n == 1 { "" } else { "s" })
}

/// Serializes to pretty JSON (infallible for the value types used here; NaN becomes null).
pub fn to_json_pretty(v: &serde_json::Value) -> String {
    serde_json::to_string_pretty(v).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

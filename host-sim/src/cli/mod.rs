//! The `dynamocap` command line: clap types, dispatch, error and exit-code policy, and the
//! helpers the commands share (loading models, trials and configurations with located
//! errors, writing outputs atomically, a progress line on a terminal).
//!
//! Policy (see `--help`): results go to stdout, messages and warnings to stderr as
//! `error: ...` / `warning: ...`; exit status 0 on success, 2 for bad input (files, flags,
//! data), 1 for an internal failure. Every output file is written to a temporary file in
//! its destination directory and renamed only when everything succeeded, so a failure
//! leaves no half-written file.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::config::RunConfig;
use crate::io::Trial;
use dynamocap_codegen::{load_model_dir, LoadOptions, LoadedModel};

pub mod calibrate;
pub mod codegen;
pub mod config_cmd;
pub mod decode;
pub mod demo;
pub mod evaluate;
pub mod model;
pub mod run;
pub mod simulate;
pub mod tune;

/// Shown at the end of `dynamocap --help`.
const TOP_AFTER_HELP: &str = "\
Examples:
  dynamocap demo
  dynamocap run --model-dir ../shared/data/kuka_iiwa7 --trial ../shared/data/kuka_iiwa7/trial_1.csv --out est.csv --plot est.png
  dynamocap evaluate --data ../shared/data --format markdown
  dynamocap simulate --model-dir models/arm6 --motion track --duration 20 --rate 100 --seed 1 --out sim.csv
  dynamocap calibrate --model-dir ../shared/data/kuka_iiwa7 --trial trial_1.csv --out calibrated/
  dynamocap tune --model-dir ../shared/data/pendulum3 --trial trial_1.csv --trial trial_3.csv --grid process.tau=0.3,1,2
  dynamocap config --model-dir ../shared/data/kuka_iiwa7 > kuka.toml
  dynamocap model show --model-dir ../shared/data/pendulum3
  dynamocap model eval --model-dir ../shared/reference/test_arm3 --states states.json
  dynamocap codegen --model-dir models/arm6 --out arm6.rs
  dynamocap decode --input /dev/ttyACM0 --out est.csv --joints j1,j2,j3

Exit status:
  0  success
  2  bad input: unreadable or malformed file (the message gives file:line:column), a model
     that does not match the trial, an invalid option value
  1  internal error (a bug: please report it)";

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
}

/// Why a command failed; decides the exit status.
#[derive(Debug, Clone, PartialEq)]
pub enum CliError {
    /// Bad input (files, options, data): exit status 2.
    BadInput(String),
    /// A failure that is not the user's: exit status 1.
    Internal(String),
}

impl CliError {
    /// Bad input with a message.
    pub fn bad(msg: impl Into<String>) -> Self {
        CliError::BadInput(msg.into())
    }
    /// An internal failure with a message.
    pub fn internal(msg: impl Into<String>) -> Self {
        CliError::Internal(msg.into())
    }
    /// The message.
    pub fn message(&self) -> &str {
        match self {
            CliError::BadInput(m) | CliError::Internal(m) => m,
        }
    }
    /// The documented exit status.
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::BadInput(_) => 2,
            CliError::Internal(_) => 1,
        }
    }
}

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.message())
    }
}

impl std::error::Error for CliError {}

/// Result of a command.
pub type CliResult<T = ()> = Result<T, CliError>;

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
    match dispatch(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", e.message());
            ExitCode::from(e.exit_code())
        }
    }
}

/// Runs one parsed command.
pub fn dispatch(cmd: Command) -> CliResult {
    match cmd {
        Command::Run(a) => run::run(&a),
        Command::Evaluate(a) => evaluate::evaluate(&a),
        Command::Simulate(a) => simulate::simulate(&a),
        Command::Demo(a) => demo::demo(&a),
        Command::Config(a) => config_cmd::config(&a),
        Command::Model(m) => model::model(&m),
        Command::Codegen(a) => codegen::codegen(&a),
        Command::Calibrate(a) => calibrate::calibrate(&a),
        Command::Tune(a) => tune::tune(&a),
        Command::Decode(a) => decode::decode(&a),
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

/// The name of a directory (after resolving `.` and `..`), e.g. `kuka_iiwa7`.
pub fn dir_name(dir: &Path) -> String {
    let d = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
    d.file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default()
}

/// Prints a warning to stderr.
pub fn warn(msg: impl AsRef<str>) {
    eprintln!("warning: {}", msg.as_ref());
}

/// Loads a model directory; load problems are bad input.
pub fn load_model(dir: &Path, strict: bool) -> CliResult<LoadedModel> {
    let m =
        load_model_dir(dir, LoadOptions { strict }).map_err(|e| CliError::bad(e.to_string()))?;
    for w in &m.warnings {
        warn(format!("{}: {w}", dir.display()));
    }
    Ok(m)
}

/// Reads a trial CSV; a located error on failure. Time stamps that do not increase are a
/// warning listing their lines (the estimator counts them as time anomalies), or an error
/// with `strict_time`.
pub fn read_trial(path: &Path, strict_time: bool) -> CliResult<Trial> {
    let trial = Trial::read(path).map_err(|e| CliError::bad(locate_header(e)))?;
    let problems = trial.check_time();
    if !problems.is_empty() {
        if strict_time {
            return Err(CliError::bad(
                trial
                    .require_monotonic_time()
                    .err()
                    .map(|e| e.to_string())
                    .unwrap_or_else(|| format!("{}: time does not increase", path.display())),
            ));
        }
        let shown: Vec<String> = problems
            .iter()
            .take(10)
            .map(|p| p.line.to_string())
            .collect();
        let more = if problems.len() > 10 {
            format!(" and {} more", problems.len() - 10)
        } else {
            String::new()
        };
        warn(format!(
            "{}: {} time stamp{} not after the previous one, on line{} {}{more}; the estimator \
             counts them as time anomalies (use --strict-time to refuse such a trial)",
            path.display(),
            problems.len(),
            if problems.len() == 1 { " is" } else { "s are" },
            if problems.len() == 1 { "" } else { "s" },
            shown.join(", ")
        ));
    }
    Ok(trial)
}

/// The `Display` of a reader error, located at line 1 when the problem is in the header
/// (missing or partial column blocks) and the reader gave no line.
pub fn locate_header(e: crate::io::TrialError) -> String {
    use crate::io::ErrorKind as k;
    let header_kind = matches!(
        e.kind,
        k::MissingColumn | k::PartialBlock | k::EmptyFile | k::MissingTimeColumn
    );
    if e.line.is_none() && header_kind {
        format!("{}:1: {}", e.path.display(), e.message)
    } else {
        e.to_string()
    }
}

/// The file name of a model directory's own filter configuration (calibrate writes it).
pub const MODEL_DIR_CONFIG: &str = "filter.toml";

/// The configuration a command uses without `--config`: `<model dir>/filter.toml` when the
/// directory has one (calibrate writes the configuration it used beside its model.toml, so a
/// calibrated directory keeps its system's settings whatever it is called), else the shipped
/// one for the directory's name.
pub fn default_config(model_dir: &Path) -> CliResult<RunConfig> {
    let p = model_dir.join(MODEL_DIR_CONFIG);
    if p.is_file() {
        return read_config(Some(&p));
    }
    config_cmd::parse_shipped(&dir_name(model_dir))
}

/// Reads a filter configuration file (`None`: the built-in defaults).
pub fn read_config(path: Option<&Path>) -> CliResult<RunConfig> {
    match path {
        Some(p) => RunConfig::read(p).map_err(|e| CliError::bad(e.to_string())),
        None => Ok(RunConfig::default()),
    }
}

/// Checks that `trial` carries every column the model and configuration need, with a
/// message naming the trial (line 1, the header), the model.toml and the names that differ.
pub fn check_model_matches_trial(
    model: &LoadedModel,
    trial: &Trial,
    trial_path: &Path,
    cfg: &RunConfig,
    cfg_path: Option<&Path>,
) -> CliResult {
    let model_toml = model.dir.join("model.toml");
    let trial_imus = trial.imu_names();
    let unknown: Vec<&String> = trial_imus
        .iter()
        .filter(|n| !model.imu_info.iter().any(|s| &s.name == *n))
        .collect();
    for s in &model.imu_info {
        match trial.imu_block(&s.name) {
            Ok(Some(_)) => {}
            Ok(None) => {
                let hint = if unknown.is_empty() {
                    String::new()
                } else {
                    let col = unknown
                        .first()
                        .and_then(|u| first_column_of(trial, u))
                        .map(|c| format!(" (first at column {c})"))
                        .unwrap_or_default();
                    format!(
                        "; the trial has IMU{} {} that {} not in the model{col}",
                        if unknown.len() == 1 { "" } else { "s" },
                        unknown
                            .iter()
                            .map(|u| format!("\"{u}\""))
                            .collect::<Vec<_>>()
                            .join(", "),
                        if unknown.len() == 1 { "is" } else { "are" }
                    )
                };
                return Err(CliError::bad(format!(
                    "{}:1: the model {} has IMU \"{}\" but the trial has no column \"{}.gyr_x\" (nor the rest of its block){hint}; \
                     use the model directory the trial was recorded with",
                    trial_path.display(),
                    model_toml.display(),
                    s.name,
                    s.name
                )));
            }
            Err(e) => return Err(CliError::bad(locate_header(e))),
        }
    }
    if cfg.measurements.markers {
        for s in &model.marker_info {
            match trial.marker(&s.name) {
                Ok(Some(_)) => {}
                Ok(None) => {
                    return Err(CliError::bad(format!(
                        "{}:1: measurements.markers = true, but the trial has no column \"{}.x\" for marker \"{}\" of {}",
                        trial_path.display(),
                        s.name,
                        s.name,
                        model_toml.display()
                    )))
                }
                Err(e) => return Err(CliError::bad(locate_header(e))),
            }
        }
    }
    if cfg.measurements.encoders {
        for j in &model.joint_info {
            let c = format!("{}.q", j.name);
            if !trial.has_column(&c) {
                return Err(CliError::bad(format!(
                    "{}:1: measurements.encoders = true, but the trial has no column \"{c}\" (joint of {})",
                    trial_path.display(),
                    model_toml.display()
                )));
            }
        }
    }
    if let Ok(crate::config::ZeroTorqueMode::Flag(c)) =
        crate::config::ZeroTorqueMode::parse(&cfg.measurements.zero_torque)
    {
        trial.flag(&c).map_err(|e| CliError::bad(e.to_string()))?.ok_or_else(|| {
            CliError::bad(format!(
                "{}:1: measurements.zero_torque = \"flag:{c}\", but the trial has no column \"{c}\"",
                trial_path.display()
            ))
        })?;
    }
    for name in cfg.noise.imu.keys() {
        if !model.imu_info.iter().any(|s| &s.name == name) {
            let loc = cfg_path
                .map(|p| locate_in_toml(p, &format!("noise.imu.{name}")))
                .unwrap_or_else(|| "configuration".into());
            return Err(CliError::bad(format!(
                "{loc}: [noise.imu.{name}]: the model {} has no IMU \"{name}\" (its IMUs: {})",
                model_toml.display(),
                model.imu_names().join(", ")
            )));
        }
    }
    Ok(())
}

/// 1-based file column of the first column named `<prefix>.*`.
fn first_column_of(trial: &Trial, prefix: &str) -> Option<usize> {
    let p = format!("{prefix}.");
    // `t` is one of the file's columns but not of `columns()`; it is normally first
    trial
        .columns()
        .iter()
        .position(|c| c.starts_with(&p))
        .map(|i| i + 2)
}

/// `path:line:col` of the first line of a TOML file that mentions `key` (a dotted table
/// name), or `path` alone.
pub fn locate_in_toml(path: &Path, key: &str) -> String {
    let last = key.rsplit('.').next().unwrap_or(key);
    if let Ok(text) = std::fs::read_to_string(path) {
        for (i, line) in text.lines().enumerate() {
            let l = line.trim_start();
            if l.starts_with('#') {
                continue;
            }
            if l.contains(key) || (l.starts_with('[') && l.contains(last)) {
                let col = line.find(last).map(|c| c + 1).unwrap_or(1);
                return format!("{}:{}:{col}", path.display(), i + 1);
            }
        }
    }
    path.display().to_string()
}

/// Output files written to temporaries in their destination directories and renamed into
/// place by [`Staged::commit`]; dropped without commit, the temporaries are removed.
#[derive(Debug, Default)]
pub struct Staged {
    items: Vec<(PathBuf, PathBuf)>,
}

impl Staged {
    /// No files yet.
    pub fn new() -> Self {
        Staged::default()
    }

    /// A temporary path next to `dest` with the same extension (writers choose formats by
    /// it); checks that the destination directory exists.
    pub fn stage(&mut self, dest: &Path) -> CliResult<PathBuf> {
        let dir = match dest.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if !dir.is_dir() {
            return Err(CliError::bad(format!(
                "{}: the directory {} does not exist",
                dest.display(),
                dir.display()
            )));
        }
        let name = dest
            .file_name()
            .ok_or_else(|| CliError::bad(format!("{}: not a file name", dest.display())))?
            .to_string_lossy()
            .to_string();
        let ext = dest
            .extension()
            .map(|e| format!(".{}", e.to_string_lossy()))
            .unwrap_or_default();
        let tmp = dir.join(format!(
            ".{name}.{}.{}.tmp{ext}",
            std::process::id(),
            self.items.len()
        ));
        self.items.push((tmp.clone(), dest.to_path_buf()));
        Ok(tmp)
    }

    /// Renames every temporary into place.
    pub fn commit(mut self) -> CliResult {
        let items = std::mem::take(&mut self.items);
        for (i, (tmp, dest)) in items.iter().enumerate() {
            if let Err(e) = std::fs::rename(tmp, dest) {
                for (t, _) in &items[i..] {
                    let _ = std::fs::remove_file(t);
                }
                return Err(CliError::bad(format!(
                    "{}: cannot write: {e}",
                    dest.display()
                )));
            }
        }
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        for (tmp, _) in &self.items {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// A progress line on stderr, drawn only when stderr is a terminal and the work is long.
///
/// A plain `\r`-redrawn line instead of a crate such as `indicatif`: one bar, no styling,
/// and no extra dependency for the MCU-oriented workspace.
pub struct Progress {
    label: String,
    active: bool,
    last_drawn: Option<std::time::Instant>,
}

impl Progress {
    /// A progress line for `total` steps, shown when stderr is a terminal and `total >=
    /// min_total`.
    pub fn new(label: impl Into<String>, total: usize, min_total: usize) -> Self {
        Progress {
            label: label.into(),
            active: std::io::stderr().is_terminal() && total >= min_total,
            last_drawn: None,
        }
    }

    /// Updates the line (at most 10 times per second).
    pub fn update(&mut self, done: usize, total: usize) {
        if !self.active || total == 0 {
            return;
        }
        let now = std::time::Instant::now();
        if done < total
            && self
                .last_drawn
                .is_some_and(|t| now.duration_since(t).as_millis() < 100)
        {
            return;
        }
        self.last_drawn = Some(now);
        let frac = done as f64 / total as f64;
        let width = 30;
        let filled = (frac * width as f64).round() as usize;
        eprint!(
            "\r{} [{}{}] {:>3.0}% ({done}/{total})",
            self.label,
            "#".repeat(filled),
            " ".repeat(width - filled.min(width)),
            frac * 100.0
        );
        if done >= total {
            // clear the line
            eprint!("\r{}\r", " ".repeat(self.label.len() + width + 30));
        }
    }
}

/// The joint-name suffix `-s`-style helper: `"1 joint"`, `"3 joints"`.
pub fn plural(n: usize, what: &str) -> String {
    format!("{n} {what}{}", if n == 1 { "" } else { "s" })
}

/// Serializes to pretty JSON (infallible for the value types used here; NaN becomes null).
pub fn to_json_pretty(v: &serde_json::Value) -> String {
    serde_json::to_string_pretty(v).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

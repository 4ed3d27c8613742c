//! `dynamocap evaluate`: every trial under a data directory, every measurement set the trial
//! supports, the registration as given and as calibrated from the trial's own IMU data; one
//! table beside the paper's and the authors'-filter numbers (what BENCHMARKS.md reports).

use std::path::PathBuf;

use super::terminal::Stderr;
use dynamocap_host::error::{Error, Result};
use dynamocap_host::evaluate::{evaluate_all_reporting, Entry, MeasurementSet};
use dynamocap_host::pipeline::JointRmsd;
use dynamocap_host::reference_numbers::{Numbers, References};
use dynamocap_host::report::evaluation::{entries_events_text, entries_json};

/// Shown at the end of `dynamocap evaluate --help`.
pub const AFTER_HELP: &str = "\
Example:
  dynamocap evaluate --data ../shared/data/pendulum3 --format markdown
  dynamocap evaluate --data ../shared/data/pendulum3 --config-dir host-sim/configs --format json

DIR holds one directory per model (model.toml + URDF + trial_N.csv), or is one. Per trial it runs: IMU
only with the registration of model.toml as given; IMU only with the registration calibrated
from that trial's IMU data (start pose = the trial's first-sample pose); where the model has
markers and the trial their columns, IMU + markers, and IMU + markers + zero torque where the
trial's free_swing flag is 1. Configuration per model: CONFIGS/<model dir name>.toml, default
the files shipped in host-sim/configs/; for a model with neither a file there nor a shipped one
(and no filter.toml), each trial's derived from its IMU columns (`dynamocap config --trial`). The paper's numbers in the table come from DIR/README.md
where its table of the paper's IMU-only results lists the trial (rows \"| <system> <N> .. | q
per joint | tau per joint |\", <system> the start of the model directory's name), else from the
numbers built in for the public trials.

--format json prints {\"trials\": [{\"model\", \"trial\", \"measurements\": \"imu\" | \"imu+markers\" |
\"imu+markers+zero_torque\", \"registration\": \"given\" | \"calibrated\", \"rmsd\": {\"<joint>\":
{\"q_deg\", \"qd_rad_s\", \"tau_nm\"}}, \"rmsd_after_1s\": {..}, \"gravity_tilt_deg\": the base tilt
calibrate estimated for a calibrated run (estimate.gravity_tilt), else null, \"error\": why the
run failed, else null}, ..]}. A trial that does not read or match its model, or a calibration
that stops, fails that run only: the others go on, and the exit status is 2 at the end.

--bounds (with --format json) adds to every run \"checks\": [{\"window\": \"whole\" | \"after_1s\",
\"name\", \"value\", \"bound\", \"met\", \"text\"}, ..], the accuracy issue's bounds that the
recorded-trial tests apply: IMU only, calibrated registration: KUKA mean q <= 1.0 deg, every
joint q <= max(paper, 2.0 deg) and tau <= paper; pendulum q <= max(paper, authors' filter);
registration as given: q and tau <= the authors' filter where listed; other runs: [].";

/// Output format of `evaluate`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EvalFormat {
    /// A Markdown table.
    Markdown,
    /// A JSON document.
    Json,
}

/// Flags of `dynamocap evaluate`.
#[derive(clap::Args, Debug, Clone)]
pub struct EvaluateArgs {
    /// Data directory: `<model>/model.toml` and `<model>/trial_N.csv` (the layout of ../shared/data), or one model directory.
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// Directory of `<model dir name>.toml` configurations [default: the shipped ones].
    #[arg(long, value_name = "CONFIGS")]
    pub config_dir: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = EvalFormat::Markdown)]
    pub format: EvalFormat,
    /// Arithmetic.
    #[arg(long, value_enum, default_value_t = super::run::PrecisionArg::F64)]
    pub precision: super::run::PrecisionArg,
    /// With --format json: each run's checks against the accuracy bounds (see below).
    #[arg(long)]
    pub bounds: bool,
}

fn cell(v: Option<f64>, decimals: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.decimals$}"),
        _ => String::new(),
    }
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let v: Vec<f64> = v.collect();
    if v.is_empty() {
        None
    } else {
        Some(v.iter().sum::<f64>() / v.len() as f64)
    }
}

/// The Markdown table: one row per joint and a mean row per run, beside the numbers of
/// `refs`.
pub fn entries_markdown(entries: &[Entry], refs: &References) -> String {
    let mut s = String::new();
    s.push_str(
        "RMSD per joint against the trials' ground truth: q in deg, tau in N m; whole trial and without the first second. \
         Paper: the paper's IMU-only results; authors: the authors' filter (ported), registration as given.\n\n",
    );
    s.push_str("| model | trial | measurements | registration | joint | q | q after 1 s | q paper | q authors | tau | tau after 1 s | tau paper | tau authors |\n");
    s.push_str("|---|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for e in entries {
        let imu = e.measurements == MeasurementSet::Imu;
        let paper = if imu {
            refs.paper(&e.model, e.trial)
        } else {
            None
        };
        let authors = if imu && !e.calibrated {
            refs.authors(&e.model, e.trial)
        } else {
            None
        };
        let (paper, authors) = (paper.as_ref(), authors.as_ref());
        let reg = if e.calibrated { "calibrated" } else { "given" };
        if let Some(err) = &e.error {
            s.push_str(&format!(
                "| {} | {} | {} | {reg} | (failed: {}) | | | | | | | | |\n",
                e.model,
                e.trial,
                e.measurements.name(),
                err.replace('|', "/")
            ));
            continue;
        }
        let Some(whole) = &e.rmsd.whole else {
            s.push_str(&format!(
                "| {} | {} | {} | {reg} | (no ground truth) | | | | | | | | |\n",
                e.model,
                e.trial,
                e.measurements.name()
            ));
            continue;
        };
        let after: Option<&Vec<JointRmsd>> = e.rmsd.after_1s.as_ref();
        let refv = |r: Option<&Numbers>, q: bool, j: usize| {
            r.and_then(|r| r.values(q)).and_then(|v| v.get(j).copied())
        };
        for (j, r) in whole.iter().enumerate() {
            let a = after.and_then(|a| a.get(j));
            s.push_str(&format!(
                "| {} | {} | {} | {reg} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                e.model,
                e.trial,
                e.measurements.name(),
                r.joint,
                cell(Some(r.q_deg), 2),
                cell(a.map(|a| a.q_deg), 2),
                cell(refv(paper, true, j), 2),
                cell(refv(authors, true, j), 2),
                cell(Some(r.tau_nm), 2),
                cell(a.map(|a| a.tau_nm), 2),
                cell(refv(paper, false, j), 2),
                cell(refv(authors, false, j), 2),
            ));
        }
        let n = whole.len();
        let refmean = |r: Option<&Numbers>, q: bool| {
            r.and_then(|r| r.values(q))
                .and_then(|v| mean(v.iter().take(n).copied()))
        };
        s.push_str(&format!(
            "| {} | {} | {} | {reg} | **mean** | **{}** | **{}** | {} | {} | **{}** | **{}** | {} | {} |\n",
            e.model,
            e.trial,
            e.measurements.name(),
            cell(mean(whole.iter().map(|r| r.q_deg)), 2),
            cell(after.and_then(|a| mean(a.iter().map(|r| r.q_deg))), 2),
            cell(refmean(paper, true), 2),
            cell(refmean(authors, true), 2),
            cell(mean(whole.iter().map(|r| r.tau_nm)), 2),
            cell(after.and_then(|a| mean(a.iter().map(|r| r.tau_nm))), 2),
            cell(refmean(paper, false), 2),
            cell(refmean(authors, false), 2),
        ));
    }
    let tilts: Vec<String> = entries
        .iter()
        .filter_map(|e| {
            e.gravity_tilt_deg
                .map(|t| format!("{} trial {} {t:.3} deg", e.model, e.trial))
        })
        .collect();
    if !tilts.is_empty() {
        s.push_str(&format!(
            "\nBase tilt estimated by calibrate (`estimate.gravity_tilt`) and used in the calibrated runs: {}.\n",
            tilts.join(", ")
        ));
    }
    s
}

/// `dynamocap evaluate`.
pub fn evaluate(a: &EvaluateArgs, stderr: &mut Stderr) -> Result {
    let start = std::time::Instant::now();
    if a.bounds && a.format != EvalFormat::Json {
        return Err(Error::bad("--bounds goes with --format json"));
    }
    // read first: a README table that does not read stops before the long runs
    let refs = References::for_data(&a.data).map_err(Error::bad)?;
    let (config_dir, precision) = (a.config_dir.as_deref(), a.precision.into());
    let entries = evaluate_all_reporting(&a.data, config_dir, precision, stderr)?;
    match a.format {
        EvalFormat::Json => {
            let v = entries_json(&entries, a.bounds.then_some(&refs));
            println!("{}", super::to_json_pretty(&v))
        }
        EvalFormat::Markdown => print!(
            "{}\nFilter events (beyond skipped blocks):\n{}",
            entries_markdown(&entries, &refs),
            Some(entries_events_text(&entries))
                .filter(|t| !t.is_empty())
                .unwrap_or("- none\n".into())
        ),
    }
    let failed: Vec<&Entry> = entries.iter().filter(|e| e.error.is_some()).collect();
    if let Some(first) = failed.first() {
        return Err(Error::bad(format!(
            "{} of {} runs failed (the table has the others); the first: {}",
            failed.len(),
            entries.len(),
            first.error.as_deref().unwrap_or_default()
        )));
    }
    eprintln!(
        "evaluated {} runs in {:.1} s",
        entries.len(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

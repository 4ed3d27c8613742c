//! `dynamocap run`: one trial through the estimator, estimates to CSV / OpenSim / plot, RMSD
//! against the trial's ground truth, speed.

use std::path::{Path, PathBuf};

use serde_json::json;

use super::terminal::Stderr;
use super::Format;
use dynamocap_host::error::{Error, Result};
use dynamocap_host::io::staged::Staged;
use dynamocap_host::io::{EstimatesTable, Trial};
use dynamocap_host::pipeline::{JointRmsd, Precision, RunOptions};
use dynamocap_host::report::{
    block_events_words, held_out_json, rmsd_json, speed_json, speed_text, Events,
};
use dynamocap_host::score::{duration, RmsdSet};
use dynamocap_host::workflow::run::CoordinateUnits;
use dynamocap_host::workflow::run::{write_estimates, RunInputs};

/// Shown at the end of `dynamocap run --help`.
pub const AFTER_HELP: &str = "\
Example:
  dynamocap run --model-dir ../shared/data/kuka_iiwa7 --trial ../shared/data/kuka_iiwa7/trial_1.csv \\
      --out /tmp/est.csv --mot /tmp/est.mot --plot /tmp/est.png

The estimates CSV has `t`, per joint `<joint>.q`, `.qd`, `.tau` and `.q_std`, `.qd_std`,
`.tau_std` (rad, rad/s, N m), and per-step diagnostics: iterations, cost_before, cost_after,
blocks_used, blocks_skipped, blocks_rejected, health, dt, nan_cells (NaN measurement cells of
the row, treated as missing measurements), and with filter.block_nis the normalized innovation
squared of each measurement block, `<imu>.gyro.nis`, `<imu>.acc.nis`, .., and the natural log
of its innovation covariance's determinant, `<imu>.gyro.log_det_s`, .. (NaN where the block was
not used; a block's log-likelihood is -(nis + log_det_s + size ln 2 pi) / 2). --mot also writes
the torques next to it as .sto. Refused before the run (exit 2): an output that is an input (trial,
configuration, model.toml, URDF; also via a symlink or hard link) or another output (--out est.sto
with --mot est.mot); a state over 512 values or a mass matrix too ill-conditioned for --precision.

--format json prints {\"rmsd\": {\"<joint>\": {\"q_deg\", \"qd_rad_s\", \"tau_nm\"}}, \"rmsd_after_1s\": {..},
\"steps\", \"seconds\" (wall-clock time of the run, with --smooth its backward pass too),
\"realtime_factor\" (trial duration / seconds), \"filter_seconds\" and \"filter_realtime_factor\"
(the forward filter alone), \"smoother\" (null without --smooth: \"backward_seconds\",
\"rerun_seconds\", \"peak_bytes\", \"checkpoints\", \"segment_steps\", \"record_step_bytes\",
\"checkpoint_bytes\"), \"skipped_blocks\", \"rejected_blocks\", \"held_out\": {\"<block>\": {\"rms\", \"rms_after_1s\"}}};
rmsd objects are empty without ground truth.

--hold-out <imu>.gyro | <imu>.acc (repeatable) keeps that block out of the update and predicts
its reading from the state after each sample's update with the other blocks (ground-truth-free
validation; the block counts as skipped). --out then has `<block>.held_out_x/y/z`, measured
minus predicted; the start pose and velocity may still use the block's first readings.";

/// Arithmetic of a run.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PrecisionArg {
    /// Single precision, as on the MCU.
    F32,
    /// Double precision.
    F64,
}

impl From<PrecisionArg> for Precision {
    fn from(p: PrecisionArg) -> Self {
        match p {
            PrecisionArg::F32 => Precision::F32,
            PrecisionArg::F64 => Precision::F64,
        }
    }
}

/// Flags of `dynamocap run`.
#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    /// Model directory (model.toml + URDF), read at run time.
    #[arg(long, value_name = "DIR")]
    pub model_dir: PathBuf,
    /// Trial CSV (columns by name; unknown columns are ignored).
    #[arg(long, value_name = "TRIAL.csv")]
    pub trial: PathBuf,
    /// Filter configuration (TOML) [default: the model directory's filter.toml if it has one
    /// (calibrate writes it), else the shipped one for the directory's name, printed by
    /// `dynamocap config`; a directory with neither: derived from the trial's IMU columns, as
    /// `dynamocap config --trial` prints it, said in one line on stderr].
    #[arg(long, value_name = "FILTER.toml")]
    pub config: Option<PathBuf>,
    /// Write the estimates CSV here.
    #[arg(long, value_name = "EST.csv")]
    pub out: Option<PathBuf>,
    /// Write OpenSim joint angles (.mot, degrees) here, and the torques next to it (.sto).
    #[arg(long, value_name = "EST.mot")]
    pub mot: Option<PathBuf>,
    /// Plot estimates (and ground truth) to a .png or .svg.
    #[arg(long, value_name = "FILE.png|.svg")]
    pub plot: Option<PathBuf>,
    /// Arithmetic (f32 refuses a model whose mass matrix it cannot factor, e.g. a chain of 48 links).
    #[arg(long, value_enum, default_value_t = PrecisionArg::F64)]
    pub precision: PrecisionArg,
    /// Output format of the summary on stdout.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    pub format: Format,
    /// Refuse a trial whose time stamps do not strictly increase (default: warn and go on).
    #[arg(long)]
    pub strict_time: bool,
    /// Offline analysis: follow the filter with a fixed-interval (Rauch-Tung-Striebel)
    /// smoother, so every estimate uses the whole trial (not real time); memory grows with
    /// the square root of the trial's length (checkpoints, one more filter pass).
    #[arg(long)]
    pub smooth: bool,
    /// Hold an IMU block out of the update and predict it from the state instead
    /// (`<imu>.gyro` or `<imu>.acc`; repeatable): a check of the estimates that needs no
    /// ground truth (the summary gives the residual's RMS, --out its columns).
    #[arg(long, value_name = "BLOCK")]
    pub hold_out: Vec<String>,
}

/// The RMSD table as text (one row per joint; column groups per scoring window).
pub fn rmsd_table_text(set: &RmsdSet) -> String {
    let Some(whole) = &set.whole else {
        return "no ground truth in the trial: no RMSD\n".into();
    };
    let mut groups: Vec<(&str, &Vec<JointRmsd>)> = vec![("whole trial", whole)];
    if let Some(a) = &set.after_1s {
        groups.push(("without first 1 s", a));
    }
    if let Some(f) = &set.free_swing {
        groups.push(("free swing", f));
    }
    let w = whole
        .iter()
        .map(|j| j.joint.len())
        .max()
        .unwrap_or(5)
        .max(5);
    let mut s = String::new();
    s.push_str(&format!(
        "RMSD against ground truth (q deg, qd rad/s, tau N m)\n{:w$}",
        ""
    ));
    for (name, _) in &groups {
        s.push_str(&format!(" | {name:^26}"));
    }
    s.push_str(&format!("\n{:w$}", "joint"));
    for _ in &groups {
        s.push_str(&format!(" | {:>8} {:>8} {:>8}", "q", "qd", "tau"));
    }
    s.push('\n');
    for (j, jr) in whole.iter().enumerate() {
        s.push_str(&format!("{:w$}", jr.joint));
        for (_, g) in &groups {
            let r = &g[j];
            s.push_str(&format!(
                " | {:>8.3} {:>8.4} {:>8.3}",
                r.q_deg, r.qd_rad_s, r.tau_nm
            ));
        }
        s.push('\n');
    }
    s.push_str(&format!("{:w$}", "mean"));
    for (_, g) in &groups {
        let m =
            |f: &dyn Fn(&JointRmsd) -> f64| g.iter().map(f).sum::<f64>() / g.len().max(1) as f64;
        s.push_str(&format!(
            " | {:>8.3} {:>8.4} {:>8.3}",
            m(&|r| r.q_deg),
            m(&|r| r.qd_rad_s),
            m(&|r| r.tau_nm)
        ));
    }
    s.push('\n');
    s
}

/// Stages the estimates (`out`, `mot` with the joints' `translational` flags, see
/// [`write_estimates`]) and the plot of `table`
/// against `trial`'s ground truth (`plot`, a checked file name) in `staged`.
pub fn write_outputs(
    staged: &mut Staged,
    table: &EstimatesTable,
    trial: &Trial,
    [out, mot, plot]: [Option<&Path>; 3],
    units: &CoordinateUnits,
) -> Result {
    write_estimates(staged, table, out, mot.map(|p| (p, units)))?;
    if let Some(p) = plot {
        let tmp = staged.stage(p)?;
        let truth = crate::plot::Truth::from_trial(trial);
        let truth = (!truth.joints.is_empty()).then_some(&truth);
        let title = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        crate::plot::plot_estimates_titled(&tmp, table, truth, &title)
            .map_err(|e| Error::internal(format!("{}: {e}", p.display())))?;
    }
    Ok(())
}

/// `dynamocap run`.
pub fn run(a: &RunArgs, stderr: &mut Stderr) -> Result {
    let inputs = RunInputs::read(
        &a.model_dir,
        &a.trial,
        a.config.as_deref(),
        a.strict_time,
        false,
        stderr,
    )?;
    if let Some(p) = &a.plot {
        let ext = p.extension().map(|e| e.to_string_lossy().to_lowercase());
        if !matches!(ext.as_deref(), Some("png") | Some("svg")) {
            let p = p.display();
            return Err(Error::bad(format!(
                "--plot {p}: use a .png or .svg file name"
            )));
        }
    }
    let mut staged = inputs.guard_outputs(a.out.as_deref(), a.mot.as_deref(), a.plot.as_deref())?;
    let precision: Precision = a.precision.into();
    let opts = RunOptions {
        precision,
        q0: None,
        hold_out: a.hold_out.clone(),
        smooth: a.smooth,
    };
    let r = dynamocap_host::workflow::run::run(&inputs, &opts, stderr)?;
    let (model, trial, out) = (&inputs.model, &inputs.trial, &r.out);
    let files = [a.out.as_deref(), a.mot.as_deref(), a.plot.as_deref()];
    let units = dynamocap_host::workflow::run::coordinate_units(model);
    write_outputs(&mut staged, &r.table, trial, files, &units)?;
    staged.commit()?;
    let (set, nan_cells) = (&r.rmsd, r.nan_cells);
    match a.format {
        Format::Json => {
            let mut v = json!({
                "rmsd": rmsd_json(&set.whole),
                "rmsd_after_1s": rmsd_json(&set.after_1s),
                "steps": out.estimates.len(),
                "skipped_blocks": out.counters.skipped_blocks,
                "rejected_blocks": out.counters.rejected_blocks,
                "events": Events::of(out).json(Some(out)),
                "held_out": held_out_json(out),
            });
            if let Some(m) = v.as_object_mut() {
                m.extend(speed_json(out));
            }
            println!("{}", super::to_json_pretty(&v));
            if nan_cells > 0.0 {
                eprintln!(
                    "note: {nan_cells} NaN measurement cells treated as missing measurements"
                );
            }
        }
        Format::Table => {
            println!(
                "trial {} ({} samples, {:.2} s); model {} ({}, {})",
                a.trial.display(),
                trial.len(),
                duration(out),
                a.model_dir.display(),
                super::plural(model.dof(), "joint"),
                super::plural(model.imus.len(), "IMU")
            );
            print!("{}", rmsd_table_text(set));
            println!("{}", speed_text(out, precision));
            let per_block = block_events_words(out);
            println!(
                "health: {}; NaN measurement cells {nan_cells} (treated as missing){}{per_block}",
                Events::of(out).words(),
                if per_block.is_empty() {
                    ""
                } else {
                    "; per block: "
                }
            );
            // the consistency diagnostic (filter.block_nis): expectation = block size
            let nis: Vec<String> = out
                .block_nis
                .iter()
                .filter(|(_, n, m)| *n > 0 && m.is_finite())
                .map(|(name, _, m)| format!("{name} {m:.2}"))
                .collect();
            if !nis.is_empty() {
                println!(
                    "mean NIS per block (expect 3 for gyro/acc/marker, 1 for encoder/zero torque): {}",
                    nis.join(", ")
                );
            }
            for h in &out.held_out {
                let (whole, after_1s) = h.rms_whole_and_after_1s(&out.estimates.t);
                println!(
                    "held out {}: residual RMS {whole:.4} (after 1 s {after_1s:.4}) {}",
                    h.name,
                    if h.name.ends_with(".acc") {
                        "m/s^2"
                    } else {
                        "rad/s"
                    }
                );
            }
            for (p, what) in [
                (&a.out, "estimates"),
                (&a.mot, "OpenSim angles"),
                (&a.plot, "plot"),
            ] {
                if let Some(p) = p {
                    println!("wrote {what}: {}", p.display());
                }
            }
            if let Some(p) = &a.mot {
                println!(
                    "wrote OpenSim torques: {}",
                    p.with_extension("sto").display()
                );
            }
        }
    }
    Ok(())
}

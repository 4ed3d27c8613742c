//! `dynamocap calibrate`: the IMU registration from a trial's IMU columns alone.

use std::path::PathBuf;

use super::terminal::Stderr;
use dynamocap_host::error::Result;
use dynamocap_host::workflow::calibrate::{calibrate_to_dir, CalibrateRequest};

/// Shown at the end of `dynamocap calibrate --help`.
pub const AFTER_HELP: &str = "\
Example:
  dynamocap calibrate --model-dir ../shared/data/kuka_iiwa7 --trial ../shared/data/kuka_iiwa7/trial_1.csv \\
      --out /tmp/calibrated/ --q0 0.018,0.075,0.034,0.031,0.115,0.063
  dynamocap run --model-dir /tmp/calibrated/ --trial ../shared/data/kuka_iiwa7/trial_1.csv

Reads only `t` and the model's IMU columns (never ground truth, encoders or markers). Without
--q0 the start pose comes from the configuration's initial.pose (\"first_sample\" is replaced by
\"static\": fitted to the accelerometers at rest; where gravity does not see a joint, e.g. the
wrist rolls of an upright arm, calibrate stops and names the joints: give --q0). Writes
OUT_DIR/model.toml (IMU rotations re-estimated, everything else as given) and a copy of the
URDF. With `estimate.gravity_tilt = true` in the configuration it also estimates the gravity
direction (the base's tilt, two angles, from the same IMU columns) and writes it as
model.toml's `gravity`; a search that does not converge, or a tilt over 5 deg, keeps the given
gravity and says so. All files or none: OUT_DIR is written whole, or its files replaced as one
set; an OUT_DIR holding any of them is refused unless --force, the model directory always.";

/// Flags of `dynamocap calibrate`.
#[derive(clap::Args, Debug, Clone)]
pub struct CalibrateArgs {
    /// Model directory (model.toml + URDF).
    #[arg(long, value_name = "DIR")]
    pub model_dir: PathBuf,
    /// Trial CSV with the model's IMU columns.
    #[arg(long, value_name = "TRIAL.csv")]
    pub trial: PathBuf,
    /// Output model directory (created if needed).
    #[arg(long, value_name = "OUT_DIR")]
    pub out: PathBuf,
    /// Known start pose, rad, tool joint order (pins the rotations about joint axes).
    #[arg(
        long,
        value_name = "Q1,Q2,..",
        value_delimiter = ',',
        allow_negative_numbers = true
    )]
    pub q0: Option<Vec<f64>>,
    /// Filter configuration (TOML) [default: the model directory's filter.toml if it has one,
    /// else the shipped one for the directory's name, else derived from the trial's IMU
    /// columns as `dynamocap config --trial` prints it]. Written to OUT_DIR/filter.toml, which
    /// `run` and `calibrate` then use for OUT_DIR by default.
    #[arg(long, value_name = "F")]
    pub config: Option<PathBuf>,
    /// Refuse a trial whose time stamps do not strictly increase.
    #[arg(long)]
    pub strict_time: bool,
    /// Replace model.toml, the URDF copy and filter.toml in an existing OUT_DIR (never in
    /// the model directory itself, never an input).
    #[arg(long)]
    pub force: bool,
}

/// `dynamocap calibrate`.
pub fn calibrate(a: &CalibrateArgs, stderr: &mut Stderr) -> Result {
    let req = CalibrateRequest {
        model_dir: &a.model_dir,
        trial: &a.trial,
        out: &a.out,
        q0: a.q0.as_deref(),
        config: a.config.as_deref(),
        strict_time: a.strict_time,
        force: a.force,
    };
    let calibrated = calibrate_to_dir(&req, stderr)?;
    let cal = &calibrated.calibration;
    println!(
        "registration calibrated from {} ({} samples; IMU columns only)",
        a.trial.display(),
        calibrated.samples
    );
    println!(
        "start pose (rad): [{}]",
        cal.q0
            .iter()
            .map(|v| format!("{v:.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let w = cal
        .imus
        .iter()
        .map(|c| c.name.len())
        .max()
        .unwrap_or(3)
        .max(3);
    println!("{:w$}  {:>14}  {:>14}", "IMU", "correction deg", "std deg");
    for c in &cal.imus {
        println!(
            "{:w$}  {:>14.3}  {:>14.3}",
            c.name, c.correction_deg, c.std_deg
        );
        for u in &c.undetermined {
            println!("{:w$}    undetermined: {u}", "");
        }
    }
    if let Some(g) = &cal.gravity {
        let v = |x: &[f64; 3]| format!("[{:.4}, {:.4}, {:.4}]", x[0], x[1], x[2]);
        match &g.rejected {
            Some(why) => println!("gravity: {why}"),
            None => println!(
                "gravity: {} m/s^2 (model.toml {}): base tilt {:.3} deg, {} calibration passes",
                v(&g.gravity),
                v(&g.given),
                g.tilt_deg,
                g.passes
            ),
        }
        for i in 0..2 {
            let a = &g.axes[i];
            if g.determined[i] {
                println!(
                    "  tilt about [{:.3}, {:.3}, {:.3}]: std {:.3} deg",
                    a[0], a[1], a[2], g.std_deg[i]
                );
            } else {
                println!(
                    "  tilt about [{:.3}, {:.3}, {:.3}]: undetermined (std {:.3} deg > {} deg): kept from model.toml",
                    a[0],
                    a[1],
                    a[2],
                    g.std_deg[i],
                    dynamocap_host::calibrate::MAX_TILT_STD_DEG
                );
            }
        }
    }
    println!("wrote {}", a.out.join("model.toml").display());
    Ok(())
}

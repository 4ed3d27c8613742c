//! `dynamocap model show`, `eval`, `torque-floor` and `human-arm`.

use std::path::PathBuf;

use serde_json::json;

use super::terminal::Stderr;
use dynamocap_codegen::describe;
use dynamocap_host::error::{Error, Result};
use dynamocap_host::human::{Person, Sex, Side};
use dynamocap_host::inputs::{load_model, read_trial};
use dynamocap_host::torque_floor::{torque_errors, DEFAULT_WINDOW};
use dynamocap_host::workflow::human_arm::{write_human_arm, HumanArmRequest};
use dynamocap_host::workflow::model_eval::eval_states_file;

const SHOW_HELP: &str = "\
Example:
  dynamocap model show --model-dir models/arm6 --strict";

const EVAL_HELP: &str = "\
Example:
  dynamocap model eval --model-dir models/pendulum3 --states models/pendulum3/states.json > /tmp/eval.json

STATES.json: {\"states\": [{\"q\": [..], \"qd\": [..], \"tau\": [..]}, ..]} in tool joint order
(`dynamocap model show` lists it). Output, f64: {\"joint_names\": [..], \"samples\": [{\"M\", \"bias\",
\"qdd\", \"imu\": {\"<name>\": {\"gyro\", \"acc\"}}, \"marker\": {\"<name>\": [x, y, z]}, \"dqdd_dq\",
\"dqdd_dqd\", \"dqdd_dtau\", \"dy_dq\", \"dy_dqd\", \"dy_dtau\"}, ..]} with the meaning and layout of
../shared/reference/*.json: bias = RNEA(q, qd, 0), qdd = forward dynamics, sensor readings at that
qdd, matrices as nested row lists d out[i] / d in[j] at [i][j]; rows of dy_* in sensor order (per
IMU gyro xyz then acc xyz, model.toml order, then per marker xyz).";

const TORQUE_FLOOR_HELP: &str = "\
Example:
  dynamocap model torque-floor --model-dir ../shared/data/kuka_iiwa7 \\
      --trial ../shared/data/kuka_iiwa7/trial_1.csv

The inverse dynamics of the trial's ground-truth motion (q, qd; qdd by central differences of
qd over +-WINDOW samples) against its `tau` columns, per joint: no estimate built on this model
can be expected to do much better on a joint. Output: {\"joint_names\": [..],
\"window\", \"from_s\", \"samples\": samples used, \"joints\": [{\"joint\", \"rms_nm\": the error's RMS,
\"mean_nm\": its mean, \"torque_rms_nm\": the trial's torque RMS over all samples}, ..]} and with
--per-sample also \"per_sample\": {\"index\": [sample indices], \"error_nm\": [[per sample] per
joint], \"gravity_nm\": [[the model's gravity torque G(q) per sample] per joint]}.";

const HUMAN_ARM_HELP: &str = "\
Example:
  dynamocap model human-arm --height 1.68 --mass 61 --sex female --side left --out /tmp/arm_left
  dynamocap model show --model-dir /tmp/arm_left

Pelvis fixed (the chair); trunk, shoulder (flexion, abduction, internal rotation: singular only
at abduction +-90 deg), elbow, forearm, wrist: 10 joints; IMUs on sternum, upper arm, forearm,
hand. de Leva 1996 segments, AAOS joint limits (README.md, \"A person's arm\"). Refused (exit 2):
height outside 1.40-2.10 m, mass outside 35-150 kg, BMI outside 15-50; an --out holding files
without --force (which replaces its model.toml, model.urdf and filter.toml).";

/// `dynamocap model ...`.
#[derive(clap::Subcommand, Debug, Clone)]
pub enum ModelCommand {
    /// Print the loaded model: joints in tool order, bodies, sensors, warnings.
    #[command(after_help = SHOW_HELP)]
    Show(ShowArgs),
    /// Evaluate dynamics, sensors and derivatives at given states (JSON in, JSON out).
    #[command(after_help = EVAL_HELP)]
    Eval(EvalArgs),
    /// The model's own torque error along a trial's ground-truth motion, per joint (JSON).
    #[command(after_help = TORQUE_FLOOR_HELP)]
    TorqueFloor(TorqueFloorArgs),
    /// Write the model directory of a seated person's trunk and one arm.
    #[command(after_help = HUMAN_ARM_HELP)]
    HumanArm(HumanArmArgs),
}

/// Flags of `model show`.
#[derive(clap::Args, Debug, Clone)]
pub struct ShowArgs {
    /// Model directory (model.toml + URDF).
    #[arg(long, value_name = "DIR")]
    pub model_dir: PathBuf,
    /// Turn load warnings (suspicious inertia) into errors.
    #[arg(long)]
    pub strict: bool,
}

/// Flags of `model eval`.
#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    /// Model directory (model.toml + URDF).
    #[arg(long, value_name = "DIR")]
    pub model_dir: PathBuf,
    /// The states, JSON.
    #[arg(long, value_name = "STATES.json")]
    pub states: PathBuf,
}

/// Flags of `model torque-floor`.
#[derive(clap::Args, Debug, Clone)]
pub struct TorqueFloorArgs {
    /// Model directory (model.toml + URDF).
    #[arg(long, value_name = "DIR")]
    pub model_dir: PathBuf,
    /// Trial CSV with the joints' `q`, `qd` and `tau` columns.
    #[arg(long, value_name = "TRIAL.csv")]
    pub trial: PathBuf,
    /// Samples on each side of qdd's central difference.
    #[arg(long, default_value_t = DEFAULT_WINDOW)]
    pub window: usize,
    /// Use the samples from this time on, s from the trial's start.
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    pub from: f64,
    /// Also every sample's error and gravity torque.
    #[arg(long)]
    pub per_sample: bool,
}

/// Flags of `model human-arm`.
#[derive(clap::Args, Debug, Clone)]
pub struct HumanArmArgs {
    /// Standing height, m.
    #[arg(long, value_name = "M")]
    pub height: f64,
    /// Body mass, kg.
    #[arg(long, value_name = "KG")]
    pub mass: f64,
    /// Which of de Leva's tables.
    #[arg(long, default_value = "male", value_parser = ["male", "female"])]
    pub sex: String,
    /// Which arm.
    #[arg(long, default_value = "right", value_parser = ["right", "left"])]
    pub side: String,
    /// The model directory to write.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Replace model.toml, model.urdf and filter.toml in an --out that holds files.
    #[arg(long)]
    pub force: bool,
}

/// `dynamocap model ...`.
pub fn model(cmd: &ModelCommand, stderr: &mut Stderr) -> Result {
    match cmd {
        ModelCommand::Show(a) => {
            let m = load_model(&a.model_dir, a.strict, stderr)?;
            print!("{}", describe(&m));
        }
        ModelCommand::Eval(a) => {
            let m = load_model(&a.model_dir, false, stderr)?;
            let v = eval_states_file(&m, &a.states)?;
            println!(
                "{}",
                serde_json::to_string(&v).map_err(|e| Error::internal(e.to_string()))?
            );
        }
        ModelCommand::TorqueFloor(a) => torque_floor(a, stderr)?,
        ModelCommand::HumanArm(a) => {
            let (sex, side) = (Sex::parse(&a.sex)?, Side::parse(&a.side)?);
            let person = Person {
                height: a.height,
                mass: a.mass,
                sex,
                side,
            };
            let (out, force) = (&a.out, a.force);
            let w = write_human_arm(&HumanArmRequest { person, out, force })?;
            let (n, kg) = (w.model.dof(), w.files.link_mass);
            println!(
                "wrote {}: {n} joints, {kg:.2} kg of {} kg",
                out.display(),
                a.mass
            );
        }
    }
    Ok(())
}

/// `dynamocap model torque-floor`.
fn torque_floor(a: &TorqueFloorArgs, stderr: &mut Stderr) -> Result {
    let m = load_model(&a.model_dir, false, stderr)?;
    let trial = read_trial(&a.trial, false, stderr)?;
    let e = torque_errors(&m, &trial, a.from, a.window)?;
    let (rms, mean) = (e.rms(), e.mean());
    let joints: Vec<_> = (0..e.joints.len())
        .map(|i| {
            json!({"joint": e.joints[i], "rms_nm": rms[i], "mean_nm": mean[i],
                   "torque_rms_nm": e.torque_rms[i]})
        })
        .collect();
    let mut v = json!({"joint_names": e.joints, "window": a.window, "from_s": a.from,
                       "samples": e.samples.len(), "joints": joints});
    if a.per_sample {
        v["per_sample"] = json!({"index": e.samples, "error_nm": e.error, "gravity_nm": e.gravity});
    }
    println!("{}", super::to_json_pretty(&v));
    Ok(())
}

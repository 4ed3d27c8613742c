//! `dynamocap model show` and `dynamocap model eval`.

use std::path::PathBuf;

use serde::Deserialize;
use serde_json::{json, Map, Value};

use super::{load_model, CliError, CliResult};
use dynamocap_codegen::{describe, DerivativeBuffers, HostModel, LoadedModel};
use dynamocap_estimator::DynamicsModel;

const SHOW_HELP: &str = "\
Example:
  dynamocap model show --model-dir ../shared/data/pendulum3 --strict";

const EVAL_HELP: &str = "\
Example:
  dynamocap model eval --model-dir ../shared/reference/test_arm3 --states states.json > out.json

STATES.json: {\"states\": [{\"q\": [..], \"qd\": [..], \"tau\": [..]}, ..]} in tool joint order
(`dynamocap model show` lists it). Output, f64: {\"joint_names\": [..], \"samples\": [{\"M\", \"bias\",
\"qdd\", \"imu\": {\"<name>\": {\"gyro\", \"acc\"}}, \"marker\": {\"<name>\": [x, y, z]}, \"dqdd_dq\",
\"dqdd_dqd\", \"dqdd_dtau\", \"dy_dq\", \"dy_dqd\", \"dy_dtau\"}, ..]} with the meaning and layout of
../shared/reference/*.json: bias = RNEA(q, qd, 0), qdd = forward dynamics, sensor readings at that
qdd, matrices as nested row lists d out[i] / d in[j] at [i][j]; rows of dy_* in sensor order (per
IMU gyro xyz then acc xyz, model.toml order, then per marker xyz).";

/// `dynamocap model ...`.
#[derive(clap::Subcommand, Debug, Clone)]
pub enum ModelCommand {
    /// Print the loaded model: joints in tool order, bodies, sensors, warnings.
    #[command(after_help = SHOW_HELP)]
    Show(ShowArgs),
    /// Evaluate dynamics, sensors and derivatives at given states (JSON in, JSON out).
    #[command(after_help = EVAL_HELP)]
    Eval(EvalArgs),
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

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StatesFile {
    states: Vec<State>,
}

#[derive(Deserialize)]
struct State {
    q: Vec<f64>,
    qd: Vec<f64>,
    tau: Vec<f64>,
}

/// `dynamocap model ...`.
pub fn model(cmd: &ModelCommand) -> CliResult {
    match cmd {
        ModelCommand::Show(a) => {
            let m = load_model(&a.model_dir, a.strict)?;
            print!("{}", describe(&m));
            Ok(())
        }
        ModelCommand::Eval(a) => {
            let m = load_model(&a.model_dir, false)?;
            let text = std::fs::read_to_string(&a.states)
                .map_err(|e| CliError::bad(format!("{}: {e}", a.states.display())))?;
            let v = eval_states(&m, &text, &a.states.display().to_string())?;
            println!(
                "{}",
                serde_json::to_string(&v).map_err(|e| CliError::internal(e.to_string()))?
            );
            Ok(())
        }
    }
}

fn rows(v: &[f64], cols: usize) -> Value {
    Value::Array(v.chunks(cols.max(1)).map(|r| json!(r)).collect())
}

/// Evaluates the states of `text` (the STATES.json document; `name` for messages).
pub fn eval_states(m: &LoadedModel, text: &str, name: &str) -> CliResult<Value> {
    let sf: StatesFile = serde_json::from_str(text)
        .map_err(|e| CliError::bad(format!("{name}:{}:{}: {e}", e.line(), e.column())))?;
    let n = m.dof();
    let mut hm = HostModel::<f64>::from_loaded(m);
    let ny = hm.sensor_len();
    let mut bufs = DerivativeBuffers::<f64>::new(n, ny);
    let mut mm = vec![0.0; n * n];
    let mut bias = vec![0.0; n];
    let zero = vec![0.0; n];
    let mut samples = Vec::with_capacity(sf.states.len());
    for (k, s) in sf.states.iter().enumerate() {
        for (what, v) in [("q", &s.q), ("qd", &s.qd), ("tau", &s.tau)] {
            if v.len() != n {
                return Err(CliError::bad(format!(
                    "{name}: states[{k}].{what} has {} values, the model has {n} joints ({})",
                    v.len(),
                    m.joint_names().join(", ")
                )));
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(CliError::bad(format!(
                    "{name}: states[{k}].{what}[{i}] is not finite"
                )));
            }
        }
        let dyn_err = |e: dynamocap_estimator::DynamicsError| {
            CliError::bad(format!("{name}: states[{k}]: {e}"))
        };
        hm.mass_matrix(&s.q, &mut mm).map_err(dyn_err)?;
        hm.inverse_dynamics(&s.q, &s.qd, &zero, &mut bias)
            .map_err(dyn_err)?;
        hm.derivatives(&s.q, &s.qd, &s.tau, &mut bufs.view())
            .map_err(dyn_err)?;
        let mut imu = Map::new();
        for (i, info) in m.imu_info.iter().enumerate() {
            let y = &bufs.y[6 * i..6 * i + 6];
            imu.insert(info.name.clone(), json!({"gyro": &y[..3], "acc": &y[3..]}));
        }
        let mut marker = Map::new();
        let off = 6 * m.imu_info.len();
        for (i, info) in m.marker_info.iter().enumerate() {
            marker.insert(
                info.name.clone(),
                json!(&bufs.y[off + 3 * i..off + 3 * i + 3]),
            );
        }
        samples.push(json!({
            "M": rows(&mm, n),
            "bias": bias,
            "qdd": bufs.qdd,
            "imu": imu,
            "marker": marker,
            "dqdd_dq": rows(&bufs.dqdd_dq, n),
            "dqdd_dqd": rows(&bufs.dqdd_dqd, n),
            "dqdd_dtau": rows(&bufs.dqdd_dtau, n),
            "dy_dq": rows(&bufs.dy_dq, n),
            "dy_dqd": rows(&bufs.dy_dqd, n),
            "dy_dtau": rows(&bufs.dy_dtau, n),
        }));
    }
    Ok(json!({"joint_names": m.joint_names(), "samples": samples}))
}

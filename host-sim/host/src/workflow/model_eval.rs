//! `dynamocap model eval`'s workflow: a model's dynamics, sensor readings and derivatives at
//! given states, as the JSON document of `../shared/reference/*.json`.

use std::path::Path;

use serde::Deserialize;
use serde_json::{json, Map, Value};

use crate::error::{Error, Result};
use dynamocap_codegen::{DerivativeBuffers, HostModel, LoadedModel};
use dynamocap_estimator::DynamicsModel;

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

/// A matrix stored row-major as nested row lists.
fn rows(v: &[f64], cols: usize) -> Value {
    Value::Array(v.chunks(cols.max(1)).map(|r| json!(r)).collect())
}

/// Largest STATES.json: 256 MiB.
pub const STATES_LIMIT: u64 = 256 << 20;

/// Evaluates the states of the STATES.json file `path` (at most [`STATES_LIMIT`] bytes).
pub fn eval_states_file(m: &LoadedModel, path: &Path) -> Result<Value> {
    let text = dynamocap_codegen::files::read_text_capped(path, STATES_LIMIT, "states file")
        .map_err(|e| Error::bad(format!("{}: {e}", path.display())))?;
    eval_states(m, &text, &path.display().to_string())
}

/// Evaluates the states of `text` (the STATES.json document; `name` for messages).
pub fn eval_states(m: &LoadedModel, text: &str, name: &str) -> Result<Value> {
    let sf: StatesFile = serde_json::from_str(text)
        .map_err(|e| Error::bad(format!("{name}:{}:{}: {e}", e.line(), e.column())))?;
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
                return Err(Error::bad(format!(
                    "{name}: states[{k}].{what} has {} values, the model has {n} joints ({})",
                    v.len(),
                    m.joint_names().join(", ")
                )));
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(Error::bad(format!(
                    "{name}: states[{k}].{what}[{i}] is not finite"
                )));
            }
        }
        let dyn_err =
            |e: dynamocap_estimator::DynamicsError| Error::bad(format!("{name}: states[{k}]: {e}"));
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

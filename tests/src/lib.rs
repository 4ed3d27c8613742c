//! Shared helpers of the integration tests: locating `../shared` and reading the
//! reference fixtures.
#![warn(missing_docs)]

use dynamocap_codegen::{DerivativeBuffers, HostModel, LoadedModel};
use dynamocap_estimator::{Derivatives, DynamicsError, DynamicsModel};
use std::path::PathBuf;

/// The reference comparison the estimator's and codegen's tests use too.
pub use dynamocap_estimator::testing::assert_close;

/// The read-only `../shared` folder beside the repository, if present.
///
/// When it is missing: under `CI=true` this panics (tests that need it must fail loudly),
/// otherwise it prints a visible skip line and returns `None`.
pub fn shared_dir(test: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared");
    if p.join("data").is_dir() {
        return Some(p);
    }
    if std::env::var("CI").map(|v| v == "true").unwrap_or(false) {
        panic!(
            "{test}: ../shared (expected at {}) is missing, and CI=true",
            p.display()
        );
    }
    eprintln!("SKIPPED {test}: ../shared not found at {}", p.display());
    None
}

/// Effective number of independent samples of the mean of `e^2` for a Gaussian series `e`:
/// `N / (1 + 2 sum_k rho_k^2)`, the autocorrelations summed up to the first lag where they
/// fall below 0.05 (estimation errors of a filter are strongly time-correlated).
pub fn effective_samples(e: &[f64]) -> f64 {
    effective_count(e, |rho| rho * rho)
}

/// `N / (1 + 2 sum_k w(rho_k))` over the autocorrelations `rho_k` of `x`, summed up to the first
/// lag where they fall below 0.05; `N` for a constant or non-finite series.
fn effective_count(x: &[f64], w: impl Fn(f64) -> f64) -> f64 {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
    if var.is_nan() || var <= 0.0 {
        return n as f64;
    }
    let mut tau = 1.0;
    for lag in 1..n / 2 {
        let rho = (0..n - lag)
            .map(|k| (x[k] - mean) * (x[k + lag] - mean))
            .sum::<f64>()
            / ((n - lag) as f64 * var);
        if rho < 0.05 {
            break;
        }
        tau += 2.0 * w(rho);
    }
    n as f64 / tau
}

/// Two-sided 99% interval of `chi2(k) / k` (Wilson-Hilferty).
pub fn chi2_mean_interval(k: f64) -> (f64, f64) {
    chi2_mean_interval_at(k, 0.01)
}

/// Two-sided interval of `chi2(k) / k` that holds with probability `1 - alpha`
/// (Wilson-Hilferty; for `m` checks at a family-wise level, pass `alpha / m`).
pub fn chi2_mean_interval_at(k: f64, alpha: f64) -> (f64, f64) {
    let z = normal_quantile(1.0 - 0.5 * alpha);
    let q = |z: f64| (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3);
    (q(-z), q(z))
}

/// The standard normal quantile (Acklam's rational approximation, relative error below
/// 1.2e-9), for `0 < p < 1`.
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// Effective number of independent samples of the mean of a series `x` (e.g. per-step NIS
/// values): `N / (1 + 2 sum_k rho_k)`, the autocorrelations of `x` summed up to the first lag
/// where they fall below 0.05. White series (the innovations of a consistent filter) give
/// about `N`.
pub fn effective_samples_of_series(x: &[f64]) -> f64 {
    effective_count(x, |rho| rho)
}

/// Reads a JSON file.
pub fn read_json(path: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A JSON array of numbers as a vector.
pub fn vec_f64(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// A JSON matrix (array of rows) flattened row-major.
pub fn mat_f64(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .flat_map(vec_f64)
        .collect()
}

/// Asserts `a` equals `b` within `tol` absolute.
pub fn close_abs(what: &str, a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len(), "{what}: length");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol, "{what}[{i}]: {x} vs reference {y}");
    }
}

/// A model's `forward_dynamics_derivatives` as a plain function (for generated models).
pub type FdOnly =
    fn(&[f64], &[f64], &[f64], &mut Derivatives<'_, f64>) -> Result<(), DynamicsError>;

/// Checks derivative buffers against a reference sample `s`: qdd to 1e-10 relative and the
/// forward-dynamics Jacobians to 1e-7 absolute, with `sensors` also the readings and their
/// Jacobians; `what` names the check in failures.
fn check_derivatives(what: &str, b: &DerivativeBuffers<f64>, s: &serde_json::Value, sensors: bool) {
    assert_close(&format!("{what} qdd"), &b.qdd, &vec_f64(&s["qdd"]), 1e-10);
    let mut jacobians = vec![
        ("dqdd_dq", &b.dqdd_dq),
        ("dqdd_dqd", &b.dqdd_dqd),
        ("dqdd_dtau", &b.dqdd_dtau),
    ];
    if sensors {
        assert_close(&format!("{what} y"), &b.y, &vec_f64(&s["sensor_y"]), 1e-10);
        jacobians.extend([
            ("dy_dq", &b.dy_dq),
            ("dy_dqd", &b.dy_dqd),
            ("dy_dtau", &b.dy_dtau),
        ]);
    }
    for (name, got) in jacobians {
        close_abs(&format!("{what} {name}"), got, &mat_f64(&s[name]), 1e-7);
    }
}

/// Checks `dm` against `../shared/reference/<ref_name>`: joint order, M, bias, RNEA, qdd and
/// sensor readings to 1e-10 relative, all Jacobians to 1e-7 absolute, `L L^T = M`, and
/// (when given) the forward-dynamics-only derivatives.
pub fn check_reference<M: DynamicsModel<f64>>(
    dm: &mut M,
    joint_names: &[&str],
    shared: &std::path::Path,
    ref_name: &str,
    fd_only: Option<FdOnly>,
) {
    let r = read_json(&shared.join("reference").join(ref_name));
    let names: Vec<&str> = r["meta"]["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(joint_names, names.as_slice(), "joint order");
    let n = dm.dof();
    let ny = dm.sensor_len();
    assert_eq!(ny as u64, r["meta"]["ny"].as_u64().unwrap());
    let mut buf = DerivativeBuffers::<f64>::new(n, ny);
    for (k, s) in r["samples"].as_array().unwrap().iter().enumerate() {
        let q = vec_f64(&s["q"]);
        let qd = vec_f64(&s["qd"]);
        let tau = vec_f64(&s["tau"]);
        let mut m = vec![0.0; n * n];
        dm.mass_matrix(&q, &mut m).unwrap();
        assert_close(&format!("sample {k} M"), &m, &mat_f64(&s["M"]), 1e-10);
        let mut b = vec![0.0; n];
        dm.inverse_dynamics(&q, &qd, &vec![0.0; n], &mut b).unwrap();
        assert_close(&format!("sample {k} bias"), &b, &vec_f64(&s["bias"]), 1e-10);
        let mut t2 = vec![0.0; n];
        dm.inverse_dynamics(&q, &qd, &vec_f64(&s["qdd_given"]), &mut t2)
            .unwrap();
        assert_close(
            &format!("sample {k} rnea"),
            &t2,
            &vec_f64(&s["rnea_tau"]),
            1e-10,
        );
        let mut qdd = vec![0.0; n];
        dm.forward_dynamics(&q, &qd, &tau, &mut qdd).unwrap();
        assert_close(&format!("sample {k} qdd"), &qdd, &vec_f64(&s["qdd"]), 1e-10);
        let mut y = vec![0.0; ny];
        dm.sensors(&q, &qd, &qdd, &mut y).unwrap();
        assert_close(
            &format!("sample {k} y"),
            &y,
            &vec_f64(&s["sensor_y"]),
            1e-10,
        );
        if let Some(f) = fd_only {
            let mut b2 = DerivativeBuffers::<f64>::new(n, 0);
            f(&q, &qd, &tau, &mut b2.view()).unwrap();
            check_derivatives(&format!("sample {k} fd-only"), &b2, s, false);
        }
        dm.derivatives(&q, &qd, &tau, &mut buf.view()).unwrap();
        check_derivatives(&format!("sample {k} d."), &buf, s, true);
        // the factor is the one of M
        let l = &buf.mass_chol;
        let mref = mat_f64(&s["M"]);
        let mut llt = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                llt[i * n + j] = (0..n).map(|c| l[i * n + c] * l[j * n + c]).sum();
            }
        }
        assert_close(&format!("sample {k} L L^T"), &llt, &mref, 1e-10);
    }
}

/// [`dynamocap_host::bounds::calibrated_bounds`] as (met, description) per check.
pub fn calibrated_bounds(
    model: &str,
    trial: u32,
    r: &[dynamocap_host::pipeline::JointRmsd],
    refs: &dynamocap_host::reference_numbers::References,
) -> Vec<(bool, String)> {
    dynamocap_host::bounds::calibrated_bounds(model, trial, r, refs)
        .into_iter()
        .map(|c| (c.met, c.text))
        .collect()
}

/// The torque error of the model itself on a recorded trial, per joint (N m RMS, joint order
/// of the model), over the samples at or after `t_from` (s from the trial's start): see
/// [`dynamocap_host::torque_floor`] (what `dynamocap model torque-floor` prints).
pub fn model_torque_floor(
    model_dir: &std::path::Path,
    trial: &dynamocap_host::io::Trial,
    t_from: f64,
) -> Vec<f64> {
    use dynamocap_host::torque_floor::{torque_errors, DEFAULT_WINDOW};
    let loaded =
        dynamocap_codegen::load_model_dir(model_dir, Default::default()).expect("model loads");
    torque_errors(&loaded, trial, t_from, DEFAULT_WINDOW)
        .expect("ground-truth columns")
        .rms()
}

/// One sample of [`sine_motion`]: time, joint state, the torque that drives it and the
/// model's exact sensor vector (6 per IMU, then 3 per marker).
pub struct ExactSample {
    /// Time, s.
    pub t: f64,
    /// Joint angles.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// Inverse-dynamics torques.
    pub tau: Vec<f64>,
    /// Exact sensor readings.
    pub y: Vec<f64>,
}

/// `steps` samples, `dt` apart, of the smooth motion `q_j = a_j sin(w_j t)` with `w_j = 2 pi
/// (f0 + df j)` and `a_j = amp / (1 + j)`, its torques by inverse dynamics and the model's
/// exact readings (the filter tests' prescribed motion).
pub fn sine_motion(
    m: &LoadedModel,
    steps: usize,
    dt: f64,
    (f0, df, amp): (f64, f64, f64),
) -> Vec<ExactSample> {
    let n = m.dof();
    let mut hm = HostModel::<f64>::from_loaded(m);
    let ny = 6 * m.imus.len() + 3 * m.markers.len();
    (0..steps)
        .map(|k| {
            let t = k as f64 * dt;
            let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            for j in 0..n {
                let w = 2.0 * std::f64::consts::PI * (f0 + df * j as f64);
                let a = amp / (1.0 + j as f64);
                q[j] = a * (w * t).sin();
                qd[j] = a * w * (w * t).cos();
                qdd[j] = -a * w * w * (w * t).sin();
            }
            let mut tau = vec![0.0; n];
            hm.inverse_dynamics(&q, &qd, &qdd, &mut tau).unwrap();
            let mut y = vec![0.0; ny];
            hm.sensors(&q, &qd, &qdd, &mut y).unwrap();
            ExactSample { t, q, qd, tau, y }
        })
        .collect()
}

/// Simulates `opts` on `model` and checks that no joint's speed reached `peak_limit` rad/s (a
/// torque walk that spun the model up makes a test of nothing); `label` names the case in
/// the message.
pub fn simulate_within_speed(
    model: &LoadedModel,
    opts: &dynamocap_host::simulate::SimOptions,
    peak_limit: f64,
    label: &str,
) -> dynamocap_host::io::Trial {
    let trial = dynamocap_host::simulate::simulate(model, opts).expect("simulate the walk");
    for info in &model.joint_info {
        let qd = trial
            .joint_column(&info.name, dynamocap_host::io::JointField::Qd)
            .unwrap();
        let peak = qd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(
            peak < peak_limit,
            "{label}: {} reaches {peak:.1} rad/s: the walk spun the model up",
            info.name
        );
    }
    trial
}

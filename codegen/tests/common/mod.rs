//! Shared helpers of the codegen integration tests: URDF/TOML fixtures as strings, and
//! small numeric checks on loaded models.
#![allow(dead_code)]

use dynamocap_codegen::{
    load_from_text, DerivativeBuffers, HostModel, LoadError, LoadOptions, LoadedModel,
};
use dynamocap_estimator::{DynamicsModel, Mat3};
use std::path::{Path, PathBuf};

/// The directory named in messages of models loaded from strings.
pub fn fixture_dir() -> PathBuf {
    PathBuf::from("fixture")
}

/// A `<robot>` around `body`.
pub fn robot(body: &str) -> String {
    format!("<?xml version=\"1.0\"?>\n<robot name=\"t\">\n{body}\n</robot>\n")
}

/// A URDF robot of the given link and joint elements, in order.
pub fn robot_of(parts: &[String]) -> String {
    robot(&parts.concat())
}

/// A link with mass, COM and a diagonal inertia (no `<inertial>` when `mass` is `None`).
pub fn link(name: &str, inertial: Option<(f64, [f64; 3], [f64; 3])>) -> String {
    match inertial {
        None => format!("<link name=\"{name}\"/>\n"),
        Some((m, c, i)) => format!(
            "<link name=\"{name}\"><inertial><origin xyz=\"{} {} {}\"/><mass value=\"{m}\"/>\
             <inertia ixx=\"{}\" ixy=\"0\" ixz=\"0\" iyy=\"{}\" iyz=\"0\" izz=\"{}\"/></inertial></link>\n",
            c[0], c[1], c[2], i[0], i[1], i[2]
        ),
    }
}

/// A solid-ish link: mass 1, COM at `(0.1, 0, 0)`, inertia diag(0.01, 0.02, 0.025).
pub fn body(name: &str) -> String {
    link(name, Some((1.0, [0.1, 0.0, 0.0], [0.01, 0.02, 0.025])))
}

/// A joint with origin and (for moving joints) axis.
pub fn joint(
    name: &str,
    ty: &str,
    parent: &str,
    child: &str,
    xyz: [f64; 3],
    rpy: [f64; 3],
    axis: Option<[f64; 3]>,
) -> String {
    let axis = axis
        .map(|a| format!("<axis xyz=\"{} {} {}\"/>", a[0], a[1], a[2]))
        .unwrap_or_default();
    format!(
        "<joint name=\"{name}\" type=\"{ty}\"><parent link=\"{parent}\"/><child link=\"{child}\"/>\
         <origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/>{axis}\
         <limit lower=\"-2\" upper=\"2\" effort=\"10\" velocity=\"5\"/></joint>\n",
        xyz[0], xyz[1], xyz[2], rpy[0], rpy[1], rpy[2]
    )
}

/// A revolute joint about `axis` with a small offset along x.
pub fn rev(name: &str, parent: &str, child: &str, axis: [f64; 3]) -> String {
    rev_at(name, parent, child, [0.2, 0.0, 0.0], axis)
}

/// A revolute joint about `axis` with its origin at `xyz` in the parent, unrotated.
pub fn rev_at(name: &str, parent: &str, child: &str, xyz: [f64; 3], axis: [f64; 3]) -> String {
    joint(name, "revolute", parent, child, xyz, [0.0; 3], Some(axis))
}

/// A minimal model.toml (gravity given) followed by `rest`.
pub fn toml(rest: &str) -> String {
    format!("urdf = \"model.urdf\"\ngravity = [0.0, 0.0, -9.81]\n{rest}\n")
}

/// Loads from strings with default options.
pub fn load(toml_text: &str, urdf: &str) -> Result<LoadedModel, LoadError> {
    load_from_text(&fixture_dir(), toml_text, urdf, LoadOptions::default())
}

/// Loads from strings with `--strict`.
pub fn load_strict(toml_text: &str, urdf: &str) -> Result<LoadedModel, LoadError> {
    load_from_text(
        &fixture_dir(),
        toml_text,
        urdf,
        LoadOptions { strict: true },
    )
}

/// Loads and panics with the message on failure.
pub fn load_ok(toml_text: &str, urdf: &str) -> LoadedModel {
    load(toml_text, urdf).unwrap_or_else(|e| panic!("model should load: {e}"))
}

/// Loads, expects failure and returns the displayed message.
pub fn load_err(toml_text: &str, urdf: &str) -> String {
    match load(toml_text, urdf) {
        Ok(m) => panic!(
            "model should be rejected; loaded with {} joints, warnings {:?}",
            m.dof(),
            m.warnings
        ),
        Err(e) => e.to_string(),
    }
}

/// Asserts that `msg` contains every one of `parts`.
pub fn assert_mentions(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "message {msg:?} should mention {p:?}");
    }
}

/// Asserts that `urdf` with an empty model.toml is rejected with a message that mentions
/// every one of `parts`.
pub fn assert_urdf_rejected(urdf: &str, parts: &[&str]) {
    assert_mentions(&load_err(&toml(""), urdf), parts);
}

/// URDF roll-pitch-yaw of a rotation (inverse of `Mat3::from_rpy`, away from gimbal lock).
pub fn rpy_of(m: &Mat3<f64>) -> [f64; 3] {
    let r = &m.0;
    [
        r[2][1].atan2(r[2][2]),
        (-r[2][0]).clamp(-1.0, 1.0).asin(),
        r[1][0].atan2(r[0][0]),
    ]
}

/// All dynamics outputs of a model at one state, for comparing two models.
#[derive(Debug)]
pub struct Eval {
    /// Mass matrix.
    pub m: Vec<f64>,
    /// Bias `RNEA(q, qd, 0)`.
    pub bias: Vec<f64>,
    /// Forward dynamics of `tau`.
    pub qdd: Vec<f64>,
    /// Sensor readings at `qdd`.
    pub y: Vec<f64>,
}

/// Evaluates `M`, bias, forward dynamics and sensors.
pub fn eval(model: &LoadedModel, q: &[f64], qd: &[f64], tau: &[f64]) -> Eval {
    let n = model.dof();
    let mut h = HostModel::<f64>::from_loaded(model);
    let mut m = vec![0.0; n * n];
    h.mass_matrix(q, &mut m).unwrap();
    let mut bias = vec![0.0; n];
    h.inverse_dynamics(q, qd, &vec![0.0; n], &mut bias).unwrap();
    let mut qdd = vec![0.0; n];
    h.forward_dynamics(q, qd, tau, &mut qdd).unwrap();
    let mut y = vec![0.0; h.sensor_len()];
    h.sensors(q, qd, &qdd, &mut y).unwrap();
    Eval { m, bias, qdd, y }
}

pub use dynamocap_estimator::testing::assert_close;

/// A deterministic state of `n` joints from a seed (angles within +-1.5).
pub fn state(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let q = (0..n).map(|_| 1.5 * next()).collect();
    let qd = (0..n).map(|_| 2.0 * next()).collect();
    let tau = (0..n).map(|_| 3.0 * next()).collect();
    (q, qd, tau)
}

/// Checks the core identities on a loaded model at one state: `M` symmetric positive
/// definite, `M qdd + bias = RNEA(q, qd, qdd)`, `RNEA(q, qd, FD(q, qd, tau)) = tau`, the
/// dual-number derivatives against central differences, and f32 against f64.
pub fn check_identities(model: &LoadedModel, q: &[f64], qd: &[f64], tau: &[f64]) {
    let n = model.dof();
    let ny = 6 * model.imus.len() + 3 * model.markers.len();
    let mut h = HostModel::<f64>::from_loaded(model);
    let e = eval(model, q, qd, tau);
    // symmetric
    for i in 0..n {
        for j in 0..n {
            assert!(
                (e.m[i * n + j] - e.m[j * n + i]).abs() <= 1e-12 * (1.0 + e.m[i * n + i].abs()),
                "M not symmetric at ({i},{j})"
            );
        }
    }
    // positive definite
    let mut l = e.m.clone();
    dynamocap_estimator::linalg::cholesky_in_place(&mut l, n).expect("M positive definite");
    // M qdd + bias = RNEA(q, qd, qdd) for an arbitrary qdd
    let qdd_any: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.7).sin()).collect();
    let mut t = vec![0.0; n];
    h.inverse_dynamics(q, qd, &qdd_any, &mut t).unwrap();
    let mq: Vec<f64> = (0..n)
        .map(|i| (0..n).map(|j| e.m[i * n + j] * qdd_any[j]).sum::<f64>() + e.bias[i])
        .collect();
    assert_close("M qdd + bias vs RNEA", &mq, &t, 1e-10);
    // forward dynamics inverts RNEA
    h.inverse_dynamics(q, qd, &e.qdd, &mut t).unwrap();
    assert_close("RNEA(FD(tau)) vs tau", &t, tau, 1e-9);

    // derivatives vs central differences
    let mut buf = DerivativeBuffers::<f64>::new(n, ny);
    h.derivatives(q, qd, tau, &mut buf.view()).unwrap();
    assert_close("derivatives qdd", &buf.qdd, &e.qdd, 1e-12);
    assert_close("derivatives y", &buf.y, &e.y, 1e-12);
    let step = 1e-6;
    for (which, base) in [(0usize, q), (1, qd), (2, tau)] {
        for c in 0..n {
            let mut plus = [q.to_vec(), qd.to_vec(), tau.to_vec()];
            let mut minus = plus.clone();
            plus[which][c] = base[c] + step;
            minus[which][c] = base[c] - step;
            let ep = eval(model, &plus[0], &plus[1], &plus[2]);
            let em = eval(model, &minus[0], &minus[1], &minus[2]);
            let fd_qdd: Vec<f64> = (0..n)
                .map(|i| (ep.qdd[i] - em.qdd[i]) / (2.0 * step))
                .collect();
            let fd_y: Vec<f64> = (0..ny)
                .map(|i| (ep.y[i] - em.y[i]) / (2.0 * step))
                .collect();
            let (dqdd, dy) = match which {
                0 => (&buf.dqdd_dq, &buf.dy_dq),
                1 => (&buf.dqdd_dqd, &buf.dy_dqd),
                _ => (&buf.dqdd_dtau, &buf.dy_dtau),
            };
            let col_qdd: Vec<f64> = (0..n).map(|i| dqdd[i * n + c]).collect();
            let col_y: Vec<f64> = (0..ny).map(|i| dy[i * n + c]).collect();
            let name = ["q", "qd", "tau"][which];
            assert_close(&format!("dqdd/d{name}[{c}]"), &col_qdd, &fd_qdd, 1e-5);
            assert_close(&format!("dy/d{name}[{c}]"), &col_y, &fd_y, 1e-5);
        }
    }

    // f32 close to f64
    let mut h32 = HostModel::<f32>::from_loaded(model);
    let f = |v: &[f64]| v.iter().map(|x| *x as f32).collect::<Vec<f32>>();
    let (q32, qd32, tau32) = (f(q), f(qd), f(tau));
    let mut m32 = vec![0.0f32; n * n];
    h32.mass_matrix(&q32, &mut m32).unwrap();
    let back = |v: &[f32]| v.iter().map(|x| *x as f64).collect::<Vec<f64>>();
    assert_close("f32 M", &back(&m32), &e.m, 1e-4);
    let mut b32 = vec![0.0f32; n];
    h32.inverse_dynamics(&q32, &qd32, &vec![0.0; n], &mut b32)
        .unwrap();
    assert_close("f32 bias", &back(&b32), &e.bias, 1e-4);
    let mut qdd32 = vec![0.0f32; n];
    h32.forward_dynamics(&q32, &qd32, &tau32, &mut qdd32)
        .unwrap();
    // forward dynamics is amplified by the conditioning of M
    let mut y32 = vec![0.0f32; ny];
    h32.sensors(&q32, &qd32, &qdd32, &mut y32).unwrap();
    // rough condition number of M from the Cholesky diagonal
    let d: Vec<f64> = (0..n).map(|i| l[i * n + i].abs()).collect();
    let (dmax, dmin) = d
        .iter()
        .fold((0.0f64, f64::INFINITY), |(a, b), x| (a.max(*x), b.min(*x)));
    let cond = if n == 0 { 1.0 } else { (dmax / dmin).powi(2) };
    let cond_tol = (1e-5 * cond).max(1e-3);
    assert_close("f32 qdd", &back(&qdd32), &e.qdd, cond_tol);
    assert_close("f32 y", &back(&y32), &e.y, cond_tol);
}

/// `<CARGO_MANIFEST_DIR>/../../shared`, or `None` (with a visible skip line) when it is
/// missing; panics under `CI=true`.
pub fn shared_dir() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared");
    if p.is_dir() {
        return Some(p.canonicalize().unwrap_or(p));
    }
    if std::env::var("CI").map(|v| v == "true").unwrap_or(false) {
        panic!(
            "../shared (expected at {}) is missing and CI=true",
            p.display()
        );
    }
    println!("SKIPPED: ../shared not found");
    None
}

//! The prediction step on the project's pendulum model: the torque noise's exact
//! discretization (its effect on the motion within the interval), the inertia- and
//! pose-shaped torque noise, and the jerk step's accuracy. Needs nothing from ../shared.

use dynamocap_codegen::{load_model_dir, DerivativeBuffers, HostModel, LoadedModel};
use dynamocap_estimator::{
    BlockStatus, DynamicsModel, FilterConfig, FilterDims, Iekf, Measurements,
};
use std::path::Path;

fn pendulum() -> LoadedModel {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/pendulum3");
    load_model_dir(&dir, Default::default()).expect("models/pendulum3")
}

fn dims(m: &LoadedModel) -> FilterDims {
    FilterDims {
        dof: m.dof(),
        imus: m.imus.len(),
        markers: m.markers.len(),
        gyro_bias: false,
        imu_rotation: false,
        torque_rate: false,
        acc_bias: false,
    }
}

/// A tilted, moving state; the torque holds the pose against gravity but not the motion.
fn state(m: &LoadedModel) -> Vec<f64> {
    let n = m.dof();
    let mut x = vec![0.0; 3 * n];
    for i in 0..n {
        x[i] = 0.3 - 0.2 * i as f64;
        x[n + i] = 0.8 - 0.5 * i as f64;
    }
    let mut hm = HostModel::<f64>::from_loaded(m);
    let zero = vec![0.0; n];
    let mut tau = vec![0.0; n];
    hm.inverse_dynamics(&x[..n], &zero, &zero, &mut tau)
        .unwrap();
    x[2 * n..].copy_from_slice(&tau);
    x
}

/// State and covariance after one prediction of length `h` from `x0`, no measurements (with
/// an almost exact initial state the covariance is the process noise of one interval, `Q`).
fn predict_one_step(
    m: &LoadedModel,
    cfg: FilterConfig<f64>,
    x0: &[f64],
    h: f64,
) -> (Vec<f64>, Vec<f64>) {
    let d = dims(m);
    let mut buf = vec![0.0; d.buffer_len()];
    let mut blocks = vec![BlockStatus::Absent; d.block_count()];
    let mut f = Iekf::new(
        HostModel::<f64>::from_loaded(m),
        d,
        cfg,
        &mut buf,
        &mut blocks,
        x0,
    )
    .unwrap();
    f.step(0.0, &Measurements::none()).unwrap();
    f.step(h, &Measurements::none()).unwrap();
    (f.state().to_vec(), f.covariance().to_vec())
}

fn one_step_covariance(m: &LoadedModel, cfg: FilterConfig<f64>, x0: &[f64], h: f64) -> Vec<f64> {
    predict_one_step(m, cfg, x0, h).1
}

fn quiet_config() -> FilterConfig<f64> {
    let mut c = FilterConfig::<f64>::default_imu();
    c.initial.q = 1e-12;
    c.initial.qd = 1e-12;
    c.initial.tau = 1e-12;
    c.process.q = 0.0;
    c.process.qd = 0.0;
    c.process.tau = 0.0;
    c.variance_floor = 0.0;
    c.max_substep = 1.0;
    // the prediction alone: never lose the motion over a long step
    c.monitor = dynamocap_estimator::filter::MonitorConfig::off();
    c
}

/// `M`, `M^-1` and `dqdd/dq` at `x`.
fn dynamics_at(m: &LoadedModel, x: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = m.dof();
    let mut hm = HostModel::<f64>::from_loaded(m);
    let mut mass = vec![0.0; n * n];
    hm.mass_matrix(&x[..n], &mut mass).unwrap();
    let mut d = DerivativeBuffers::new(n, 6 * m.imus.len() + 3 * m.markers.len());
    hm.forward_dynamics_derivatives(&x[..n], &x[n..2 * n], &x[2 * n..], &mut d.view())
        .unwrap();
    (mass, d.dqdd_dtau.clone(), d.dqdd_dq.clone())
}

fn matmul(a: &[f64], b: &[f64], n: usize) -> Vec<f64> {
    let mut c = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            c[i * n + j] = (0..n).map(|k| a[i * n + k] * b[k * n + j]).sum();
        }
    }
    c
}

fn transpose(a: &[f64], n: usize) -> Vec<f64> {
    (0..n * n).map(|k| a[(k % n) * n + k / n]).collect()
}

/// Checks the blocks of a one-step covariance against the exact discretization of a torque
/// walk of spectral density `s` (n x n).
fn check_blocks(p: &[f64], s: &[f64], minv: &[f64], n: usize, h: f64) {
    let nx = 3 * n;
    let a = matmul(minv, s, n);
    let bm = matmul(&a, &transpose(minv, n), n);
    let blocks: [(&str, usize, usize, &Vec<f64>, f64); 6] = [
        ("tau,tau", 2 * n, 2 * n, &s.to_vec(), h),
        ("qd,tau", n, 2 * n, &a, h * h / 2.0),
        ("qd,qd", n, n, &bm, h.powi(3) / 3.0),
        ("q,tau", 0, 2 * n, &a, h.powi(3) / 6.0),
        ("q,qd", 0, n, &bm, h.powi(4) / 8.0),
        ("q,q", 0, 0, &bm, h.powi(5) / 20.0),
    ];
    for (name, r0, c0, m, c) in blocks {
        let scale = m.iter().fold(0.0f64, |x, v| x.max(v.abs())) * c;
        for i in 0..n {
            for j in 0..n {
                let got = p[(r0 + i) * nx + c0 + j];
                let want = c * m[i * n + j];
                assert!(
                    (got - want).abs() <= 1e-6 * scale,
                    "P[{name}][{i}][{j}] = {got:e}, want {want:e}"
                );
                // and the mirrored block
                let got_t = p[(c0 + j) * nx + r0 + i];
                assert!(
                    (got_t - want).abs() <= 1e-6 * scale,
                    "P[{name}]^T[{j}][{i}] = {got_t:e}, want {want:e}"
                );
            }
        }
    }
}

#[test]
fn torque_walk_is_discretized_exactly() {
    let m = pendulum();
    let n = m.dof();
    let x0 = state(&m);
    let h = 0.01;
    let (mass, minv, dqdd_dq) = dynamics_at(&m, &x0);

    // isotropic walk: S = sigma^2 I
    let mut cfg = quiet_config();
    cfg.process.tau = 2.0;
    let p = one_step_covariance(&m, cfg, &x0, h);
    let s: Vec<f64> = (0..n * n)
        .map(|k| if k % (n + 1) == 0 { 4.0 } else { 0.0 })
        .collect();
    check_blocks(&p, &s, &minv, n, h);

    // inertia-shaped: S = sigma_a^2 M M^T, so the acceleration walks by sigma_a on every joint
    let mut cfg = quiet_config();
    cfg.process.tau_accel = 3.0;
    let p = one_step_covariance(&m, cfg, &x0, h);
    let s: Vec<f64> = matmul(&mass, &transpose(&mass, n), n)
        .iter()
        .map(|v| 9.0 * v)
        .collect();
    check_blocks(&p, &s, &minv, n, h);
    for i in 0..n {
        let v = p[(n + i) * 3 * n + n + i];
        assert!(
            (v - 9.0 * h.powi(3) / 3.0).abs() < 1e-6 * v,
            "qd variance {v:e}"
        );
    }

    // pose-shaped: S = sigma_p^2 K K^T, K = -M dqdd/dq
    let mut cfg = quiet_config();
    cfg.process.tau_pose = 0.7;
    let p = one_step_covariance(&m, cfg, &x0, h);
    let k: Vec<f64> = matmul(&mass, &dqdd_dq, n).iter().map(|v| -v).collect();
    let s: Vec<f64> = matmul(&k, &transpose(&k, n), n)
        .iter()
        .map(|v| 0.49 * v)
        .collect();
    check_blocks(&p, &s, &minv, n, h);
}

/// Passive motion from `x0` over `t` with RK4 at `steps` steps (the reference).
fn rk4(m: &LoadedModel, x0: &[f64], t: f64, steps: usize) -> Vec<f64> {
    let n = m.dof();
    let mut hm = HostModel::<f64>::from_loaded(m);
    let tau = x0[2 * n..].to_vec();
    let mut acc = |q: &[f64], qd: &[f64]| {
        let mut a = vec![0.0; n];
        hm.forward_dynamics(q, qd, &tau, &mut a).unwrap();
        a
    };
    let (mut q, mut qd) = (x0[..n].to_vec(), x0[n..2 * n].to_vec());
    let h = t / steps as f64;
    for _ in 0..steps {
        let k1 = (qd.clone(), acc(&q, &qd));
        let at = |c: f64, k: &(Vec<f64>, Vec<f64>)| {
            (
                (0..n).map(|i| q[i] + c * k.0[i]).collect::<Vec<f64>>(),
                (0..n).map(|i| qd[i] + c * k.1[i]).collect::<Vec<f64>>(),
            )
        };
        let (q2, qd2) = at(h / 2.0, &k1);
        let k2 = (qd2.clone(), acc(&q2, &qd2));
        let (q3, qd3) = at(h / 2.0, &k2);
        let k3 = (qd3.clone(), acc(&q3, &qd3));
        let (q4, qd4) = at(h, &k3);
        let k4 = (qd4.clone(), acc(&q4, &qd4));
        for i in 0..n {
            q[i] += h / 6.0 * (k1.0[i] + 2.0 * k2.0[i] + 2.0 * k3.0[i] + k4.0[i]);
            qd[i] += h / 6.0 * (k1.1[i] + 2.0 * k2.1[i] + 2.0 * k3.1[i] + k4.1[i]);
        }
    }
    q.into_iter().chain(qd).collect()
}

/// Largest velocity error of one prediction of length `h` against the reference.
fn one_step_velocity_error(m: &LoadedModel, x0: &[f64], h: f64, jerk: bool) -> f64 {
    let n = m.dof();
    let mut cfg = quiet_config();
    cfg.jerk_step = jerk;
    let (x, _) = predict_one_step(m, cfg, x0, h);
    let truth = rk4(m, x0, h, 200);
    (0..n)
        .map(|i| (x[n + i] - truth[n + i]).abs())
        .fold(0.0, f64::max)
}

#[test]
fn jerk_step_makes_the_velocity_error_third_order() {
    let m = pendulum();
    let x0 = state(&m);
    let (c1, c2) = (
        one_step_velocity_error(&m, &x0, 0.01, false),
        one_step_velocity_error(&m, &x0, 0.005, false),
    );
    let (j1, j2) = (
        one_step_velocity_error(&m, &x0, 0.01, true),
        one_step_velocity_error(&m, &x0, 0.005, true),
    );
    eprintln!("velocity error of one step: constant acceleration {c1:.3e} (h = 10 ms), {c2:.3e} (5 ms); jerk step {j1:.3e}, {j2:.3e}");
    // constant acceleration: h^2; jerk: h^3
    assert!(
        (c1 / c2 - 4.0).abs() < 0.5,
        "constant-acceleration order: {}",
        c1 / c2
    );
    assert!((j1 / j2 - 8.0).abs() < 1.5, "jerk-step order: {}", j1 / j2);
    assert!(j1 < 0.1 * c1, "jerk step {j1:e} against {c1:e}");
}

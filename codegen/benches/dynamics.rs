//! Forward dynamics and forward dynamics with all derivatives (qdd, sensor readings and
//! their Jacobians), generic core (`HostModel`) vs generated code, f64 and f32, on the
//! 6-DoF models: our `arm6` and (when ../shared is present) the KUKA iiwa reference model.
//!
//! `scripts/bench-dynamics` runs this next to Pinocchio's native benchmark on the same URDF
//! and writes the ratios to BENCHMARKS.md. Ids: `<model>/<fd|fd_derivs>/<generic|generated>_<f64|f32>`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use dynamocap_codegen::{load_model_dir, DerivativeBuffers, HostModel, LoadOptions};
use dynamocap_estimator::{Derivatives, DynamicsError, DynamicsModel, Real};
use std::path::Path;

/// 64 pseudo-random states (q, qd, tau), like Pinocchio's benchmark.
fn states(n: usize) -> Vec<[Vec<f64>; 3]> {
    let mut s = 0x2545f4914f6cdd1du64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    (0..64)
        .map(|_| {
            let q = (0..n).map(|_| 2.0 * next()).collect();
            let qd = (0..n).map(|_| 2.0 * next()).collect();
            let tau = (0..n).map(|_| 5.0 * next()).collect();
            [q, qd, tau]
        })
        .collect()
}

fn bench_model<R: Real, M: DynamicsModel<R>>(
    c: &mut Criterion,
    id: &str,
    model: &mut M,
    all: &[[Vec<f64>; 3]],
) {
    let n = model.dof();
    let ny = model.sensor_len();
    let st: Vec<[Vec<R>; 3]> = all
        .iter()
        .map(|s| s.clone().map(|v| v.into_iter().map(R::from_f64).collect()))
        .collect();
    let mut qdd = vec![R::from_f64(0.0); n];
    let mut k = 0;
    c.bench_function(&format!("{id}/fd"), |b| {
        b.iter(|| {
            let [q, qd, tau] = &st[k & 63];
            k += 1;
            model
                .forward_dynamics(black_box(q), black_box(qd), black_box(tau), &mut qdd)
                .unwrap();
            black_box(&qdd);
        })
    });
    let mut buf = DerivativeBuffers::<R>::new(n, ny);
    c.bench_function(&format!("{id}/fd_derivs"), |b| {
        b.iter(|| {
            let [q, qd, tau] = &st[k & 63];
            k += 1;
            model
                .derivatives(black_box(q), black_box(qd), black_box(tau), &mut buf.view())
                .unwrap();
            black_box(&buf.dy_dtau);
        })
    });
}

/// Generated forward dynamics with its derivatives only (no sensors), the quantity
/// Pinocchio's `computeABADerivatives` computes.
type FdDerivs<R> = fn(&[R], &[R], &[R], &mut Derivatives<'_, R>) -> Result<(), DynamicsError>;

fn bench_fd_only<R: Real>(
    c: &mut Criterion,
    id: &str,
    f: FdDerivs<R>,
    all: &[[Vec<f64>; 3]],
    n: usize,
) {
    let st: Vec<[Vec<R>; 3]> = all
        .iter()
        .map(|s| s.clone().map(|v| v.into_iter().map(R::from_f64).collect()))
        .collect();
    let mut buf = DerivativeBuffers::<R>::new(n, 0);
    let mut k = 0;
    c.bench_function(&format!("{id}/fd_derivs_only"), |b| {
        b.iter(|| {
            let [q, qd, tau] = &st[k & 63];
            k += 1;
            f(black_box(q), black_box(qd), black_box(tau), &mut buf.view()).unwrap();
            black_box(&buf.dqdd_dq);
        })
    });
}

fn bench_pair<G: DynamicsModel<f64> + DynamicsModel<f32>>(
    c: &mut Criterion,
    name: &str,
    dir: &Path,
    mut generated: G,
    fd_only: (FdDerivs<f64>, FdDerivs<f32>),
) {
    let loaded = load_model_dir(dir, LoadOptions::default()).expect("model loads");
    let st = states(loaded.dof());
    bench_model(
        c,
        &format!("{name}/generic_f64"),
        &mut HostModel::<f64>::from_loaded(&loaded),
        &st,
    );
    bench_model::<f64, _>(c, &format!("{name}/generated_f64"), &mut generated, &st);
    bench_model(
        c,
        &format!("{name}/generic_f32"),
        &mut HostModel::<f32>::from_loaded(&loaded),
        &st,
    );
    bench_model::<f32, _>(c, &format!("{name}/generated_f32"), &mut generated, &st);
    bench_fd_only(
        c,
        &format!("{name}/generated_f64"),
        fd_only.0,
        &st,
        loaded.dof(),
    );
    bench_fd_only(
        c,
        &format!("{name}/generated_f32"),
        fd_only.1,
        &st,
        loaded.dof(),
    );
}

fn benches(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    dynamocap_models::if_shared_kuka! {
        bench_pair(
            c,
            "kuka_iiwa7",
            &root.join("../shared/data/kuka_iiwa7"),
            dynamocap_models::shared::kuka_iiwa7::KukaIiwa7,
            (
                |q, qd, t, o| dynamocap_models::shared::kuka_iiwa7::KukaIiwa7.forward_dynamics_derivatives(q, qd, t, o),
                |q, qd, t, o| dynamocap_models::shared::kuka_iiwa7::KukaIiwa7.forward_dynamics_derivatives(q, qd, t, o),
            ),
        );
    }
    use dynamocap_models::arm6::Arm6;
    bench_pair(
        c,
        "arm6",
        &root.join("models/arm6"),
        Arm6,
        (
            |q, qd, t, o| Arm6.forward_dynamics_derivatives(q, qd, t, o),
            |q, qd, t, o| Arm6.forward_dynamics_derivatives(q, qd, t, o),
        ),
    );
}

criterion_group!(dynamics, benches);
criterion_main!(dynamics);

//! Host time of one filter step (predict + iterated update) on the KUKA model with 6 IMUs,
//! f64 and f32, 1-3 iterations, without and with gyro-bias states (nx 18 / 36) and with
//! bias and registration states (nx 54, the shipped KUKA file on the host): the run-time
//! model (`HostModel`, any URDF) and the code generated for this URDF. Inputs: the first
//! 500 samples of the real KUKA trial_1, cycled with increasing time stamps. Needs ../shared
//! (skips with a message otherwise).
//!
//! `cargo bench -p dynamocap-tests --bench filter_step`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use dynamocap_codegen::{load_model_dir, HostModel};
use dynamocap_estimator::{
    BlockStatus, DynamicsModel, FilterConfig, FilterDims, Iekf, Measurements, Real,
};
use std::path::PathBuf;

#[cfg(shared_models)]
include!(concat!(env!("OUT_DIR"), "/shared_models.rs"));

struct Samples {
    gyro: Vec<Vec<[f64; 3]>>,
    acc: Vec<Vec<[f64; 3]>>,
    q0: Vec<f64>,
}

fn samples(shared: &std::path::Path) -> Samples {
    let text = std::fs::read_to_string(shared.join("data/kuka_iiwa7/trial_1.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let rows: Vec<Vec<f64>> = lines
        .take(500)
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let mut s = Samples {
        gyro: vec![],
        acc: vec![],
        q0: (1..=6)
            .map(|j| rows[0][col(&format!("joint_{j}.q"))])
            .collect(),
    };
    for r in &rows {
        let g = (1..=6)
            .map(|i| ["x", "y", "z"].map(|a| r[col(&format!("imu_{i}.gyr_{a}"))]))
            .collect();
        let a = (1..=6)
            .map(|i| ["x", "y", "z"].map(|a| r[col(&format!("imu_{i}.acc_{a}"))]))
            .collect();
        s.gyro.push(g);
        s.acc.push(a);
    }
    s
}

fn config<R: Real>(iterations: usize) -> FilterConfig<R> {
    let f = R::from_f64;
    let mut c = FilterConfig::<R>::default_imu();
    c.max_iterations = iterations;
    c.convergence = f(0.0); // always run every iteration: the worst case
    c.gyro_std = f(0.02);
    c.acc_std = f(0.3);
    c.process.qd = f(0.0);
    c.process.tau = f(5.0);
    c.process.tau_accel = f(1.0);
    c.initial.gyro_bias = f(0.005);
    c
}

fn bench_model<R: Real, M: DynamicsModel<R> + Clone>(
    c: &mut Criterion,
    name: &str,
    model: M,
    s: &Samples,
) {
    for (gyro_bias, imu_rotation, suffix) in [
        (false, false, ""),
        (true, false, "_gyro_bias"),
        (true, true, "_gyro_bias_registration"),
    ] {
        let name = format!("{name}{suffix}");
        bench_dims(c, &name, model.clone(), s, gyro_bias, imu_rotation);
    }
}

/// One benchmark group: the shipped KUKA filter settings, with the optional states chosen.
fn bench_dims<R: Real, M: DynamicsModel<R> + Clone>(
    c: &mut Criterion,
    name: &str,
    model: M,
    s: &Samples,
    gyro_bias: bool,
    imu_rotation: bool,
) {
    let dims = FilterDims {
        dof: 6,
        imus: 6,
        markers: 0,
        gyro_bias,
        imu_rotation,
        torque_rate: false,
        acc_bias: false,
    };
    let gyro: Vec<Vec<[R; 3]>> = s
        .gyro
        .iter()
        .map(|v| v.iter().map(|a| a.map(R::from_f64)).collect())
        .collect();
    let acc: Vec<Vec<[R; 3]>> = s
        .acc
        .iter()
        .map(|v| v.iter().map(|a| a.map(R::from_f64)).collect())
        .collect();
    let mut group = c.benchmark_group(format!("filter_step/{name}"));
    for it in 1..=3 {
        let mut buf = vec![R::from_f64(0.0); dims.buffer_len()];
        let mut x0 = vec![R::from_f64(0.0); 3 * dims.dof];
        for (x, q) in x0.iter_mut().zip(&s.q0) {
            *x = R::from_f64(*q);
        }
        let mut blocks = vec![BlockStatus::Absent; dims.block_count()];
        let mut f = Iekf::new(
            model.clone(),
            dims,
            config::<R>(it),
            &mut buf,
            &mut blocks,
            &x0,
        )
        .unwrap();
        let mut k = 0usize;
        group.bench_function(
            BenchmarkId::from_parameter(format!("{it}_iterations")),
            |b| {
                b.iter(|| {
                    let i = k % gyro.len();
                    let m = Measurements {
                        gyro: &gyro[i],
                        acc: &acc[i],
                        markers: &[],
                        encoders: &[],
                        zero_torque: &[],
                    };
                    let d = f.step(k as f64 * 0.01, &m).unwrap();
                    k += 1;
                    d
                })
            },
        );
    }
    group.finish();
}

fn benches(c: &mut Criterion) {
    let shared = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared");
    if !shared.join("data").is_dir() {
        eprintln!("SKIPPED filter_step benchmark: ../shared not found");
        return;
    }
    let s = samples(&shared);
    let loaded = load_model_dir(&shared.join("data/kuka_iiwa7"), Default::default()).unwrap();
    bench_model::<f64, _>(
        c,
        "kuka_runtime_model_f64",
        HostModelClone(HostModel::from_loaded(&loaded), loaded.clone()),
        &s,
    );
    bench_model::<f32, _>(
        c,
        "kuka_runtime_model_f32",
        HostModelClone(HostModel::from_loaded(&loaded), loaded.clone()),
        &s,
    );
    #[cfg(shared_models)]
    {
        bench_model::<f64, _>(c, "kuka_generated_f64", kuka_iiwa7::KukaIiwa7, &s);
        bench_model::<f32, _>(c, "kuka_generated_f32", kuka_iiwa7::KukaIiwa7, &s);
    }
}

/// `HostModel` owns scratch and is not `Clone`; this wrapper rebuilds it on clone.
struct HostModelClone<R: Real>(HostModel<R>, dynamocap_codegen::LoadedModel);

impl<R: Real> Clone for HostModelClone<R> {
    fn clone(&self) -> Self {
        HostModelClone(HostModel::from_loaded(&self.1), self.1.clone())
    }
}

impl<R: Real> DynamicsModel<R> for HostModelClone<R> {
    fn dof(&self) -> usize {
        self.0.dof()
    }
    fn imu_count(&self) -> usize {
        self.0.imu_count()
    }
    fn marker_count(&self) -> usize {
        self.0.marker_count()
    }
    // `required`: this wrapper leaves forward_dynamics_derivatives to its default (through
    // `derivatives`), so the measured step stays the one BENCHMARKS.md reports.
    dynamocap_estimator::forward_dynamics_methods!(required R, |self| self.0);
}

criterion_group! {
    name = filter;
    config = Criterion::default().warm_up_time(std::time::Duration::from_secs(1)).measurement_time(std::time::Duration::from_secs(3));
    targets = benches
}
criterion_main!(filter);

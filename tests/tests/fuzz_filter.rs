//! Fuzz target of the filter step ([`Iekf::step`]) on arbitrary measurements: the
//! project's pendulum (`models/pendulum3`, 3 joints, 4 IMUs, 8 markers) through `HostModel`,
//! in f64 and f32, with any of the optional states and settings (gate, monitor, adaptive
//! noise, jerk step, iterations, joint limits), fed the exact readings of a smooth motion in
//! which any value may become NaN, infinite, huge, tiny, zero or repeated, any block may be
//! missing, and any time stamp may repeat, go back, jump, be NaN or infinite. The property:
//! no panic, no hang, a step never fails on data, and after every step the state is finite
//! and the covariance diagonal finite and positive (the health monitor resets a state that
//! is not). The runner and its environment variables: `tests/fuzz/runner.rs`.

#[path = "../fuzz/runner.rs"]
mod runner;

use dynamocap_codegen::{load_model_dir, HostModel, LoadedModel};
use dynamocap_estimator::filter::MonitorConfig;
use dynamocap_estimator::{BlockStatus, FilterConfig, FilterDims, Iekf, Measurements, Real};
use proptest::prelude::*;
use runner::fuzz;
use std::path::Path;

const DT: f64 = 0.01;
const SAMPLES: usize = 40;

fn model() -> LoadedModel {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/pendulum3");
    load_model_dir(&dir, Default::default()).unwrap()
}

/// The exact readings of a smooth motion: per sample `[q, qd, tau]` and the sensor vector
/// (6 per IMU, then 3 per marker).
struct Motion {
    x: Vec<Vec<f64>>,
    y: Vec<Vec<f64>>,
}

fn motion(m: &LoadedModel) -> Motion {
    let samples = dynamocap_tests::sine_motion(m, SAMPLES, DT, (0.5, 0.2, 0.5));
    Motion {
        x: samples
            .iter()
            .map(|s| [&s.q[..], &s.qd, &s.tau].concat())
            .collect(),
        y: samples.into_iter().map(|s| s.y).collect(),
    }
}

/// How one value of a reading is changed.
#[derive(Clone, Copy, Debug)]
enum Value {
    Exact,
    Noise(f64),
    Special(f64),
    /// The value of the previous sample (a stuck sensor).
    Previous,
}

fn value() -> impl Strategy<Value = Value> {
    prop_oneof![
        12 => Just(Value::Exact),
        4 => (-0.5f64..0.5).prop_map(Value::Noise),
        1 => any::<f64>().prop_map(Value::Special),
        1 => prop::sample::select(vec![
            f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, 1e300, -1e300, 1e30, 1e-300,
            5e-324, 3.5e38, 1e6, -1e6, f64::MAX, 30.0, 150.0,
        ])
        .prop_map(Value::Special),
        1 => Just(Value::Previous),
    ]
}

/// How one time stamp is changed from `k * DT`.
#[derive(Clone, Copy, Debug)]
enum Time {
    Regular,
    /// Shifted by this (also backwards, or far ahead).
    Shift(f64),
    Special(f64),
}

fn time() -> impl Strategy<Value = Time> {
    prop_oneof![
        20 => Just(Time::Regular),
        1 => prop::sample::select(vec![
            -DT, -1.0, 1e-12, 0.3, 1.5, 1000.0, 1e9, 1e300, -1e300,
        ])
        .prop_map(Time::Shift),
        1 => prop::sample::select(vec![
            f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, f64::MAX, 1e15,
        ])
        .prop_map(Time::Special),
        1 => any::<f64>().prop_map(Time::Special),
    ]
}

/// One sample: its time, which blocks are given, and how each value is changed.
#[derive(Clone, Debug)]
struct Sample {
    time: Time,
    /// gyro, acc, markers, encoders, zero torque.
    present: [bool; 5],
    values: Vec<Value>,
}

fn samples(ny: usize, n: usize) -> impl Strategy<Value = Vec<Sample>> {
    let present = (
        prop::bool::weighted(0.9),
        prop::bool::weighted(0.9),
        prop::bool::weighted(0.2),
        prop::bool::weighted(0.2),
        prop::bool::weighted(0.1),
    )
        .prop_map(|(a, b, c, d, e)| [a, b, c, d, e]);
    let sample = (time(), present, proptest::collection::vec(value(), ny + n)).prop_map(
        |(time, present, values)| Sample {
            time,
            present,
            values,
        },
    );
    proptest::collection::vec(sample, 1..SAMPLES)
}

/// The filter's options.
#[derive(Clone, Debug)]
struct Options {
    f32: bool,
    /// gyro bias, IMU rotation, torque rate, accelerometer bias states.
    states: [bool; 4],
    gate: bool,
    monitor: bool,
    adaptive: bool,
    jerk: bool,
    iterations: usize,
    limits: bool,
    /// Start away from the motion (a wrong start pose and rate).
    offset: f64,
}

fn options() -> impl Strategy<Value = Options> {
    (
        any::<bool>(),
        any::<[bool; 4]>(),
        prop::bool::weighted(0.7),
        prop::bool::weighted(0.8),
        any::<bool>(),
        any::<bool>(),
        1usize..5,
        any::<bool>(),
        prop_oneof![3 => Just(0.0), 1 => -2.0f64..2.0],
    )
        .prop_map(
            |(f32, states, gate, monitor, adaptive, jerk, iterations, limits, offset)| Options {
                f32,
                states,
                gate,
                monitor,
                adaptive,
                jerk,
                iterations,
                limits,
                offset,
            },
        )
}

fn config<R: Real>(o: &Options) -> FilterConfig<R> {
    let mut c = FilterConfig::<f64>::default_imu();
    c.gyro_std = 0.01;
    c.acc_std = 0.1;
    c.process.tau = 2.0;
    c.process.imu_rotation = 1e-4;
    c.process.torque_rate = 1.0;
    c.gate_chi2_3 = if o.gate { 11.34 } else { 0.0 };
    c.gate_chi2_1 = if o.gate { 6.63 } else { 0.0 };
    c.acc_range = 156.9;
    c.gyro_range = 34.9;
    c.max_iterations = o.iterations;
    c.adaptive_noise = if o.adaptive { 0.01 } else { 0.0 };
    c.jerk_step = o.jerk;
    c.block_nis = true;
    c.monitor = if o.monitor {
        MonitorConfig::standard()
    } else {
        MonitorConfig::off()
    };
    dynamocap_host::setup::convert_config(&c)
}

/// Runs the samples through a filter in scalar `R`; fails on the first step that breaks the
/// property.
fn run<R: Real>(
    m: &LoadedModel,
    mo: &Motion,
    o: &Options,
    samples: &[Sample],
) -> Result<(), TestCaseError> {
    let n = m.dof();
    let dims = FilterDims {
        dof: n,
        imus: m.imus.len(),
        markers: m.markers.len(),
        gyro_bias: o.states[0],
        imu_rotation: o.states[1],
        torque_rate: o.states[2],
        acc_bias: o.states[3],
    };
    let mut buf = vec![R::from_f64(0.0); dims.buffer_len()];
    let mut blocks = vec![BlockStatus::Absent; dims.block_count()];
    let x0: Vec<R> = mo.x[0]
        .iter()
        .enumerate()
        .map(|(i, v)| R::from_f64(if i < 2 * n { v + o.offset } else { *v }))
        .collect();
    let hm = HostModel::<R>::from_loaded(m);
    let mut f = Iekf::new(hm, dims, config::<R>(o), &mut buf, &mut blocks, &x0)
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    if o.limits {
        for j in 0..n {
            f.set_joint_limits(j, R::from_f64(-3.0), R::from_f64(3.0));
        }
    }
    let (ni, nm) = (m.imus.len(), m.markers.len());
    let nx = dims.state_len();
    let mut prev = mo.y[0].clone();
    prev.extend_from_slice(&mo.x[0][..n]);
    for (k, s) in samples.iter().enumerate() {
        let exact: Vec<f64> = mo.y[k].iter().chain(&mo.x[k][..n]).copied().collect();
        let vals: Vec<f64> = exact
            .iter()
            .zip(&s.values)
            .zip(&prev)
            .map(|((e, v), p)| match *v {
                Value::Exact => *e,
                Value::Noise(d) => e + d,
                Value::Special(x) => x,
                Value::Previous => *p,
            })
            .collect();
        prev.clone_from(&vals);
        let r = |x: f64| R::from_f64(x);
        let triple = |i: usize| [r(vals[i]), r(vals[i + 1]), r(vals[i + 2])];
        let gyro: Vec<[R; 3]> = (0..ni).map(|i| triple(6 * i)).collect();
        let acc: Vec<[R; 3]> = (0..ni).map(|i| triple(6 * i + 3)).collect();
        let markers: Vec<[R; 3]> = (0..nm).map(|i| triple(6 * ni + 3 * i)).collect();
        let encoders: Vec<R> = (0..n).map(|j| r(vals[6 * ni + 3 * nm + j])).collect();
        let zero_torque = vec![true; n];
        let pick = |on: bool, len: usize| if on { len } else { 0 };
        let meas = Measurements {
            gyro: &gyro[..pick(s.present[0], ni)],
            acc: &acc[..pick(s.present[1], ni)],
            markers: &markers[..pick(s.present[2], nm)],
            encoders: &encoders[..pick(s.present[3], n)],
            zero_torque: &zero_torque[..pick(s.present[4], n)],
        };
        let t = match s.time {
            Time::Regular => k as f64 * DT,
            Time::Shift(d) => k as f64 * DT + d,
            Time::Special(t) => t,
        };
        let d = f
            .step(t, &meas)
            .map_err(|e| TestCaseError::fail(format!("step {k} failed: {e}")))?;
        let x = f.state();
        prop_assert!(
            x.iter().all(|v| v.to_f64().is_finite()),
            "step {}: state not finite (health {:#x}): {:?}",
            k,
            d.health,
            x.iter().map(|v| v.to_f64()).collect::<Vec<_>>()
        );
        let p = f.covariance();
        for i in 0..nx {
            let v = p[i * nx + i].to_f64();
            prop_assert!(
                v.is_finite() && v > 0.0,
                "step {}: covariance diagonal {} is {} (health {:#x})",
                k,
                i,
                v,
                d.health
            );
        }
    }
    Ok(())
}

#[test]
fn fuzz_filter_step() {
    let m = model();
    let mo = motion(&m);
    let ny = mo.y[0].len();
    fuzz(
        "filter_step",
        150,
        (options(), samples(ny, m.dof())),
        |(o, s)| {
            if o.f32 {
                run::<f32>(&m, &mo, &o, &s)
            } else {
                run::<f64>(&m, &mo, &o, &s)
            }
        },
    );
}

//! Bad input never stops or corrupts the filter: NaN samples, an IMU dropping out and
//! coming back, a saturated accelerometer, repeated and backwards timestamps, a
//! zero-length interval, wrong dimensions. Runs on the project's own pendulum model with a
//! prescribed (exact) motion, so it needs nothing from ../shared.

use dynamocap_codegen::{load_from_text, HostModel, LoadedModel};
use dynamocap_estimator::filter::{health, FilterCounters, FilterError, MonitorConfig};
use dynamocap_estimator::{BlockStatus, FilterConfig, FilterDims, Iekf, Measurements};
use std::path::Path;

fn model() -> LoadedModel {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/pendulum3");
    let toml = std::fs::read_to_string(dir.join("model.toml")).unwrap();
    let urdf = std::fs::read_to_string(dir.join("model.urdf")).unwrap();
    load_from_text(&dir, &toml, &urdf, Default::default()).unwrap()
}

/// Exact readings of a smooth prescribed motion: (t, q, qd, tau, gyro, acc) per sample.
struct Motion {
    t: Vec<f64>,
    q: Vec<Vec<f64>>,
    tau: Vec<Vec<f64>>,
    gyro: Vec<Vec<[f64; 3]>>,
    acc: Vec<Vec<[f64; 3]>>,
}

fn motion(m: &LoadedModel, steps: usize, dt: f64) -> Motion {
    let samples = dynamocap_tests::sine_motion(m, steps, dt, (0.4, 0.15, 0.4));
    let k = m.imus.len();
    let triple = |y: &[f64], o: usize| {
        (0..k)
            .map(|i| [y[6 * i + o], y[6 * i + o + 1], y[6 * i + o + 2]])
            .collect()
    };
    Motion {
        t: samples.iter().map(|s| s.t).collect(),
        q: samples.iter().map(|s| s.q.clone()).collect(),
        tau: samples.iter().map(|s| s.tau.clone()).collect(),
        gyro: samples.iter().map(|s| triple(&s.y, 0)).collect(),
        acc: samples.iter().map(|s| triple(&s.y, 3)).collect(),
    }
}

/// The filter dimensions of model `m` with the optional states chosen.
fn dims_of(m: &LoadedModel, gyro_bias: bool, imu_rotation: bool) -> FilterDims {
    FilterDims {
        dof: m.dof(),
        imus: m.imus.len(),
        markers: m.markers.len(),
        gyro_bias,
        imu_rotation,
        torque_rate: false,
        acc_bias: false,
    }
}

fn config() -> FilterConfig<f64> {
    let mut c = FilterConfig::<f64>::default_imu();
    c.gyro_std = 0.005;
    c.acc_std = 0.05;
    c.process.qd = 0.02;
    c.process.tau = 2.0;
    c.gate_chi2_3 = 30.0;
    c.acc_range = 40.0;
    c
}

/// The filter on model `m` with [`config`] over caller storage (the constructor's checks of
/// the storage and the start state are what some tests are about).
fn filter<'a>(
    m: &LoadedModel,
    dims: FilterDims,
    buf: &'a mut [f64],
    blocks: &'a mut [BlockStatus],
    x0: &[f64],
) -> Result<Iekf<'a, f64, HostModel<f64>>, FilterError> {
    filter_with(m, dims, config(), buf, blocks, x0)
}

/// [`filter`] with the configuration `cfg`.
fn filter_with<'a>(
    m: &LoadedModel,
    dims: FilterDims,
    cfg: FilterConfig<f64>,
    buf: &'a mut [f64],
    blocks: &'a mut [BlockStatus],
    x0: &[f64],
) -> Result<Iekf<'a, f64, HostModel<f64>>, FilterError> {
    Iekf::new(HostModel::from_loaded(m), dims, cfg, buf, blocks, x0)
}

/// The filter's storage for `dims`: its buffer and its block statuses.
fn storage(dims: &FilterDims) -> (Vec<f64>, Vec<BlockStatus>) {
    (
        vec![0.0; dims.buffer_len()],
        vec![BlockStatus::Absent; dims.block_count()],
    )
}

/// The state at the motion's first sample: its pose and torque, at rest.
fn rest_start(mo: &Motion, n: usize) -> Vec<f64> {
    mo.q[0]
        .iter()
        .copied()
        .chain(vec![0.0; n])
        .chain(mo.tau[0].iter().copied())
        .collect()
}

/// What a run over a motion gave.
struct Run {
    /// Angle RMSD after the first 50 samples, deg.
    rmsd: f64,
    counters: FilterCounters,
    /// Health flags per step.
    flags: Vec<u16>,
    /// Largest angle error over the joints per step, deg (NaN for a sample not given).
    err_deg: Vec<f64>,
    /// Per step, each joint's reported angle standard deviation, rad, and whether the
    /// filter called the angle undetermined.
    q_std: Vec<Vec<(f64, bool)>>,
}

/// Runs the filter over the motion with `edit` applied to each sample's readings (and time).
fn run_with(
    m: &LoadedModel,
    mo: &Motion,
    edit: impl FnMut(usize, &mut f64, &mut Vec<[f64; 3]>, &mut Vec<[f64; 3]>),
) -> Run {
    run_skipping(m, mo, edit, 0..0)
}

/// [`run_with`], the samples in `skipped` not given to the filter at all (rows missing).
fn run_skipping(
    m: &LoadedModel,
    mo: &Motion,
    mut edit: impl FnMut(usize, &mut f64, &mut Vec<[f64; 3]>, &mut Vec<[f64; 3]>),
    skipped: std::ops::Range<usize>,
) -> Run {
    let n = m.dof();
    let dims = dims_of(m, false, false);
    let (mut buf, mut blocks) = storage(&dims);
    let mut x0 = rest_start(mo, n);
    // true initial velocity is not zero: start from truth velocity to keep the test short
    let w: Vec<f64> = (0..n)
        .map(|j| 2.0 * std::f64::consts::PI * (0.4 + 0.15 * j as f64) * 0.4 / (1.0 + j as f64))
        .collect();
    x0[n..2 * n].copy_from_slice(&w);
    let mut f = filter(m, dims, &mut buf, &mut blocks, &x0).unwrap();
    let mut err2 = 0.0;
    let mut cnt = 0;
    let mut flags = Vec::new();
    let mut err_deg = Vec::new();
    let mut q_std = Vec::new();
    for k in 0..mo.t.len() {
        if skipped.contains(&k) {
            flags.push(0);
            err_deg.push(f64::NAN);
            q_std.push(Vec::new());
            continue;
        }
        let mut t = mo.t[k];
        let (mut g, mut a) = (mo.gyro[k].clone(), mo.acc[k].clone());
        edit(k, &mut t, &mut g, &mut a);
        let meas = Measurements {
            gyro: &g,
            acc: &a,
            markers: &[],
            encoders: &[],
            zero_torque: &[],
        };
        let d = f.step(t, &meas).expect("step never fails on data");
        flags.push(d.health);
        q_std.push(
            (0..n)
                .map(|j| (f.std(j), f.angle_undetermined(j)))
                .collect(),
        );
        let x = f.state();
        assert!(
            x.iter().all(|v| v.is_finite()),
            "state not finite at step {k}"
        );
        err_deg.push(
            x[..n]
                .iter()
                .zip(&mo.q[k])
                .map(|(xj, qj)| (xj - qj).abs().to_degrees())
                .fold(0.0, f64::max),
        );
        if k > 50 {
            for (xj, qj) in x[..n].iter().zip(&mo.q[k]) {
                err2 += (xj - qj).powi(2);
                cnt += 1;
            }
        }
    }
    Run {
        rmsd: (err2 / cnt as f64).sqrt().to_degrees(),
        counters: f.counters(),
        flags,
        err_deg,
        q_std,
    }
}

/// The 6 s test motion of [`model`] at 100 Hz with `edit` applied to its samples.
fn faulted_run(edit: impl FnMut(usize, &mut f64, &mut Vec<[f64; 3]>, &mut Vec<[f64; 3]>)) -> Run {
    let m = model();
    let mo = motion(&m, 600, 0.01);
    run_with(&m, &mo, edit)
}

/// [`faulted_run`] with `fault` applied to the first accelerometer's reading in `samples`.
fn first_acc_fault(samples: std::ops::Range<usize>, fault: impl Fn(&mut [f64; 3])) -> Run {
    faulted_run(|k, _, _, a| {
        if samples.contains(&k) {
            fault(&mut a[0]);
        }
    })
}

#[test]
fn clean_run_is_accurate() {
    let Run {
        rmsd, counters: c, ..
    } = faulted_run(|_, _, _, _| {});
    assert!(rmsd < 0.2, "clean RMSD {rmsd:.3} deg");
    assert_eq!(c.skipped_blocks, 0);
    assert_eq!(c.recoveries, 0);
}

#[test]
fn nan_samples_are_skipped_and_counted() {
    let Run {
        rmsd, counters: c, ..
    } = faulted_run(|k, _, g, a| {
        if k % 37 == 5 {
            g[0][1] = f64::NAN;
        }
        if k % 53 == 7 {
            a[1] = [f64::NAN; 3];
        }
    });
    let expected =
        (0..600).filter(|k| k % 37 == 5).count() + (0..600).filter(|k| k % 53 == 7).count();
    assert_eq!(
        c.skipped_blocks as usize, expected,
        "every NaN block counted once"
    );
    assert!(rmsd < 0.3, "RMSD with NaN blocks {rmsd:.3} deg");
}

#[test]
fn imu_dropout_and_return() {
    let m = model();
    let mo = motion(&m, 600, 0.01);
    let last = m.imus.len() - 1;
    let Run {
        rmsd, counters: c, ..
    } = run_with(&m, &mo, |k, _, g, a| {
        if (200..250).contains(&k) {
            g[last] = [f64::NAN; 3];
            a[last] = [f64::NAN; 3];
        }
    });
    assert_eq!(c.skipped_blocks, 100, "50 samples x (gyro + acc)");
    assert!(rmsd < 0.5, "RMSD with a 50-sample dropout {rmsd:.3} deg");
}

#[test]
fn saturated_accelerometer_is_skipped() {
    // pinned at the configured 40 m/s^2 range
    let Run {
        rmsd, counters: c, ..
    } = first_acc_fault(300..320, |a| *a = [40.0, -40.0, 40.0]);
    assert_eq!(c.skipped_blocks, 20);
    assert!(rmsd < 0.3, "RMSD with saturation {rmsd:.3} deg");
}

#[test]
fn impact_spike_is_gated() {
    // an impact inside the range: gate, not saturation
    let Run {
        rmsd, counters: c, ..
    } = first_acc_fault(400..401, |a| a[0] += 15.0);
    assert!(c.rejected_blocks >= 1, "spike rejected by the gate: {c:?}");
    assert!(rmsd < 0.3, "RMSD with a spike {rmsd:.3} deg");
}

#[test]
fn repeated_backwards_and_zero_length_timestamps() {
    let m = model();
    let mo = motion(&m, 600, 0.01);
    let Run {
        rmsd,
        counters: c,
        flags,
        ..
    } = run_with(&m, &mo, |k, t, _, _| {
        if k == 100 || k == 101 {
            *t = mo.t[99]; // repeated (zero-length interval) twice
        }
        if k == 300 {
            *t = mo.t[290]; // backwards
        }
    });
    assert_eq!(c.time_anomalies, 3, "{c:?}");
    assert!(flags[100] & health::TIME_NOT_INCREASING != 0);
    assert!(flags[300] & health::TIME_NOT_INCREASING != 0);
    assert!(rmsd < 0.3, "RMSD with bad timestamps {rmsd:.3} deg");
}

#[test]
fn long_blackout_loses_and_reacquires_the_motion() {
    let m = model();
    let mo = motion(&m, 600, 0.01);
    let r = run_with(&m, &mo, |k, _, g, a| {
        if (200..230).contains(&k) {
            *g = vec![[f64::NAN; 3]; g.len()];
            *a = vec![[f64::NAN; 3]; a.len()];
        }
    });
    assert!(r.flags.iter().all(|f| f & health::UPDATE_FAILED == 0));
    assert_eq!(r.counters.skipped_blocks, 30 * 2 * m.imus.len() as u64);
    // After monitor.hold (0.2 s) without measurements the motion is lost: held, not
    // integrated open loop (dead-reckoning on the dynamics with the torque held had the light
    // distal joint off by 11 deg at the end of the 0.3 s), then re-acquired by the first
    // samples after the blackout.
    let lost = r.flags.iter().position(|f| f & health::MOTION_LOST != 0);
    let back = r.flags.iter().position(|f| f & health::REACQUIRED != 0);
    assert_eq!(
        lost,
        Some(220),
        "lost after 0.2 s blind: {:?}",
        &r.flags[195..235]
    );
    assert_eq!(back, Some(230), "re-acquired at the first sample back");
    assert_eq!((r.counters.motion_lost, r.counters.reacquisitions), (1, 1));
    let during = r.err_deg[200..230].iter().fold(0.0f64, |a, b| a.max(*b));
    let after = r.err_deg[330..].iter().fold(0.0f64, |a, b| a.max(*b));
    eprintln!(
        "largest angle error: {during:.3} deg in the 0.3 s blackout, {after:.3} deg from 1 s after it; RMSD {:.3} deg",
        r.rmsd
    );
    assert!(
        during.is_finite() && during < 20.0,
        "angle error in the blackout {during:.3} deg"
    );
    assert!(
        after < 0.25,
        "not recovered: {after:.3} deg from 1 s after the gap"
    );
}

#[test]
fn wrong_dimensions_are_errors_not_panics() {
    let m = model();
    let n = m.dof();
    let dims = dims_of(&m, true, true);
    let mut small = vec![0.0; dims.buffer_len() - 1];
    let mut blocks = vec![BlockStatus::Absent; dims.block_count()];
    let x0 = vec![0.0; 3 * n];
    let r = filter(&m, dims, &mut small, &mut blocks, &x0);
    assert!(matches!(r, Err(FilterError::Storage { .. })));
    let (mut buf, mut blocks) = storage(&dims);
    let r = filter(&m, dims, &mut buf, &mut blocks, &x0[..n]);
    assert!(matches!(r, Err(FilterError::BadInitialState)));
    let mut f = filter(&m, dims, &mut buf, &mut blocks, &x0).unwrap();
    let g = vec![[0.0; 3]; m.imus.len() + 1];
    let r = f.step(
        0.0,
        &Measurements {
            gyro: &g,
            acc: &[],
            markers: &[],
            encoders: &[],
            zero_torque: &[],
        },
    );
    assert!(matches!(
        r,
        Err(FilterError::Dimension { what: "gyro", .. })
    ));
    let bad = vec![f64::NAN; 3 * n];
    assert!(f.reset(&bad).is_err());
    // a NaN time is a data problem: flagged, not an error
    let d = f.step(f64::NAN, &Measurements::none()).unwrap();
    assert!(d.health & health::TIME_NOT_INCREASING != 0);
}

#[test]
fn registration_prior_is_validated_and_kept_through_steps_and_resets() {
    use dynamocap_estimator::{Mat3, Vec3};
    let m = model();
    let n = m.dof();
    let dims = dims_of(&m, false, true);
    let nx = dims.state_len();
    let ro = dims.rotation_offset();
    let mo = motion(&m, 200, 0.01);
    let x0 = rest_start(&mo, n);
    let (mut buf, mut blocks) = storage(&dims);
    let mut f = filter(&m, dims, &mut buf, &mut blocks, &x0).unwrap();
    // pin the direction u of IMU 0 to 1% of the prior std
    let u = Vec3([0.6, 0.0, 0.8]);
    let (s, sp) = (0.1f64, 0.001f64);
    let mut c = Mat3::<f64>::identity();
    for i in 0..3 {
        for j in 0..3 {
            let d = if i == j { 1.0 } else { 0.0 };
            c.0[i][j] = s * s * d - (s * s - sp * sp) * u.0[i] * u.0[j];
        }
    }
    f.set_registration_prior(0, &c).unwrap();
    let var_along = |f: &Iekf<'_, f64, HostModel<f64>>| {
        let p = f.covariance();
        let mut v = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                v += u.0[i] * p[(ro + i) * nx + ro + j] * u.0[j];
            }
        }
        v
    };
    assert!((var_along(&f) - sp * sp).abs() < 1e-15);
    // rejected: singular, not symmetric, not finite, out of range, and without the states
    let mut singular = c;
    for i in 0..3 {
        for j in 0..3 {
            singular.0[i][j] -= sp * sp * u.0[i] * u.0[j];
        }
    }
    assert!(f.set_registration_prior(0, &singular).is_err());
    let mut skew = c;
    skew.0[0][1] += 1e-3;
    assert!(f.set_registration_prior(0, &skew).is_err());
    let mut nan = c;
    nan.0[2][2] = f64::NAN;
    assert!(f.set_registration_prior(0, &nan).is_err());
    assert!(f.set_registration_prior(m.imus.len(), &c).is_err());
    // the pinned direction stays pinned while the data move the others
    for k in 1..mo.t.len() {
        let meas = Measurements {
            gyro: &mo.gyro[k],
            acc: &mo.acc[k],
            markers: &[],
            encoders: &[],
            zero_torque: &[],
        };
        f.step(mo.t[k], &meas).unwrap();
    }
    assert!(var_along(&f) <= sp * sp * 1.0001, "{}", var_along(&f));
    // and a reset restores the prior set, not the configured one
    f.reset(&x0).unwrap();
    assert!((var_along(&f) - sp * sp).abs() < 1e-15);
    let mut plain_blocks = vec![BlockStatus::Absent; dims.block_count()];
    let mut plain = vec![
        0.0;
        FilterDims {
            imu_rotation: false,
            ..dims
        }
        .buffer_len()
    ];
    let mut g = filter(
        &m,
        FilterDims {
            imu_rotation: false,
            ..dims
        },
        &mut plain,
        &mut plain_blocks,
        &x0,
    )
    .unwrap();
    assert!(g.set_registration_prior(0, &c).is_err());
}

#[test]
fn time_jump_is_not_integrated() {
    let m = model();
    let mo = motion(&m, 600, 0.01);
    // the hub's clock jumps by 1000 s at sample 300 (the motion goes on as recorded)
    let r = run_with(&m, &mo, |k, t, _, _| {
        if k >= 300 {
            *t += 1000.0;
        }
    });
    assert!(r.flags[300] & health::TIME_GAP != 0, "{:#x}", r.flags[300]);
    assert!(
        r.flags[300] & health::REACQUIRED != 0,
        "re-acquired in the same step"
    );
    assert_eq!(r.counters.time_gaps, 1, "{:?}", r.counters);
    assert_eq!(r.counters.reacquisitions, 1, "{:?}", r.counters);
    let after = r.err_deg[400..].iter().fold(0.0f64, |a, b| a.max(*b));
    assert!(after < 0.5, "{after:.3} deg from 1 s after the jump");
}

#[test]
fn stuck_imu_is_dropped_until_it_reads_again() {
    let m = model();
    let mo = motion(&m, 600, 0.01);
    let (mut held_g, mut held_a) = (Vec::new(), Vec::new());
    let r = run_with(&m, &mo, |k, _, g, a| {
        if k == 300 {
            held_g = g.clone();
            held_a = a.clone();
        }
        if (300..400).contains(&k) {
            g[1] = held_g[1];
            a[1] = held_a[1];
        }
    });
    assert!(r.counters.stuck_episodes >= 1, "{:?}", r.counters);
    let flagged: Vec<usize> = (0..600)
        .filter(|&k| r.flags[k] & health::SENSOR_STUCK != 0)
        .collect();
    assert!(
        flagged.first().is_some_and(|&k| k < 330) && flagged.last().is_some_and(|&k| k < 400),
        "stuck flagged within 0.3 s and released when it reads again: {flagged:?}"
    );
    let after = r.err_deg[450..].iter().fold(0.0f64, |a, b| a.max(*b));
    assert!(
        after < 0.3,
        "{after:.3} deg from 0.5 s after the sensor reads again"
    );
}

#[test]
fn dead_accelerometer_is_dropped() {
    let m = model();
    let mo = motion(&m, 600, 0.01);
    let clean = run_with(&m, &mo, |_, _, _, _| {});
    let r = run_with(&m, &mo, |_, _, _, a| a[1] = [0.0; 3]);
    assert!(r.counters.stuck_episodes >= 1, "{:?}", r.counters);
    assert!(
        r.counters.stuck_blocks >= 550,
        "dead for the whole run: {:?}",
        r.counters
    );
    // measured 0.12 deg (0.02 deg clean, exact readings): the other sensors carry the pose
    assert!(
        r.rmsd < 0.25,
        "{:.3} deg with a dead accelerometer ({:.3} clean)",
        r.rmsd,
        clean.rmsd
    );
}

#[test]
fn dead_middle_accelerometer_leaves_its_angles_undetermined_and_says_so() {
    let m = model();
    let mo = motion(&m, 600, 0.01);
    // a planar chain: the middle link's accelerometer is what splits the angles around it
    // (the last link's tilt gives their sum); it reads zero from 2 s to 4 s
    let r = run_with(&m, &mo, |k, _, _, a| {
        if (200..400).contains(&k) {
            a[1] = [0.0; 3];
        }
    });
    let lost_q_std = MonitorConfig::<f64>::standard().lost_q_std;
    let flagged: Vec<usize> = (0..600)
        .filter(|&k| r.flags[k] & health::ANGLE_UNDETERMINED != 0)
        .collect();
    assert!(
        flagged.first().is_some_and(|&k| (200..230).contains(&k))
            && flagged.last().is_some_and(|&k| (390..410).contains(&k)),
        "flagged from when the accelerometer is found dead until it reads again: {:?}..{:?}",
        flagged.first(),
        flagged.last()
    );
    assert_eq!(r.counters.undetermined_steps as usize, flagged.len());
    let at = |k: usize| &r.q_std[k];
    assert!(
        !at(300)[0].1,
        "the first angle has its own link's accelerometer"
    );
    for j in [1, 2] {
        assert!(at(300)[j].1, "joint {j} undetermined: {:?}", at(300));
        assert!(at(300)[j].0 >= lost_q_std, "its std says so: {:?}", at(300));
    }
    assert!(at(300)[0].0 < 0.05, "{:?}", at(300));
    // reading again: determined, and the covariance's own deviation is reported again
    for j in 0..3 {
        assert!(!at(450)[j].1 && at(450)[j].0 < 0.1, "{:?}", at(450));
    }
}

#[test]
fn row_gap_is_predicted_for_hold_like_a_blackout_of_nan_readings() {
    let m = model();
    let mo = motion(&m, 600, 0.01);
    // 0.3 s of rows missing, and the same 0.3 s of NaN readings; sample 330 comes back
    // without readings too, so that its state is the prediction over the gap
    let blank = |k: usize, g: &mut Vec<[f64; 3]>, a: &mut Vec<[f64; 3]>| {
        if (300..=330).contains(&k) {
            *g = vec![[f64::NAN; 3]; g.len()];
            *a = vec![[f64::NAN; 3]; a.len()];
        }
    };
    let rows = run_skipping(&m, &mo, |k, _, g, a| blank(k, g, a), 300..330);
    let nans = run_with(&m, &mo, |k, _, g, a| blank(k, g, a));
    assert!(
        rows.flags[330] & health::TIME_GAP != 0,
        "{:#x}",
        rows.flags[330]
    );
    assert_eq!(rows.counters.motion_lost, 1, "{:?}", rows.counters);
    // both carried by the dynamics for monitor.hold (0.2 s), then held for 0.1 s: the same
    // state (holding the whole gap, as before, gave the rows' run another one: off by 2.9
    // deg against 3.5, measured)
    let (a, b) = (rows.err_deg[330], nans.err_deg[330]);
    eprintln!("state over the gap: off by {a:.3} deg (rows), {b:.3} deg (NaN)");
    assert!((a - b).abs() < 0.1 * b, "{a:.3} vs {b:.3} deg");
    let after = rows.err_deg[430..].iter().fold(0.0f64, |x, y| x.max(*y));
    assert!(after < 0.25, "{after:.3} deg from 1 s after the gap");
}

#[test]
fn single_spike_costs_nothing_after_it() {
    let m = model();
    let mo = motion(&m, 600, 0.01);
    let clean = run_with(&m, &mo, |_, _, _, _| {});
    let r = run_with(&m, &mo, |k, _, g, _| {
        if k == 300 {
            g[2] = [30.0; 3];
        }
    });
    assert_eq!(r.counters.rejected_blocks, 1, "{:?}", r.counters);
    // rejected: the rest of the run is the clean run's but for the one sample's missing
    // gyroscope (measured: 1e-3 deg at most)
    let d = r.err_deg[300..]
        .iter()
        .zip(&clean.err_deg[300..])
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        d < 0.01,
        "{d:.4} deg from the clean run after a rejected spike"
    );
}

#[test]
fn configuration_out_of_range_is_refused_naming_the_field() {
    let m = model();
    let n = m.dof();
    let dims = dims_of(&m, false, false);
    let x0 = vec![0.0; 3 * n];
    let bad = |edit: &dyn Fn(&mut FilterConfig<f64>)| {
        let mut c = config();
        edit(&mut c);
        let (mut buf, mut blocks) = storage(&dims);
        match filter_with(&m, dims, c, &mut buf, &mut blocks, &x0) {
            Err(FilterError::BadConfig(field)) => field,
            Err(e) => panic!("{e}"),
            Ok(_) => "accepted",
        }
    };
    assert_eq!(bad(&|c| c.gyro_range = f64::NAN), "gyro_range");
    assert_eq!(bad(&|c| c.gyro_std = 0.0), "gyro_std");
    assert_eq!(bad(&|c| c.max_substep = f64::NAN), "max_substep");
    assert_eq!(bad(&|c| c.max_substeps = 1_000_000), "max_substeps");
    assert_eq!(bad(&|c| c.monitor.hold = -1.0), "monitor.hold");
    assert_eq!(bad(&|c| c.process.tau = f64::INFINITY), "process.tau");
    // a full scale of +inf means none; a margin of +inf never counts a limit
    assert_eq!(bad(&|c| c.acc_range = f64::INFINITY), "accepted");
    assert_eq!(bad(&|c| c.monitor = MonitorConfig::off()), "accepted");
}

/// A filter restored from [`Iekf::save`] repeats the saved filter's steps bit for bit,
/// with the health monitor mid-episode (a stuck accelerometer, NaN readings, a blackout)
/// and the optional states on: what the checkpointed smoother's re-runs rely on.
#[test]
fn restored_filter_repeats_its_steps_bit_for_bit() {
    let m = model();
    let mo = motion(&m, 600, 0.01);
    let n = m.dof();
    let dims = dims_of(&m, true, true);
    let (mut buf, mut blocks) = storage(&dims);
    let mut f = filter(&m, dims, &mut buf, &mut blocks, &rest_start(&mo, n)).unwrap();
    let readings = |k: usize| {
        let (mut g, mut a) = (mo.gyro[k].clone(), mo.acc[k].clone());
        if (100..250).contains(&k) {
            a[1] = mo.acc[100][1]; // stuck
        }
        if (300..320).contains(&k) {
            g[0] = [f64::NAN; 3];
        }
        if (400..480).contains(&k) {
            g.iter_mut()
                .chain(a.iter_mut())
                .for_each(|r| *r = [f64::NAN; 3]);
        }
        (g, a)
    };
    let step = |f: &mut Iekf<'_, f64, HostModel<f64>>, k: usize| {
        let (g, a) = readings(k);
        let meas = Measurements {
            gyro: &g,
            acc: &a,
            markers: &[],
            encoders: &[],
            zero_torque: &[],
        };
        f.step(mo.t[k], &meas).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
        (bits(f.state()), bits(f.covariance()))
    };
    let at = [0, 137, 240, 310, 450];
    let mut saved = Vec::new();
    let mut first = Vec::new();
    for k in 0..mo.t.len() {
        if at.contains(&k) {
            let mut s = vec![0.0; dims.buffer_len()];
            let mut st = vec![BlockStatus::Absent; dims.block_count()];
            let resume = f.save(&mut s, &mut st).unwrap();
            saved.push((k, s, st, resume));
        }
        first.push(step(&mut f, k));
    }
    assert!(f.counters().stuck_episodes >= 1, "{:?}", f.counters());
    let end_counters = f.counters();
    for (k0, s, st, resume) in &saved {
        f.restore(s, st, resume).unwrap();
        for (k, first_pass) in first.iter().enumerate().skip(*k0) {
            assert!(
                step(&mut f, k) == *first_pass,
                "step {k} after a restore at {k0}"
            );
        }
        assert_eq!(f.counters(), end_counters);
    }
    // a copy of the wrong length is an error, not a panic
    let mut short = vec![0.0; dims.buffer_len() - 1];
    let mut st = vec![BlockStatus::Absent; dims.block_count()];
    assert!(matches!(
        f.save(&mut short, &mut st),
        Err(FilterError::Storage { .. })
    ));
}

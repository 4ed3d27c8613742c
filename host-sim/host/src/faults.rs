//! Fault injection: the faults a wearable hub meets outside the lab (blackouts, a jump in
//! time, spikes, a scaled or stuck or dead sensor) put into a recorded trial, each run
//! through the filter and scored against the clean run over the same samples (what
//! `dynamocap faults` prints and BENCHMARKS.md reports).
//!
//! Scoring, per fault: the mean over the joints of the q RMSD during the fault and from
//! `settle` seconds after it ends to the end of the trial (rows flagged `ref_edge` left
//! out), against the clean run's over the same rows. The bound after the fault is
//! `1.25 x clean + 0.1 deg`; a dead IMU (the fault lasts the whole trial) is bounded by twice
//! the clean whole-trial RMSD. After a blackout of 1 s or more, or a time jump, the
//! heading joints (a joint about a vertical axis with no moving joint between it and the
//! fixed base: nothing but a heading reference would give it back) are left out of the
//! mean, and their standard deviation at the start of the window must say the heading is
//! lost (above [`HEADING_LOST_STD`]); with a dead IMU, so are the joints that no other IMU
//! moves, or whose angle the other IMUs' tilts do not determine where all IMUs' do (in a
//! planar chain only the sum of two angles is seen), with their deviation at the end of the
//! trial.

use std::path::Path;

use crate::config::RunConfig;
use crate::error::{Error, Result};
use crate::io::{JointField, Trial};
use crate::observer::Observer;
use crate::pipeline::{RunOptions, RunOutput};
pub use crate::report::Events;
use crate::score::run_with_progress;
use dynamocap_codegen::{HostModel, LoadedModel};
use dynamocap_estimator::linalg::{cholesky_in_place, cholesky_inverse};
use dynamocap_estimator::DynamicsModel;

/// A heading joint's standard deviation (rad) that says its angle is lost.
pub const HEADING_LOST_STD: f64 = 0.1;

/// What is done to the trial.
#[derive(Clone, Debug, PartialEq)]
pub enum FaultKind {
    /// Every IMU cell NaN over the window (the radio drops every packet).
    BlackoutNan,
    /// The rows of the window removed (the hub stops sampling): a gap in time.
    BlackoutRows,
    /// Every time stamp from the window's start on moved by `jump` seconds.
    TimeJump {
        /// s.
        jump: f64,
    },
    /// One gyroscope sample of IMU `imu` set to `value` rad/s on every axis.
    GyroSpike {
        /// IMU name.
        imu: String,
        /// rad/s.
        value: f64,
    },
    /// One accelerometer sample of IMU `imu` set to `value` m/s^2 on every axis.
    AccSpike {
        /// IMU name.
        imu: String,
        /// m/s^2.
        value: f64,
    },
    /// The accelerometer of IMU `imu` scaled by `factor` over the window.
    AccScale {
        /// IMU name.
        imu: String,
        /// Scale factor.
        factor: f64,
    },
    /// Every reading of IMU `imu` held at its value at the window's start.
    Stuck {
        /// IMU name.
        imu: String,
    },
    /// IMU `imu` reads zero over the whole trial.
    Dead {
        /// IMU name.
        imu: String,
    },
}

/// A fault: what, and when (s, in the clean trial's time).
#[derive(Clone, Debug, PartialEq)]
pub struct Fault {
    /// Short name for the table, e.g. `blackout 1 s (NaN)` or `gyro spike imu_3`.
    pub name: String,
    /// The name without the IMU (the table's row for the same fault on every IMU).
    pub group: String,
    /// What is done.
    pub kind: FaultKind,
    /// Start, s.
    pub start: f64,
    /// End, s (the start for a single-sample fault).
    pub end: f64,
}

/// The faulted trial and, per of its rows, the clean row it came from.
pub struct FaultedTrial {
    /// The trial with the fault in it.
    pub trial: Trial,
    /// Clean row index of each row.
    pub rows: Vec<usize>,
}

/// Puts `fault` into `trial`; the IMU names are those of the model.
pub fn inject(trial: &Trial, fault: &Fault, imus: &[String]) -> Result<FaultedTrial> {
    let t = trial.t();
    let in_window = |k: usize| t[k] >= fault.start && t[k] <= fault.end;
    let first = t.iter().position(|&v| v >= fault.start).ok_or_else(|| {
        Error::bad(format!(
            "fault \"{}\" starts at {} s, after the trial ends",
            fault.name, fault.start
        ))
    })?;
    let imu_cols = |imu: &str, acc_only: bool| -> Vec<usize> {
        trial
            .columns()
            .iter()
            .enumerate()
            .filter(|(_, c)| {
                let Some(field) = c.strip_prefix(imu).and_then(|r| r.strip_prefix('.')) else {
                    return false;
                };
                if acc_only {
                    field.starts_with("acc_")
                } else {
                    field.starts_with("acc_") || field.starts_with("gyr_")
                }
            })
            .map(|(i, _)| i)
            .collect()
    };
    let mut data: Vec<Vec<f64>> = trial.data().to_vec();
    let mut time = t.to_vec();
    let mut rows: Vec<usize> = (0..t.len()).collect();
    let known = |imu: &str| -> Result<()> {
        if imus.iter().any(|i| i == imu) {
            Ok(())
        } else {
            Err(Error::bad(format!(
                "fault names IMU \"{imu}\", which the model does not have"
            )))
        }
    };
    match &fault.kind {
        FaultKind::BlackoutNan => {
            for imu in imus {
                for c in imu_cols(imu, false) {
                    for (k, v) in data[c].iter_mut().enumerate() {
                        if in_window(k) {
                            *v = f64::NAN;
                        }
                    }
                }
            }
        }
        FaultKind::BlackoutRows => {
            rows.retain(|&k| !in_window(k));
            time = rows.iter().map(|&k| t[k]).collect();
            for col in &mut data {
                *col = rows.iter().map(|&k| col[k]).collect();
            }
        }
        FaultKind::TimeJump { jump } => {
            for v in &mut time[first..] {
                *v += jump;
            }
        }
        FaultKind::GyroSpike { imu, value } | FaultKind::AccSpike { imu, value } => {
            known(imu)?;
            let acc = matches!(fault.kind, FaultKind::AccSpike { .. });
            for c in imu_cols(imu, acc) {
                let gyro_col = trial.columns()[c].contains(".gyr_");
                if gyro_col != acc {
                    data[c][first] = *value;
                }
            }
        }
        FaultKind::AccScale { imu, factor } => {
            known(imu)?;
            for c in imu_cols(imu, true) {
                for (k, v) in data[c].iter_mut().enumerate() {
                    if in_window(k) {
                        *v *= factor;
                    }
                }
            }
        }
        FaultKind::Stuck { imu } => {
            known(imu)?;
            for c in imu_cols(imu, false) {
                let held = data[c][first];
                for (k, v) in data[c].iter_mut().enumerate() {
                    if in_window(k) {
                        *v = held;
                    }
                }
            }
        }
        FaultKind::Dead { imu } => {
            known(imu)?;
            for c in imu_cols(imu, false) {
                data[c].iter_mut().for_each(|v| *v = 0.0);
            }
        }
    }
    let columns = trial.columns().iter().cloned().zip(data).collect();
    let trial = Trial::from_columns(time, columns)
        .map_err(|e| Error::internal(format!("fault \"{}\": {e}", fault.name)))?;
    Ok(FaultedTrial { trial, rows })
}

/// The standard faults of `dynamocap faults` on a trial of duration `duration` starting at
/// `t0`, for the model's IMUs: blackouts of 0.3, 1 and 3 s (NaN cells, and missing rows),
/// a time jump of 1000 s, and for every IMU a gyroscope sample of 30 rad/s, an
/// accelerometer sample of 150 m/s^2, the accelerometer x3 for 1 s, the IMU stuck for 1.5 s,
/// and the IMU dead for the whole trial. Every fault starts at 30 % of the trial.
pub fn standard_faults(t0: f64, duration: f64, imus: &[String]) -> Vec<Fault> {
    let s = t0 + 0.3 * duration;
    let f = |name: String, kind, len: f64| Fault {
        group: name.clone(),
        name,
        kind,
        start: s,
        end: s + len,
    };
    let mut v = Vec::new();
    for len in [0.3, 1.0, 3.0] {
        v.push(f(
            format!("blackout {len} s (NaN)"),
            FaultKind::BlackoutNan,
            len,
        ));
        v.push(f(
            format!("blackout {len} s (rows)"),
            FaultKind::BlackoutRows,
            len,
        ));
    }
    v.push(f(
        "time jump 1000 s".into(),
        FaultKind::TimeJump { jump: 1000.0 },
        0.0,
    ));
    let per_imu = |mut fault: Fault, imu: &str| {
        fault.name = format!("{} {imu}", fault.group);
        fault
    };
    for imu in imus {
        let imu = imu.clone();
        v.push(per_imu(
            f(
                "gyro spike 30 rad/s".into(),
                FaultKind::GyroSpike {
                    imu: imu.clone(),
                    value: 30.0,
                },
                0.0,
            ),
            &imu,
        ));
        v.push(per_imu(
            f(
                "acc spike 150 m/s^2".into(),
                FaultKind::AccSpike {
                    imu: imu.clone(),
                    value: 150.0,
                },
                0.0,
            ),
            &imu,
        ));
        v.push(per_imu(
            f(
                "acc x3 1 s".into(),
                FaultKind::AccScale {
                    imu: imu.clone(),
                    factor: 3.0,
                },
                1.0,
            ),
            &imu,
        ));
        v.push(per_imu(
            f(
                "stuck 1.5 s".into(),
                FaultKind::Stuck { imu: imu.clone() },
                1.5,
            ),
            &imu,
        ));
        v.push(Fault {
            name: format!("dead {imu}"),
            group: "dead".into(),
            kind: FaultKind::Dead { imu },
            start: t0,
            end: t0 + duration,
        });
    }
    v
}

impl FaultKind {
    /// Whether `events` report this fault (the clean run's `clean` subtracted): a blackout,
    /// gap or jump as lost and re-acquired motion (a short NaN blackout may also show only
    /// as skipped blocks), a spike or scaled sensor as rejected blocks, a stuck or dead
    /// sensor as a stuck episode.
    pub fn reported_by(&self, events: &Events, clean: &Events) -> bool {
        let more = |a: u64, b: u64| a > b;
        match self {
            FaultKind::BlackoutNan => {
                more(events.skipped_blocks, clean.skipped_blocks)
                    && (events.motion_lost == 0 || events.reacquisitions > 0)
            }
            FaultKind::BlackoutRows | FaultKind::TimeJump { .. } => {
                events.time_gaps > clean.time_gaps && events.reacquisitions > clean.reacquisitions
            }
            FaultKind::GyroSpike { .. }
            | FaultKind::AccSpike { .. }
            | FaultKind::AccScale { .. } => {
                more(events.rejected_blocks, clean.rejected_blocks)
                    || more(events.skipped_blocks, clean.skipped_blocks)
            }
            FaultKind::Stuck { .. } | FaultKind::Dead { .. } => {
                more(events.stuck_episodes, clean.stuck_episodes)
            }
        }
    }
}

/// A mean q RMSD over one window, deg, of the faulted run and of the clean run over the
/// same rows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Compared<T> {
    /// The faulted run's.
    pub faulted: T,
    /// The clean run's.
    pub clean: T,
}

/// The joints left out of a fault's means (the heading joints after a long blackout or a
/// jump; a dead IMU's only-observed joints), and how they did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LeftOut {
    /// Their names.
    pub joints: Vec<String>,
    /// Their smallest standard deviation at the start of the after window (a dead IMU: at
    /// the end of the trial), rad.
    pub std: Option<f64>,
    /// Their mean q RMSD over the after window, deg.
    pub after_deg: Option<f64>,
}

/// One fault's result.
#[derive(Clone, Debug)]
pub struct FaultResult {
    /// The fault.
    pub fault: Fault,
    /// Every estimate finite.
    pub finite: bool,
    /// Over the fault's rows (`None` where a run has no rows there: missing rows).
    pub during: Compared<Option<f64>>,
    /// From `settle` after the fault to the end (whole trial for a dead IMU).
    pub after: Compared<f64>,
    /// The bound on `after.faulted`, deg.
    pub bound_deg: f64,
    /// The joints left out of the means.
    pub left_out: LeftOut,
    /// The run's events.
    pub events: Events,
    /// The summary reports the fault.
    pub reported: bool,
}

impl FaultResult {
    /// Finite, reported, within the bound, and the left-out joints either within the bound
    /// too or with a deviation that says they are lost.
    pub fn pass(&self) -> bool {
        self.finite && self.reported && self.after.faulted <= self.bound_deg && self.excluded_ok()
    }

    /// The left-out joints are estimated within the bound, or their deviation says they are
    /// lost (above [`HEADING_LOST_STD`]).
    pub fn excluded_ok(&self) -> bool {
        self.left_out.after_deg.is_none_or(|e| e <= self.bound_deg)
            || self.left_out.std.is_none_or(|s| s > HEADING_LOST_STD)
    }
}

/// The clean run of a trial and every fault's result.
#[derive(Clone, Debug)]
pub struct FaultTable {
    /// Mean q RMSD of the clean run over the whole trial, deg.
    pub clean_deg: f64,
    /// The clean run's events.
    pub clean_events: Events,
    /// Seconds after a fault's end from which it is scored.
    pub settle: f64,
    /// The results, in the order of the faults.
    pub results: Vec<FaultResult>,
}

/// The settle time of a trial: 2 s, or 1.5 s for a trial shorter than 20 s (the pendulum's
/// 8 s trials leave too little after a 3 s blackout otherwise).
pub fn settle_time(duration: f64) -> f64 {
    if duration < 20.0 {
        1.5
    } else {
        2.0
    }
}

/// The heading joints of `model`: a joint whose parent is the root (or a link fixed to it)
/// and whose axis is vertical (parallel to gravity) at `q`. Found from the sensor model: with
/// only that joint moving, the gyroscope of an IMU it moves is parallel to its accelerometer
/// at rest.
pub fn heading_joints(model: &LoadedModel, q: &[f64]) -> Vec<usize> {
    let n = model.dof();
    let ni = model.imus.len();
    let mut hm = HostModel::<f64>::from_loaded(model);
    let zero = vec![0.0; n];
    let mut y_rest = vec![0.0; hm.sensor_len()];
    if hm.sensors(q, &zero, &zero, &mut y_rest).is_err() {
        return Vec::new();
    }
    let root_links: Vec<&str> = std::iter::once(model.root_link.as_str())
        .chain(model.root_merged_links.iter().map(|s| s.as_str()))
        .collect();
    let mut out = Vec::new();
    for (j, info) in model.coordinates().iter().enumerate() {
        if !root_links.contains(&info.parent_link.as_str()) {
            continue;
        }
        let mut qd = zero.clone();
        qd[j] = 1.0;
        let mut y = vec![0.0; hm.sensor_len()];
        if hm.sensors(q, &qd, &zero, &mut y).is_err() {
            continue;
        }
        let mut vertical = None;
        for k in 0..ni {
            let w = &y[6 * k..6 * k + 3];
            let a = &y_rest[6 * k + 3..6 * k + 6];
            let (nw, na) = (norm(w), norm(a));
            if nw < 0.5 || na < 1e-6 {
                continue; // not moved by this joint
            }
            let c = [
                w[1] * a[2] - w[2] * a[1],
                w[2] * a[0] - w[0] * a[2],
                w[0] * a[1] - w[1] * a[0],
            ];
            vertical = Some(vertical.unwrap_or(true) && norm(&c) / (nw * na) < 1e-3);
        }
        if vertical == Some(true) {
            out.push(j);
        }
    }
    out
}

/// The joints (state coordinates) between the fixed base and `link` (a link of the URDF),
/// tip first.
pub fn joints_above(model: &LoadedModel, link: &str) -> Vec<usize> {
    let body_of = |l: &str| {
        model
            .joint_info
            .iter()
            .position(|j| j.child_link == l || j.merged_links.iter().any(|m| m == l))
    };
    let mut out = Vec::new();
    let mut cur = body_of(link);
    while let Some(j) = cur {
        if out.contains(&j) {
            break; // a tree has no loop; guard anyway
        }
        out.push(j);
        cur = body_of(&model.joint_info[j].parent_link);
    }
    // tree joints to the state coordinates that move them
    let mut coords: Vec<usize> = Vec::new();
    for c in out.into_iter().map(|j| model.joint_coordinate(j)) {
        if !coords.contains(&c) {
            coords.push(c);
        }
    }
    coords
}

/// Per joint, whether the tilts of the IMUs in `used` (their accelerometers at rest: the
/// gravity direction in each sensor frame) determine its angle at `q`: the joint's marginal
/// variance from the tilts' Jacobian (finite differences, weakly regularized) is small.
pub fn tilt_observable(model: &LoadedModel, q: &[f64], used: &[bool]) -> Vec<bool> {
    let n = model.dof();
    let mut hm = HostModel::<f64>::from_loaded(model);
    let ny = hm.sensor_len();
    let zero = vec![0.0; n];
    let tilts = |hm: &mut HostModel<f64>, q: &[f64]| -> Option<Vec<f64>> {
        let mut y = vec![0.0; ny];
        hm.sensors(q, &zero, &zero, &mut y).ok()?;
        let mut v = Vec::new();
        for (k, u) in used.iter().enumerate() {
            if *u {
                let a = &y[6 * k + 3..6 * k + 6];
                let na = norm(a).max(1e-9);
                v.extend(a.iter().map(|x| x / na));
            }
        }
        Some(v)
    };
    let Some(y0) = tilts(&mut hm, q) else {
        return vec![false; n];
    };
    let h = 1e-6;
    let mut jac = vec![vec![0.0; y0.len()]; n];
    for j in 0..n {
        let mut qp = q.to_vec();
        qp[j] += h;
        let Some(y1) = tilts(&mut hm, &qp) else {
            return vec![false; n];
        };
        for (r, (a, b)) in y1.iter().zip(&y0).enumerate() {
            jac[j][r] = (a - b) / h;
        }
    }
    // information J^T J + eps I (symmetric positive definite), inverted by the estimator's
    // Cholesky factorization
    let eps = 1e-6;
    let mut info = vec![0.0; n * n];
    for i in 0..n {
        for k in 0..n {
            info[i * n + k] = jac[i].iter().zip(&jac[k]).map(|(x, y)| x * y).sum::<f64>();
        }
        info[i * n + i] += eps;
    }
    if cholesky_in_place(&mut info, n).is_err() {
        return vec![false; n];
    }
    let (mut cov, mut col) = (vec![0.0; n * n], vec![0.0; n]);
    cholesky_inverse(&info, n, &mut cov, &mut col);
    // a null direction has variance ~1/eps; a determined angle ~1 (unit tilt per radian)
    (0..n).map(|j| cov[j * n + j] < 1e2).collect()
}

/// The joints a dead `imu` leaves undetermined: the tilts of all IMUs determine them, those of
/// the others do not, at the majority of five poses of `truth` (per joint, the angles over
/// the trial). A heading that no tilt gives (a vertical first joint) is not among them: the
/// gyroscopes carry it from the start.
pub fn joints_lost_with_dead_imu(model: &LoadedModel, imu: &str, truth: &[&[f64]]) -> Vec<usize> {
    let n = model.dof();
    let len = truth.first().map_or(0, |c| c.len());
    let all = vec![true; model.imus.len()];
    let others: Vec<bool> = model.imu_info.iter().map(|s| s.name != imu).collect();
    let mut votes = vec![0usize; n];
    let poses = 5;
    for p in 0..poses {
        let k = (len.saturating_sub(1)) * (2 * p + 1) / (2 * poses);
        let q: Vec<f64> = truth.iter().map(|c| c[k]).collect();
        let with = tilt_observable(model, &q, &all);
        let without = tilt_observable(model, &q, &others);
        for j in 0..n {
            if with[j] && !without[j] {
                votes[j] += 1;
            }
        }
    }
    (0..n).filter(|&j| 2 * votes[j] > poses).collect()
}

/// The joints that no IMU but `imu` moves (nothing else observes them when it is dead).
pub fn joints_only_observed_by(model: &LoadedModel, imu: &str) -> Vec<usize> {
    let mut seen_by_others = vec![false; model.dof()];
    let mut seen_by_it = vec![false; model.dof()];
    for s in &model.imu_info {
        for j in joints_above(model, &s.body_link) {
            if s.name == imu {
                seen_by_it[j] = true;
            } else {
                seen_by_others[j] = true;
            }
        }
    }
    (0..model.dof())
        .filter(|&j| seen_by_it[j] && !seen_by_others[j])
        .collect()
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Runs the clean trial and every fault in `faults`, scoring each.
pub fn fault_table(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    faults: &[Fault],
    settle: f64,
    observer: &mut dyn Observer,
) -> Result<FaultTable> {
    // as `dynamocap run` does: the start pose from the configuration
    let opts = RunOptions::default();
    let n = model.dof();
    let names = model.joint_names();
    let truth: Vec<&[f64]> = names
        .iter()
        .map(|j| trial.joint_column(j, JointField::Q))
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| Error::bad(format!("faults need the ground truth: {e}")))?;
    let edge = trial.flag("ref_edge").ok().flatten();
    let scored = |k: usize| edge.as_ref().is_none_or(|e| !e[k]);
    let clean = run_with_progress(model, trial, cfg, &opts, "", observer)?;
    let clean_events = Events::of(&clean);
    let t = trial.t();
    // mean over the joints not in `skip` of the q RMSD (deg) of `est` over the clean rows
    // `sel` (est row i is clean row rows[i])
    let rmsd = |est: &RunOutput, rows: &[usize], sel: &dyn Fn(usize) -> bool, skip: &[usize]| {
        let mut sum = 0.0;
        let mut joints = 0;
        for j in (0..n).filter(|j| !skip.contains(j)) {
            let (mut s2, mut m) = (0.0, 0usize);
            for (i, &k) in rows.iter().enumerate() {
                if sel(k) && scored(k) {
                    let e = est.estimates.q[j][i] - truth[j][k];
                    s2 += e * e;
                    m += 1;
                }
            }
            if m > 0 {
                sum += (s2 / m as f64).sqrt().to_degrees();
                joints += 1;
            }
        }
        (joints > 0).then(|| sum / joints as f64)
    };
    let all: Vec<usize> = (0..t.len()).collect();
    let clean_deg = rmsd(&clean, &all, &|_| true, &[]).unwrap_or(f64::NAN);
    let imus = model.imu_names();
    let mut results = Vec::new();
    for fault in faults {
        let ft = inject(trial, fault, &imus)?;
        let out = run_with_progress(model, &ft.trial, cfg, &opts, "", observer)?;
        let finite = out
            .estimates
            .q
            .iter()
            .chain(&out.estimates.qd)
            .chain(&out.estimates.tau)
            .all(|c| c.iter().all(|v| v.is_finite()));
        let events = Events::of(&out);
        let dead = matches!(fault.kind, FaultKind::Dead { .. });
        let lost_heading = match fault.kind {
            FaultKind::BlackoutNan | FaultKind::BlackoutRows => fault.end - fault.start >= 1.0,
            FaultKind::TimeJump { .. } => true,
            _ => false,
        };
        let after_from = fault.end + settle;
        let excluded: Vec<usize> = match &fault.kind {
            _ if lost_heading => {
                let k0 = t.iter().position(|&v| v >= fault.end).unwrap_or(0);
                let q: Vec<f64> = truth.iter().map(|c| c[k0]).collect();
                heading_joints(model, &q)
            }
            FaultKind::Dead { imu } => {
                let mut v = joints_only_observed_by(model, imu);
                for j in joints_lost_with_dead_imu(model, imu, &truth) {
                    if !v.contains(&j) {
                        v.push(j);
                    }
                }
                v.sort();
                v
            }
            _ => Vec::new(),
        };
        let in_fault = |k: usize| t[k] >= fault.start && t[k] <= fault.end;
        let after = |k: usize| dead || t[k] >= after_from;
        let during_deg = rmsd(&out, &ft.rows, &in_fault, &excluded);
        let clean_during_deg = rmsd(&clean, &all, &in_fault, &excluded);
        let after_deg = rmsd(&out, &ft.rows, &after, &excluded).unwrap_or(f64::NAN);
        let clean_after_deg = rmsd(&clean, &all, &after, &excluded).unwrap_or(f64::NAN);
        let bound_deg = if dead {
            2.0 * clean_deg
        } else {
            1.25 * clean_after_deg + 0.1
        };
        // a dead IMU's joints: their deviation at the end of the trial
        let std_row = if dead {
            ft.rows.len().checked_sub(1)
        } else {
            ft.rows.iter().position(|&k| t[k] >= after_from)
        };
        let excluded_std = std_row.and_then(|i| {
            excluded
                .iter()
                .map(|&j| out.estimates.q_std[j][i])
                .reduce(f64::min)
        });
        let reported = fault.kind.reported_by(&events, &clean_events);
        let kept: Vec<usize> = (0..n).filter(|j| !excluded.contains(j)).collect();
        let excluded_after_deg = if excluded.is_empty() {
            None
        } else {
            rmsd(&out, &ft.rows, &after, &kept)
        };
        results.push(FaultResult {
            fault: fault.clone(),
            finite,
            during: Compared {
                faulted: during_deg,
                clean: clean_during_deg,
            },
            after: Compared {
                faulted: after_deg,
                clean: clean_after_deg,
            },
            bound_deg,
            left_out: LeftOut {
                joints: excluded.iter().map(|&j| names[j].clone()).collect(),
                std: excluded_std,
                after_deg: excluded_after_deg,
            },
            events,
            reported,
        });
    }
    Ok(FaultTable {
        clean_deg,
        clean_events,
        settle,
        results,
    })
}

/// [`fault_table`] with the [`standard_faults`] and [`settle_time`] of the trial.
pub fn standard_fault_table(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    observer: &mut dyn Observer,
) -> Result<FaultTable> {
    let t = trial.t();
    let (t0, t1) = match (t.first(), t.last()) {
        (Some(a), Some(b)) if b > a => (*a, *b),
        _ => return Err(Error::bad("faults need a trial of at least two samples")),
    };
    let faults = standard_faults(t0, t1 - t0, &model.imu_names());
    fault_table(model, trial, cfg, &faults, settle_time(t1 - t0), observer)
}

/// Reads the standard fault table of every trial of one model directory.
pub fn model_dir_fault_tables(
    dir: &Path,
    cfg: &RunConfig,
    observer: &mut dyn Observer,
) -> Result<Vec<(u32, FaultTable)>> {
    let model = crate::inputs::load_model(dir, false, observer)?;
    let mut v = Vec::new();
    for (n, path) in crate::evaluate::trial_files(dir)? {
        let trial = crate::inputs::read_trial(&path, false, observer)?;
        crate::inputs::check_model_matches_trial(&model, &trial, &path, cfg, None)?;
        v.push((n, standard_fault_table(&model, &trial, cfg, observer)?));
    }
    Ok(v)
}

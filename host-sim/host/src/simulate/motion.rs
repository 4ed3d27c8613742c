//! The true motion of each kind ([`Motion`]): prescribed sines, computed-torque tracking,
//! release from a held pose, the torque random walk and the person's daily tasks
//! ([`super::tasks`]); and the draws of their reference and poses from the motion stream.

use dynamocap_codegen::{HostModel, LoadedModel};
use dynamocap_estimator::{DynamicsModel, JointKind};

use super::error::{dyn_err, SimError};
use super::integrate::{check_finite, integrate_under_torque, Rk4, Truth};
use super::options::{Motion, SimOptions};
use super::reference::SinesReference;
use super::rng::{Rng, Stream};
use super::tasks;
use super::validate::Timing;

/// Draws the sums-of-sines reference (motion stream).
fn draw_reference(model: &LoadedModel, opts: &SimOptions, rng: &mut Rng) -> SinesReference {
    let n = model.dof();
    let k = opts.components;
    let mut r = SinesReference {
        center: vec![0.0; n],
        amp: vec![vec![0.0; k]; n],
        freq_hz: vec![vec![0.0; k]; n],
        phase: vec![vec![0.0; k]; n],
    };
    let ln_ratio = (opts.freq_max / opts.freq_min).ln();
    for (i, j) in model.coordinates().iter().enumerate() {
        let prismatic = model.joints[model.coordinate_joint(i)].kind == JointKind::Prismatic;
        let mut a = opts.amplitude * if prismatic { 0.1 } else { 1.0 };
        if let Some((lo, hi)) = j.limits {
            r.center[i] = 0.5 * (lo + hi);
            a = a.min(0.9 * 0.5 * (hi - lo));
        }
        // log-uniform frequencies, sorted; equal amplitudes, so the peak excursion from the
        // centre is at most `a`.
        let mut f: Vec<f64> = (0..k)
            .map(|_| opts.freq_min * (ln_ratio * rng.uniform()).exp())
            .collect();
        f.sort_by(f64::total_cmp);
        for (c, fc) in f.into_iter().enumerate() {
            r.freq_hz[i][c] = fc;
            r.phase[i][c] = rng.uniform_in(0.0, 2.0 * std::f64::consts::PI);
            r.amp[i][c] = a / k as f64;
        }
    }
    r
}

/// Draws a release pose (motion stream): within `+-span` rad (revolute joints; prismatic
/// `+-0.05` m) and the inner 80 % of the joint limits.
fn draw_release_pose(model: &LoadedModel, rng: &mut Rng, span: f64) -> Vec<f64> {
    model
        .coordinates()
        .iter()
        .enumerate()
        .map(|(i, j)| {
            let prismatic = model.joints[model.coordinate_joint(i)].kind == JointKind::Prismatic;
            let span = if prismatic { 0.05 } else { span };
            let mut v = rng.uniform_in(-span, span);
            if let Some((lo, hi)) = j.limits {
                let m = 0.1 * (hi - lo);
                v = v.clamp(lo + m, hi - m);
            }
            v
        })
        .collect()
}

/// Prescribed motion (`eval(t, q, qd, qdd)` on `n` joints): exact truth.
fn run_prescribed(
    host: &mut HostModel<f64>,
    n: usize,
    eval: impl Fn(f64, &mut [f64], &mut [f64], &mut [f64]),
    opts: &SimOptions,
    samples: usize,
) -> Result<Truth, SimError> {
    let (mut q, mut qd, mut qdd, mut tau) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut truth = Truth::with_capacity(samples);
    for k in 0..samples {
        let t = k as f64 / opts.rate;
        eval(t, &mut q, &mut qd, &mut qdd);
        host.inverse_dynamics(&q, &qd, &qdd, &mut tau)
            .map_err(dyn_err(t))?;
        for i in 0..n {
            tau[i] += opts.damping * qd[i];
        }
        truth.push(&q, &qd, &qdd, &tau);
    }
    Ok(truth)
}

/// Computed-torque tracking, RK4, torque held per integration step. Returns the truth and the
/// largest tracking error per joint.
fn run_track(
    model: &LoadedModel,
    host: &mut HostModel<f64>,
    reference: &SinesReference,
    opts: &SimOptions,
    timing: &Timing,
    gains: (f64, f64),
) -> Result<(Truth, Vec<f64>), SimError> {
    let n = model.dof();
    let (kp, kd) = gains;
    let (mut qr, mut qdr, mut qddr) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    reference.eval(0.0, &mut qr, &mut qdr, &mut qddr);
    let (q0, qd0) = (qr.clone(), qdr.clone());
    let mut v = vec![0.0; n];
    let mut err_max = vec![0.0f64; n];
    let truth = integrate_under_torque(
        model,
        host,
        (&q0, &qd0),
        opts,
        timing,
        |_, t, host, q, qd, tau| {
            reference.eval(t, &mut qr, &mut qdr, &mut qddr);
            for i in 0..n {
                let e = qr[i] - q[i];
                err_max[i] = err_max[i].max(e.abs());
                v[i] = qddr[i] + kp * e + kd * (qdr[i] - qd[i]);
            }
            host.inverse_dynamics(q, qd, &v, tau).map_err(dyn_err(t))?;
            for i in 0..n {
                tau[i] += opts.damping * qd[i];
            }
            Ok(())
        },
    )?;
    Ok((truth, err_max))
}

/// Static hold at `pose` until step `release_step`, then passive RK4.
fn run_release(
    model: &LoadedModel,
    host: &mut HostModel<f64>,
    pose: &[f64],
    opts: &SimOptions,
    timing: &Timing,
    release_step: usize,
) -> Result<Truth, SimError> {
    let n = model.dof();
    let h = 1.0 / timing.sim_rate;
    let zero = vec![0.0; n];
    let mut hold_tau = vec![0.0; n];
    host.inverse_dynamics(pose, &zero, &zero, &mut hold_tau)
        .map_err(dyn_err(0.0))?;
    let (mut q, mut qd) = (pose.to_vec(), zero.clone());
    let (mut qdd, mut force) = (vec![0.0; n], vec![0.0; n]);
    let mut rk = Rk4::new(n);
    let mut truth = Truth::with_capacity(timing.samples);
    let mut free = Vec::with_capacity(timing.samples);
    let steps = (timing.samples - 1) * timing.substeps;
    for j in 0..=steps {
        let t = j as f64 / timing.sim_rate;
        let passive = j >= release_step;
        if passive {
            Rk4::accel(host, &q, &qd, &zero, opts.damping, &mut force, &mut qdd)
                .map_err(dyn_err(t))?;
        }
        if j % timing.substeps == 0 {
            if passive {
                truth.push(&q, &qd, &qdd, &zero);
            } else {
                truth.push(&q, &zero, &zero, &hold_tau);
            }
            free.push(if passive { 1.0 } else { 0.0 });
        }
        if j == steps {
            break;
        }
        if passive {
            rk.step(host, &mut q, &mut qd, &qdd, &zero, opts.damping, h)
                .map_err(dyn_err(t))?;
            check_finite(model, t + h, &q, &qd)?;
        }
    }
    truth.free_swing = Some(free);
    Ok(truth)
}

/// From rest at `pose`, the torque a random walk around the holding torque (increments
/// `sqrt(h) (sigma xi_1 + sigma_a M(q) xi_2)` per integration step of length `h`, `xi`
/// standard normal per joint, drawn from `rng`), RK4.
fn run_walk(
    model: &LoadedModel,
    host: &mut HostModel<f64>,
    pose: &[f64],
    opts: &SimOptions,
    timing: &Timing,
    rng: &mut Rng,
) -> Result<Truth, SimError> {
    let n = model.dof();
    let h = 1.0 / timing.sim_rate;
    let zero = vec![0.0; n];
    let step = opts.torque_walk * h.sqrt();
    let step_a = opts.torque_walk_accel * h.sqrt();
    let (mut mass, mut xi) = (vec![0.0; n * n], vec![0.0; n]);
    integrate_under_torque(
        model,
        host,
        (pose, &zero),
        opts,
        timing,
        |j, t, host, q, _, tau| {
            if j == 0 {
                return host
                    .inverse_dynamics(pose, &zero, &zero, tau)
                    .map_err(dyn_err(0.0));
            }
            if step_a > 0.0 {
                host.mass_matrix(q, &mut mass).map_err(dyn_err(t))?;
            }
            for x in &mut xi {
                *x = rng.normal();
            }
            for i in 0..n {
                let mut d = step * rng.normal();
                if step_a > 0.0 {
                    d += step_a * (0..n).map(|c| mass[i * n + c] * xi[c]).sum::<f64>();
                }
                tau[i] += d;
            }
            Ok(())
        },
    )
}

/// The true motion of a simulation and what was drawn or measured to make it (for the
/// report).
pub(crate) struct SimulatedMotion {
    /// The truth at every sample.
    pub(crate) truth: Truth,
    /// The joint reference (sines, track).
    pub(crate) reference: Option<SinesReference>,
    /// Tracking gains `(Kp, Kd)` (track).
    pub(crate) gains: Option<(f64, f64)>,
    /// Largest tracking error per joint (track).
    pub(crate) tracking_error_max: Option<Vec<f64>>,
    /// Held (release) or start (walk) pose.
    pub(crate) release_pose: Option<Vec<f64>>,
    /// Time of the release, s (release).
    pub(crate) release_time: Option<f64>,
}

/// Simulates the motion `opts.motion` from the motion stream of `opts.seed`; a release whose
/// hold covers the whole trial adds a warning.
pub(crate) fn simulate_motion(
    model: &LoadedModel,
    host: &mut HostModel<f64>,
    opts: &SimOptions,
    timing: &Timing,
    warnings: &mut Vec<String>,
) -> Result<SimulatedMotion, SimError> {
    let samples = timing.samples;
    let mut motion_rng = Rng::new(opts.seed, Stream::Motion, 0);
    let mut reference = None;
    let mut gains = None;
    let mut tracking_error_max = None;
    let mut release_pose = None;
    let mut release_time = None;
    let truth = match opts.motion {
        Motion::Sines => {
            let drawn = draw_reference(model, opts, &mut motion_rng);
            let r = opts.reference.clone().unwrap_or(drawn);
            let n = r.center.len();
            let tr = run_prescribed(
                host,
                n,
                |t, q, qd, qdd| r.eval(t, q, qd, qdd),
                opts,
                samples,
            )?;
            reference = Some(r);
            tr
        }
        Motion::Track => {
            let drawn = draw_reference(model, opts, &mut motion_rng);
            let r = opts.reference.clone().unwrap_or(drawn);
            let w = 2.0 * std::f64::consts::PI * opts.track_bandwidth;
            let g = (w * w, 2.0 * w);
            let (tr, emax) = run_track(model, host, &r, opts, timing, g)?;
            reference = Some(r);
            gains = Some(g);
            tracking_error_max = Some(emax);
            tr
        }
        Motion::Release => {
            let drawn = draw_release_pose(model, &mut motion_rng, 0.9);
            let pose = opts.release_pose.clone().unwrap_or(drawn);
            let release_step = (opts.hold * timing.sim_rate).round() as usize;
            let tr = run_release(model, host, &pose, opts, timing, release_step)?;
            release_time = Some(release_step as f64 / timing.sim_rate);
            if release_step >= (timing.samples - 1) * timing.substeps {
                warnings.push(format!(
                    "release: --hold {} s is not shorter than the trial: no passive phase",
                    opts.hold
                ));
            }
            release_pose = Some(pose);
            tr
        }
        Motion::Walk => {
            // near the zero pose: a hanging chain held by constant torques far from it can be
            // unstable (it then spins up under the walk)
            let drawn = draw_release_pose(model, &mut motion_rng, 0.2);
            let pose = opts.release_pose.clone().unwrap_or(drawn);
            let tr = run_walk(model, host, &pose, opts, timing, &mut motion_rng)?;
            release_pose = Some(pose);
            tr
        }
        Motion::Reach | Motion::Drink | Motion::Comb | Motion::Rom => {
            let plan = tasks::plan(model, opts.motion)?;
            let eval = |t, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]| plan.eval(t, q, qd, qdd);
            run_prescribed(host, model.dof(), eval, opts, samples)?
        }
    };
    Ok(SimulatedMotion {
        truth,
        reference,
        gains,
        tracking_error_max,
        release_pose,
        release_time,
    })
}

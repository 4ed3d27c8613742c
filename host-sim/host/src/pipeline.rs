//! Running a recorded or simulated trial through the estimator: trial columns to
//! measurements, the filter loop in f32 or f64, and the estimates with their standard
//! deviations and per-step diagnostics.

use crate::config::{RunConfig, ZeroTorqueMode};
use crate::held_out::{held_out_blocks, push_held_out};
use crate::io::{EstimatesTable, Trial};
use crate::setup::{required_column, setup_registration, start_static_gyro_bias, FilterSetup};
use crate::smoother::ForwardKeep;
use dynamocap_codegen::{HostModel, LoadedModel};
use dynamocap_estimator::filter::{BlockKind, BlockStatus, FilterCounters, StepDiagnostics};
use dynamocap_estimator::{DynamicsModel, FilterDims, Iekf, Mat3, Measurements, Real};

pub use crate::held_out::HeldOutBlock;
pub use crate::smoother::{SmootherMemory, SmootherReport};

pub use crate::setup::{
    convert_config, first_sample_pose, initial_pose, initial_velocity, registration_prior,
    RunError, PINNED_REGISTRATION_RATIO,
};

/// Arithmetic of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    /// Single precision, as on the MCU.
    F32,
    /// Double precision.
    F64,
}

/// What a run produced, in f64.
#[derive(Clone, Debug)]
pub struct RunOutput {
    /// The estimates of every joint at every sample with their standard deviations
    /// (`[joint][sample]`, model joint order); its diagnostics columns are left empty (see
    /// [`crate::score::estimates_table`]).
    pub estimates: EstimatesTable,
    /// Per-step diagnostics.
    pub diagnostics: Vec<StepDiagnostics<f64>>,
    /// Totals.
    pub counters: FilterCounters,
    /// Cells of the trial that were NaN in the measurement columns used.
    pub nan_cells: usize,
    /// Registration corrections at the end (per IMU), when estimated.
    pub registration: Vec<Mat3<f64>>,
    /// Estimated gyro biases at the end (per IMU), when estimated.
    pub gyro_bias: Vec<[f64; 3]>,
    /// Estimated accelerometer biases at the end (per IMU, sensor frame, m/s^2), when
    /// estimated.
    pub acc_bias: Vec<[f64; 3]>,
    /// Posterior covariance of each IMU's registration error at the end (rad^2, sensor
    /// frame), when estimated.
    pub rotation_cov: Vec<[[f64; 3]; 3]>,
    /// Wall-clock seconds spent in the filter loop (the forward pass; with the smoother,
    /// its checkpoints too).
    pub filter_seconds: f64,
    /// With the smoother: its backward pass (time, memory); `None` without.
    pub smoother: Option<SmootherReport>,
    /// Per measurement block (filter block order): its name, the number of steps it was
    /// used, and the mean normalized innovation squared over those steps.
    pub block_nis: Vec<(String, usize, f64)>,
    /// The normalized innovation squared per sample and block (`[sample][block]`, block
    /// order as `block_nis`): NaN where the block was not used; empty when
    /// `filter.block_nis` is off.
    pub step_nis: Vec<Vec<f64>>,
    /// The natural log of the determinant of each block's innovation covariance per sample
    /// (`[sample][block]`, NaN and empty as in `step_nis`): with the NIS, the block's
    /// log-likelihood.
    pub step_log_det_s: Vec<Vec<f64>>,
    /// The blocks of [`RunOptions::hold_out`], in its order, with their residuals.
    pub held_out: Vec<HeldOutBlock>,
    /// Per measurement block (filter block order, names as `block_nis`): the steps it was
    /// skipped, rejected and stuck.
    pub block_events: Vec<BlockEvents>,
}

impl RunOutput {
    /// Wall-clock seconds of the whole run: the filter and, with the smoother, its
    /// backward pass.
    pub fn total_seconds(&self) -> f64 {
        self.filter_seconds + self.smoother.map_or(0.0, |s| s.backward_seconds)
    }
}

/// How often one measurement block was skipped, rejected by the gate, or stuck.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct BlockEvents {
    /// `<imu>.gyro`, `<imu>.acc`, `<marker>.marker`, `<joint>.encoder` or
    /// `<joint>.zero_torque`.
    pub name: String,
    /// Steps skipped (NaN, saturated; stuck ones too).
    pub skipped: u64,
    /// Steps rejected by the gate.
    pub rejected: u64,
    /// Steps skipped as stuck or dead.
    pub stuck: u64,
}

/// The measurement columns of a trial for a model, resolved once.
pub struct TrialColumns<'a> {
    gyro: Vec<[&'a [f64]; 3]>,
    acc: Vec<[&'a [f64]; 3]>,
    markers: Vec<[&'a [f64]; 3]>,
    encoders: Vec<&'a [f64]>,
    zero_torque: Vec<bool>,
    /// NaN cells in the used measurement columns.
    pub nan_cells: usize,
}

impl<'a> TrialColumns<'a> {
    /// Resolves the columns the model and configuration need; a missing IMU column is an
    /// error naming it; markers and encoders are used only if configured and present.
    pub fn resolve(
        model: &LoadedModel,
        trial: &'a Trial,
        cfg: &RunConfig,
    ) -> Result<Self, RunError> {
        let missing = |e: crate::io::TrialError| RunError(required_column(&e));
        let mut nan_cells = 0;
        let count = |c: &[f64]| c.iter().filter(|v| v.is_nan()).count();
        let imus = trial.require_imus(&model.imu_names()).map_err(missing)?;
        for imu in &imus {
            nan_cells += imu
                .gyr
                .iter()
                .chain(imu.acc.iter())
                .map(|c| count(c))
                .sum::<usize>();
        }
        let mut markers = Vec::new();
        if cfg.measurements.markers {
            for s in &model.marker_info {
                let m = trial.marker(&s.name).map_err(missing)?.ok_or_else(|| {
                    RunError(format!(
                        "trial has no column \"{}.x\" (required by the model)",
                        s.name
                    ))
                })?;
                nan_cells += m.xyz.iter().map(|c| count(c)).sum::<usize>();
                markers.push(m.xyz);
            }
        }
        let mut encoders = Vec::new();
        if cfg.measurements.encoders {
            for j in model.coordinates() {
                encoders.push(required(trial, &format!("{}.q", j.name))?);
            }
        }
        let n = trial.t().len();
        let zero_torque: Vec<bool> = match &cfg.measurements.zero_torque {
            ZeroTorqueMode::None => Vec::new(),
            ZeroTorqueMode::Always => vec![true; n],
            ZeroTorqueMode::Window(a, b) => trial.t().iter().map(|&t| t >= *a && t <= *b).collect(),
            ZeroTorqueMode::Flag(c) => required(trial, c)?.iter().map(|v| *v > 0.5).collect(),
        };
        Ok(TrialColumns {
            gyro: imus.iter().map(|i| i.gyr).collect(),
            acc: imus.iter().map(|i| i.acc).collect(),
            markers,
            encoders,
            zero_torque,
            nan_cells,
        })
    }
}

/// Column `name` of the trial, or the error a run gives for a missing one.
fn required<'a>(trial: &'a Trial, name: &str) -> Result<&'a [f64], RunError> {
    trial.column(name).ok_or_else(|| {
        RunError(format!(
            "trial has no column \"{name}\" (required by the model)"
        ))
    })
}

/// Options of one run beyond the configuration file.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// f32 or f64.
    pub precision: Precision,
    /// Initial joint angles (rad); `None`: from the configuration.
    pub q0: Option<Vec<f64>>,
    /// IMU blocks held out of the update (`<imu>.gyro`, `<imu>.acc`): the filter never sees
    /// them and each sample's reading is predicted from the state instead
    /// ([`RunOutput::held_out`]), a validation that needs no ground truth.
    pub hold_out: Vec<String>,
    /// Follow the filter with the fixed-interval smoother ([`run_trial_with_progress`]):
    /// offline analysis, every estimate then uses the whole trial.
    pub smooth: bool,
}

impl Default for RunOptions {
    /// f64, the configuration's start pose, nothing held out, not smoothed.
    fn default() -> Self {
        RunOptions {
            precision: Precision::F64,
            q0: None,
            hold_out: Vec::new(),
            smooth: false,
        }
    }
}

/// Runs the trial through the filter.
pub fn run_trial(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    opts: &RunOptions,
) -> Result<RunOutput, RunError> {
    run_trial_with_progress(model, trial, cfg, opts, &mut |_, _| {})
}

/// [`run_trial`], calling `progress(steps_done, steps_total)` every 256 steps and at the end
/// (for the command line's progress bar; with the smoother the total counts the forward
/// pass and the backward pass's re-runs, `2 x` the steps).
///
/// With `opts.smooth` the filter is followed by a fixed-interval Rauch-Tung-Striebel
/// smoother (offline analysis): every estimate then uses the whole trial. The smoother runs
/// in f64 on the filter's posteriors, priors and transition Jacobians, kept in bounded
/// memory ([`SmootherMemory::Checkpointed`], see [`crate::smoother`]). With registration
/// states, the registration is taken as the filter had it at each step (the filter folds
/// those states into it after every step), so only joint states and biases are smoothed;
/// torque-rate states are refused (their transition is not recorded).
pub fn run_trial_with_progress(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    opts: &RunOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RunOutput, RunError> {
    let memory = opts.smooth.then_some(SmootherMemory::Checkpointed);
    run_at_precision(model, trial, cfg, opts, progress, memory)
}

/// [`run_trial_with_progress`] with the smoother (whatever `opts.smooth` says) keeping what
/// its backward pass needs as `memory` says: every way gives the same estimates, bit for
/// bit; the ways differ in memory and time ([`RunOutput::smoother`]).
pub fn run_trial_smoothed(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    opts: &RunOptions,
    memory: SmootherMemory,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RunOutput, RunError> {
    run_at_precision(model, trial, cfg, opts, progress, Some(memory))
}

/// Writes the smoothed state `x` and covariance `p` (f64, `nx` states) of step `k` into the
/// estimates; an angle the filter reported undetermined keeps its standard deviation
/// ([`Iekf::std`]).
fn put_smoothed(out: &mut RunOutput, lost_q_std: f64, k: usize, x: &[f64], p: &[f64]) {
    let nx = x.len();
    let e = &mut out.estimates;
    let n = e.joint_names.len();
    let undetermined_flag =
        out.diagnostics[k].health & dynamocap_estimator::filter::health::ANGLE_UNDETERMINED != 0;
    for j in 0..n {
        e.q[j][k] = x[j];
        e.qd[j][k] = x[n + j];
        e.tau[j][k] = x[2 * n + j];
        let undetermined = undetermined_flag && e.q_std[j][k] >= lost_q_std;
        if !undetermined {
            e.q_std[j][k] = p[j * nx + j].max(0.0).sqrt();
        }
        e.qd_std[j][k] = p[(n + j) * nx + n + j].max(0.0).sqrt();
        e.tau_std[j][k] = p[(2 * n + j) * nx + 2 * n + j].max(0.0).sqrt();
    }
}

/// The run in the scalar of `opts.precision`, smoothed when `smoother` is given.
fn run_at_precision(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    opts: &RunOptions,
    progress: &mut dyn FnMut(usize, usize),
    smoother: Option<SmootherMemory>,
) -> Result<RunOutput, RunError> {
    match opts.precision {
        Precision::F64 => run_generic::<f64>(model, trial, cfg, opts, progress, smoother),
        Precision::F32 => run_generic::<f32>(model, trial, cfg, opts, progress, smoother),
    }
}

/// The per-sample measurement buffers of a run in scalar `R`, filled from the trial's
/// columns sample by sample.
struct SampleInputs<R> {
    gyro: Vec<[R; 3]>,
    acc: Vec<[R; 3]>,
    markers: Vec<[R; 3]>,
    encoders: Vec<R>,
    zero_torque: Vec<bool>,
    /// The held-out readings of the sample, f64, in [`RunOptions::hold_out`] order.
    held: Vec<[f64; 3]>,
}

impl<R: Real> SampleInputs<R> {
    fn new(cols: &TrialColumns<'_>, n: usize, held_out: usize) -> Self {
        let z = R::from_f64(0.0);
        SampleInputs {
            gyro: vec![[z; 3]; cols.gyro.len()],
            acc: vec![[z; 3]; cols.acc.len()],
            markers: vec![[z; 3]; cols.markers.len()],
            encoders: vec![z; cols.encoders.len()],
            zero_torque: vec![false; if cols.zero_torque.is_empty() { 0 } else { n }],
            held: vec![[0.0; 3]; held_out],
        }
    }

    /// Sample `k` of the columns; a held-out reading goes to `held`, the filter sees it
    /// missing.
    fn load(&mut self, cols: &TrialColumns<'_>, hold: &[(usize, bool)], k: usize) {
        for i in 0..self.gyro.len() {
            for a in 0..3 {
                self.gyro[i][a] = R::from_f64(cols.gyro[i][a][k]);
                self.acc[i][a] = R::from_f64(cols.acc[i][a][k]);
            }
        }
        for (h, &(i, is_acc)) in self.held.iter_mut().zip(hold) {
            let src = if is_acc {
                &mut self.acc[i]
            } else {
                &mut self.gyro[i]
            };
            for a in 0..3 {
                h[a] = src[a].to_f64();
                src[a] = R::from_f64(f64::NAN);
            }
        }
        for (i, m) in cols.markers.iter().enumerate() {
            for a in 0..3 {
                self.markers[i][a] = R::from_f64(m[a][k]);
            }
        }
        for (i, e) in cols.encoders.iter().enumerate() {
            self.encoders[i] = R::from_f64(e[k]);
        }
        if !self.zero_torque.is_empty() {
            self.zero_torque.fill(cols.zero_torque[k]);
        }
    }

    /// The measurements of the loaded sample (the configured sensor types only).
    fn measurements(&self, cfg: &RunConfig) -> Measurements<'_, R> {
        Measurements {
            gyro: if cfg.measurements.gyro {
                &self.gyro
            } else {
                &[]
            },
            acc: if cfg.measurements.acc { &self.acc } else { &[] },
            markers: &self.markers,
            encoders: &self.encoders,
            zero_torque: &self.zero_torque,
        }
    }
}

/// The per-block NIS sums and counts of a run (the first sample left out: it has no
/// prediction step, its innovation is the prior's).
struct NisTotals {
    sum: Vec<f64>,
    count: Vec<usize>,
    /// Per block: skipped, rejected, stuck steps.
    events: Vec<[u64; 3]>,
}

impl NisTotals {
    /// Adds step `k`'s used blocks; with `filter.block_nis`, also the step's rows of
    /// [`RunOutput::step_nis`] and [`RunOutput::step_log_det_s`].
    fn add<R: Real, M: DynamicsModel<R>>(
        &mut self,
        f: &Iekf<'_, R, M>,
        k: usize,
        rows: bool,
        out: &mut RunOutput,
    ) {
        let nb = self.sum.len();
        // the per-step rows only when computed (NaN otherwise); the counts always
        let mut row = if rows { vec![f64::NAN; nb] } else { Vec::new() };
        let mut log_det = row.clone();
        for b in 0..nb {
            let (st, nis) = f.block_status(b);
            match st {
                BlockStatus::Skipped => self.events[b][0] += 1,
                BlockStatus::Rejected => self.events[b][1] += 1,
                BlockStatus::Stuck => {
                    self.events[b][0] += 1;
                    self.events[b][2] += 1;
                }
                BlockStatus::Used | BlockStatus::Absent => {}
            }
            if st == BlockStatus::Used {
                if rows {
                    row[b] = nis.to_f64();
                    log_det[b] = f.block_innovation_det(b).to_f64().ln();
                }
                if k > 0 {
                    self.sum[b] += nis.to_f64();
                    self.count[b] += 1;
                }
            }
        }
        if rows {
            out.step_nis.push(row);
            out.step_log_det_s.push(log_det);
        }
    }
}

/// Appends the estimates and diagnostics of the step at time `t`.
fn push_estimates<R: Real, M: DynamicsModel<R>>(
    f: &Iekf<'_, R, M>,
    t: f64,
    d: &StepDiagnostics<R>,
    out: &mut RunOutput,
) {
    let n = out.estimates.joint_names.len();
    let x = f.state();
    let e = &mut out.estimates;
    e.t.push(t);
    for j in 0..n {
        e.q[j].push(x[j].to_f64());
        e.qd[j].push(x[n + j].to_f64());
        e.tau[j].push(x[2 * n + j].to_f64());
        e.q_std[j].push(f.std(j).to_f64());
        e.qd_std[j].push(f.std(n + j).to_f64());
        e.tau_std[j].push(f.std(2 * n + j).to_f64());
    }
    out.diagnostics.push(StepDiagnostics {
        iterations: d.iterations,
        cost_before: d.cost_before.to_f64(),
        cost_after: d.cost_after.to_f64(),
        blocks_used: d.blocks_used,
        blocks_skipped: d.blocks_skipped,
        blocks_rejected: d.blocks_rejected,
        blocks_stuck: d.blocks_stuck,
        health: d.health,
        dt: d.dt.to_f64(),
    });
}

/// The end of a run: each block's name, use count and mean NIS; the counters; per IMU the
/// registration, its covariance and the biases, when estimated.
fn finish<R: Real, M: DynamicsModel<R>>(
    f: &Iekf<'_, R, M>,
    model: &LoadedModel,
    dims: &FilterDims,
    nis: &NisTotals,
    out: &mut RunOutput,
) {
    for b in 0..nis.sum.len() {
        let (kind, i) = f.block_info(b);
        let name = match kind {
            BlockKind::Gyro => format!("{}.gyro", model.imu_info[i].name),
            BlockKind::Acc => format!("{}.acc", model.imu_info[i].name),
            BlockKind::Marker => format!("{}.marker", model.marker_info[i].name),
            BlockKind::Encoder => format!("{}.encoder", model.coordinates()[i].name),
            BlockKind::ZeroTorque => format!("{}.zero_torque", model.coordinates()[i].name),
        };
        let mean = if nis.count[b] > 0 {
            nis.sum[b] / nis.count[b] as f64
        } else {
            f64::NAN
        };
        let [skipped, rejected, stuck] = nis.events[b];
        out.block_events.push(BlockEvents {
            name: name.clone(),
            skipped,
            rejected,
            stuck,
        });
        out.block_nis.push((name, nis.count[b], mean));
    }
    out.counters = f.counters();
    for k in 0..dims.imus {
        let r = f.imu_registration(k);
        let mut m = Mat3::<f64>::identity();
        for i in 0..3 {
            for j in 0..3 {
                m.0[i][j] = r.0[i][j].to_f64();
            }
        }
        out.registration.push(m);
        if dims.imu_rotation {
            let ro = dims.rotation_offset() + 3 * k;
            let nx = dims.state_len();
            let p = f.covariance();
            let mut c = [[0.0; 3]; 3];
            for (i, row) in c.iter_mut().enumerate() {
                for (j, v) in row.iter_mut().enumerate() {
                    *v = p[(ro + i) * nx + ro + j].to_f64();
                }
            }
            out.rotation_cov.push(c);
        }
        for (accelerometer, biases) in [(false, &mut out.gyro_bias), (true, &mut out.acc_bias)] {
            if let Some(bo) = dims.imu_bias_offset(k, accelerometer) {
                let x = f.state();
                biases.push([x[bo].to_f64(), x[bo + 1].to_f64(), x[bo + 2].to_f64()]);
            }
        }
    }
}

/// An empty output for `steps` samples of `model`, with room for the per-step rows.
fn empty_output(
    model: &LoadedModel,
    cfg: &RunConfig,
    opts: &RunOptions,
    steps: usize,
    nan_cells: usize,
) -> RunOutput {
    let rows = if cfg.filter.block_nis { steps } else { 0 };
    RunOutput {
        estimates: EstimatesTable::with_joints(model.joint_names(), steps),
        diagnostics: Vec::with_capacity(steps),
        counters: FilterCounters::default(),
        nan_cells,
        registration: Vec::new(),
        gyro_bias: Vec::new(),
        acc_bias: Vec::new(),
        rotation_cov: Vec::new(),
        filter_seconds: 0.0,
        smoother: None,
        block_nis: Vec::new(),
        step_nis: Vec::with_capacity(rows),
        step_log_det_s: Vec::with_capacity(rows),
        held_out: opts
            .hold_out
            .iter()
            .map(|name| HeldOutBlock {
                name: name.clone(),
                residual: Vec::with_capacity(steps),
            })
            .collect(),
        block_events: Vec::new(),
    }
}

/// The filter over `model` in scalar `R` as `setup` and `cfg` ask (per-IMU noise, and the
/// registration priors when estimated), in `storage` and `blocks`.
fn build_filter<'s, R: Real>(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    setup: &FilterSetup,
    storage: &'s mut [R],
    blocks: &'s mut [BlockStatus],
) -> Result<Iekf<'s, R, HostModel<R>>, RunError> {
    let rm = HostModel::<R>::from_loaded(model);
    let mut f = Iekf::new(
        rm,
        setup.dims,
        setup.config_in::<R>(),
        storage,
        blocks,
        &setup.x0_in::<R>(),
    )
    .map_err(|e| RunError(e.to_string()))?;
    setup.apply_imu_noise(&mut f);
    setup.apply_joint_limits(&mut f);
    if cfg.initial.static_gyro_bias {
        start_static_gyro_bias(&mut f, model, trial)?;
    }
    if setup.dims.imu_rotation {
        setup_registration(&mut f, model, trial, cfg, setup.q0())?;
    }
    Ok(f)
}

/// A run's per-sample input: the trial's columns and held-out blocks, loaded into the
/// filter's measurement buffers one sample at a time.
struct Sampler<'c, R> {
    cols: TrialColumns<'c>,
    hold: Vec<(usize, bool)>,
    inputs: SampleInputs<R>,
    cfg: &'c RunConfig,
    dims: FilterDims,
    t: &'c [f64],
}

impl<R: Real> Sampler<'_, R> {
    /// Step `k` of the run: the sample into the filter, then the held-out blocks'
    /// predictions appended to `held_out`. The smoother's re-runs call it exactly as the
    /// forward pass did, so that the filter repeats its steps.
    fn step<M: DynamicsModel<R>>(
        &mut self,
        f: &mut Iekf<'_, R, M>,
        k: usize,
        held_out: &mut [HeldOutBlock],
    ) -> Result<StepDiagnostics<R>, RunError> {
        self.inputs.load(&self.cols, &self.hold, k);
        let d = f
            .step(self.t[k], &self.inputs.measurements(self.cfg))
            .map_err(|e| RunError(e.to_string()))?;
        let (dims, cfg) = (&self.dims, self.cfg);
        push_held_out(f, dims, cfg, &self.hold, &self.inputs.held, held_out);
        Ok(d)
    }
}

/// One run in scalar `R`: the columns and the setup, then per sample the update, its NIS,
/// the held-out residuals, what the smoother keeps and the estimates; then the smoother's
/// backward pass when `smoother` is given.
fn run_generic<R: Real>(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    opts: &RunOptions,
    progress: &mut dyn FnMut(usize, usize),
    smoother: Option<SmootherMemory>,
) -> Result<RunOutput, RunError> {
    cfg.validate().map_err(|e| RunError(e.0))?;
    if smoother.is_some() && cfg.estimate.torque_rate {
        return Err(RunError(
            "the smoother (--smooth) does not support estimate.torque_rate yet: turn one off"
                .into(),
        ));
    }
    let cols = TrialColumns::resolve(model, trial, cfg)?;
    let hold = held_out_blocks(model, &opts.hold_out)?;
    // what the filter cannot estimate is refused before the run (crate::limits)
    crate::limits::check_state_len(&crate::setup::filter_dims(model, cfg))?;
    let mut setup = FilterSetup::new(model, trial, cfg, opts.q0.as_deref())?;
    let eps = R::EPSILON.to_f64();
    crate::limits::check_mass_matrix(model, setup.q0(), eps, core::any::type_name::<R>())?;
    setup.config.record_transition = smoother.is_some();
    let dims = setup.dims;
    let mut storage = vec![R::from_f64(0.0); dims.buffer_len()];
    let mut blocks = vec![BlockStatus::Absent; dims.block_count()];
    let mut f = build_filter(model, trial, cfg, &setup, &mut storage, &mut blocks)?;
    let t = trial.t();
    let steps = t.len();
    let inputs = SampleInputs::<R>::new(&cols, dims.dof, hold.len());
    let mut out = empty_output(model, cfg, opts, steps, cols.nan_cells);
    let mut sampler = Sampler {
        cols,
        hold,
        inputs,
        cfg,
        dims,
        t,
    };
    let nb = dims.block_count();
    let mut nis = NisTotals {
        sum: vec![0.0; nb],
        count: vec![0; nb],
        events: vec![[0; 3]; nb],
    };
    let mut keep = smoother.map(|m| ForwardKeep::<R>::new(&dims, steps, m));
    let total = if keep.is_some() { 2 * steps } else { steps };
    let start = std::time::Instant::now();
    for k in 0..steps {
        if k % 256 == 0 {
            progress(k, total);
        }
        if let Some(keep) = keep.as_mut() {
            keep.before_step(&f, k)?;
        }
        let d = sampler.step(&mut f, k, &mut out.held_out)?;
        nis.add(&f, k, cfg.filter.block_nis, &mut out);
        if let Some(keep) = keep.as_mut() {
            keep.after_step(&f);
        }
        push_estimates(&f, t[k], &d, &mut out);
    }
    out.filter_seconds = start.elapsed().as_secs_f64();
    progress(steps, total);
    finish(&f, model, &dims, &nis, &mut out);
    if let Some(keep) = keep {
        // the re-runs' held-out predictions are the forward pass's again: thrown away
        let mut held_scratch = out.held_out.clone();
        held_scratch
            .iter_mut()
            .for_each(|h| h.residual = Vec::new());
        let mut rerun_steps = 0;
        let mut rerun = |f: &mut Iekf<'_, R, HostModel<R>>, k: usize| {
            held_scratch.iter_mut().for_each(|h| h.residual.clear());
            sampler.step(f, k, &mut held_scratch)?;
            // the re-runs go from the last segment back: counted, not by step number
            rerun_steps += 1;
            if rerun_steps % 256 == 0 {
                progress(steps + rerun_steps, total);
            }
            Ok(())
        };
        let lost_q_std = cfg.monitor.lost_q_std;
        let report = keep.smooth(&mut f, &mut rerun, &mut |k, x, p| {
            put_smoothed(&mut out, lost_q_std, k, x, p)
        })?;
        out.smoother = Some(report);
        progress(total, total);
    }
    Ok(out)
}

/// Root-mean-square differences per joint between estimates and truth columns
/// (`<joint>.q`, `.qd`, `.tau`) over the samples with `t >= t_from` and `mask` true.
#[derive(Clone, Debug, PartialEq)]
pub struct JointRmsd {
    /// Joint name.
    pub joint: String,
    /// Angle RMSD, degrees.
    pub q_deg: f64,
    /// Velocity RMSD, rad/s.
    pub qd_rad_s: f64,
    /// Torque RMSD, N m.
    pub tau_nm: f64,
}

/// RMSD per joint of a run against the truth columns of its trial; `None` if the trial has
/// no truth.
pub fn rmsd(
    model: &LoadedModel,
    trial: &Trial,
    out: &RunOutput,
    t_from: f64,
    mask: Option<&[f64]>,
) -> Option<Vec<JointRmsd>> {
    let mut res = Vec::new();
    for (j, info) in model.coordinates().iter().enumerate() {
        let q = trial.column(&format!("{}.q", info.name))?;
        let qd = trial.column(&format!("{}.qd", info.name));
        let tau = trial.column(&format!("{}.tau", info.name));
        let mut acc = [0.0f64; 3];
        let mut cnt = [0usize; 3];
        let e = &out.estimates;
        for k in 0..e.t.len() {
            if e.t[k] < t_from {
                continue;
            }
            if let Some(m) = mask {
                if m[k].is_nan() || m[k] <= 0.5 {
                    continue;
                }
            }
            let add = |a: &mut f64, c: &mut usize, e: f64| {
                if e.is_finite() {
                    *a += e * e;
                    *c += 1;
                }
            };
            add(&mut acc[0], &mut cnt[0], e.q[j][k] - q[k]);
            if let Some(c) = qd {
                add(&mut acc[1], &mut cnt[1], e.qd[j][k] - c[k]);
            }
            if let Some(c) = tau {
                add(&mut acc[2], &mut cnt[2], e.tau[j][k] - c[k]);
            }
        }
        let r = |i: usize| {
            if cnt[i] > 0 {
                (acc[i] / cnt[i] as f64).sqrt()
            } else {
                f64::NAN
            }
        };
        res.push(JointRmsd {
            joint: info.name.clone(),
            q_deg: r(0).to_degrees(),
            qd_rad_s: r(1),
            tau_nm: r(2),
        });
    }
    Some(res)
}

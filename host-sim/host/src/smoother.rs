//! The offline fixed-interval smoother after a filter run (`RunOptions::smooth` of
//! [`crate::pipeline::run_trial_with_progress`]): what the forward pass keeps and the
//! backward pass over it, through the estimator's no_std Rauch-Tung-Striebel recursion
//! ([`dynamocap_estimator::smoother`]).
//!
//! The recursion needs per step the posterior, the prior and the transition: `2 nx^2 +
//! 2 nx + 2n nx` values, 54 kB per step at nx = 54, 19 GB for an hour at 100 Hz. So by
//! default ([`SmootherMemory::Checkpointed`]) the forward pass keeps only a copy of the
//! whole filter ([`Iekf::save`]) every `K` steps; the backward pass walks the segments from
//! the last to the first, restores the segment's copy, re-runs the filter over the segment
//! recording its steps, checks that the re-run ends exactly where the first pass was at the
//! next copy (bit for bit, or the run is an error), and runs the recursion over the
//! segment, carrying the smoothed first step back into the segment before it. The
//! arithmetic is that of the recursion over the whole record, in the same order, so the
//! estimates are the same bits; the cost is one more filter pass. With `K = ceil(sqrt(T c
//! / r))` (`T` steps, `r` bytes per recorded step, `c` per copy) the smoother holds
//! `(K + 1) r + (ceil(T / K) + 1) c`, about `2 sqrt(T r c)`, instead of `T r`.

use crate::setup::RunError;
use dynamocap_estimator::filter::FilterResume;
use dynamocap_estimator::smoother::{self, FilterRecord};
use dynamocap_estimator::{BlockStatus, DynamicsModel, FilterDims, Iekf, Real};

/// Takes step `k` of the run again on the filter, as the forward pass took it.
type Rerun<'f, 's, R, M> = dyn FnMut(&mut Iekf<'s, R, M>, usize) -> Result<(), RunError> + 'f;

/// Receives step `k`'s smoothed state and covariance (f64).
type Emit<'f> = dyn FnMut(usize, &[f64], &[f64]) + 'f;

/// How the smoother keeps what its backward pass needs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SmootherMemory {
    /// A copy of the filter every `ceil(sqrt(T c / r))` steps and one segment's record at a
    /// time (see the module documentation): memory grows with the square root of the
    /// trial's length. What `dynamocap run --smooth` uses.
    Checkpointed,
    /// A copy of the filter every this many steps (at least 1): for tests of the
    /// segmentation.
    Segments(usize),
    /// Every step's record in memory (`T r` bytes), no re-run: the reference the
    /// checkpointed smoother equals.
    WholeRecord,
}

/// What the smoother held and how long it took.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SmootherReport {
    /// Steps per segment (the trial's length for [`SmootherMemory::WholeRecord`]).
    pub segment_steps: usize,
    /// Filter copies kept (0 for [`SmootherMemory::WholeRecord`]).
    pub checkpoints: usize,
    /// Bytes of one recorded step (f64 posterior, prior and transition rows).
    pub record_step_bytes: usize,
    /// Bytes of one filter copy.
    pub checkpoint_bytes: usize,
    /// Bytes the smoother's buffers held at most: records plus copies.
    pub peak_bytes: usize,
    /// Wall-clock seconds of the backward pass: the filter's re-runs and the recursion.
    pub backward_seconds: f64,
    /// Of which the filter's re-runs over the segments.
    pub rerun_seconds: f64,
}

/// What the recursion needs per step, in f64, flat (step after step; see
/// [`dynamocap_estimator::smoother::FilterRecord`]).
#[derive(Default)]
struct SmootherRecord {
    /// State length.
    nx: usize,
    /// Rows of the transition that are not identity (2n: angles and rates).
    n2: usize,
    /// Posterior states (smoothed in place).
    x: Vec<f64>,
    /// Posterior covariances (smoothed in place).
    p: Vec<f64>,
    /// Prior states of the steps.
    xp: Vec<f64>,
    /// Prior covariances of the steps.
    pp: Vec<f64>,
    /// First 2n rows of the transition into each step.
    tr: Vec<f64>,
}

impl SmootherRecord {
    /// An empty record for `dims` with room for `steps` steps.
    fn with_capacity(dims: &FilterDims, steps: usize) -> Self {
        let (nx, n2) = (dims.state_len(), 2 * dims.dof);
        SmootherRecord {
            nx,
            n2,
            x: Vec::with_capacity(steps * nx),
            p: Vec::with_capacity(steps * nx * nx),
            xp: Vec::with_capacity(steps * nx),
            pp: Vec::with_capacity(steps * nx * nx),
            tr: Vec::with_capacity(steps * n2 * nx),
        }
    }

    /// Bytes of one step.
    fn step_bytes(dims: &FilterDims) -> usize {
        let nx = dims.state_len();
        8 * (2 * nx + 2 * nx * nx + 2 * dims.dof * nx)
    }

    /// Steps recorded.
    fn steps(&self) -> usize {
        self.x.len() / self.nx.max(1)
    }

    /// Appends the filter's state after a step.
    fn push<R: Real, M: DynamicsModel<R>>(&mut self, f: &Iekf<'_, R, M>) {
        let put = |to: &mut Vec<f64>, v: &[R]| to.extend(v.iter().map(|x| x.to_f64()));
        put(&mut self.x, f.state());
        put(&mut self.p, f.covariance());
        let (xp, pp) = f.prior();
        put(&mut self.xp, xp);
        put(&mut self.pp, pp);
        put(&mut self.tr, f.transition());
    }

    /// Appends step `k` of `other`.
    fn push_step_of(&mut self, other: &SmootherRecord, k: usize) {
        let (nx, n2) = (self.nx, self.n2);
        let (v, m, t) = (nx, nx * nx, n2 * nx);
        self.x.extend_from_slice(&other.x[k * v..(k + 1) * v]);
        self.p.extend_from_slice(&other.p[k * m..(k + 1) * m]);
        self.xp.extend_from_slice(&other.xp[k * v..(k + 1) * v]);
        self.pp.extend_from_slice(&other.pp[k * m..(k + 1) * m]);
        self.tr.extend_from_slice(&other.tr[k * t..(k + 1) * t]);
    }

    /// Empties the record, keeping its room.
    fn clear(&mut self) {
        for v in [
            &mut self.x,
            &mut self.p,
            &mut self.xp,
            &mut self.pp,
            &mut self.tr,
        ] {
            v.clear();
        }
    }

    /// Bytes the record's buffers hold.
    fn capacity_bytes(&self) -> usize {
        let c = self.x.capacity()
            + self.p.capacity()
            + self.xp.capacity()
            + self.pp.capacity()
            + self.tr.capacity();
        8 * c
    }

    /// The estimator's recursion over the record, in place.
    fn smooth(&mut self, scratch: &mut [f64]) -> Result<(), RunError> {
        let filtered = FilterRecord {
            nx: self.nx,
            rows: self.n2,
            x: &mut self.x,
            p: &mut self.p,
            x_prior: &self.xp,
            p_prior: &self.pp,
            transition: &self.tr,
        };
        smoother::rts_smooth(filtered, scratch).map_err(|e| RunError(e.to_string()))
    }

    /// Step `k`'s (smoothed) state and covariance.
    fn state(&self, k: usize) -> (&[f64], &[f64]) {
        let nx = self.nx;
        (
            &self.x[k * nx..(k + 1) * nx],
            &self.p[k * nx * nx..(k + 1) * nx * nx],
        )
    }
}

/// Copies of the filter, one every `every` steps (before that step), and one after the last.
struct Checkpoints<R> {
    every: usize,
    scalars_each: usize,
    statuses_each: usize,
    scalars: Vec<R>,
    statuses: Vec<BlockStatus>,
    resumes: Vec<FilterResume<R>>,
}

impl<R: Real> Checkpoints<R> {
    /// Bytes of one copy of a filter of `dims`.
    fn copy_bytes(dims: &FilterDims) -> usize {
        dims.buffer_len() * core::mem::size_of::<R>()
            + dims.block_count() * core::mem::size_of::<BlockStatus>()
            + core::mem::size_of::<FilterResume<R>>()
    }

    /// Room for the copies of a run of `steps` steps, one every `every`.
    fn new(dims: &FilterDims, steps: usize, every: usize) -> Self {
        let count = steps.div_ceil(every) + 1;
        let (scalars_each, statuses_each) = (dims.buffer_len(), dims.block_count());
        Checkpoints {
            every,
            scalars_each,
            statuses_each,
            scalars: Vec::with_capacity(count * scalars_each),
            statuses: Vec::with_capacity(count * statuses_each),
            resumes: Vec::with_capacity(count),
        }
    }

    /// Appends a copy of `f`.
    fn push<M: DynamicsModel<R>>(&mut self, f: &Iekf<'_, R, M>) -> Result<(), RunError> {
        let (s0, b0) = (self.scalars.len(), self.statuses.len());
        self.scalars
            .resize(s0 + self.scalars_each, R::from_f64(0.0));
        self.statuses
            .resize(b0 + self.statuses_each, BlockStatus::Absent);
        let resume = f
            .save(&mut self.scalars[s0..], &mut self.statuses[b0..])
            .map_err(|e| RunError(format!("smoother checkpoint: {e}")))?;
        self.resumes.push(resume);
        Ok(())
    }

    /// Copy `i`: its scalars, statuses and the rest.
    fn get(&self, i: usize) -> (&[R], &[BlockStatus], &FilterResume<R>) {
        let (s, b) = (self.scalars_each, self.statuses_each);
        (
            &self.scalars[i * s..(i + 1) * s],
            &self.statuses[i * b..(i + 1) * b],
            &self.resumes[i],
        )
    }

    /// Bytes the copies' buffers hold.
    fn capacity_bytes(&self) -> usize {
        self.scalars.capacity() * core::mem::size_of::<R>()
            + self.statuses.capacity() * core::mem::size_of::<BlockStatus>()
            + self.resumes.capacity() * core::mem::size_of::<FilterResume<R>>()
    }
}

/// Whether two scalars are the same bits (NaN equal to NaN: scratch may hold them).
fn same<R: Real>(a: R, b: R) -> bool {
    a == b || (a.to_f64().is_nan() && b.to_f64().is_nan())
}

/// What the forward pass keeps for the smoother: the whole record or the filter's copies.
pub(crate) struct ForwardKeep<R> {
    steps: usize,
    dims: FilterDims,
    whole: Option<SmootherRecord>,
    checkpoints: Option<Checkpoints<R>>,
}

impl<R: Real> ForwardKeep<R> {
    /// What to keep over a run of `steps` steps of a filter of `dims`.
    pub(crate) fn new(dims: &FilterDims, steps: usize, memory: SmootherMemory) -> Self {
        let every = match memory {
            SmootherMemory::WholeRecord => {
                return ForwardKeep {
                    steps,
                    dims: *dims,
                    whole: Some(SmootherRecord::with_capacity(dims, steps)),
                    checkpoints: None,
                }
            }
            SmootherMemory::Segments(k) => k.max(1),
            SmootherMemory::Checkpointed => {
                let (r, c) = (
                    SmootherRecord::step_bytes(dims),
                    Checkpoints::<R>::copy_bytes(dims),
                );
                ((steps as f64 * c as f64 / r as f64).sqrt().ceil() as usize).clamp(1, steps.max(1))
            }
        };
        ForwardKeep {
            steps,
            dims: *dims,
            whole: None,
            checkpoints: Some(Checkpoints::new(dims, steps, every)),
        }
    }

    /// Before step `k` of the forward pass.
    pub(crate) fn before_step<M: DynamicsModel<R>>(
        &mut self,
        f: &Iekf<'_, R, M>,
        k: usize,
    ) -> Result<(), RunError> {
        match &mut self.checkpoints {
            Some(c) if k.is_multiple_of(c.every) => c.push(f),
            _ => Ok(()),
        }
    }

    /// After step `k` of the forward pass.
    pub(crate) fn after_step<M: DynamicsModel<R>>(&mut self, f: &Iekf<'_, R, M>) {
        if let Some(w) = &mut self.whole {
            w.push(f);
        }
    }

    /// The backward pass, after the forward pass's last step: `emit(k, x, p)` gets each
    /// step's smoothed state and covariance (f64), from the last step to the first. For
    /// the checkpointed smoother `rerun(f, k)` must take step `k` as the forward pass took
    /// it (the same readings and calls); `f` is left at some point of the run.
    pub(crate) fn smooth<'s, M: DynamicsModel<R>>(
        self,
        f: &mut Iekf<'s, R, M>,
        rerun: &mut Rerun<'_, 's, R, M>,
        emit: &mut Emit<'_>,
    ) -> Result<SmootherReport, RunError> {
        let start = std::time::Instant::now();
        let mut scratch = vec![0.0; smoother::scratch_len(self.dims.state_len())];
        let record_step_bytes = SmootherRecord::step_bytes(&self.dims);
        let mut report = SmootherReport {
            segment_steps: self.steps,
            record_step_bytes,
            checkpoint_bytes: Checkpoints::<R>::copy_bytes(&self.dims),
            ..SmootherReport::default()
        };
        if let Some(mut whole) = self.whole {
            whole.smooth(&mut scratch)?;
            for k in (0..whole.steps()).rev() {
                let (x, p) = whole.state(k);
                emit(k, x, p);
            }
            report.peak_bytes = whole.capacity_bytes();
        } else if let Some(mut ck) = self.checkpoints {
            ck.push(f)?; // where the last segment's re-run must end
            report.rerun_seconds = smooth_segments(
                f,
                &ck,
                self.steps,
                &self.dims,
                rerun,
                emit,
                &mut scratch,
                &mut report,
            )?;
            report.segment_steps = ck.every;
            report.checkpoints = ck.resumes.len();
            report.peak_bytes += ck.capacity_bytes();
        }
        report.backward_seconds = start.elapsed().as_secs_f64();
        Ok(report)
    }
}

/// The checkpointed backward pass over `steps` steps with the copies `ck` (see the module
/// documentation); adds the records' bytes to `report.peak_bytes` and returns the seconds
/// spent in re-runs.
#[allow(clippy::too_many_arguments)]
fn smooth_segments<'s, R: Real, M: DynamicsModel<R>>(
    f: &mut Iekf<'s, R, M>,
    ck: &Checkpoints<R>,
    steps: usize,
    dims: &FilterDims,
    rerun: &mut Rerun<'_, 's, R, M>,
    emit: &mut Emit<'_>,
    scratch: &mut [f64],
    report: &mut SmootherReport,
) -> Result<f64, RunError> {
    let every = ck.every;
    let mut seg = SmootherRecord::with_capacity(dims, every + 1);
    // the smoothed first step of the segment after this one, with its prior and transition
    let mut carry = SmootherRecord::with_capacity(dims, 1);
    let mut end = vec![R::from_f64(0.0); dims.buffer_len()];
    let mut end_status = vec![BlockStatus::Absent; dims.block_count()];
    let mut rerun_seconds = 0.0;
    for s in (0..steps.div_ceil(every)).rev() {
        let (a, b) = (s * every, ((s + 1) * every).min(steps));
        let t0 = std::time::Instant::now();
        let (scalars, statuses, resume) = ck.get(s);
        f.restore(scalars, statuses, resume)
            .map_err(|e| RunError(format!("smoother checkpoint: {e}")))?;
        seg.clear();
        for k in a..b {
            rerun(f, k)?;
            seg.push(f);
        }
        // the re-run must have reached the first pass's state at the next copy exactly
        let next = ck.get(s + 1);
        let now = f
            .save(&mut end, &mut end_status)
            .map_err(|e| RunError(format!("smoother checkpoint: {e}")))?;
        let same_state = end.iter().zip(next.0).all(|(x, y)| same(*x, *y))
            && end_status == next.1
            && now.counters() == next.2.counters();
        if !same_state {
            return Err(RunError(format!(
                "the smoother's re-run of steps {a}..{b} did not repeat the filter's first pass \
                 (the filter is not deterministic here): please report this; run without --smooth"
            )));
        }
        rerun_seconds += t0.elapsed().as_secs_f64();
        if carry.steps() == 1 {
            seg.push_step_of(&carry, 0);
        }
        seg.smooth(scratch)?;
        for k in (a..b).rev() {
            let (x, p) = seg.state(k - a);
            emit(k, x, p);
        }
        carry.clear();
        carry.push_step_of(&seg, 0);
    }
    report.peak_bytes += seg.capacity_bytes() + carry.capacity_bytes();
    Ok(rerun_seconds)
}

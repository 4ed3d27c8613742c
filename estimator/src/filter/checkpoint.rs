//! A copy of the filter to restart from: [`Iekf::save`] copies every storage slice (in
//! carving order, [`FilterDims::buffer_len`] scalars and [`FilterDims::block_count`]
//! statuses) and returns the rest of what a step reads ([`FilterResume`]);
//! [`Iekf::restore`] puts them back. Everything is copied, scratch included, so that no
//! judgement of which buffer a step reads before writing is needed: a restored filter given
//! the same measurements repeats the same steps bit for bit, provided its model keeps no
//! state between calls (scratch only, as the run-time and generated models do).

use super::{BlockStatus, Bufs, FilterDims, FilterError, FilterResume, Iekf};
use crate::dynamics::DynamicsModel;
use crate::scalar::Real;

/// Lists each storage slice of [`Bufs`] once, for the shared and the mutable walk, so the
/// two cannot disagree on the order.
macro_rules! each_slice {
    ($($name:ident),* $(,)?) => {
        /// Number of scalar slices in [`Bufs`].
        const SLICES: usize = [$(stringify!($name)),*].len();

        impl<R> Bufs<'_, R> {
            /// The scalar slices in carving order.
            fn slices(&self) -> [&[R]; SLICES] {
                [$(&*self.$name),*]
            }

            /// The scalar slices in carving order, mutable.
            fn slices_mut(&mut self) -> [&mut [R]; SLICES] {
                [$(&mut *self.$name),*]
            }
        }
    };
}

each_slice!(
    x,
    xbar,
    xtrial,
    step,
    grad,
    tmpx,
    scale,
    colx,
    p,
    pbar,
    pinv,
    lam,
    lam_f,
    ap,
    qdd,
    mass_chol,
    dqdd_dq,
    dqdd_dqd,
    dqdd_dtau,
    y,
    dy_dq,
    dy_dqd,
    dy_dtau,
    y_eval,
    qdd_eval,
    hb,
    trans,
    fsub,
    rb,
    reg,
    rot_prior,
    noise_imu,
    noise_floor,
    nis,
    s_det,
    stuck_last,
    stuck_pred,
    stuck_count,
    stuck_moved,
    stuck_pred_prev,
    stuck_dy2,
    stuck_noisy,
    nis_ema,
    imu_reject_ema,
    limits,
    unobserved,
    acc_stuck,
);

/// A [`FilterError::Storage`] / [`FilterError::BlockStorage`] unless the copy's slices have
/// exactly the filter's lengths.
fn check_copy_len(dims: &FilterDims, scalars: usize, statuses: usize) -> Result<(), FilterError> {
    let (needed, nb) = (dims.buffer_len(), dims.block_count());
    if scalars != needed {
        return Err(FilterError::Storage {
            needed,
            given: scalars,
        });
    }
    if statuses != nb {
        return Err(FilterError::BlockStorage {
            needed: nb,
            given: statuses,
        });
    }
    Ok(())
}

impl<R: Real, M: DynamicsModel<R>> Iekf<'_, R, M> {
    /// Copies the filter's storage into `scalars` (exactly [`FilterDims::buffer_len`]) and
    /// `statuses` (exactly [`FilterDims::block_count`]) and returns the rest of its state:
    /// with [`Iekf::restore`] the filter restarts here. Other lengths are a
    /// [`FilterError::Storage`] / [`FilterError::BlockStorage`].
    pub fn save(
        &self,
        scalars: &mut [R],
        statuses: &mut [BlockStatus],
    ) -> Result<FilterResume<R>, FilterError> {
        check_copy_len(&self.dims, scalars.len(), statuses.len())?;
        let mut rest = scalars;
        for s in self.b.slices() {
            let (head, tail) = core::mem::take(&mut rest).split_at_mut(s.len());
            head.copy_from_slice(s);
            rest = tail;
        }
        statuses.copy_from_slice(self.b.status);
        Ok(FilterResume {
            cfg: self.cfg,
            t_prev: self.t_prev,
            counters: self.counters,
            last: self.last,
            blind: self.blind,
            lost: self.lost,
            reacquire_left: self.reacquire_left,
            reject_ema: self.reject_ema,
            diverged: self.diverged,
        })
    }

    /// Puts back a copy [`Iekf::save`] made of a filter with the same dimensions (lengths
    /// as there, else the same errors): the next steps are then those the saved filter
    /// would have taken.
    pub fn restore(
        &mut self,
        scalars: &[R],
        statuses: &[BlockStatus],
        resume: &FilterResume<R>,
    ) -> Result<(), FilterError> {
        check_copy_len(&self.dims, scalars.len(), statuses.len())?;
        let mut rest = scalars;
        for s in self.b.slices_mut() {
            let (head, tail) = rest.split_at(s.len());
            s.copy_from_slice(head);
            rest = tail;
        }
        self.b.status.copy_from_slice(statuses);
        let r = *resume;
        self.cfg = r.cfg;
        self.t_prev = r.t_prev;
        self.counters = r.counters;
        self.last = r.last;
        self.blind = r.blind;
        self.lost = r.lost;
        self.reacquire_left = r.reacquire_left;
        self.reject_ema = r.reject_ema;
        self.diverged = r.diverged;
        Ok(())
    }
}

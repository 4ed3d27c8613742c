//! The update: Gauss-Newton iterations in information form on
//! `J(x) = |x - xbar|^2_{Pbar^-1} + sum_b |y_b - h_b(x)|^2_{R_b^-1}`, with a backtracking
//! line search, over the blocks that are present, usable and pass the gate.

use super::blocks::Block;
use super::jacobian::block_columns;
use super::{health, BlockStatus, FilterDims, Iekf, Measurements, StepDiagnostics, XSel};
use crate::dynamics::DynamicsModel;
use crate::linalg::{factor_equilibrated, inverse_equilibrated, mirror_upper, solve_equilibrated};
use crate::scalar::Real;

impl<R: Real, M: DynamicsModel<R>> Iekf<'_, R, M> {
    /// The update of one step with the measurements `meas`.
    pub(super) fn update(&mut self, meas: &Measurements<'_, R>, diag: &mut StepDiagnostics<R>) {
        if self.lost && self.has_motion_reading(meas) {
            self.inflate_lost_motion(self.blind + diag.dt.to_f64());
        }
        self.b.xbar.copy_from_slice(self.b.x);
        self.b.pbar.copy_from_slice(self.b.p);
        if !self.invert_prior(diag) {
            // unusable prior: reset the covariance to the initial one, keep the state
            diag.health |= health::UPDATE_FAILED;
            self.reset_covariance();
            return;
        }
        if !self.select_blocks(meas, diag) {
            return;
        }
        let (it, cost) = self.iterate(meas, diag);
        diag.iterations = it as u8;
        diag.cost_after = cost;
        diag.blocks_used = self.b.status[..self.dims.block_count()]
            .iter()
            .filter(|s| **s == BlockStatus::Used)
            .count() as u16;
        if diag.health & health::UPDATE_FAILED != 0 || it == 0 {
            self.restore_prior();
            return;
        }
        self.posterior_covariance(diag);
        self.fold_registration();
    }

    /// `pinv = Pbar^-1`, boosting the diagonal of `Pbar` until it factors (flagged). False
    /// when it does not factor even so.
    fn invert_prior(&mut self, diag: &mut StepDiagnostics<R>) -> bool {
        let nx = self.dims.state_len();
        for attempt in 0..4 {
            self.b.lam_f.copy_from_slice(self.b.pbar);
            if attempt > 0 {
                diag.health |= health::PRIOR_REPAIRED;
                let boost = R::from_f64(libm::pow(10.0, attempt as f64 * 3.0 - 12.0));
                for i in 0..nx {
                    let v = self.b.pbar[i * nx + i].abs();
                    let fl = self.cfg.variance_floor;
                    self.b.pbar[i * nx + i] =
                        (if v > fl { v } else { fl }) * (R::from_f64(1.0) + boost);
                }
                self.b.lam_f.copy_from_slice(self.b.pbar);
            }
            if factor_equilibrated(self.b.lam_f, nx, self.b.scale).is_ok() {
                inverse_equilibrated(self.b.lam_f, nx, self.b.scale, self.b.pinv, self.b.colx);
                return true;
            }
        }
        false
    }

    /// Whether any motion block (IMU, marker, encoder) has a usable reading.
    fn has_motion_reading(&self, meas: &Measurements<'_, R>) -> bool {
        let mut ym = [R::from_f64(0.0); 3];
        self.dims
            .blocks()
            .any(|blk| blk.is_gated() && blk.reading(&self.cfg, meas, &mut ym) == Some(true))
    }

    /// Marks every block absent, skipped (counted) or used; clears its NIS and determinant.
    /// True when any block is used.
    fn select_blocks(&mut self, meas: &Measurements<'_, R>, diag: &mut StepDiagnostics<R>) -> bool {
        let dims = self.dims;
        let mut ym = [R::from_f64(0.0); 3];
        let mut any = false;
        for blk in dims.blocks() {
            let id = blk.id;
            self.b.nis[id] = R::from_f64(0.0);
            self.b.s_det[id] = R::from_f64(f64::NAN);
            self.b.status[id] = match blk.reading(&self.cfg, meas, &mut ym) {
                None => BlockStatus::Absent,
                Some(false) => {
                    diag.blocks_skipped += 1;
                    BlockStatus::Skipped
                }
                Some(true) if self.reading_stuck(&blk, &ym) => {
                    diag.blocks_skipped += 1;
                    diag.blocks_stuck += 1;
                    diag.health |= health::SENSOR_STUCK;
                    BlockStatus::Stuck
                }
                Some(true) => {
                    any = true;
                    BlockStatus::Used
                }
            };
        }
        any
    }

    /// The Gauss-Newton iterations from the prior; returns the iterations taken and the cost
    /// at the last accepted iterate, which is left in `x`.
    fn iterate(&mut self, meas: &Measurements<'_, R>, diag: &mut StepDiagnostics<R>) -> (usize, R) {
        let mut xi_is_x = true; // the current iterate lives in x (true) or xtrial (false)
        let mut cost_i = R::from_f64(0.0);
        let max_it = if self.reacquiring() {
            self.cfg
                .max_iterations
                .max(self.cfg.monitor.reacquire_iterations)
        } else {
            self.cfg.max_iterations
        }
        .max(1);
        let mut it = 0;
        while it < max_it {
            // linearize at the current iterate
            // one call site: the model's derivatives are large straight-line code (flash)
            let at = if xi_is_x { XSel::X } else { XSel::Trial };
            let lin = self.derivatives_with(at, true);
            if lin.is_err() || self.b.y.iter().any(|v| !v.is_finite()) {
                diag.health |= health::DYNAMICS_FAILED;
                break;
            }
            if !xi_is_x {
                self.b.x.copy_from_slice(self.b.xtrial);
                xi_is_x = true;
            }
            // information matrix and gradient: lam = Pinv + sum H^T W H,
            // grad = sum H^T W r - Pinv (x_i - xbar)
            self.b.lam.copy_from_slice(self.b.pinv);
            let prior_cost = self.prior_cost(XSel::X, true);
            let meas_cost = self.add_measurements(meas, it == 0, diag);
            mirror_upper(self.b.lam, self.dims.state_len());
            if self.reacquiring() {
                self.pin_optional_states();
            }
            cost_i = prior_cost + meas_cost;
            if it == 0 {
                diag.cost_before = cost_i;
            }
            if !self.solve_step() {
                diag.health |= health::UPDATE_FAILED;
                break;
            }
            it += 1;
            let Some((cost, alpha)) = self.line_search(meas, cost_i) else {
                diag.health |= health::LINE_SEARCH_STALLED;
                break;
            };
            cost_i = cost;
            let dn = self.step_information_norm(alpha);
            xi_is_x = false;
            if dn < self.cfg.convergence {
                break;
            }
        }
        if !xi_is_x {
            self.b.x.copy_from_slice(self.b.xtrial);
        }
        (it, cost_i)
    }

    /// `(x - xbar)^T Pinv (x - xbar)` at `x` or `xtrial` (the difference left in `tmpx`);
    /// with `gradient`, `grad = -Pinv (x - xbar)` too.
    fn prior_cost(&mut self, at: XSel, gradient: bool) -> R {
        let nx = self.dims.state_len();
        let b = &mut self.b;
        let xs: &[R] = match at {
            XSel::X => b.x,
            XSel::Trial => b.xtrial,
        };
        for i in 0..nx {
            b.tmpx[i] = xs[i] - b.xbar[i];
        }
        let mut cost = R::from_f64(0.0);
        for i in 0..nx {
            let mut s = R::from_f64(0.0);
            for (p, t) in b.pinv[i * nx..(i + 1) * nx].iter().zip(b.tmpx.iter()) {
                s += *p * *t;
            }
            if gradient {
                b.grad[i] = -s;
            }
            cost += s * b.tmpx[i];
        }
        cost
    }

    /// Adds every used block to the information matrix and the gradient at the
    /// linearization in the derivative buffers; on the `first` iteration it computes the
    /// blocks' NIS (when needed), applies the gate (rejected blocks are marked and counted)
    /// and the adaptive noise. Returns the blocks' cost.
    fn add_measurements(
        &mut self,
        meas: &Measurements<'_, R>,
        first: bool,
        diag: &mut StepDiagnostics<R>,
    ) -> R {
        let dims = self.dims;
        let zero = R::from_f64(0.0);
        let mut ym = [zero; 3];
        let mut meas_cost = zero;
        for id in 0..dims.block_count() {
            let Some(blk) = self.used_block(&dims, id) else {
                continue;
            };
            let _ = blk.reading(&self.cfg, meas, &mut ym);
            let mut yp = [zero; 3];
            blk.predict(&self.dims, self.b.reg, self.b.x, self.b.y, &mut yp);
            let sz = blk.size;
            self.block_jacobian(&blk);
            let cols = block_columns(self.b.hb, dims.state_len(), 3 * dims.dof, sz);
            let w = blk.weight(&self.cfg, self.b.noise_imu);
            for r in 0..sz {
                self.b.rb[r] = ym[r] - yp[r];
            }
            if first {
                self.watch_prediction(&blk, &yp, w);
            }
            if first && self.screen_block(&blk, w, cols) {
                self.b.status[blk.id] = BlockStatus::Rejected;
                diag.blocks_rejected += 1;
                diag.health |= health::BLOCK_REJECTED;
                continue;
            }
            for r in 0..sz {
                meas_cost += self.b.rb[r] * self.b.rb[r] * w;
            }
            self.accumulate_block(sz, w, cols);
        }
        meas_cost
    }

    /// The first iteration's look at a block (residual in `rb`, Jacobian in `hb`, weight
    /// `w`): its NIS and determinant when a diagnostic, the gate or the adaptive noise needs
    /// them (else NIS NaN), the gate's decision (true = reject) and the adaptive noise.
    fn screen_block(&mut self, blk: &Block, w: R, cols: super::jacobian::BlockColumns) -> bool {
        let zero = R::from_f64(0.0);
        let adaptive = self.cfg.adaptive_noise > zero;
        if !(self.cfg.block_nis || adaptive || blk.gate_threshold(&self.cfg) > zero) {
            self.b.nis[blk.id] = R::from_f64(f64::NAN);
            return false;
        }
        let inn = self.innovation(blk.size, w, cols);
        self.b.nis[blk.id] = inn.nis;
        self.b.s_det[blk.id] = inn.det;
        let reject = self.gate_rejects(blk, inn.nis);
        if !reject && adaptive && blk.is_imu() && inn.nis.is_finite() {
            self.adapt_imu_noise(blk.id, blk.size, w, &inn);
        }
        reject
    }

    /// Block `id` if it is used in this step (the status is checked before the layout is
    /// computed: most passes skip many blocks).
    fn used_block(&self, dims: &FilterDims, id: usize) -> Option<Block> {
        if self.b.status[id] != BlockStatus::Used {
            return None;
        }
        dims.block(id)
    }

    /// Re-acquiring a lost motion, only the motion states move: the biases and registrations
    /// are not lost by a blackout, and with the angles free they would absorb pose errors
    /// (and keep them, folded into the registrations). Their rows and columns of `lam` become
    /// the identity and their gradient zero, so the step solves the motion states' system.
    fn pin_optional_states(&mut self) {
        let nx = self.dims.state_len();
        let m = 3 * self.dims.dof;
        let zero = R::from_f64(0.0);
        for i in m..nx {
            for c in 0..nx {
                self.b.lam[i * nx + c] = zero;
                self.b.lam[c * nx + i] = zero;
            }
            self.b.lam[i * nx + i] = R::from_f64(1.0);
            self.b.grad[i] = zero;
        }
    }

    /// Solves `lam step = grad` (the factor left in `lam_f`); false when `lam` does not
    /// factor.
    fn solve_step(&mut self) -> bool {
        let nx = self.dims.state_len();
        self.b.lam_f.copy_from_slice(self.b.lam);
        if factor_equilibrated(self.b.lam_f, nx, self.b.scale).is_err() {
            return false;
        }
        self.b.step.copy_from_slice(self.b.grad);
        solve_equilibrated(self.b.lam_f, nx, self.b.scale, self.b.step);
        true
    }

    /// Step length: `xtrial = x + alpha step`, halving `alpha` (at most four tries) until
    /// the cost does not exceed `cost`. Returns the new cost and `alpha`, or `None` when no
    /// try decreased it.
    fn line_search(&mut self, meas: &Measurements<'_, R>, cost: R) -> Option<(R, R)> {
        let nx = self.dims.state_len();
        let mut alpha = R::from_f64(1.0);
        for _ in 0..4 {
            for i in 0..nx {
                self.b.xtrial[i] = self.b.x[i] + alpha * self.b.step[i];
            }
            if let Some(c) = self.cost_at_trial(meas) {
                if c <= cost {
                    return Some((c, alpha));
                }
            }
            alpha *= R::from_f64(0.5);
        }
        None
    }

    /// The squared information norm of the step taken, `alpha^2 step^T lam step` (the
    /// convergence test).
    fn step_information_norm(&self, alpha: R) -> R {
        let nx = self.dims.state_len();
        let mut dn = R::from_f64(0.0);
        for i in 0..nx {
            let mut s = R::from_f64(0.0);
            for (l, d) in self.b.lam[i * nx..(i + 1) * nx]
                .iter()
                .zip(self.b.step.iter())
            {
                s += *l * *d;
            }
            dn += s * self.b.step[i] * alpha * alpha;
        }
        dn
    }

    /// Cheap evaluation of the cost at `xtrial` (forward dynamics + sensors, no
    /// derivatives) over the used blocks.
    fn cost_at_trial(&mut self, meas: &Measurements<'_, R>) -> Option<R> {
        let n = self.dims.dof;
        {
            let b = &mut self.b;
            let xs = &b.xtrial;
            if self
                .model
                .forward_dynamics(&xs[..n], &xs[n..2 * n], &xs[2 * n..3 * n], b.qdd_eval)
                .is_err()
            {
                return None;
            }
            if self
                .model
                .sensors(&xs[..n], &xs[n..2 * n], b.qdd_eval, b.y_eval)
                .is_err()
            {
                return None;
            }
        }
        let mut cost = self.prior_cost(XSel::Trial, false);
        let dims = self.dims;
        let mut ym = [R::from_f64(0.0); 3];
        let mut yp = [R::from_f64(0.0); 3];
        for id in 0..dims.block_count() {
            let Some(blk) = self.used_block(&dims, id) else {
                continue;
            };
            let _ = blk.reading(&self.cfg, meas, &mut ym);
            blk.predict(&dims, self.b.reg, self.b.xtrial, self.b.y_eval, &mut yp);
            let w = blk.weight(&self.cfg, self.b.noise_imu);
            for r in 0..blk.size {
                let e = ym[r] - yp[r];
                cost += e * e * w;
            }
        }
        if cost.is_finite() {
            Some(cost)
        } else {
            None
        }
    }

    /// Back to the prior (the update failed or made no iteration).
    fn restore_prior(&mut self) {
        self.b.x.copy_from_slice(self.b.xbar);
        self.b.p.copy_from_slice(self.b.pbar);
    }

    /// The posterior covariance, the inverse of the last information matrix (factor in
    /// `lam_f`), with the variance floor; a non-finite state or covariance restores the
    /// prior (flagged).
    fn posterior_covariance(&mut self, diag: &mut StepDiagnostics<R>) {
        let nx = self.dims.state_len();
        inverse_equilibrated(self.b.lam_f, nx, self.b.scale, self.b.p, self.b.colx);
        if self.reacquiring() {
            // the pinned states keep their prior covariance, uncorrelated with the motion
            let m = 3 * self.dims.dof;
            for i in 0..nx {
                for j in m..nx {
                    let v = if i >= m {
                        self.b.pbar[i * nx + j]
                    } else {
                        R::from_f64(0.0)
                    };
                    self.b.p[i * nx + j] = v;
                    self.b.p[j * nx + i] = v;
                }
            }
        }
        let fl = self.cfg.variance_floor;
        let mut finite = true;
        for i in 0..nx {
            if self.b.p[i * nx + i] < fl {
                self.b.p[i * nx + i] = fl;
            }
            if !self.b.x[i].is_finite() {
                finite = false;
            }
        }
        if !finite || self.b.p.iter().any(|v| !v.is_finite()) {
            diag.health |= health::STATE_RESTORED;
            self.restore_prior();
        }
    }
}

//! The Jacobian rows of a measurement block and their accumulation into the information
//! matrix (only the columns a block can touch).

use super::blocks::{Block, BlockKind};
use super::sensor_frame::{registration_total, rotated};
use super::Iekf;
use crate::dynamics::DynamicsModel;
use crate::scalar::Real;
use crate::spatial::Vec3;

impl<R: Real, M: DynamicsModel<R>> Iekf<'_, R, M> {
    /// Kind and sensor/joint index of block `b` (see [`FilterDims::block`]; a block beyond
    /// the count reads as zero torque of joint `b - block_count + dof`, as it always did).
    pub fn block_info(&self, b: usize) -> (BlockKind, usize) {
        match self.dims.block(b) {
            Some(blk) => (blk.kind, blk.index),
            None => {
                let d = self.dims;
                (BlockKind::ZeroTorque, b - 2 * d.imus - d.markers - d.dof)
            }
        }
    }

    /// Jacobian rows of block `blk` at the linearization in the derivative buffers (state
    /// `x`), written into `hb` (`size x nx`, the unused rows zero).
    pub(super) fn block_jacobian(&mut self, blk: &Block) {
        let d = self.dims;
        let n = d.dof;
        let nx = d.state_len();
        let b = &mut self.b;
        let xs: &[R] = b.x;
        b.hb.fill(R::from_f64(0.0));
        let off = blk.offset;
        match blk.kind {
            BlockKind::Encoder | BlockKind::ZeroTorque => {
                b.hb[off] = R::from_f64(1.0);
                return;
            }
            BlockKind::Gyro | BlockKind::Acc | BlockKind::Marker => {}
        }
        // model rows
        for r in 0..3 {
            for c in 0..n {
                b.hb[r * nx + c] = b.dy_dq[(off + r) * n + c];
                b.hb[r * nx + n + c] = b.dy_dqd[(off + r) * n + c];
                b.hb[r * nx + 2 * n + c] = b.dy_dtau[(off + r) * n + c];
            }
        }
        if !blk.is_imu() {
            return;
        }
        let k = blk.index;
        // rotate the model rows into the registered sensor frame: rows' = G^T rows
        let g = registration_total(b.reg, k, xs, &d);
        for c in 0..3 * n {
            let col = [b.hb[c], b.hb[nx + c], b.hb[2 * nx + c]];
            for r in 0..3 {
                b.hb[r * nx + c] = g.0[0][r] * col[0] + g.0[1][r] * col[1] + g.0[2][r] * col[2];
            }
        }
        if let Some(bo) = d.imu_bias_offset(k, blk.kind == BlockKind::Acc) {
            for r in 0..3 {
                b.hb[r * nx + bo + r] = R::from_f64(1.0);
            }
        }
        if d.imu_rotation {
            // h = Exp(d)^T C^T y  ->  dh/dd ~ [h]x (first order about the current d)
            let v = Vec3([b.y[off], b.y[off + 1], b.y[off + 2]]);
            let hv = rotated(b.reg, k, xs, &d, &v).0;
            let ro = d.rotation_offset() + 3 * k;
            // [h]x
            b.hb[ro + 1] = -hv[2];
            b.hb[ro + 2] = hv[1];
            b.hb[nx + ro] = hv[2];
            b.hb[nx + ro + 2] = -hv[0];
            b.hb[2 * nx + ro] = -hv[1];
            b.hb[2 * nx + ro + 1] = hv[0];
        }
    }

    /// Adds block `hb` (rows `sz`, weight `w`, residual `rb`, columns from [`block_columns`])
    /// to the information matrix (upper triangle) and the gradient. The rows are dense over
    /// `(q, qd, tau)` and have a few entries among the optional states (a bias, a rotation),
    /// so the work is the dense `3n x 3n` part plus those columns, not `nx^2` per row.
    #[inline(never)]
    pub(super) fn accumulate_block(&mut self, sz: usize, w: R, (d3, ex, nex): BlockColumns) {
        let nx = self.dims.state_len();
        let zero = R::from_f64(0.0);
        let b = &mut self.b;
        for r in sz..3 {
            b.rb[r] = zero; // the unused rows of hb are zero: keep 0 * residual finite
        }
        let (h0, rest) = b.hb.split_at(nx);
        let (h1, h2) = rest.split_at(nx);
        let (r0, r1, r2) = (b.rb[0], b.rb[1], b.rb[2]);
        let cols = (0..d3).chain(ex[..nex].iter().copied());
        for (pos, i) in cols.enumerate() {
            let (a0, a1, a2) = (w * h0[i], w * h1[i], w * h2[i]);
            if a0 == zero && a1 == zero && a2 == zero {
                continue;
            }
            b.grad[i] += a0 * r0 + a1 * r1 + a2 * r2;
            let lam_row = &mut b.lam[i * nx..(i + 1) * nx];
            if i < d3 {
                for (((lv, x0), x1), x2) in lam_row[i..d3]
                    .iter_mut()
                    .zip(&h0[i..d3])
                    .zip(&h1[i..d3])
                    .zip(&h2[i..d3])
                {
                    *lv += a0 * *x0 + a1 * *x1 + a2 * *x2;
                }
            }
            let first_ex = pos.saturating_sub(d3);
            for &e in &ex[first_ex..nex] {
                lam_row[e] += a0 * h0[e] + a1 * h1[e] + a2 * h2[e];
            }
        }
    }
}

/// The columns that block rows `hb[..sz]` can touch: `(d, ex, nex)` = a dense range `0..d`
/// (the `d3 = 3n` columns of `(q, qd, tau)`) plus the sorted optional-state columns
/// `ex[..nex]` that any row touches (a bias, a rotation: at most 6). With more than 9 such
/// columns (a layout this filter does not have yet) everything is treated as dense:
/// `(nx, _, 0)`.
pub(super) fn block_columns<R: Real>(hb: &[R], nx: usize, d3: usize, sz: usize) -> BlockColumns {
    let zero = R::from_f64(0.0);
    let mut ex = [0usize; 9];
    let mut nex = 0;
    for c in d3..nx {
        if (0..sz).any(|r| hb[r * nx + c] != zero) {
            if nex == ex.len() {
                return (nx, ex, 0);
            }
            ex[nex] = c;
            nex += 1;
        }
    }
    (d3, ex, nex)
}

/// `(dense end, extra columns, count of extra columns)` of a block: see [`block_columns`].
pub(super) type BlockColumns = (usize, [usize; 9], usize);

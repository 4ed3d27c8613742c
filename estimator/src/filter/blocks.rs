//! The measurement blocks: their layout (one table, [`FilterDims::block`]), and per kind
//! the reading, its usability, the prediction, the noise and the Jacobian rows.
//!
//! Block order: gyroscope and accelerometer of IMU 0, of IMU 1, ..., then the markers, the
//! joint encoders and the zero-torque pseudo-measurements (one per joint).

use super::{FilterConfig, FilterDims, Iekf};
use crate::dynamics::DynamicsModel;
use crate::scalar::Real;
use crate::spatial::Vec3;

/// The measurements of one sample. An empty slice means the sensor type is absent;
/// a NaN anywhere in a block means that block is missing.
#[derive(Clone, Copy, Debug)]
pub struct Measurements<'a, R> {
    /// Gyroscope readings per IMU (sensor frame, rad/s): empty or one per IMU.
    pub gyro: &'a [[R; 3]],
    /// Accelerometer readings per IMU (sensor frame, m/s^2): empty or one per IMU.
    pub acc: &'a [[R; 3]],
    /// Marker positions (world frame, m): empty or one per marker.
    pub markers: &'a [[R; 3]],
    /// Joint encoder readings: empty or one per joint.
    pub encoders: &'a [R],
    /// Joints on which to apply the zero-torque pseudo-measurement: empty or one per joint.
    pub zero_torque: &'a [bool],
}

impl<R> Measurements<'_, R> {
    /// No measurements at all (prediction only).
    pub fn none() -> Self {
        Measurements {
            gyro: &[],
            acc: &[],
            markers: &[],
            encoders: &[],
            zero_torque: &[],
        }
    }
}

/// Kind of a measurement block.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BlockKind {
    /// Gyroscope of an IMU.
    Gyro,
    /// Accelerometer of an IMU.
    Acc,
    /// Marker position.
    Marker,
    /// Joint encoder.
    Encoder,
    /// Zero-torque pseudo-measurement.
    ZeroTorque,
}

/// Where one measurement block sits in the layout ([`FilterDims::block`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Block {
    /// Position of the block in the block order (`0..block_count`).
    pub id: usize,
    /// What the block measures.
    pub kind: BlockKind,
    /// Which sensor or joint: IMU, marker or joint index.
    pub index: usize,
    /// Where the prediction is read: the block's first row in the model's sensor vector
    /// (gyroscope, accelerometer, marker), or the state it measures (encoder: `q_j`, zero
    /// torque: `tau_j`).
    pub offset: usize,
    /// Number of rows (3, or 1 for encoder and zero torque).
    pub size: usize,
}

impl FilterDims {
    /// Layout of block `b`, or `None` beyond [`FilterDims::block_count`]. The one place
    /// that knows the block order.
    pub const fn block(&self, b: usize) -> Option<Block> {
        let (imu_blocks, n) = (2 * self.imus, self.dof);
        let (kind, index, offset, size) = if b < imu_blocks {
            let (k, acc) = (b / 2, b % 2 == 1);
            let kind = if acc { BlockKind::Acc } else { BlockKind::Gyro };
            (kind, k, 6 * k + 3 * (acc as usize), 3)
        } else if b < imu_blocks + self.markers {
            let m = b - imu_blocks;
            (BlockKind::Marker, m, 6 * self.imus + 3 * m, 3)
        } else if b < imu_blocks + self.markers + n {
            let j = b - imu_blocks - self.markers;
            (BlockKind::Encoder, j, j, 1)
        } else if b < self.block_count() {
            let j = b - imu_blocks - self.markers - n;
            (BlockKind::ZeroTorque, j, 2 * n + j, 1)
        } else {
            return None;
        };
        Some(Block {
            id: b,
            kind,
            index,
            offset,
            size,
        })
    }

    /// Every block, in block order.
    pub fn blocks(&self) -> impl Iterator<Item = Block> + '_ {
        (0..self.block_count()).filter_map(|b| self.block(b))
    }
}

impl Block {
    /// Whether this is a gyroscope or accelerometer block (adaptive noise, per-IMU noise).
    pub const fn is_imu(&self) -> bool {
        matches!(self.kind, BlockKind::Gyro | BlockKind::Acc)
    }

    /// Whether the chi-square gate may reject the block (the zero-torque pseudo-measurement
    /// is a modelling choice, never an outlier).
    pub const fn is_gated(&self) -> bool {
        !matches!(self.kind, BlockKind::ZeroTorque)
    }

    /// The chi-square gate for a block of this size (`<= 0`: off).
    pub fn gate_threshold<R: Real>(&self, cfg: &FilterConfig<R>) -> R {
        if self.size == 3 {
            cfg.gate_chi2_3
        } else {
            cfg.gate_chi2_1
        }
    }

    /// The block's reading into `out`: `None` if the sensor type or this pseudo-measurement
    /// is absent this sample, else whether the reading is usable (finite, not saturated).
    pub fn reading<R: Real>(
        &self,
        cfg: &FilterConfig<R>,
        meas: &Measurements<'_, R>,
        out: &mut [R; 3],
    ) -> Option<bool> {
        let i = self.index;
        match self.kind {
            BlockKind::Gyro | BlockKind::Acc => {
                let (src, range) = if self.kind == BlockKind::Gyro {
                    (meas.gyro, cfg.gyro_range)
                } else {
                    (meas.acc, cfg.acc_range)
                };
                *out = *src.get(i)?;
                Some(reading_usable(out, range))
            }
            BlockKind::Marker => {
                *out = *meas.markers.get(i)?;
                Some(reading_usable(out, R::from_f64(0.0)))
            }
            BlockKind::Encoder => {
                out[0] = *meas.encoders.get(i)?;
                Some(out[0].is_finite())
            }
            BlockKind::ZeroTorque => {
                if !meas.zero_torque.get(i).copied().unwrap_or(false) {
                    return None;
                }
                out[0] = R::from_f64(0.0);
                Some(true)
            }
        }
    }

    /// Predicted value of the block at the state `xs` given the model's sensor vector `y`
    /// there and the registrations `reg`, into `out[..size]`.
    pub(super) fn predict<R: Real>(
        &self,
        dims: &FilterDims,
        reg: &[R],
        xs: &[R],
        y: &[R],
        out: &mut [R],
    ) {
        let off = self.offset;
        match self.kind {
            BlockKind::Gyro | BlockKind::Acc => {
                let k = self.index;
                let v = Vec3([y[off], y[off + 1], y[off + 2]]);
                let mut v = super::registration::rotated(reg, k, xs, dims, &v).0;
                if let Some(bo) = dims.imu_bias_offset(k, self.kind == BlockKind::Acc) {
                    for i in 0..3 {
                        v[i] += xs[bo + i];
                    }
                }
                out[..3].copy_from_slice(&v);
            }
            BlockKind::Marker => out[..3].copy_from_slice(&y[off..off + 3]),
            BlockKind::Encoder | BlockKind::ZeroTorque => out[0] = xs[off],
        }
    }

    /// The block's noise weight `1 / std^2` (`imu_noise`: the current per-IMU-block std).
    pub(super) fn weight<R: Real>(&self, cfg: &FilterConfig<R>, imu_noise: &[R]) -> R {
        let s = match self.kind {
            BlockKind::Gyro | BlockKind::Acc => imu_noise[self.id],
            BlockKind::Marker => cfg.marker_std,
            BlockKind::Encoder => cfg.encoder_std,
            BlockKind::ZeroTorque => cfg.zero_torque_std,
        };
        R::from_f64(1.0) / (s * s)
    }
}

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
        let g = super::registration::registration_total(b.reg, k, xs, &d);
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
            let hv = super::registration::rotated(b.reg, k, xs, &d, &v).0;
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

/// Whether a sensor reading is usable: every component finite and, with a full-scale `range`
/// above zero, below it in magnitude (a reading at full scale is saturated).
pub fn reading_usable<R: Real>(v: &[R], range: R) -> bool {
    v.iter()
        .all(|x| x.is_finite() && (range <= R::from_f64(0.0) || x.abs() < range))
}

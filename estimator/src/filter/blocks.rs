//! The measurement blocks: their layout (one table, [`FilterDims::block`]), and per kind
//! the reading, its usability, the prediction and the noise (the Jacobian rows are in
//! `jacobian`).
//!
//! Block order: gyroscope and accelerometer of IMU 0, of IMU 1, ..., then the markers, the
//! joint encoders and the zero-torque pseudo-measurements (one per joint).

use super::sensor_frame::rotated;
use super::{FilterConfig, FilterDims};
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
                let mut v = rotated(reg, k, xs, dims, &v).0;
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

/// Whether a sensor reading is usable: every component finite and, with a full-scale `range`
/// above zero, below it in magnitude (a reading at full scale is saturated).
pub fn reading_usable<R: Real>(v: &[R], range: R) -> bool {
    v.iter()
        .all(|x| x.is_finite() && (range <= R::from_f64(0.0) || x.abs() < range))
}

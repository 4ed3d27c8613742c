//! The chi-square gate: the innovation covariance of a block at the prior, its normalized
//! innovation squared (NIS) and determinant, and the decision to reject the block.

use super::blocks::Block;
use super::jacobian::BlockColumns;
use super::Iekf;
use crate::dynamics::DynamicsModel;
use crate::linalg::{axpy, cholesky_in_place, cholesky_solve, dot};
use crate::scalar::Real;

/// A block's innovation at the prior and its statistics.
pub(super) struct Innovation<R> {
    /// `S = H Pbar H^T + R`, the first `size` rows and columns.
    pub(super) s: [[R; 3]; 3],
    /// The residual `y - h(xbar)`, the first `size` entries (the rest zero).
    pub(super) r: [R; 3],
    /// `r^T S^-1 r` (infinite when `S` does not factor).
    pub(super) nis: R,
    /// `det S` (infinite when `S` does not factor).
    pub(super) det: R,
}

impl<R: Real, M: DynamicsModel<R>> Iekf<'_, R, M> {
    /// The innovation statistics of the block whose Jacobian rows are in `hb` and residual
    /// in `rb` (`sz` rows, noise weight `w`), at the prior covariance, over the block's
    /// columns only (see `block_columns`).
    pub(super) fn innovation(
        &mut self,
        sz: usize,
        w: R,
        (d3, ex, nex): BlockColumns,
    ) -> Innovation<R> {
        let nx = self.dims.state_len();
        let zero = R::from_f64(0.0);
        let b = &mut self.b;
        let mut s = [[zero; 3]; 3];
        for r in 0..sz {
            let h = &b.hb[r * nx..(r + 1) * nx];
            let u = &mut b.colx[..nx];
            u.fill(zero);
            for i in (0..d3).chain(ex[..nex].iter().copied()) {
                let hi = h[i];
                if hi == zero {
                    continue;
                }
                let prow = &b.pbar[i * nx..(i + 1) * nx];
                axpy(&mut u[..d3], hi, &prow[..d3]);
                for &e in &ex[..nex] {
                    u[e] += hi * prow[e];
                }
            }
            for (c, srow) in s.iter_mut().enumerate().take(sz) {
                let hc = &b.hb[c * nx..(c + 1) * nx];
                let mut v = dot(&hc[..d3], &u[..d3]);
                for &e in &ex[..nex] {
                    v += hc[e] * u[e];
                }
                srow[r] = v;
            }
            s[r][r] += R::from_f64(1.0) / w;
        }
        let mut sm = [zero; 9];
        for i in 0..sz {
            for j in 0..sz {
                sm[i * sz + j] = s[i][j];
            }
        }
        let mut rr = [zero; 3];
        rr[..sz].copy_from_slice(&b.rb[..sz]);
        let (nis, det) = if cholesky_in_place(&mut sm[..sz * sz], sz).is_ok() {
            let mut v = rr;
            cholesky_solve(&sm[..sz * sz], sz, &mut v[..sz]);
            let mut q = zero;
            let mut det = R::from_f64(1.0);
            for i in 0..sz {
                q += v[i] * rr[i];
                det *= sm[i * sz + i] * sm[i * sz + i];
            }
            (q, det)
        } else {
            (R::from_f64(f64::INFINITY), R::from_f64(f64::INFINITY))
        };
        Innovation { s, r: rr, nis, det }
    }

    /// Whether the gate rejects block `blk` with normalized innovation squared `nis` (a NaN
    /// NIS fails the gate): above the chi-square gate and above `monitor.gate_ratio` times
    /// the block's windowed NIS of the used steps. The second bound keeps a block whose
    /// innovations are heavier-tailed than its noise says (model mismatch in fast motion)
    /// from being starved of its most informative samples; a filter whose noise is set well
    /// above the sensors' (small NIS) keeps the chi-square gate.
    pub(super) fn gate_rejects(&self, blk: &Block, nis: R) -> bool {
        let zero = R::from_f64(0.0);
        let mut thr = blk.gate_threshold(&self.cfg);
        // re-acquiring a lost motion, every reading is far from the held state
        if !blk.is_gated() || thr <= zero || self.reacquiring() {
            return false;
        }
        let ema = self.b.nis_ema[blk.id];
        let ratio = self.cfg.monitor.gate_ratio;
        if ratio > zero && ema.is_finite() && ratio * ema > thr {
            thr = ratio * ema;
        }
        !(nis <= thr)
    }
}

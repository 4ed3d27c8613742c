//! Per-IMU noise: the configured or set standard deviations, and the adaptive
//! (covariance-matching) estimate that `FilterConfig::adaptive_noise` turns on.

use super::gate::Innovation;
use super::Iekf;
use crate::dynamics::DynamicsModel;
use crate::scalar::Real;

impl<R: Real, M: DynamicsModel<R>> Iekf<'_, R, M> {
    /// Sets the noise of one IMU (rad/s, m/s^2), overriding the configured defaults.
    pub fn set_imu_noise(&mut self, imu: usize, gyro_std: R, acc_std: R) {
        if imu < self.dims.imus {
            self.b.noise_imu[2 * imu] = gyro_std;
            self.b.noise_imu[2 * imu + 1] = acc_std;
            self.b.noise_floor[2 * imu] = gyro_std;
            self.b.noise_floor[2 * imu + 1] = acc_std;
        }
    }

    /// The current noise std of IMU block `blk` (gyro `2k`, acc `2k + 1`), which adaptive
    /// noise changes over time.
    pub fn imu_noise(&self, blk: usize) -> R {
        if blk < 2 * self.dims.imus {
            self.b.noise_imu[blk]
        } else {
            R::from_f64(0.0)
        }
    }

    /// One covariance-matching update of IMU block `blk`'s noise variance from its prior
    /// innovation `inn` (block size `sz`, noise weight `w` in this step):
    /// `s2 = (1 - a) s2 + a max(floor^2, (|r|^2 - tr(H Pbar H^T)) / sz)`, kept between the
    /// set noise (the floor) and 100 times it. The new noise applies from the line search on.
    pub(super) fn adapt_imu_noise(&mut self, blk: usize, sz: usize, w: R, inn: &Innovation<R>) {
        let alpha = self.cfg.adaptive_noise;
        let zero = R::from_f64(0.0);
        let r_var = R::from_f64(1.0) / w;
        let mut tr_hph = zero;
        let mut r2 = zero;
        for i in 0..sz {
            tr_hph += inn.s[i][i] - r_var;
            r2 += inn.r[i] * inn.r[i];
        }
        let floor = self.b.noise_floor[blk];
        let fl2 = floor * floor;
        let ceil2 = fl2 * R::from_f64(1e4);
        let mut sample = (r2 - tr_hph) / R::from_f64(sz as f64);
        if sample < fl2 {
            sample = fl2;
        }
        let mut v = (R::from_f64(1.0) - alpha) * r_var + alpha * sample;
        if v > ceil2 {
            v = ceil2;
        }
        if v < fl2 {
            v = fl2;
        }
        self.b.noise_imu[blk] = v.sqrt();
    }
}

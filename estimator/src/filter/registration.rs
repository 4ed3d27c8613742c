//! The IMU registrations: the fixed correction of each IMU's rotation on its link, its
//! prior, and (with registration states) the estimated error folded into it after every
//! step.

use super::sensor_frame::{orthonormalize, stored_registration};
use super::{FilterError, Iekf};
use crate::dynamics::DynamicsModel;
use crate::scalar::Real;
use crate::spatial::{Mat3, Vec3};

impl<R: Real, M: DynamicsModel<R>> Iekf<'_, R, M> {
    /// Sets the registration correction of an IMU: the filter predicts its readings as if
    /// its rotation on the link were `R_link_sensor(model) * corr`.
    pub fn set_imu_registration(&mut self, imu: usize, corr: &Mat3<R>) {
        if imu < self.dims.imus {
            for i in 0..3 {
                for j in 0..3 {
                    self.b.reg[9 * imu + 3 * i + j] = corr.0[i][j];
                }
            }
        }
    }

    /// The registration correction of an IMU (identity unless set or estimated).
    pub fn imu_registration(&self, imu: usize) -> Mat3<R> {
        if imu < self.dims.imus {
            stored_registration(self.b.reg, imu)
        } else {
            Mat3::identity()
        }
    }

    /// Sets the mean of IMU `imu`'s gyroscope-bias states, rad/s (e.g. its mean reading over
    /// an interval at rest; [`Self::reset`] starts them at zero). Call it before the first
    /// step. `Err(BadInitialState)` when the biases are not estimated, `imu` is out of range
    /// or `b` is not finite.
    pub fn set_gyro_bias(&mut self, imu: usize, b: &[R; 3]) -> Result<(), FilterError> {
        let Some(o) = self.dims.imu_bias_offset(imu, false) else {
            return Err(FilterError::BadInitialState);
        };
        if imu >= self.dims.imus || b.iter().any(|v| !v.is_finite()) {
            return Err(FilterError::BadInitialState);
        }
        self.b.x[o..o + 3].copy_from_slice(b);
        Ok(())
    }

    /// Sets the prior covariance (rad^2, sensor frame) of IMU `imu`'s registration error,
    /// replacing `initial.imu_rotation^2 I`: e.g. a small variance along a direction the
    /// data cannot determine (it would otherwise trade with a joint angle offset). Takes
    /// effect on the covariance now (the block's cross-covariances are cleared) and at
    /// every reset. Call it before the first step. The matrix must be symmetric positive
    /// definite (the update works in information form); `Err(BadInitialState)` otherwise,
    /// or when the filter has no registration states.
    pub fn set_registration_prior(&mut self, imu: usize, cov: &Mat3<R>) -> Result<(), FilterError> {
        if !self.dims.imu_rotation || imu >= self.dims.imus {
            return Err(FilterError::BadInitialState);
        }
        let c = &cov.0;
        let zero = R::from_f64(0.0);
        // symmetric and positive definite: leading minors > 0
        let m1 = c[0][0];
        let m2 = c[0][0] * c[1][1] - c[0][1] * c[1][0];
        let m3 = c[0][0] * (c[1][1] * c[2][2] - c[1][2] * c[2][1])
            - c[0][1] * (c[1][0] * c[2][2] - c[1][2] * c[2][0])
            + c[0][2] * (c[1][0] * c[2][1] - c[1][1] * c[2][0]);
        let finite = c.iter().flatten().all(|v| v.is_finite());
        let symmetric = (0..3).all(|i| (0..3).all(|j| c[i][j] == c[j][i]));
        if !(finite && symmetric && m1 > zero && m2 > zero && m3 > zero) {
            return Err(FilterError::BadInitialState);
        }
        let nx = self.dims.state_len();
        let ro = self.dims.rotation_offset() + 3 * imu;
        for i in 0..3 {
            for j in 0..3 {
                self.b.rot_prior[9 * imu + 3 * i + j] = c[i][j];
            }
            for col in 0..nx {
                self.b.p[(ro + i) * nx + col] = zero;
                self.b.p[col * nx + ro + i] = zero;
            }
        }
        for i in 0..3 {
            for j in 0..3 {
                self.b.p[(ro + i) * nx + ro + j] = c[i][j];
            }
        }
        Ok(())
    }

    /// Folds the estimated registration errors into the registrations and zeroes them.
    pub(super) fn fold_registration(&mut self) {
        let d = self.dims;
        if !d.imu_rotation {
            return;
        }
        for k in 0..d.imus {
            let ro = d.rotation_offset() + 3 * k;
            let dv = Vec3([self.b.x[ro], self.b.x[ro + 1], self.b.x[ro + 2]]);
            let e = Mat3::from_rotation_vector(&dv);
            let c = self.imu_registration(k).mul_mat(&e);
            self.set_imu_registration(k, &orthonormalize(&c));
            for i in 0..3 {
                self.b.x[ro + i] = R::from_f64(0.0);
            }
        }
    }
}

//! Register-level IMU drivers. Both take their bus by value (an `SpiDevice` or an `I2c`)
//! and return typed errors, never panic on bus data.

/// The [`Imu`](crate::imu::Imu) implementation every driver shares: it maps the part's own
/// methods (`init_part`, `is_data_ready`, `read_raw`, `convert`, the configured scales) onto
/// the bus-independent trait and refuses reads before `init`.
macro_rules! impl_imu_for_driver {
    ($driver:ident, $bus:ident: $bound:path) => {
        impl<$bus: $bound> crate::imu::Imu for $driver<$bus> {
            fn init(
                &mut self,
                delay: &mut dyn embedded_hal::delay::DelayNs,
            ) -> Result<(), crate::imu::ImuError> {
                self.init_part(delay).map_err(crate::imu::ImuError::from)
            }
            fn data_ready(&mut self) -> Result<bool, crate::imu::ImuError> {
                crate::imu::require_initialized(self.initialized)?;
                self.is_data_ready().map_err(crate::imu::ImuError::from)
            }
            fn read_sample(&mut self) -> Result<crate::imu::ImuSample, crate::imu::ImuError> {
                crate::imu::require_initialized(self.initialized)?;
                let raw = self.read_raw().map_err(crate::imu::ImuError::from)?;
                Ok(self.convert(&raw))
            }
            fn full_scale(&self) -> crate::imu::FullScale {
                crate::imu::FullScale::of_scales(
                    self.config.gyro_scale(),
                    self.config.accel_scale(),
                )
            }
        }
    };
}

pub mod icm42688;
pub mod lsm6dsox;

/// Output data rate common to both parts (each driver maps it to its own register code;
/// the LSM6DSOX rounds to its nearest rate, see its docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Odr {
    /// 12.5 Hz.
    Hz12_5,
    /// 25 Hz (LSM6DSOX: 26 Hz).
    Hz25,
    /// 50 Hz (LSM6DSOX: 52 Hz).
    Hz50,
    /// 100 Hz (LSM6DSOX: 104 Hz).
    Hz100,
    /// 200 Hz (LSM6DSOX: 208 Hz).
    Hz200,
    /// 500 Hz (LSM6DSOX: 416 Hz).
    Hz500,
    /// 1 kHz (LSM6DSOX: 833 Hz).
    Hz1000,
    /// 2 kHz (LSM6DSOX: 1.66 kHz).
    Hz2000,
}

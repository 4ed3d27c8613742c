//! Register-level IMU drivers. Both take their bus by value (an `SpiDevice` or an `I2c`)
//! and return typed errors, never panic on bus data.

use crate::imu::{BusErrorKind, ImuError};

/// A driver's error, generic over its bus's error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DriverError<E> {
    /// The bus transfer failed.
    Bus(E),
    /// WHO_AM_I read this value instead of the part's own.
    WrongIdentity(u8),
    /// The soft reset did not complete.
    ResetTimeout,
}

impl<E> DriverError<E> {
    /// `WrongIdentity` unless the WHO_AM_I value read, `id`, is the part's `expected` one.
    pub fn check_identity(id: u8, expected: u8) -> Result<(), Self> {
        if id == expected {
            Ok(())
        } else {
            Err(DriverError::WrongIdentity(id))
        }
    }

    /// The hub's bus-independent error: a bus error through `bus`, a wrong identity against
    /// the part's `expected` WHO_AM_I.
    pub fn into_imu_error(self, expected: u8, bus: impl FnOnce(E) -> BusErrorKind) -> ImuError {
        match self {
            DriverError::Bus(b) => ImuError::Bus(bus(b)),
            DriverError::WrongIdentity(found) => ImuError::WrongIdentity { expected, found },
            DriverError::ResetTimeout => ImuError::ResetTimeout,
        }
    }
}

/// A driver's struct over its bus (held in the field `$field`) and its configuration, with
/// what every driver has: `new` (nothing is sent until `init`), `release`, `config`, `convert` and
/// `read_reg` (one register through the part's own `read_regs`).
macro_rules! bus_driver {
    ($(#[$meta:meta])* $driver:ident, $bus:ident: $bound:path, $field:ident) => {
        $(#[$meta])*
        pub struct $driver<$bus> {
            $field: $bus,
            config: Config,
            initialized: bool,
        }

        impl<$bus: $bound> $driver<$bus> {
            /// Wraps the bus; nothing is sent until `init`.
            pub fn new($field: $bus, config: Config) -> Self {
                $driver {
                    $field,
                    config,
                    initialized: false,
                }
            }

            /// Gives the bus back.
            pub fn release(self) -> $bus {
                self.$field
            }

            /// The configuration.
            pub fn config(&self) -> &Config {
                &self.config
            }

            /// Converts raw counts to SI units at the configured ranges.
            pub fn convert(&self, raw: &crate::imu::RawSample) -> crate::imu::ImuSample {
                raw.to_si(self.config.gyro_scale(), self.config.accel_scale())
            }

            /// Reads one register.
            pub fn read_reg(&mut self, reg: u8) -> Result<u8, Error<$bus::Error>> {
                let mut b = [0u8; 1];
                self.read_regs(reg, &mut b)?;
                Ok(b[0])
            }
        }
    };
}

/// The [`Imu`](crate::imu::Imu) implementation every driver shares: it maps the part's own
/// methods (`init_part`, `is_data_ready`, `read_raw`, `convert`, the configured scales) onto
/// the bus-independent trait (bus errors through `$bus_kind`) and refuses reads before
/// `init`.
macro_rules! impl_imu_for_driver {
    ($driver:ident, $bus:ident: $bound:path, $bus_kind:expr) => {
        impl<$bus: $bound> crate::imu::Imu for $driver<$bus> {
            fn init(
                &mut self,
                delay: &mut dyn embedded_hal::delay::DelayNs,
            ) -> Result<(), crate::imu::ImuError> {
                self.init_part(delay)
                    .map_err(|e| e.into_imu_error(WHO_AM_I_VALUE, $bus_kind))
            }
            fn data_ready(&mut self) -> Result<bool, crate::imu::ImuError> {
                crate::imu::require_initialized(self.initialized)?;
                self.is_data_ready()
                    .map_err(|e| e.into_imu_error(WHO_AM_I_VALUE, $bus_kind))
            }
            fn read_sample(&mut self) -> Result<crate::imu::ImuSample, crate::imu::ImuError> {
                crate::imu::require_initialized(self.initialized)?;
                let raw = self
                    .read_raw()
                    .map_err(|e| e.into_imu_error(WHO_AM_I_VALUE, $bus_kind))?;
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

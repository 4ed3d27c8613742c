//! Register-level IMU drivers. Both take their bus by value (an `SpiDevice` or an `I2c`)
//! and return typed errors, never panic on bus data.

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

//! The part-independent IMU interface the hub works with.

use embedded_hal::delay::DelayNs;

/// One inertial sample in SI units, in the sensor's own axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuSample {
    /// Angular rate, rad/s.
    pub gyro: [f32; 3],
    /// Specific force, m/s^2.
    pub acc: [f32; 3],
}

impl ImuSample {
    /// All components NaN: the value of a missing sensor (the filter skips the block).
    pub const NAN: ImuSample = ImuSample {
        gyro: [f32::NAN; 3],
        acc: [f32::NAN; 3],
    };
    /// All components zero.
    pub const ZERO: ImuSample = ImuSample {
        gyro: [0.0; 3],
        acc: [0.0; 3],
    };
}

/// The largest magnitudes a part can report at its configured ranges (the converted value
/// of a raw count of +32767). A reading at or beyond this is saturated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FullScale {
    /// Gyro full scale, rad/s.
    pub gyro: f32,
    /// Accelerometer full scale, m/s^2.
    pub acc: f32,
}

impl FullScale {
    /// The magnitudes of a +32767 count at these scales (rad/s and m/s^2 per count).
    pub fn of_scales(gyro_scale: f32, acc_scale: f32) -> Self {
        FullScale {
            gyro: 32767.0 * gyro_scale,
            acc: 32767.0 * acc_scale,
        }
    }
}

/// Raw register counts of one sample (16-bit two's complement per axis, as both supported
/// parts deliver them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RawSample {
    /// Gyro X, Y, Z counts.
    pub gyro: [i16; 3],
    /// Accelerometer X, Y, Z counts.
    pub acc: [i16; 3],
}

impl RawSample {
    /// In SI units at the given scales (rad/s and m/s^2 per count).
    pub fn to_si(&self, gyro_scale: f32, acc_scale: f32) -> ImuSample {
        ImuSample {
            gyro: self.gyro.map(|v| v as f32 * gyro_scale),
            acc: self.acc.map(|v| v as f32 * acc_scale),
        }
    }
}

/// `Err(NotInitialized)` unless the part has been initialized: the guard of every
/// [`Imu`] operation but `init`.
pub fn require_initialized(initialized: bool) -> Result<(), ImuError> {
    if initialized {
        Ok(())
    } else {
        Err(ImuError::NotInitialized)
    }
}

/// The kind of a bus error, independent of the HAL's concrete error type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BusErrorKind {
    /// An SPI error.
    Spi(embedded_hal::spi::ErrorKind),
    /// An I2C error.
    I2c(embedded_hal::i2c::ErrorKind),
}

/// Why an IMU operation failed, in a form the hub can store (no generics).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImuError {
    /// The bus transaction failed.
    Bus(BusErrorKind),
    /// The WHO_AM_I register did not hold the expected value.
    WrongIdentity {
        /// The identity the driver expects.
        expected: u8,
        /// The value read.
        found: u8,
    },
    /// The part did not finish its soft reset in time.
    ResetTimeout,
    /// A read was attempted before a successful `init`.
    NotInitialized,
}

impl core::fmt::Display for ImuError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ImuError::Bus(k) => write!(f, "bus error: {k:?}"),
            ImuError::WrongIdentity { expected, found } => {
                write!(
                    f,
                    "wrong identity: expected {expected:#04x}, found {found:#04x}"
                )
            }
            ImuError::ResetTimeout => write!(f, "soft reset timed out"),
            ImuError::NotInitialized => write!(f, "not initialized"),
        }
    }
}

/// The operations the hub needs from any IMU part. Object safe, so the hub can hold
/// different parts on different buses side by side (`&mut dyn Imu`).
pub trait Imu {
    /// Checks the identity, soft-resets and configures the part. May be called again to
    /// recover a part that dropped out.
    fn init(&mut self, delay: &mut dyn DelayNs) -> Result<(), ImuError>;
    /// Whether a new sample is available since the last read (reading clears it on parts
    /// where the flag is clear-on-read).
    fn data_ready(&mut self) -> Result<bool, ImuError>;
    /// Reads the latest gyro and accelerometer data, converted to rad/s and m/s^2.
    fn read_sample(&mut self) -> Result<ImuSample, ImuError>;
    /// The configured full-scale magnitudes.
    fn full_scale(&self) -> FullScale;
}

/// Standard gravity, m/s^2 (the g of the accelerometer data sheets).
pub const STANDARD_GRAVITY: f32 = 9.80665;

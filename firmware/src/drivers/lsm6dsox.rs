//! STMicroelectronics LSM6DSOX over I2C (`I2c`, 7-bit address 0x6A with SA0 low, 0x6B high).
//!
//! A thin register driver: identity check, software reset, range/rate/filter
//! configuration with block data update and address auto-increment, data-ready status
//! (STATUS_REG) and the 12-byte gyro+accel burst read (little-endian `OUTX_L_G..OUTZ_H_A`).
//! The sensitivities are the data-sheet values (e.g. 70 mdps/LSB at ±2000 °/s), not FS/32768.

use super::Odr;
use crate::imu::{BusErrorKind, STANDARD_GRAVITY};
use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;

/// Register addresses.
pub mod reg {
    /// WHO_AM_I.
    pub const WHO_AM_I: u8 = 0x0F;
    /// CTRL1_XL: bits 7:4 ODR_XL, bits 3:2 FS_XL, bit 1 LPF2_XL_EN.
    pub const CTRL1_XL: u8 = 0x10;
    /// CTRL2_G: bits 7:4 ODR_G, bits 3:2 FS_G, bit 1 FS_125.
    pub const CTRL2_G: u8 = 0x11;
    /// CTRL3_C: bit 6 BDU, bit 2 IF_INC, bit 0 SW_RESET.
    pub const CTRL3_C: u8 = 0x12;
    /// CTRL4_C: bit 1 LPF1_SEL_G.
    pub const CTRL4_C: u8 = 0x13;
    /// CTRL6_C: bits 2:0 FTYPE (gyro LPF1 bandwidth).
    pub const CTRL6_C: u8 = 0x15;
    /// INT1_CTRL: bit 1 INT1_DRDY_G, bit 0 INT1_DRDY_XL.
    pub const INT1_CTRL: u8 = 0x0D;
    /// STATUS_REG: bit 1 GDA, bit 0 XLDA.
    pub const STATUS_REG: u8 = 0x1E;
    /// First output register (gyro X low byte); gyro XYZ then accel XYZ follow.
    pub const OUTX_L_G: u8 = 0x22;
}

/// The WHO_AM_I value of the LSM6DSOX.
pub const WHO_AM_I_VALUE: u8 = 0x6C;
/// How many times `init` polls SW_RESET (100 µs apart).
pub const RESET_POLLS: usize = 5;
/// Default 7-bit address (SA0 low).
pub const ADDRESS_SA0_LOW: u8 = 0x6A;
/// Address with SA0 high.
pub const ADDRESS_SA0_HIGH: u8 = 0x6B;
/// CTRL3_C bits: BDU | IF_INC.
pub const CTRL3_BDU_IF_INC: u8 = 0x44;
/// CTRL3_C SW_RESET bit.
pub const CTRL3_SW_RESET: u8 = 0x01;
/// STATUS_REG: gyro and accel data available.
pub const STATUS_GDA_XLDA: u8 = 0x03;

/// Gyro range (FS_G / FS_125).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GyroRange {
    /// ±125 °/s.
    Dps125,
    /// ±250 °/s.
    Dps250,
    /// ±500 °/s.
    Dps500,
    /// ±1000 °/s.
    Dps1000,
    /// ±2000 °/s.
    Dps2000,
}

impl GyroRange {
    /// Bits 3:1 of CTRL2_G.
    pub fn bits(self) -> u8 {
        match self {
            GyroRange::Dps125 => 0b0010,
            GyroRange::Dps250 => 0b0000,
            GyroRange::Dps500 => 0b0100,
            GyroRange::Dps1000 => 0b1000,
            GyroRange::Dps2000 => 0b1100,
        }
    }
    /// Sensitivity in millidegrees per second per LSB.
    pub fn mdps_per_lsb(self) -> f32 {
        match self {
            GyroRange::Dps125 => 4.375,
            GyroRange::Dps250 => 8.75,
            GyroRange::Dps500 => 17.5,
            GyroRange::Dps1000 => 35.0,
            GyroRange::Dps2000 => 70.0,
        }
    }
}

/// Accelerometer range (FS_XL).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AccelRange {
    /// ±2 g.
    G2,
    /// ±4 g.
    G4,
    /// ±8 g.
    G8,
    /// ±16 g.
    G16,
}

impl AccelRange {
    /// Bits 3:2 of CTRL1_XL.
    pub fn bits(self) -> u8 {
        match self {
            AccelRange::G2 => 0b0000,
            AccelRange::G16 => 0b0100,
            AccelRange::G4 => 0b1000,
            AccelRange::G8 => 0b1100,
        }
    }
    /// Sensitivity in milli-g per LSB.
    pub fn mg_per_lsb(self) -> f32 {
        match self {
            AccelRange::G2 => 0.061,
            AccelRange::G4 => 0.122,
            AccelRange::G8 => 0.244,
            AccelRange::G16 => 0.488,
        }
    }
}

/// ODR register code (bits 7:4 of CTRL1_XL / CTRL2_G), nearest available rate.
pub fn odr_code(odr: Odr) -> u8 {
    match odr {
        Odr::Hz12_5 => 0b0001,
        Odr::Hz25 => 0b0010,
        Odr::Hz50 => 0b0011,
        Odr::Hz100 => 0b0100,
        Odr::Hz200 => 0b0101,
        Odr::Hz500 => 0b0110,
        Odr::Hz1000 => 0b0111,
        Odr::Hz2000 => 0b1000,
    }
}

/// Driver configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Config {
    /// 7-bit I2C address.
    pub address: u8,
    /// Output data rate of both sensors.
    pub odr: Odr,
    /// Gyro range.
    pub gyro_range: GyroRange,
    /// Accelerometer range.
    pub accel_range: AccelRange,
    /// Gyro LPF1 bandwidth selection FTYPE (0..=7, 0 = widest), `None` = LPF1 off.
    pub gyro_lpf1: Option<u8>,
    /// Enable the accelerometer's second low-pass stage (LPF2).
    pub accel_lpf2: bool,
    /// Route gyro and accel data-ready to INT1.
    pub drdy_on_int1: bool,
}

impl Default for Config {
    /// Address 0x6A, 833 Hz, ±2000 °/s, ±16 g, LPF1 FTYPE 0, no LPF2, data-ready on INT1.
    fn default() -> Self {
        Config {
            address: ADDRESS_SA0_LOW,
            odr: Odr::Hz1000,
            gyro_range: GyroRange::Dps2000,
            accel_range: AccelRange::G16,
            gyro_lpf1: Some(0),
            accel_lpf2: false,
            drdy_on_int1: true,
        }
    }
}

impl Config {
    /// CTRL1_XL value.
    pub fn ctrl1_xl(&self) -> u8 {
        (odr_code(self.odr) << 4) | self.accel_range.bits() | if self.accel_lpf2 { 0x02 } else { 0 }
    }
    /// CTRL2_G value.
    pub fn ctrl2_g(&self) -> u8 {
        (odr_code(self.odr) << 4) | self.gyro_range.bits()
    }
    /// CTRL4_C value.
    pub fn ctrl4_c(&self) -> u8 {
        if self.gyro_lpf1.is_some() {
            0x02
        } else {
            0x00
        }
    }
    /// CTRL6_C value.
    pub fn ctrl6_c(&self) -> u8 {
        self.gyro_lpf1.unwrap_or(0) & 0x07
    }
    /// INT1_CTRL value.
    pub fn int1_ctrl(&self) -> u8 {
        if self.drdy_on_int1 {
            0x03
        } else {
            0x00
        }
    }
    /// rad/s per LSB.
    pub fn gyro_scale(&self) -> f32 {
        self.gyro_range.mdps_per_lsb() * 1e-3 * (core::f32::consts::PI / 180.0)
    }
    /// m/s^2 per LSB.
    pub fn accel_scale(&self) -> f32 {
        self.accel_range.mg_per_lsb() * 1e-3 * STANDARD_GRAVITY
    }
}

/// Driver error, generic over the I2C error (`ResetTimeout`: SW_RESET did not self-clear;
/// `WrongIdentity`: WHO_AM_I was not 0x6C).
pub use super::DriverError as Error;

/// Raw register counts of one sample (shared by the drivers).
pub use crate::imu::RawSample;

bus_driver!(
    /// The LSM6DSOX driver.
    Lsm6dsox,
    I2C: I2c,
    i2c
);

impl<I2C: I2c> Lsm6dsox<I2C> {
    /// Burst-reads consecutive registers (needs IF_INC, set by `init_part` and at reset).
    pub fn read_regs(&mut self, reg: u8, buf: &mut [u8]) -> Result<(), Error<I2C::Error>> {
        self.i2c
            .write_read(self.config.address, &[reg], buf)
            .map_err(Error::Bus)
    }

    /// Writes one register.
    pub fn write_reg(&mut self, reg: u8, value: u8) -> Result<(), Error<I2C::Error>> {
        self.i2c
            .write(self.config.address, &[reg, value])
            .map_err(Error::Bus)
    }

    /// Reads WHO_AM_I and checks it.
    pub fn check_identity(&mut self) -> Result<(), Error<I2C::Error>> {
        Error::check_identity(self.read_reg(reg::WHO_AM_I)?, WHO_AM_I_VALUE)
    }

    /// Identity check, software reset, configuration.
    ///
    /// Sequence: read WHO_AM_I; CTRL3_C = SW_RESET; poll CTRL3_C until SW_RESET clears (up
    /// to [`RESET_POLLS`] times, 100 µs apart); CTRL3_C = BDU|IF_INC; CTRL4_C, CTRL6_C
    /// (gyro LPF1), INT1_CTRL; CTRL1_XL and CTRL2_G last (they start the sensors).
    pub fn init_part(&mut self, delay: &mut dyn DelayNs) -> Result<(), Error<I2C::Error>> {
        self.initialized = false;
        self.check_identity()?;
        self.write_reg(reg::CTRL3_C, CTRL3_SW_RESET)?;
        let mut done = false;
        for _ in 0..RESET_POLLS {
            delay.delay_us(100);
            if self.read_reg(reg::CTRL3_C)? & CTRL3_SW_RESET == 0 {
                done = true;
                break;
            }
        }
        if !done {
            return Err(Error::ResetTimeout);
        }
        let c = self.config;
        self.write_reg(reg::CTRL3_C, CTRL3_BDU_IF_INC)?;
        self.write_reg(reg::CTRL4_C, c.ctrl4_c())?;
        self.write_reg(reg::CTRL6_C, c.ctrl6_c())?;
        self.write_reg(reg::INT1_CTRL, c.int1_ctrl())?;
        self.write_reg(reg::CTRL1_XL, c.ctrl1_xl())?;
        self.write_reg(reg::CTRL2_G, c.ctrl2_g())?;
        self.initialized = true;
        Ok(())
    }

    /// Whether both gyro and accel have new data (STATUS_REG GDA and XLDA).
    pub fn is_data_ready(&mut self) -> Result<bool, Error<I2C::Error>> {
        Ok(self.read_reg(reg::STATUS_REG)? & STATUS_GDA_XLDA == STATUS_GDA_XLDA)
    }

    /// Burst-reads the 12 data bytes (gyro XYZ then accel XYZ; little-endian).
    pub fn read_raw(&mut self) -> Result<RawSample, Error<I2C::Error>> {
        let mut b = [0u8; 12];
        self.read_regs(reg::OUTX_L_G, &mut b)?;
        let w = |i: usize| i16::from_le_bytes([b[2 * i], b[2 * i + 1]]);
        Ok(RawSample {
            gyro: [w(0), w(1), w(2)],
            acc: [w(3), w(4), w(5)],
        })
    }
}

impl_imu_for_driver!(Lsm6dsox, I2C: I2c, |b| BusErrorKind::I2c(
    embedded_hal::i2c::Error::kind(&b)
));

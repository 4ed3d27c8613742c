//! TDK InvenSense ICM-42688-P over SPI (`SpiDevice`, mode 0 or 3, up to 24 MHz).
//!
//! A thin register driver: identity check, soft reset, range/rate/filter configuration,
//! data-ready status and the 12-byte accel+gyro burst read (big-endian registers
//! `ACCEL_DATA_X1..GYRO_DATA_Z0`). Register bank 0 only; FIFO and APEX features unused.

use super::Odr;
use crate::imu::BusErrorKind;
use embedded_hal::delay::DelayNs;
use embedded_hal::spi::{Operation, SpiDevice};

/// Register addresses (bank 0).
pub mod reg {
    /// DEVICE_CONFIG: bit 0 = SOFT_RESET_CONFIG.
    pub const DEVICE_CONFIG: u8 = 0x11;
    /// First accel data register (X high byte); 12 bytes accel XYZ then gyro XYZ follow.
    pub const ACCEL_DATA_X1: u8 = 0x1F;
    /// First gyro data register (X high byte).
    pub const GYRO_DATA_X1: u8 = 0x25;
    /// INT_STATUS: bit 3 = DATA_RDY_INT, bit 4 = RESET_DONE_INT (clear on read).
    pub const INT_STATUS: u8 = 0x2D;
    /// PWR_MGMT0: bits 3:2 gyro mode, bits 1:0 accel mode (0b11 = low noise).
    pub const PWR_MGMT0: u8 = 0x4E;
    /// GYRO_CONFIG0: bits 7:5 GYRO_FS_SEL, bits 3:0 GYRO_ODR.
    pub const GYRO_CONFIG0: u8 = 0x4F;
    /// ACCEL_CONFIG0: bits 7:5 ACCEL_FS_SEL, bits 3:0 ACCEL_ODR.
    pub const ACCEL_CONFIG0: u8 = 0x50;
    /// GYRO_ACCEL_CONFIG0: bits 7:4 ACCEL_UI_FILT_BW, bits 3:0 GYRO_UI_FILT_BW.
    pub const GYRO_ACCEL_CONFIG0: u8 = 0x52;
    /// INT_SOURCE0: bit 3 = UI_DRDY_INT1_EN.
    pub const INT_SOURCE0: u8 = 0x65;
    /// WHO_AM_I.
    pub const WHO_AM_I: u8 = 0x75;
    /// REG_BANK_SEL.
    pub const REG_BANK_SEL: u8 = 0x76;
}

/// The WHO_AM_I value of the ICM-42688-P.
pub const WHO_AM_I_VALUE: u8 = 0x47;
/// How many times `init` polls for RESET_DONE (1 ms apart).
pub const RESET_POLLS: usize = 3;
/// INT_STATUS bit: new data available.
pub const INT_STATUS_DATA_RDY: u8 = 1 << 3;
/// INT_STATUS bit: soft reset complete.
pub const INT_STATUS_RESET_DONE: u8 = 1 << 4;
/// PWR_MGMT0 value for gyro and accel in low-noise mode.
pub const PWR_MGMT0_LN: u8 = 0x0F;
/// SPI read flag (MSB of the address byte).
pub const READ: u8 = 0x80;

/// Gyro full-scale range (GYRO_FS_SEL).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GyroRange {
    /// ±2000 °/s.
    Dps2000 = 0,
    /// ±1000 °/s.
    Dps1000 = 1,
    /// ±500 °/s.
    Dps500 = 2,
    /// ±250 °/s.
    Dps250 = 3,
    /// ±125 °/s.
    Dps125 = 4,
}

impl GyroRange {
    /// Full scale in degrees per second.
    pub fn dps(self) -> f32 {
        match self {
            GyroRange::Dps2000 => 2000.0,
            GyroRange::Dps1000 => 1000.0,
            GyroRange::Dps500 => 500.0,
            GyroRange::Dps250 => 250.0,
            GyroRange::Dps125 => 125.0,
        }
    }
    /// Decodes the 3-bit GYRO_FS_SEL field (the three finest ranges are not supported and
    /// read as `None`).
    pub fn from_bits(bits: u8) -> Option<Self> {
        Some(match bits & 7 {
            0 => GyroRange::Dps2000,
            1 => GyroRange::Dps1000,
            2 => GyroRange::Dps500,
            3 => GyroRange::Dps250,
            4 => GyroRange::Dps125,
            _ => return None,
        })
    }
}

/// Accelerometer full-scale range (ACCEL_FS_SEL).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AccelRange {
    /// ±16 g.
    G16 = 0,
    /// ±8 g.
    G8 = 1,
    /// ±4 g.
    G4 = 2,
    /// ±2 g.
    G2 = 3,
}

impl AccelRange {
    /// Full scale in g.
    pub fn g(self) -> f32 {
        match self {
            AccelRange::G16 => 16.0,
            AccelRange::G8 => 8.0,
            AccelRange::G4 => 4.0,
            AccelRange::G2 => 2.0,
        }
    }
    /// Decodes the 3-bit ACCEL_FS_SEL field.
    pub fn from_bits(bits: u8) -> Option<Self> {
        Some(match bits & 7 {
            0 => AccelRange::G16,
            1 => AccelRange::G8,
            2 => AccelRange::G4,
            3 => AccelRange::G2,
            _ => return None,
        })
    }
}

/// UI filter bandwidth (GYRO_UI_FILT_BW / ACCEL_UI_FILT_BW) in low-noise mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UiFilter {
    /// ODR/2.
    OdrDiv2 = 0,
    /// max(400 Hz, ODR)/4 (reset default).
    OdrDiv4 = 1,
    /// max(400 Hz, ODR)/5.
    OdrDiv5 = 2,
    /// max(400 Hz, ODR)/8.
    OdrDiv8 = 3,
    /// max(400 Hz, ODR)/10.
    OdrDiv10 = 4,
    /// max(400 Hz, ODR)/16.
    OdrDiv16 = 5,
    /// max(400 Hz, ODR)/20.
    OdrDiv20 = 6,
    /// max(400 Hz, ODR)/40.
    OdrDiv40 = 7,
    /// Low latency, dec2 filter at max(400 Hz, ODR).
    LowLatency = 14,
}

/// ODR register code (GYRO_ODR / ACCEL_ODR).
pub fn odr_code(odr: Odr) -> u8 {
    match odr {
        Odr::Hz12_5 => 0b1011,
        Odr::Hz25 => 0b1010,
        Odr::Hz50 => 0b1001,
        Odr::Hz100 => 0b1000,
        Odr::Hz200 => 0b0111,
        Odr::Hz500 => 0b1111,
        Odr::Hz1000 => 0b0110,
        Odr::Hz2000 => 0b0101,
    }
}

/// Driver configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Config {
    /// Output data rate of both sensors.
    pub odr: Odr,
    /// Gyro range.
    pub gyro_range: GyroRange,
    /// Accelerometer range.
    pub accel_range: AccelRange,
    /// Gyro UI filter bandwidth.
    pub gyro_filter: UiFilter,
    /// Accelerometer UI filter bandwidth.
    pub accel_filter: UiFilter,
    /// Route data-ready to the INT1 pin.
    pub drdy_on_int1: bool,
}

impl Default for Config {
    /// 1 kHz, ±2000 °/s, ±16 g, ODR/4 filters, data-ready on INT1.
    fn default() -> Self {
        Config {
            odr: Odr::Hz1000,
            gyro_range: GyroRange::Dps2000,
            accel_range: AccelRange::G16,
            gyro_filter: UiFilter::OdrDiv4,
            accel_filter: UiFilter::OdrDiv4,
            drdy_on_int1: true,
        }
    }
}

impl Config {
    /// GYRO_CONFIG0 value.
    pub fn gyro_config0(&self) -> u8 {
        ((self.gyro_range as u8) << 5) | odr_code(self.odr)
    }
    /// ACCEL_CONFIG0 value.
    pub fn accel_config0(&self) -> u8 {
        ((self.accel_range as u8) << 5) | odr_code(self.odr)
    }
    /// GYRO_ACCEL_CONFIG0 value.
    pub fn filter_config(&self) -> u8 {
        ((self.accel_filter as u8) << 4) | (self.gyro_filter as u8)
    }
    /// INT_SOURCE0 value.
    pub fn int_source0(&self) -> u8 {
        if self.drdy_on_int1 {
            0x08
        } else {
            0x00
        }
    }
    /// rad/s per LSB.
    pub fn gyro_scale(&self) -> f32 {
        self.gyro_range.dps() / 32768.0 * (core::f32::consts::PI / 180.0)
    }
    /// m/s^2 per LSB.
    pub fn accel_scale(&self) -> f32 {
        self.accel_range.g() / 32768.0 * crate::imu::STANDARD_GRAVITY
    }
}

/// Driver error, generic over the SPI error (`ResetTimeout`: RESET_DONE did not appear
/// after a soft reset; `WrongIdentity`: WHO_AM_I was not 0x47).
pub use super::DriverError as Error;

/// Raw register counts of one sample (shared by the drivers).
pub use crate::imu::RawSample;

bus_driver!(
    /// The ICM-42688-P driver.
    Icm42688,
    SPI: SpiDevice,
    spi
);

impl<SPI: SpiDevice> Icm42688<SPI> {
    /// Burst-reads consecutive registers starting at `reg`.
    pub fn read_regs(&mut self, reg: u8, buf: &mut [u8]) -> Result<(), Error<SPI::Error>> {
        self.spi
            .transaction(&mut [Operation::Write(&[reg | READ]), Operation::Read(buf)])
            .map_err(Error::Bus)
    }

    /// Writes one register.
    pub fn write_reg(&mut self, reg: u8, value: u8) -> Result<(), Error<SPI::Error>> {
        self.spi.write(&[reg & !READ, value]).map_err(Error::Bus)
    }

    /// Reads WHO_AM_I and checks it.
    pub fn check_identity(&mut self) -> Result<(), Error<SPI::Error>> {
        Error::check_identity(self.read_reg(reg::WHO_AM_I)?, WHO_AM_I_VALUE)
    }

    /// Identity check, soft reset (waiting for RESET_DONE), configuration, sensors on.
    ///
    /// Sequence: read WHO_AM_I; DEVICE_CONFIG=1; wait 1 ms; poll INT_STATUS for RESET_DONE
    /// (up to [`RESET_POLLS`] times, 1 ms apart); write GYRO_CONFIG0, ACCEL_CONFIG0,
    /// GYRO_ACCEL_CONFIG0, INT_SOURCE0; PWR_MGMT0 = low-noise; wait 200 µs. The gyro needs
    /// about 30 ms more before its data is valid (it reads -32768 until then, which the hub
    /// flags as saturated).
    pub fn init_part(&mut self, delay: &mut dyn DelayNs) -> Result<(), Error<SPI::Error>> {
        self.initialized = false;
        self.check_identity()?;
        self.write_reg(reg::DEVICE_CONFIG, 0x01)?;
        let mut done = false;
        for _ in 0..RESET_POLLS {
            delay.delay_ms(1);
            if self.read_reg(reg::INT_STATUS)? & INT_STATUS_RESET_DONE != 0 {
                done = true;
                break;
            }
        }
        if !done {
            return Err(Error::ResetTimeout);
        }
        let c = self.config;
        self.write_reg(reg::GYRO_CONFIG0, c.gyro_config0())?;
        self.write_reg(reg::ACCEL_CONFIG0, c.accel_config0())?;
        self.write_reg(reg::GYRO_ACCEL_CONFIG0, c.filter_config())?;
        self.write_reg(reg::INT_SOURCE0, c.int_source0())?;
        self.write_reg(reg::PWR_MGMT0, PWR_MGMT0_LN)?;
        delay.delay_us(200);
        self.initialized = true;
        Ok(())
    }

    /// Whether DATA_RDY_INT is set (reading INT_STATUS clears it).
    pub fn is_data_ready(&mut self) -> Result<bool, Error<SPI::Error>> {
        Ok(self.read_reg(reg::INT_STATUS)? & INT_STATUS_DATA_RDY != 0)
    }

    /// Burst-reads the 12 data bytes (accel XYZ, gyro XYZ; big-endian).
    pub fn read_raw(&mut self) -> Result<RawSample, Error<SPI::Error>> {
        let mut b = [0u8; 12];
        self.read_regs(reg::ACCEL_DATA_X1, &mut b)?;
        let w = |i: usize| i16::from_be_bytes([b[2 * i], b[2 * i + 1]]);
        Ok(RawSample {
            acc: [w(0), w(1), w(2)],
            gyro: [w(3), w(4), w(5)],
        })
    }
}

impl_imu_for_driver!(Icm42688, SPI: SpiDevice, |b| BusErrorKind::Spi(
    embedded_hal::spi::Error::kind(&b)
));

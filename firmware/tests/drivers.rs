//! Driver tests against embedded-hal-mock transaction scripts.

use dynamocap_firmware::drivers::icm42688::{self, Icm42688};
use dynamocap_firmware::drivers::lsm6dsox::{self, Lsm6dsox};
use dynamocap_firmware::drivers::Odr;
use dynamocap_firmware::imu::{BusErrorKind, Imu, ImuError, STANDARD_GRAVITY};
use embedded_hal::i2c::ErrorKind as I2cErrorKind;
use embedded_hal::spi::{ErrorKind as SpiErrorKind, ErrorType, Operation, SpiDevice};
use embedded_hal_mock::eh1::delay::NoopDelay;
use embedded_hal_mock::eh1::i2c::{Mock as I2cMock, Transaction as I2cT};
use embedded_hal_mock::eh1::spi::{Mock as SpiMock, Transaction as SpiT};

fn spi_read(reg: u8, data: Vec<u8>) -> Vec<SpiT<u8>> {
    vec![
        SpiT::transaction_start(),
        SpiT::write_vec(vec![reg | 0x80]),
        SpiT::read_vec(data),
        SpiT::transaction_end(),
    ]
}
fn spi_write(reg: u8, val: u8) -> Vec<SpiT<u8>> {
    vec![
        SpiT::transaction_start(),
        SpiT::write_vec(vec![reg, val]),
        SpiT::transaction_end(),
    ]
}

fn icm_init_script(cfg: &icm42688::Config) -> Vec<SpiT<u8>> {
    use icm42688::reg;
    let mut t = Vec::new();
    t.extend(spi_read(reg::WHO_AM_I, vec![0x47]));
    t.extend(spi_write(reg::DEVICE_CONFIG, 0x01));
    t.extend(spi_read(reg::INT_STATUS, vec![0x10]));
    t.extend(spi_write(reg::GYRO_CONFIG0, cfg.gyro_config0()));
    t.extend(spi_write(reg::ACCEL_CONFIG0, cfg.accel_config0()));
    t.extend(spi_write(reg::GYRO_ACCEL_CONFIG0, cfg.filter_config()));
    t.extend(spi_write(reg::INT_SOURCE0, cfg.int_source0()));
    t.extend(spi_write(reg::PWR_MGMT0, 0x0F));
    t
}

#[test]
fn icm_config_register_values() {
    let c = icm42688::Config {
        odr: Odr::Hz200,
        gyro_range: icm42688::GyroRange::Dps500,
        accel_range: icm42688::AccelRange::G4,
        gyro_filter: icm42688::UiFilter::OdrDiv10,
        accel_filter: icm42688::UiFilter::OdrDiv2,
        drdy_on_int1: true,
    };
    assert_eq!(c.gyro_config0(), 0b0100_0111);
    assert_eq!(c.accel_config0(), 0b0100_0111);
    assert_eq!(c.filter_config(), 0x04);
    assert_eq!(icm42688::Config::default().gyro_config0(), 0x06);
}

#[test]
fn icm_init_sequence_and_read() {
    let cfg = icm42688::Config::default();
    let mut t = icm_init_script(&cfg);
    // data-ready set, then 12 data bytes: accel X=+2048 (1 g at ±16 g), Y=-2048, Z=0;
    // gyro X=+164 (10 °/s at ±2000 °/s: 16.4 LSB/°/s -> 32768/2000), Y=-32768, Z=1
    t.extend(spi_read(icm42688::reg::INT_STATUS, vec![0x08]));
    t.extend(spi_read(
        icm42688::reg::ACCEL_DATA_X1,
        vec![
            0x08, 0x00, 0xF8, 0x00, 0x00, 0x00, 0x00, 0xA4, 0x80, 0x00, 0x00, 0x01,
        ],
    ));
    let mut spi = SpiMock::new(&t);
    let mut imu = Icm42688::new(spi.clone(), cfg);
    imu.init(&mut NoopDelay::new()).unwrap();
    assert!(imu.data_ready().unwrap());
    let s = imu.read_sample().unwrap();
    assert!((s.acc[0] - STANDARD_GRAVITY).abs() < 1e-5);
    assert!((s.acc[1] + STANDARD_GRAVITY).abs() < 1e-5);
    assert_eq!(s.acc[2], 0.0);
    let dps = 164.0 * 2000.0 / 32768.0;
    assert!((s.gyro[0] - dps * std::f32::consts::PI / 180.0).abs() < 1e-6);
    assert!((s.gyro[1] + 2000.0f32.to_radians()).abs() < 1e-4);
    let fs = imu.full_scale();
    assert!(s.gyro[1].abs() >= fs.gyro);
    spi.done();
}

#[test]
fn icm_data_not_ready() {
    let cfg = icm42688::Config::default();
    let mut t = icm_init_script(&cfg);
    t.extend(spi_read(icm42688::reg::INT_STATUS, vec![0x00]));
    let mut spi = SpiMock::new(&t);
    let mut imu = Icm42688::new(spi.clone(), cfg);
    imu.init(&mut NoopDelay::new()).unwrap();
    assert!(!imu.data_ready().unwrap());
    spi.done();
}

#[test]
fn icm_wrong_identity() {
    let t = spi_read(icm42688::reg::WHO_AM_I, vec![0x6C]);
    let mut spi = SpiMock::new(&t);
    let mut imu = Icm42688::new(spi.clone(), icm42688::Config::default());
    assert_eq!(
        imu.init(&mut NoopDelay::new()),
        Err(ImuError::WrongIdentity {
            expected: 0x47,
            found: 0x6C
        })
    );
    assert_eq!(imu.read_sample(), Err(ImuError::NotInitialized));
    spi.done();
}

#[test]
fn icm_reset_timeout() {
    let mut t = spi_read(icm42688::reg::WHO_AM_I, vec![0x47]);
    t.extend(spi_write(icm42688::reg::DEVICE_CONFIG, 0x01));
    for _ in 0..icm42688::RESET_POLLS {
        t.extend(spi_read(icm42688::reg::INT_STATUS, vec![0x00]));
    }
    let mut spi = SpiMock::new(&t);
    let mut imu = Icm42688::new(spi.clone(), icm42688::Config::default());
    assert_eq!(imu.init(&mut NoopDelay::new()), Err(ImuError::ResetTimeout));
    spi.done();
}

/// An SPI device whose every transaction fails (the SPI mock cannot inject errors).
struct BrokenSpi;
impl ErrorType for BrokenSpi {
    type Error = SpiErrorKind;
}
impl SpiDevice for BrokenSpi {
    fn transaction(&mut self, _: &mut [Operation<'_, u8>]) -> Result<(), SpiErrorKind> {
        Err(SpiErrorKind::ModeFault)
    }
}

#[test]
fn icm_bus_error() {
    let mut imu = Icm42688::new(BrokenSpi, icm42688::Config::default());
    assert_eq!(
        imu.init(&mut NoopDelay::new()),
        Err(ImuError::Bus(BusErrorKind::Spi(SpiErrorKind::ModeFault)))
    );
    assert_eq!(
        imu.check_identity(),
        Err(icm42688::Error::Bus(SpiErrorKind::ModeFault))
    );
}

const A: u8 = lsm6dsox::ADDRESS_SA0_LOW;

fn lsm_init_script(cfg: &lsm6dsox::Config) -> Vec<I2cT> {
    use lsm6dsox::reg;
    vec![
        I2cT::write_read(A, vec![reg::WHO_AM_I], vec![0x6C]),
        I2cT::write(A, vec![reg::CTRL3_C, 0x01]),
        I2cT::write_read(A, vec![reg::CTRL3_C], vec![0x01]),
        I2cT::write_read(A, vec![reg::CTRL3_C], vec![0x04]),
        I2cT::write(A, vec![reg::CTRL3_C, 0x44]),
        I2cT::write(A, vec![reg::CTRL4_C, cfg.ctrl4_c()]),
        I2cT::write(A, vec![reg::CTRL6_C, cfg.ctrl6_c()]),
        I2cT::write(A, vec![reg::INT1_CTRL, cfg.int1_ctrl()]),
        I2cT::write(A, vec![reg::CTRL1_XL, cfg.ctrl1_xl()]),
        I2cT::write(A, vec![reg::CTRL2_G, cfg.ctrl2_g()]),
    ]
}

#[test]
fn lsm_config_register_values() {
    let c = lsm6dsox::Config::default();
    assert_eq!(c.ctrl1_xl(), 0x74); // 833 Hz, ±16 g
    assert_eq!(c.ctrl2_g(), 0x7C); // 833 Hz, ±2000 °/s
    let c = lsm6dsox::Config {
        odr: Odr::Hz100,
        gyro_range: lsm6dsox::GyroRange::Dps125,
        accel_range: lsm6dsox::AccelRange::G4,
        accel_lpf2: true,
        ..c
    };
    assert_eq!(c.ctrl1_xl(), 0x4A);
    assert_eq!(c.ctrl2_g(), 0x42);
}

#[test]
fn lsm_init_sequence_and_read() {
    let cfg = lsm6dsox::Config::default();
    let mut t = lsm_init_script(&cfg);
    t.push(I2cT::write_read(
        A,
        vec![lsm6dsox::reg::STATUS_REG],
        vec![0x03],
    ));
    t.push(I2cT::write_read(
        A,
        vec![lsm6dsox::reg::STATUS_REG],
        vec![0x01],
    ));
    // gyro X = 1000 LSB (70 °/s), Y = -1, Z = 0x7FFF; accel Z = 2049 LSB (~1 g at ±16 g)
    t.push(I2cT::write_read(
        A,
        vec![lsm6dsox::reg::OUTX_L_G],
        vec![0xE8, 0x03, 0xFF, 0xFF, 0xFF, 0x7F, 0, 0, 0, 0, 0x01, 0x08],
    ));
    let mut i2c = I2cMock::new(&t);
    let mut imu = Lsm6dsox::new(i2c.clone(), cfg);
    imu.init(&mut NoopDelay::new()).unwrap();
    assert!(imu.data_ready().unwrap());
    assert!(!imu.data_ready().unwrap()); // only accel ready
    let s = imu.read_sample().unwrap();
    assert!((s.gyro[0] - 70f32.to_radians()).abs() < 1e-5);
    assert!((s.gyro[1] + 0.07f32.to_radians()).abs() < 1e-7);
    assert!(s.gyro[2] >= imu.full_scale().gyro);
    assert!((s.acc[2] - 2049.0 * 0.488e-3 * STANDARD_GRAVITY).abs() < 1e-5);
    i2c.done();
}

#[test]
fn lsm_wrong_identity_and_bus_error() {
    let t = [
        I2cT::write_read(A, vec![lsm6dsox::reg::WHO_AM_I], vec![0x47]),
        I2cT::write_read(A, vec![lsm6dsox::reg::WHO_AM_I], vec![0x00])
            .with_error(I2cErrorKind::Bus),
    ];
    let mut i2c = I2cMock::new(&t);
    let mut imu = Lsm6dsox::new(i2c.clone(), lsm6dsox::Config::default());
    let mut d = NoopDelay::new();
    assert_eq!(
        imu.init(&mut d),
        Err(ImuError::WrongIdentity {
            expected: 0x6C,
            found: 0x47
        })
    );
    assert_eq!(
        imu.init(&mut d),
        Err(ImuError::Bus(BusErrorKind::I2c(I2cErrorKind::Bus)))
    );
    i2c.done();
}

#[test]
fn lsm_reset_timeout() {
    let mut t = vec![
        I2cT::write_read(A, vec![lsm6dsox::reg::WHO_AM_I], vec![0x6C]),
        I2cT::write(A, vec![lsm6dsox::reg::CTRL3_C, 0x01]),
    ];
    for _ in 0..lsm6dsox::RESET_POLLS {
        t.push(I2cT::write_read(
            A,
            vec![lsm6dsox::reg::CTRL3_C],
            vec![0x05],
        ));
    }
    let mut i2c = I2cMock::new(&t);
    let mut imu = Lsm6dsox::new(i2c.clone(), lsm6dsox::Config::default());
    assert_eq!(imu.init(&mut NoopDelay::new()), Err(ImuError::ResetTimeout));
    i2c.done();
}

//! The hub firmware for an STM32F405 board (any STM32F405RG/VG board with an 8 MHz
//! crystal). Build with `cargo build -p dynamocap-firmware --target thumbv7em-none-eabihf
//! --release --features mcu,board-stm32f405 --bin stm32f405`; with that feature build.rs
//! links `memory/stm32f405.x` (flash 0x0800_0000 1M, RAM 0x2000_0000 128K) unless
//! `FW_BOARD` says otherwise.
//!
//! Pins and buses:
//!
//! | function | peripheral | pins | settings |
//! |---|---|---|---|
//! | ICM-42688-P #0..#2 | SPI1 | SCK PA5, MISO PA6, MOSI PA7; CS PA4, PB0, PB1 (active low) | mode 3, 8 MHz |
//! | LSM6DSOX | I2C1 | SCL PB8, SDA PB9 (4.7 kΩ pull-ups), SA0 low = 0x6A | 400 kHz fast mode |
//! | host link | USART2 TX | PA2 (RX PA3 unused) | 921600 8N1, COBS frames |
//! | sample timer | TIM2 | | 200 Hz periodic |
//! | init delays | TIM5 | | 1 MHz |
//! | timestamps | DWT cycle counter | | 168 MHz, extended to 64 bits |
//!
//! Clocks: HSE 8 MHz -> SYSCLK 168 MHz. The loop waits for the TIM2 update, samples all
//! four IMUs through the hub (offline parts are retried every 50 sets), pushes the set
//! through the SPSC queue, runs the estimator step (the IEKF over the model generated at
//! build time, `DYNAMOCAP_REPLAY_MODEL_DIR`; board sensor i feeds model IMU i, model IMUs
//! without a board sensor are absent) and writes one `EstimateFrame` per set over USART2.
//! Panics and faults reset the MCU.
#![no_std]
#![no_main]

use core::cell::RefCell;
use cortex_m::interrupt::{self, Mutex};
use cortex_m::peripheral::{DWT, SCB};
use cortex_m_rt::{entry, exception, ExceptionFrame};
#[cfg(feature = "defmt")]
use defmt_rtt as _;
use dynamocap_firmware::drivers::{icm42688, lsm6dsox, Odr};
use dynamocap_firmware::hub::{Calibration, Clock, Hub, HubConfig, SampleSet};
use dynamocap_firmware::imu::Imu;
use dynamocap_firmware::link::{encode_frame, MAX_FRAME_LEN};
use dynamocap_firmware::queue::SampleQueue;
use dynamocap_firmware::replay_step::{Stepper, Storage};
use embedded_hal_bus::spi::RefCellDevice;
use embedded_io::Write as _;
use stm32f4xx_hal::{
    i2c::{self, I2c},
    pac,
    prelude::*,
    rcc::Config as RccConfig,
    spi::{Mode, Phase, Polarity, Spi},
};

/// The filter's storage, in .bss, borrowed once by the main loop (which runs with
/// interrupts masked; it polls the timer and the UART).
static STORAGE: Mutex<RefCell<Storage>> = Mutex::new(RefCell::new(Storage::new()));

/// Number of IMUs: three ICM-42688-P on SPI1 and one LSM6DSOX on I2C1.
const IMUS: usize = 4;
/// Sample rate.
const RATE_HZ: u32 = 200;

/// Microseconds from the DWT cycle counter (168 MHz), extended past its 25.6 s wrap.
/// `now_us` must be called more often than every 25 s (the loop calls it at 200 Hz).
struct DwtClock {
    last: u32,
    high: u64,
}

impl Clock for DwtClock {
    fn now_us(&mut self) -> u64 {
        let c = DWT::cycle_count();
        if c < self.last {
            self.high += 1 << 32;
        }
        self.last = c;
        (self.high + u64::from(c)) / 168
    }
}

#[entry]
fn main() -> ! {
    let (Some(dp), Some(mut cp)) = (pac::Peripherals::take(), cortex_m::Peripherals::take()) else {
        SCB::sys_reset();
    };
    let mut rcc = dp.RCC.freeze(RccConfig::hse(8.MHz()).sysclk(168.MHz()));
    cp.DCB.enable_trace();
    cp.DWT.enable_cycle_counter();

    let gpioa = dp.GPIOA.split(&mut rcc);
    let gpiob = dp.GPIOB.split(&mut rcc);

    // USART2: the host link.
    let Ok(mut tx) = dp.USART2.tx(gpioa.pa2, 921_600.bps(), &mut rcc) else {
        SCB::sys_reset();
    };

    // SPI1 shared by three chip selects.
    let mode = Mode {
        polarity: Polarity::IdleHigh,
        phase: Phase::CaptureOnSecondTransition,
    };
    let spi = Spi::new(
        dp.SPI1,
        (Some(gpioa.pa5), Some(gpioa.pa6), Some(gpioa.pa7)),
        mode,
        8.MHz(),
        &mut rcc,
    );
    let spi_bus = RefCell::new(spi);
    let cs0 = gpioa.pa4.into_push_pull_output();
    let cs1 = gpiob.pb0.into_push_pull_output();
    let cs2 = gpiob.pb1.into_push_pull_output();
    // Driving a GPIO high cannot fail on this HAL (the error type is `Infallible`).
    let Ok(d0) = RefCellDevice::new_no_delay(&spi_bus, cs0);
    let Ok(d1) = RefCellDevice::new_no_delay(&spi_bus, cs1);
    let Ok(d2) = RefCellDevice::new_no_delay(&spi_bus, cs2);
    let icm_cfg = icm42688::Config {
        odr: Odr::Hz1000,
        ..icm42688::Config::default()
    };
    let mut icm0 = icm42688::Icm42688::new(d0, icm_cfg);
    let mut icm1 = icm42688::Icm42688::new(d1, icm_cfg);
    let mut icm2 = icm42688::Icm42688::new(d2, icm_cfg);

    // I2C1 for the LSM6DSOX.
    let i2c = I2c::new(
        dp.I2C1,
        (gpiob.pb8, gpiob.pb9),
        i2c::Mode::fast(400.kHz(), i2c::DutyCycle::Ratio2to1),
        &mut rcc,
    );
    let mut lsm = lsm6dsox::Lsm6dsox::new(
        i2c,
        lsm6dsox::Config {
            odr: Odr::Hz1000,
            ..lsm6dsox::Config::default()
        },
    );

    let delay = dp.TIM5.delay_us(&mut rcc);
    let sensors: [&mut dyn Imu; IMUS] = [&mut icm0, &mut icm1, &mut icm2, &mut lsm];
    // Per-sensor calibration would come from flash configuration; identity until then.
    let calibration = [Calibration::IDENTITY; IMUS];
    let config = HubConfig {
        period_us: 1_000_000 / RATE_HZ,
        retry_every: 50,
        check_data_ready: true,
        drdy_polls: 2,
    };
    let mut hub = Hub::new(
        sensors,
        calibration,
        config,
        DwtClock { last: 0, high: 0 },
        delay,
    );
    let _online = hub.init_all();

    let mut timer = dp.TIM2.counter_hz(&mut rcc);
    if timer.start(RATE_HZ.Hz()).is_err() {
        SCB::sys_reset();
    }

    let mut queue: SampleQueue<SampleSet<IMUS>, 8> = SampleQueue::new();
    let (mut producer, mut consumer) = queue.split();
    let mut buf = [0u8; MAX_FRAME_LEN];
    interrupt::free(|cs| {
        let mut storage = STORAGE.borrow(cs).borrow_mut();
        let Ok(mut stepper) = Stepper::new(&mut storage) else {
            SCB::sys_reset();
        };
        #[cfg(feature = "defmt")]
        defmt::info!("dynamocap hub: estimator ready, {=usize} IMUs", IMUS);
        #[cfg(feature = "defmt")]
        let mut steps: u32 = 0;
        loop {
            while timer.wait().is_err() {}
            producer.push(hub.sample());
            while let Some(set) = consumer.pop() {
                let out = stepper.step(&set);
                #[cfg(feature = "defmt")]
                {
                    steps = steps.wrapping_add(1);
                    if steps % 200 == 0 {
                        defmt::info!(
                            "{=u32} steps, queue overruns {=u32}",
                            steps,
                            producer.overruns()
                        );
                    }
                }
                if let Ok(n) = encode_frame(&out.to_frame(), &mut buf) {
                    // A failed write loses one frame; the host resynchronizes on the next 0x00.
                    let _ = tx.write_all(&buf[..n]);
                }
            }
        }
    })
}

#[exception]
unsafe fn HardFault(_ef: &ExceptionFrame) -> ! {
    SCB::sys_reset()
}

#[panic_handler]
fn panic(_info: &core::panic::PanicInfo) -> ! {
    #[cfg(feature = "defmt")]
    defmt::error!("panic: {}", defmt::Display2Format(_info));
    SCB::sys_reset()
}

//! Hub, queue and calibration tests, with fake IMUs and with the simulated ICM bus.

use dynamocap_firmware::drivers::icm42688::{Config, Icm42688};
use dynamocap_firmware::hub::{
    flags, AxisCalibration, Calibration, Clock, Hub, HubConfig, SampleSet, SensorState,
};
use dynamocap_firmware::imu::{BusErrorKind, FullScale, Imu, ImuError, ImuSample};
use dynamocap_firmware::queue::SampleQueue;
use dynamocap_firmware::sim::{Fault, FaultKind, NoDelay, SimBus, SimClock, SimIcm42688};
use embedded_hal::delay::DelayNs;
use std::cell::Cell;
use std::rc::Rc;

/// A scripted IMU: fails while `fail` is set, wrong identity while `absent` is set.
#[derive(Default)]
struct FakeImu {
    fail: Rc<Cell<bool>>,
    absent: Rc<Cell<bool>>,
    ready: Rc<Cell<bool>>,
    value: Rc<Cell<f32>>,
    inits: Rc<Cell<u32>>,
}

impl Imu for FakeImu {
    fn init(&mut self, _d: &mut dyn DelayNs) -> Result<(), ImuError> {
        self.inits.set(self.inits.get() + 1);
        if self.absent.get() {
            return Err(ImuError::WrongIdentity {
                expected: 0x47,
                found: 0xFF,
            });
        }
        if self.fail.get() {
            return Err(ImuError::Bus(BusErrorKind::Spi(
                embedded_hal::spi::ErrorKind::Other,
            )));
        }
        Ok(())
    }
    fn data_ready(&mut self) -> Result<bool, ImuError> {
        if self.fail.get() {
            return Err(ImuError::Bus(BusErrorKind::Spi(
                embedded_hal::spi::ErrorKind::Other,
            )));
        }
        Ok(self.ready.get())
    }
    fn read_sample(&mut self) -> Result<ImuSample, ImuError> {
        if self.fail.get() {
            return Err(ImuError::Bus(BusErrorKind::Spi(
                embedded_hal::spi::ErrorKind::Other,
            )));
        }
        let v = self.value.get();
        Ok(ImuSample {
            gyro: [v, 0.0, 0.0],
            acc: [0.0, 0.0, 9.8],
        })
    }
    fn full_scale(&self) -> FullScale {
        FullScale {
            gyro: 10.0,
            acc: 100.0,
        }
    }
}

struct StepClock(u64, u64);
impl Clock for StepClock {
    fn now_us(&mut self) -> u64 {
        self.0 += self.1;
        self.0
    }
}

fn fake() -> FakeImu {
    let f = FakeImu::default();
    f.ready.set(true);
    f
}

/// The tests' hub settings, each test changing what it is about: 1 kHz, retry every third
/// set, data-ready checked without extra polls.
const BASE: HubConfig = HubConfig {
    period_us: 1000,
    retry_every: 3,
    check_data_ready: true,
    drdy_polls: 0,
};

/// A hub over `sensors` with `calibration`, `cfg` and `clock`, without delays.
fn hub_of<'a, C: Clock, const N: usize>(
    sensors: [&'a mut dyn Imu; N],
    calibration: [Calibration; N],
    cfg: HubConfig,
    clock: C,
) -> Hub<'a, C, NoDelay, N> {
    Hub::new(sensors, calibration, cfg, clock, NoDelay)
}

/// [`hub_of`] the fakes, uncalibrated, with a clock that steps `step_us` per reading.
fn fake_hub<const N: usize>(
    fakes: [&mut FakeImu; N],
    cfg: HubConfig,
    step_us: u64,
) -> Hub<'_, StepClock, NoDelay, N> {
    let sensors = fakes.map(|f| f as &mut dyn Imu);
    hub_of(
        sensors,
        [Calibration::IDENTITY; N],
        cfg,
        StepClock(0, step_us),
    )
}

#[test]
fn offline_marking_and_retry() {
    let (mut a, mut b) = (fake(), fake());
    let (b_fail, b_absent, b_inits) = (b.fail.clone(), b.absent.clone(), b.inits.clone());
    let mut hub = fake_hub([&mut a, &mut b], BASE, 1000);
    assert_eq!(hub.init_all(), 0b11);

    b_fail.set(true);
    let s = hub.sample(); // b errors -> offline, NaN
    assert_eq!(s.flags, [0, flags::OFFLINE]);
    assert!(s.samples[1]
        .gyro
        .iter()
        .chain(s.samples[1].acc.iter())
        .all(|v| v.is_nan()));
    assert_eq!(s.samples[0].acc[2], 9.8);
    assert!(matches!(
        hub.status()[1].state,
        SensorState::Offline {
            reason: ImuError::Bus(_),
            ..
        }
    ));

    b_fail.set(false);
    b_absent.set(true); // comes back with the wrong identity: stays offline, reason updated
    for _ in 0..2 {
        assert_eq!(hub.sample().flags[1], flags::OFFLINE);
    }
    assert_eq!(b_inits.get(), 1);
    assert_eq!(hub.sample().flags[1], flags::OFFLINE); // 3rd set: retry fails
    assert_eq!(b_inits.get(), 2);
    assert!(matches!(
        hub.status()[1].state,
        SensorState::Offline {
            reason: ImuError::WrongIdentity { found: 0xFF, .. },
            ..
        }
    ));

    b_absent.set(false);
    assert_eq!(hub.sample().flags[1], flags::OFFLINE);
    assert_eq!(hub.sample().flags[1], flags::OFFLINE);
    let s = hub.sample(); // retry succeeds, read in the same set
    assert_eq!(s.flags[1], flags::RECOVERED);
    assert_eq!(s.online_mask(), 0b11);
    assert_eq!(hub.status()[1].errors, 2);
    assert_eq!(hub.status()[1].recoveries, 1);
    assert_eq!(hub.status()[0].errors, 0);
    assert_eq!(s.seq, 6);
}

#[test]
fn sensor_absent_at_start_is_retried() {
    let (mut a, mut b) = (fake(), fake());
    b.absent.set(true);
    let absent = b.absent.clone();
    let cfg = HubConfig {
        retry_every: 2,
        check_data_ready: false,
        ..BASE
    };
    let mut hub = fake_hub([&mut a, &mut b], cfg, 1);
    assert_eq!(hub.init_all(), 0b01);
    absent.set(false);
    assert_eq!(hub.sample().online_mask(), 0b01);
    assert_eq!(hub.sample().online_mask(), 0b11);
}

#[test]
fn saturation_and_stale_flags() {
    let mut a = fake();
    let (value, ready) = (a.value.clone(), a.ready.clone());
    let cfg = HubConfig {
        drdy_polls: 2,
        ..BASE
    };
    let mut hub = fake_hub([&mut a], cfg, 1);
    hub.init_all();
    value.set(9.99);
    assert_eq!(hub.sample().flags[0], 0);
    value.set(10.0);
    assert_eq!(hub.sample().flags[0], flags::GYRO_SATURATED);
    value.set(-12.0);
    assert_eq!(hub.sample().flags[0], flags::GYRO_SATURATED);
    value.set(f32::NAN);
    assert_eq!(hub.sample().flags[0], flags::GYRO_SATURATED);
    value.set(0.0);
    ready.set(false);
    assert_eq!(hub.sample().flags[0], flags::STALE);
    assert_eq!(hub.status()[0].saturations, 3);
    assert_eq!(hub.status()[0].stale, 1);
}

#[test]
fn poll_follows_the_rate_and_counts_missed_slots() {
    struct ManualClock(Rc<Cell<u64>>);
    impl Clock for ManualClock {
        fn now_us(&mut self) -> u64 {
            self.0.get()
        }
    }
    let now = Rc::new(Cell::new(100));
    let mut a = fake();
    let cfg = HubConfig {
        period_us: 5000,
        check_data_ready: false,
        ..BASE
    };
    let mut hub = hub_of(
        [&mut a as &mut dyn Imu],
        [Calibration::IDENTITY],
        cfg,
        ManualClock(now.clone()),
    );
    hub.init_all();
    assert_eq!(hub.poll().map(|s| s.t_us), Some(100));
    now.set(5099);
    assert!(hub.poll().is_none());
    now.set(5100);
    assert_eq!(hub.poll().map(|s| s.seq), Some(1));
    now.set(21000); // slots at 10100 and 15100 missed, 20100 taken
    assert!(hub.poll().is_some());
    assert_eq!(hub.missed_slots(), 2);
    now.set(25099);
    assert!(hub.poll().is_none());
}

#[test]
fn calibration_math() {
    let c = AxisCalibration {
        bias: [1.0, 2.0, 3.0],
        scale: [2.0, 0.5, 1.0],
        misalignment: [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], // 90° about z
    };
    // (raw - b) = [1, 2, 3] -> scaled [2, 1, 3] -> rotated [1, -2, 3]
    assert_eq!(c.apply([2.0, 4.0, 6.0]), [1.0, -2.0, 3.0]);
    assert_eq!(
        AxisCalibration::IDENTITY.apply([0.1, -0.2, 0.3]),
        [0.1, -0.2, 0.3]
    );
    let cal = Calibration {
        gyro: c,
        acc: AxisCalibration::IDENTITY,
    };
    let mut a = fake();
    a.value.set(3.0);
    let cfg = HubConfig {
        check_data_ready: false,
        ..BASE
    };
    let mut hub = hub_of([&mut a as &mut dyn Imu], [cal], cfg, StepClock(0, 1));
    hub.init_all();
    let s = hub.sample();
    // raw [3, 0, 0] - b = [2, -2, -3]; scaled [4, -1, -3]; rotated [-1, -4, -3]
    assert_eq!(s.samples[0].gyro, [-1.0, -4.0, -3.0]);
    assert_eq!(s.samples[0].acc, [0.0, 0.0, 9.8]);
}

#[test]
fn queue_overrun_is_counted_and_never_blocks() {
    let mut q: SampleQueue<SampleSet<2>, 4> = SampleQueue::new();
    let (mut p, mut c) = q.split();
    let mut set = SampleSet::<2>::EMPTY;
    for i in 0..5 {
        set.seq = i;
        let ok = p.push(set);
        assert_eq!(ok, i < 3, "capacity is Q - 1 = 3");
    }
    assert_eq!(p.overruns(), 2);
    assert_eq!(c.len(), 3);
    assert_eq!(c.pop().map(|s| s.seq), Some(0));
    set.seq = 9;
    assert!(p.push(set));
    let seqs: Vec<u32> = std::iter::from_fn(|| c.pop().map(|s| s.seq)).collect();
    assert_eq!(seqs, [1, 2, 9]);
    assert!(c.is_empty());
    assert_eq!(c.overruns(), 2);
    let _ = (p, c);
    assert_eq!(q.overruns(), 2);
}

#[test]
fn simulated_bus_through_the_real_driver() {
    // 2 parts, 3 samples (`[sample * 2 + part]`); part 1 has a bus fault at sample 1 and is absent (0xFF) at 2.
    let data = [
        [0.1, -0.2, 0.3, 0.0, 0.0, 9.80665],
        [1.0, 2.0, 3.0, 1.0, 2.0, 3.0],
        [40.0, 0.0, 0.0, 200.0, 0.0, 0.0], // sample 1, part 0: beyond ±2000 °/s and ±16 g
        [0.0; 6],
        [0.5, 0.5, 0.5, 0.5, 0.5, 0.5],
        [0.0; 6],
    ];
    let times = [0, 5000, 10000];
    let faults = [
        Fault {
            part: 1,
            from: 1,
            until: 2,
            kind: FaultKind::BusError,
        },
        Fault {
            part: 1,
            from: 2,
            until: 3,
            kind: FaultKind::Absent,
        },
    ];
    let bus = std::cell::RefCell::new(SimBus::new(&data, &times, 2, &faults));
    let mut p0 = Icm42688::new(SimIcm42688::new(&bus, 0), Config::default());
    let mut p1 = Icm42688::new(SimIcm42688::new(&bus, 1), Config::default());
    let cfg = HubConfig {
        period_us: 5000,
        retry_every: 1,
        ..BASE
    };
    let mut hub = hub_of(
        [&mut p0 as &mut dyn Imu, &mut p1],
        [Calibration::IDENTITY; 2],
        cfg,
        SimClock::new(&bus),
    );
    assert_eq!(hub.init_all(), 0b11);

    bus.borrow_mut().advance(0);
    let s = hub.sample();
    assert_eq!(s.flags, [0, 0]);
    for (got, want) in s.samples[0]
        .gyro
        .iter()
        .chain(s.samples[0].acc.iter())
        .zip(data[0].iter())
    {
        assert!((got - want).abs() < 2e-3, "{got} vs {want}"); // one LSB
    }

    bus.borrow_mut().advance(1);
    let s = hub.sample();
    assert_eq!(s.t_us, 5000);
    assert_eq!(s.flags[0], flags::ACC_SATURATED | flags::GYRO_SATURATED);
    assert_eq!(s.flags[1], flags::OFFLINE);

    bus.borrow_mut().advance(2);
    let s = hub.sample(); // retry: reads 0xFF as WHO_AM_I
    assert_eq!(s.flags[1], flags::OFFLINE);
    assert!(matches!(
        hub.status()[1].state,
        SensorState::Offline {
            reason: ImuError::WrongIdentity { found: 0xFF, .. },
            ..
        }
    ));
    bus.borrow_mut().advance(3); // past the data: the parts read zeros
    let s = hub.sample(); // fault over: re-initialized (the part lost its config), not ready yet
    assert_eq!(s.flags[1], flags::RECOVERED | flags::STALE);
    assert_eq!(s.samples[1].gyro, [0.0; 3]);
}

//! The QEMU replay loop on the host, over the same embedded trial. Prints
//! `host total checksum XXXXXXXX`; `run-qemu-tests.sh` compares it with the firmware's
//! `total checksum` line (host and Cortex-M4F must agree bit for bit). Keep the setup in
//! step with `src/bin/qemu_replay.rs`.

use dynamocap_firmware::drivers::icm42688::{Config, Icm42688};
use dynamocap_firmware::drivers::Odr;
use dynamocap_firmware::hub::{flags, Calibration, Hub, HubConfig, SampleSet};
use dynamocap_firmware::imu::Imu;
use dynamocap_firmware::link::{encode_frame, FrameDecoder, MAX_FRAME_LEN};
use dynamocap_firmware::queue::SampleQueue;
use dynamocap_firmware::replay_step::{Checksum, Stepper};
use dynamocap_firmware::sim::{Fault, FaultKind, NoDelay, SimBus, SimClock, SimIcm42688};
use std::cell::RefCell;

#[allow(dead_code)]
mod trial {
    include!(concat!(env!("OUT_DIR"), "/trial.rs"));
}
use trial::IMUS;

#[test]
fn host_replay_matches_firmware_loop() {
    let faults = [Fault {
        part: IMUS - 1,
        from: 60,
        until: 75,
        kind: FaultKind::BusError,
    }];
    let bus = RefCell::new(SimBus::new(&trial::DATA, &trial::TIMES_US, IMUS, &faults));
    let config = Config {
        odr: Odr::Hz200,
        ..Config::default()
    };
    let mut parts: Vec<Icm42688<SimIcm42688>> = (0..IMUS)
        .map(|i| Icm42688::new(SimIcm42688::new(&bus, i), config))
        .collect();
    let hub_config = HubConfig {
        period_us: 5000,
        retry_every: 10,
        check_data_ready: true,
        drdy_polls: 1,
    };
    let mut calibration = [Calibration::IDENTITY; IMUS];
    calibration[0].gyro.bias = [0.001, -0.002, 0.0005];
    let mut it = parts.iter_mut();
    let sensors: [&mut dyn Imu; IMUS] = std::array::from_fn(|_| it.next().unwrap() as &mut dyn Imu);
    let mut hub = Hub::new(
        sensors,
        calibration,
        hub_config,
        SimClock::new(&bus),
        NoDelay,
    );
    assert_eq!(hub.init_all(), (1 << IMUS) - 1);

    let mut queue: SampleQueue<SampleSet<IMUS>, 8> = SampleQueue::new();
    let (mut producer, mut consumer) = queue.split();
    let mut stepper = Stepper::new();
    let mut decoder = FrameDecoder::new();
    let mut buf = [0u8; MAX_FRAME_LEN];
    let mut total = Checksum::NEW;
    let mut offline_sets = 0;
    for k in 0..trial::STEPS {
        bus.borrow_mut().advance(k);
        assert!(producer.push(hub.sample()));
        while let Some(set) = consumer.pop() {
            if set.flags[IMUS - 1] & flags::OFFLINE != 0 {
                offline_sets += 1;
            }
            let out = stepper.step(&set);
            assert!(out.error.is_none());
            total.word(out.checksum);
            let frame = out.to_frame();
            let n = encode_frame(&frame, &mut buf).unwrap();
            assert_eq!(decoder.decode(&buf[..n]).collect::<Vec<_>>(), vec![frame]);
        }
    }
    assert_eq!(consumer.overruns(), 0);
    if trial::STEPS >= 80 {
        assert_eq!(
            offline_sets, 20,
            "offline from sample 60, retried at 70 (fails) and 80"
        );
        assert_eq!(hub.status()[IMUS - 1].recoveries, 1);
    }
    println!("host total checksum {:08x}", total.0);
}

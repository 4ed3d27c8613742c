//! Replays a recorded (or, by default, synthetic) trial under QEMU (`mps2-an386`) through
//! the real driver path: one simulated ICM-42688-P per trial IMU on a simulated SPI bus
//! answers the register protocol; the ICM-42688-P driver initializes and reads them; the
//! hub samples, calibrates and flags; sample sets go through the SPSC queue; each set is
//! passed to `replay_step::Stepper::step`; each output is framed with the link module and
//! decoded back as a self-check.
//!
//! A bus fault is injected on the last IMU for samples 60..75 to exercise offline marking
//! and the retry. Prints one `step` line per set and a summary, then exits 0 (any failed
//! self-check exits 2; a HardFault exits 3; a panic exits 1).
#![no_std]
#![no_main]

use core::cell::RefCell;
use cortex_m_rt::{entry, exception, ExceptionFrame};
use cortex_m_semihosting::hprintln;
use dynamocap_firmware::drivers::icm42688::{Config, Icm42688};
use dynamocap_firmware::drivers::Odr;
use dynamocap_firmware::hub::{Calibration, Hub, HubConfig, SampleSet};
use dynamocap_firmware::imu::Imu;
use dynamocap_firmware::link::{encode_frame, FrameDecoder, MAX_FRAME_LEN};
use dynamocap_firmware::queue::SampleQueue;
use dynamocap_firmware::replay_step::{Checksum, Stepper};
use dynamocap_firmware::rt;
use dynamocap_firmware::sim::{Fault, FaultKind, NoDelay, SimBus, SimClock, SimIcm42688};

mod trial {
    include!(concat!(env!("OUT_DIR"), "/trial.rs"));
}
use trial::IMUS;

const QUEUE: usize = 8;
/// Steps whose `step` call is measured in an icount window.
const MEASURED_STEPS: u32 = 3;

static FAULTS: [Fault; 1] = [Fault {
    part: IMUS - 1,
    from: 60,
    until: 75,
    kind: FaultKind::BusError,
}];

#[entry]
fn main() -> ! {
    let stack_at_main = rt::stack_high_water();
    hprintln!(
        "qemu_replay: {} IMUs x {} samples, names {:?}",
        IMUS,
        trial::STEPS,
        trial::NAMES
    );

    let bus = RefCell::new(SimBus::new(&trial::DATA, &trial::TIMES_US, IMUS, &FAULTS));
    let config = Config {
        odr: Odr::Hz200,
        ..Config::default()
    };
    let mut parts: [Icm42688<SimIcm42688>; IMUS] =
        core::array::from_fn(|i| Icm42688::new(SimIcm42688::new(&bus, i), config));
    let hub_config = HubConfig {
        period_us: 5000,
        retry_every: 10,
        check_data_ready: true,
        drdy_polls: 1,
    };
    let mut calibration = [Calibration::IDENTITY; IMUS];
    calibration[0].gyro.bias = [0.001, -0.002, 0.0005];
    let mut iter = parts.iter_mut();
    let sensors: [&mut dyn Imu; IMUS] = core::array::from_fn(|_| match iter.next() {
        Some(p) => p as &mut dyn Imu,
        None => unreachable_exit(),
    });
    let mut hub = Hub::new(
        sensors,
        calibration,
        hub_config,
        SimClock::new(&bus),
        NoDelay,
    );
    let up = rt::measured(|| hub.init_all());
    hprintln!("init: online mask {:#x}", up);

    let mut queue: SampleQueue<SampleSet<IMUS>, QUEUE> = SampleQueue::new();
    let (mut producer, mut consumer) = queue.split();
    let mut stepper = Stepper::new();
    let mut decoder = FrameDecoder::new();
    let mut frame_buf = [0u8; MAX_FRAME_LEN];
    let mut total = Checksum::NEW;
    let mut failures = 0u32;
    let mut step_stack = 0usize;
    let mut frame_bytes = 0usize;

    for k in 0..trial::STEPS {
        if let Ok(mut b) = bus.try_borrow_mut() {
            b.advance(k);
        }
        let set = if k == 0 {
            rt::measured(|| hub.sample())
        } else {
            hub.sample()
        };
        producer.push(set);
        while let Some(set) = consumer.pop() {
            let out = if set.seq < MEASURED_STEPS {
                let (o, used) = rt::stack_used_by(|| rt::measured(|| stepper.step(&set)));
                step_stack = step_stack.max(used);
                o
            } else {
                stepper.step(&set)
            };
            total.word(out.checksum);
            let frame = out.to_frame();
            let n = if set.seq == 0 {
                rt::measured(|| encode_frame(&frame, &mut frame_buf))
            } else {
                encode_frame(&frame, &mut frame_buf)
            };
            match n {
                Ok(n) => {
                    frame_bytes = frame_bytes.max(n);
                    let mut got = 0;
                    for f in decoder.decode(&frame_buf[..n]) {
                        got += 1;
                        if f != frame {
                            failures += 1;
                        }
                    }
                    if got != 1 {
                        failures += 1;
                    }
                }
                Err(_) => failures += 1,
            }
            if out.error.is_some() {
                failures += 1;
            }
            hprintln!(
                "step {} t={} online={:#x} flags={:?} res={} chk={:08x}",
                out.seq,
                out.t,
                out.online,
                set.flags,
                out.residual_rms,
                out.checksum
            );
        }
    }

    let st = hub.status();
    for (i, s) in st.iter().enumerate() {
        hprintln!(
            "imu {} {}: errors={} recoveries={} saturations={} stale={} state={:?}",
            i,
            trial::NAMES[i],
            s.errors,
            s.recoveries,
            s.saturations,
            s.stale,
            s.state
        );
    }
    let ds = decoder.stats();
    hprintln!(
        "link: frames={} errors={} max_frame_bytes={}",
        ds.frames,
        ds.errors(),
        frame_bytes
    );
    hprintln!("queue: overruns={}", consumer.overruns());
    hprintln!(
        "stack: at main {} B, step {} B, high-water {} B",
        stack_at_main,
        step_stack,
        rt::stack_high_water()
    );
    hprintln!("total checksum {:08x}", total.0);
    if ds.frames as usize != trial::STEPS || failures != 0 {
        hprintln!("FAILED: {} self-check failures", failures);
        rt::exit(2)
    }
    hprintln!("qemu_replay: OK");
    rt::exit(0)
}

fn unreachable_exit() -> ! {
    hprintln!("internal error: sensor array");
    rt::exit(2)
}

#[exception]
unsafe fn HardFault(ef: &ExceptionFrame) -> ! {
    hprintln!("HARDFAULT pc={:#010x} lr={:#010x}", ef.pc(), ef.lr());
    rt::exit(3)
}

#[exception]
unsafe fn DefaultHandler(irqn: i16) {
    hprintln!("unexpected exception {}", irqn);
    rt::exit(4)
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic: {}", info);
    rt::exit(1)
}

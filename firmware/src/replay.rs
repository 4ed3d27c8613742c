//! The replay loop shared by the QEMU binary (`qemu_replay`) and the host test
//! (`tests/replay.rs`), so both run literally the same code on the same embedded trial.
//!
//! One simulated ICM-42688-P per model IMU on a simulated SPI bus answers the register
//! protocol with the trial's readings (converted to register counts at the ranges in
//! [`trial::GYRO_FS_SEL`] / [`trial::ACCEL_FS_SEL`], so quantized like a real part); the
//! ICM-42688-P driver initializes and reads them; the hub samples, timestamps and flags;
//! sample sets go through the SPSC queue; each set goes through [`Stepper::step`] (the
//! estimator); each estimate is framed with [`crate::link`] and decoded back as a
//! self-check. A bus fault is injected on the last IMU for samples 60..75 to exercise
//! offline marking (NaN blocks, skipped by the filter) and the retry.
//!
//! Measurement order (the QEMU binary opens one icount window per [`Hooks::measure`] and
//! per [`Hooks::step`]): `init_all`, the first `hub.sample`, every step in order, then one
//! `encode_frame`.
//!
//! Output goes through [`Hooks::print`]: one `step` line per set and a summary, identical
//! text on host and target.

use crate::drivers::icm42688::{AccelRange, Config, GyroRange, Icm42688};
use crate::drivers::Odr;
use crate::hub::{Calibration, Hub, HubConfig, SampleSet};
use crate::imu::Imu;
use crate::link::{encode_frame, FrameDecoder, MAX_FRAME_LEN};
use crate::queue::SampleQueue;
use crate::replay_step::{
    config, Checksum, StepOutput, Stepper, Storage, BUFFER_LEN, DOF, MODEL_IMUS,
};
use crate::sim::{Fault, FaultKind, NoDelay, SimBus, SimClock, SimIcm42688};
use core::cell::RefCell;
use core::fmt::Arguments;

/// The embedded trial (`OUT_DIR/trial.rs`, written by `build.rs`).
pub mod trial {
    include!(concat!(env!("OUT_DIR"), "/trial.rs"));
}

/// IMUs replayed (= the model's IMUs).
pub const IMUS: usize = trial::IMUS;
const _: () = assert!(IMUS == MODEL_IMUS, "trial and model IMU counts differ");
const QUEUE: usize = 8;

/// Sample set `k` of the embedded trial with its recorded f32 readings as they are (no
/// register quantization, every IMU online): for driving the estimator directly.
pub fn recorded_set(k: usize) -> SampleSet<IMUS> {
    let mut set = SampleSet::<IMUS> {
        seq: k as u32,
        t_us: u64::from(trial::TIMES_US[k]),
        samples: [crate::imu::ImuSample::NAN; IMUS],
        flags: [0; IMUS],
    };
    for (i, s) in set.samples.iter_mut().enumerate() {
        let d = &trial::DATA[k * IMUS + i];
        s.gyro = [d[0], d[1], d[2]];
        s.acc = [d[3], d[4], d[5]];
    }
    set
}

/// The injected fault: the last IMU fails with bus errors for samples 60..75.
pub static FAULTS: [Fault; 1] = [Fault {
    part: IMUS - 1,
    from: 60,
    until: 75,
    kind: FaultKind::BusError,
}];

/// What the loop calls out for: printing, and wrapping work in measurements (the QEMU
/// binary opens icount windows and measures stack use; the host does nothing).
pub trait Hooks {
    /// Prints one line (without the newline).
    fn print(&mut self, line: Arguments<'_>);
    /// Runs one estimator step; the default just calls it.
    fn step(&mut self, stepper: &mut Stepper<'_>, set: &SampleSet<IMUS>) -> StepOutput {
        stepper.step(set)
    }
    /// Runs other work worth measuring (`what` names it); the default just calls it.
    fn measure<T>(&mut self, what: &'static str, f: impl FnOnce() -> T) -> T {
        let _ = what;
        f()
    }
}

/// The outcome of a replay.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// Steps run.
    pub steps: u32,
    /// Self-check failures (frame round trip, filter errors, queue overruns, construction).
    pub failures: u32,
    /// Good frames decoded back.
    pub frames: u32,
    /// Longest frame, bytes.
    pub max_frame_bytes: usize,
    /// FNV-1a over the per-step checksums.
    pub total_checksum: u32,
    /// Steps in which the last IMU was offline.
    pub offline_sets: u32,
    /// RMS joint-angle error against the trial's ground truth over the sets with every
    /// IMU online (NaN without truth), rad.
    pub rms_q_error: f32,
    /// Filter steps with a nonzero health word.
    pub unhealthy_steps: u32,
}

fn gyro_range(bits: u8) -> GyroRange {
    GyroRange::from_bits(bits).unwrap_or(GyroRange::Dps2000)
}

fn accel_range(bits: u8) -> AccelRange {
    AccelRange::from_bits(bits).unwrap_or(AccelRange::G16)
}

/// Replays the embedded trial through drivers, hub, queue, estimator and link. `storage`
/// is the filter's storage.
pub fn run<H: Hooks>(storage: &mut Storage, hooks: &mut H) -> Summary {
    let mut sum = Summary {
        steps: 0,
        failures: 0,
        frames: 0,
        max_frame_bytes: 0,
        total_checksum: 0,
        offline_sets: 0,
        rms_q_error: f32::NAN,
        unhealthy_steps: 0,
    };
    hooks.print(format_args!(
        "qemu_replay: {} IMUs x {} samples, model {} ({} DoF), trial {}",
        IMUS,
        trial::STEPS,
        config::MODEL_NAME,
        DOF,
        trial::SOURCE
    ));
    hooks.print(format_args!(
        "config: {} iterations, {}; filter storage {} f32 ({} B)",
        config::filter_config().max_iterations,
        config::CONFIG_SOURCE,
        BUFFER_LEN,
        4 * BUFFER_LEN
    ));
    hooks.print(format_args!(
        "ranges: gyro FS_SEL {:?}, accel FS_SEL {:?}",
        trial::GYRO_FS_SEL,
        trial::ACCEL_FS_SEL
    ));

    let bus = RefCell::new(SimBus::new(&trial::DATA, &trial::TIMES_US, IMUS, &FAULTS));
    let mut parts: [Icm42688<SimIcm42688>; IMUS] = core::array::from_fn(|i| {
        let cfg = Config {
            odr: Odr::Hz200,
            gyro_range: gyro_range(trial::GYRO_FS_SEL[i]),
            accel_range: accel_range(trial::ACCEL_FS_SEL[i]),
            ..Config::default()
        };
        Icm42688::new(SimIcm42688::new(&bus, i), cfg)
    });
    let hub_config = HubConfig {
        period_us: trial::PERIOD_US,
        retry_every: 10,
        check_data_ready: true,
        drdy_polls: 1,
    };
    let sensors: [&mut dyn Imu; IMUS] = parts.each_mut().map(|p| p as &mut dyn Imu);
    let mut hub = Hub::new(
        sensors,
        [Calibration::IDENTITY; IMUS],
        hub_config,
        SimClock::new(&bus),
        NoDelay,
    );
    let up = hooks.measure("init_all", || hub.init_all());
    hooks.print(format_args!("init: online mask {:#x}", up));
    if up != (1 << IMUS) - 1 {
        sum.failures += 1;
    }

    let mut stepper = match Stepper::new(storage) {
        Ok(s) => s,
        Err(e) => {
            hooks.print(format_args!("FAILED: filter construction: {}", e));
            sum.failures += 1;
            return sum;
        }
    };
    let mut queue: SampleQueue<SampleSet<IMUS>, QUEUE> = SampleQueue::new();
    let (mut producer, mut consumer) = queue.split();
    let mut decoder = FrameDecoder::new();
    let mut frame_buf = [0u8; MAX_FRAME_LEN];
    let mut total = Checksum::NEW;
    let mut err2 = 0.0f32;
    let mut err_n = 0u32;
    let mut last = None;

    for k in 0..trial::STEPS {
        if let Ok(mut b) = bus.try_borrow_mut() {
            b.advance(k);
        }
        let set = if k == 0 {
            hooks.measure("hub.sample", || hub.sample())
        } else {
            hub.sample()
        };
        if !producer.push(set) {
            sum.failures += 1;
        }
        while let Some(set) = consumer.pop() {
            let out = hooks.step(&mut stepper, &set);
            sum.steps += 1;
            total.word(out.checksum);
            if set.flags[IMUS - 1] & crate::hub::flags::OFFLINE != 0 {
                sum.offline_sets += 1;
            }
            if out.diag.health != 0 {
                sum.unhealthy_steps += 1;
            }
            if let Some(e) = out.error {
                hooks.print(format_args!("FAILED: step {}: {}", out.seq, e));
                sum.failures += 1;
            }
            // Error against the truth only while every IMU delivers (a joint whose only
            // IMU is offline is unobservable and drifts by design).
            let all_online = set.online_mask() == (1 << IMUS) - 1;
            if let (true, Some(truth)) = (all_online, trial::TRUTH_Q.get(out.seq as usize)) {
                for (e, t) in out.q.iter().zip(truth) {
                    if t.is_finite() {
                        err2 += (e - t) * (e - t);
                        err_n += 1;
                    }
                }
            }
            let frame = out.to_frame();
            match encode_frame(&frame, &mut frame_buf) {
                Ok(n) => {
                    sum.max_frame_bytes = sum.max_frame_bytes.max(n);
                    let mut got = 0;
                    for f in decoder.decode(&frame_buf[..n]) {
                        got += 1;
                        if f != frame {
                            sum.failures += 1;
                        }
                    }
                    if got != 1 {
                        sum.failures += 1;
                    }
                }
                Err(_) => sum.failures += 1,
            }
            last = Some(frame);
            hooks.print(format_args!(
                "step {} t_us={} online={:#x} it={} health={:#x} used={} skipped={} q_urad={} chk={:08x}",
                out.seq,
                (out.t * 1e6) as i64,
                out.online,
                out.diag.iterations,
                out.diag.health,
                out.diag.blocks_used,
                out.diag.blocks_skipped,
                Micro(&out.q),
                out.checksum
            ));
        }
    }
    if let Some(f) = last {
        // Measured once: the cost of framing one estimate.
        if hooks
            .measure("encode_frame", || encode_frame(&f, &mut frame_buf))
            .is_err()
        {
            sum.failures += 1;
        }
    }
    if consumer.overruns() != 0 {
        sum.failures += 1;
    }
    sum.frames = decoder.stats().frames;
    if sum.frames != sum.steps || sum.steps as usize != trial::STEPS {
        sum.failures += 1;
    }
    sum.total_checksum = total.0;
    if err_n > 0 {
        sum.rms_q_error = libm::sqrtf(err2 / err_n as f32);
    }

    for (i, s) in hub.status().iter().enumerate() {
        hooks.print(format_args!(
            "imu {} {}: errors={} recoveries={} saturations={} stale={} state={:?}",
            i,
            trial::NAMES[i],
            s.errors,
            s.recoveries,
            s.saturations,
            s.stale,
            s.state
        ));
    }
    let c = stepper.filter().counters();
    hooks.print(format_args!(
        "filter: steps={} skipped_blocks={} rejected_blocks={} recoveries={} unhealthy_steps={}",
        c.steps, c.skipped_blocks, c.rejected_blocks, c.recoveries, sum.unhealthy_steps
    ));
    hooks.print(format_args!(
        "link: frames={} errors={} max_frame_bytes={}",
        sum.frames,
        decoder.stats().errors(),
        sum.max_frame_bytes
    ));
    hooks.print(format_args!(
        "truth: rms q error {} urad over {} values (sets with all IMUs online)",
        Micro(&[sum.rms_q_error]),
        err_n
    ));
    hooks.print(format_args!("total checksum {:08x}", sum.total_checksum));
    sum
}

/// Values printed as whole micro-units (`[a, b, ..]`, `nan` for a non-finite value): integer
/// formatting only, so the firmware carries no float-printing code (about 17 KB of flash).
/// Bit-exactness is checked on the checksum, not on these lines.
struct Micro<'a>(&'a [f32]);

impl core::fmt::Display for Micro<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("[")?;
        for (i, v) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            if v.is_finite() {
                write!(f, "{}", libm::round(*v as f64 * 1e6) as i64)?;
            } else {
                f.write_str("nan")?;
            }
        }
        f.write_str("]")
    }
}

//! The sensor hub: samples several IMUs together at a configured rate, timestamps the
//! set, applies per-sensor calibration, flags saturation, and keeps running when a sensor
//! fails: a sensor that errors (bus error, wrong identity, reset timeout) is marked
//! offline with the reason, its values become NaN (so the filter skips that block), and
//! the hub re-initializes it every `retry_every` sample sets until it answers again.

use crate::imu::{Imu, ImuError, ImuSample};
use embedded_hal::delay::DelayNs;

/// A monotonic microsecond time source for the sample timestamps.
pub trait Clock {
    /// Microseconds since an arbitrary epoch; must not decrease.
    fn now_us(&mut self) -> u64;
}

/// Calibration of one 3-axis sensor: `out = M · (s ∘ (raw − b))`, i.e. subtract the bias,
/// scale each axis, then correct axis misalignment (and any mounting rotation) with `M`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisCalibration {
    /// Bias `b` in output units (rad/s or m/s^2), subtracted first.
    pub bias: [f32; 3],
    /// Per-axis scale factor `s`.
    pub scale: [f32; 3],
    /// Misalignment matrix `M` (row-major).
    pub misalignment: [[f32; 3]; 3],
}

impl AxisCalibration {
    /// No correction.
    pub const IDENTITY: AxisCalibration = AxisCalibration {
        bias: [0.0; 3],
        scale: [1.0; 3],
        misalignment: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    };

    /// Applies the calibration to one reading.
    pub fn apply(&self, raw: [f32; 3]) -> [f32; 3] {
        let mut v = [0.0f32; 3];
        for (i, x) in v.iter_mut().enumerate() {
            *x = self.scale[i] * (raw[i] - self.bias[i]);
        }
        let m = &self.misalignment;
        [
            m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
            m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
        ]
    }
}

impl Default for AxisCalibration {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// Calibration of one IMU.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Calibration {
    /// Gyro calibration.
    pub gyro: AxisCalibration,
    /// Accelerometer calibration.
    pub acc: AxisCalibration,
}

impl Calibration {
    /// No correction.
    pub const IDENTITY: Calibration = Calibration {
        gyro: AxisCalibration::IDENTITY,
        acc: AxisCalibration::IDENTITY,
    };

    /// Applies both parts.
    pub fn apply(&self, s: &ImuSample) -> ImuSample {
        ImuSample {
            gyro: self.gyro.apply(s.gyro),
            acc: self.acc.apply(s.acc),
        }
    }
}

/// Hub configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HubConfig {
    /// Sample period, µs (e.g. 5000 for 200 Hz).
    pub period_us: u32,
    /// Re-initialize an offline sensor every this many sample sets (0 is treated as 1).
    pub retry_every: u32,
    /// Check each sensor's data-ready status before reading it.
    pub check_data_ready: bool,
    /// How many extra times to poll data-ready before reading anyway (the set is then
    /// flagged [`flags::STALE`] for that sensor).
    pub drdy_polls: u8,
}

impl Default for HubConfig {
    /// 200 Hz, retry every 50 sets (4 Hz), data-ready checked with 2 extra polls.
    fn default() -> Self {
        HubConfig {
            period_us: 5000,
            retry_every: 50,
            check_data_ready: true,
            drdy_polls: 2,
        }
    }
}

/// Per-sensor flag bits of a [`SampleSet`].
pub mod flags {
    /// The sensor is offline; its values are NaN.
    pub const OFFLINE: u8 = 1 << 0;
    /// At least one gyro axis read at full scale.
    pub const GYRO_SATURATED: u8 = 1 << 1;
    /// At least one accelerometer axis read at full scale.
    pub const ACC_SATURATED: u8 = 1 << 2;
    /// Data-ready was not seen; the values may repeat the previous sample.
    pub const STALE: u8 = 1 << 3;
    /// The sensor came back online in this set (after a successful retry).
    pub const RECOVERED: u8 = 1 << 4;
}

/// One set of simultaneous samples from all sensors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleSet<const N: usize> {
    /// Sequence number of the set (increments by one per set).
    pub seq: u32,
    /// Timestamp at the start of the set, µs.
    pub t_us: u64,
    /// Calibrated samples; NaN for offline sensors.
    pub samples: [ImuSample; N],
    /// [`flags`] per sensor.
    pub flags: [u8; N],
}

impl<const N: usize> SampleSet<N> {
    /// An empty set (all NaN, all offline).
    pub const EMPTY: SampleSet<N> = SampleSet {
        seq: 0,
        t_us: 0,
        samples: [ImuSample::NAN; N],
        flags: [flags::OFFLINE; N],
    };

    /// Bit i set = sensor i delivered data.
    pub fn online_mask(&self) -> u32 {
        let mut m = 0;
        for (i, f) in self.flags.iter().enumerate() {
            if f & flags::OFFLINE == 0 {
                m |= 1 << i;
            }
        }
        m
    }
}

/// Whether a sensor is delivering data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SensorState {
    /// Delivering data.
    Online,
    /// Not delivering data.
    Offline {
        /// The error that took it offline (or the latest failed retry).
        reason: ImuError,
        /// Sample sets until the next re-initialization attempt.
        retry_in: u32,
    },
}

/// Per-sensor health counters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SensorStatus {
    /// Current state.
    pub state: SensorState,
    /// Errors seen (reads and failed inits).
    pub errors: u32,
    /// Successful recoveries after being offline.
    pub recoveries: u32,
    /// Sets with a saturated axis.
    pub saturations: u32,
    /// Sets flagged stale.
    pub stale: u32,
}

impl SensorStatus {
    const NEW: SensorStatus = SensorStatus {
        state: SensorState::Offline {
            reason: ImuError::NotInitialized,
            retry_in: 0,
        },
        errors: 0,
        recoveries: 0,
        saturations: 0,
        stale: 0,
    };
}

/// The hub over `N` sensors of any kinds.
pub struct Hub<'a, C, D, const N: usize> {
    sensors: [&'a mut dyn Imu; N],
    calibration: [Calibration; N],
    status: [SensorStatus; N],
    config: HubConfig,
    clock: C,
    delay: D,
    seq: u32,
    next_due_us: Option<u64>,
    missed: u32,
}

impl<'a, C: Clock, D: DelayNs, const N: usize> Hub<'a, C, D, N> {
    /// Builds a hub; call [`Hub::init_all`] before sampling.
    pub fn new(
        sensors: [&'a mut dyn Imu; N],
        calibration: [Calibration; N],
        config: HubConfig,
        clock: C,
        delay: D,
    ) -> Self {
        Hub {
            sensors,
            calibration,
            status: [SensorStatus::NEW; N],
            config,
            clock,
            delay,
            seq: 0,
            next_due_us: None,
            missed: 0,
        }
    }

    fn retry_every(&self) -> u32 {
        self.config.retry_every.max(1)
    }

    fn go_offline(&mut self, i: usize, reason: ImuError) {
        self.status[i].errors = self.status[i].errors.saturating_add(1);
        self.status[i].state = SensorState::Offline {
            reason,
            retry_in: self.retry_every(),
        };
    }

    /// Initializes every sensor; returns the mask of sensors that came up (bit i = sensor
    /// i). The others are offline with their error and will be retried while sampling.
    pub fn init_all(&mut self) -> u32 {
        let mut mask = 0;
        for i in 0..N {
            match self.sensors[i].init(&mut self.delay) {
                Ok(()) => {
                    self.status[i].state = SensorState::Online;
                    mask |= 1 << i;
                }
                Err(e) => self.go_offline(i, e),
            }
        }
        mask
    }

    /// Per-sensor status.
    pub fn status(&self) -> &[SensorStatus; N] {
        &self.status
    }

    /// The configuration.
    pub fn config(&self) -> &HubConfig {
        &self.config
    }

    /// Sample slots skipped by [`Hub::poll`] because it was called too late.
    pub fn missed_slots(&self) -> u32 {
        self.missed
    }

    /// The clock (e.g. to read the time between sets).
    pub fn clock_mut(&mut self) -> &mut C {
        &mut self.clock
    }

    /// Reads one sensor; `Err` takes it offline.
    fn read_one(&mut self, i: usize) -> Result<(ImuSample, u8), ImuError> {
        let mut f = 0u8;
        if self.config.check_data_ready {
            let mut ready = self.sensors[i].data_ready()?;
            let mut polls = self.config.drdy_polls;
            while !ready && polls > 0 {
                polls -= 1;
                ready = self.sensors[i].data_ready()?;
            }
            if !ready {
                f |= flags::STALE;
            }
        }
        let raw = self.sensors[i].read_sample()?;
        let fs = self.sensors[i].full_scale();
        // A raw count of +32767 converts to exactly `fs`; -32768 to slightly more.
        let lim_g = fs.gyro * 0.9999;
        let lim_a = fs.acc * 0.9999;
        // NaN counts as saturated (not a usable reading).
        let saturated = |v: &f32, lim: f32| v.is_nan() || v.abs() >= lim;
        if raw.gyro.iter().any(|v| saturated(v, lim_g)) {
            f |= flags::GYRO_SATURATED;
        }
        if raw.acc.iter().any(|v| saturated(v, lim_a)) {
            f |= flags::ACC_SATURATED;
        }
        Ok((self.calibration[i].apply(&raw), f))
    }

    /// Samples all sensors now (call from a timer interrupt, or use [`Hub::poll`]).
    pub fn sample(&mut self) -> SampleSet<N> {
        let t_us = self.clock.now_us();
        let mut set = SampleSet {
            seq: self.seq,
            t_us,
            samples: [ImuSample::NAN; N],
            flags: [0; N],
        };
        self.seq = self.seq.wrapping_add(1);
        for i in 0..N {
            let mut recovered = false;
            if let SensorState::Offline { reason, retry_in } = self.status[i].state {
                if retry_in > 1 {
                    self.status[i].state = SensorState::Offline {
                        reason,
                        retry_in: retry_in - 1,
                    };
                } else {
                    match self.sensors[i].init(&mut self.delay) {
                        Ok(()) => {
                            self.status[i].state = SensorState::Online;
                            self.status[i].recoveries = self.status[i].recoveries.saturating_add(1);
                            recovered = true;
                        }
                        Err(e) => self.go_offline(i, e),
                    }
                }
            }
            if self.status[i].state != SensorState::Online {
                set.flags[i] = flags::OFFLINE;
                continue;
            }
            match self.read_one(i) {
                Ok((s, f)) => {
                    set.samples[i] = s;
                    set.flags[i] = f | if recovered { flags::RECOVERED } else { 0 };
                    let st = &mut self.status[i];
                    if f & (flags::GYRO_SATURATED | flags::ACC_SATURATED) != 0 {
                        st.saturations = st.saturations.saturating_add(1);
                    }
                    if f & flags::STALE != 0 {
                        st.stale = st.stale.saturating_add(1);
                    }
                }
                Err(e) => {
                    self.go_offline(i, e);
                    set.flags[i] = flags::OFFLINE;
                }
            }
        }
        set
    }

    /// Samples if the next slot of the configured rate is due, else returns `None`.
    /// Slots are on a fixed grid from the first call; if called late by more than one
    /// period the skipped slots are counted in [`Hub::missed_slots`].
    pub fn poll(&mut self) -> Option<SampleSet<N>> {
        let now = self.clock.now_us();
        let period = u64::from(self.config.period_us.max(1));
        let due = *self.next_due_us.get_or_insert(now);
        if now < due {
            return None;
        }
        let late_slots = (now - due) / period;
        self.missed = self.missed.saturating_add(late_slots as u32);
        self.next_due_us = Some(due + (late_slots + 1) * period);
        Some(self.sample())
    }
}

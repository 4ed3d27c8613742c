//! A simulated bus of ICM-42688-P parts that answer the real register protocol from
//! recorded data. The QEMU replay binary runs the real driver and hub code against it,
//! and host tests use it to check the whole sampling path end to end.
//!
//! Each [`SimIcm42688`] implements `SpiDevice` on a shared [`SimBus`] (one chip select
//! each). The bus holds one register file per part, the recorded samples (SI units; they
//! are converted to register counts at the range the driver configured, clamped to the
//! i16 range exactly like a saturating sensor) and the current sample index, which the
//! harness advances with [`SimBus::advance`]; that also raises DATA_RDY. Faults can be
//! injected per part for a range of samples.

use crate::drivers::icm42688::{
    reg, AccelRange, GyroRange, INT_STATUS_DATA_RDY, INT_STATUS_RESET_DONE, WHO_AM_I_VALUE,
};
use crate::hub::Clock;
use crate::imu::STANDARD_GRAVITY;
use core::cell::RefCell;
use embedded_hal::delay::DelayNs;
use embedded_hal::spi::{ErrorKind, ErrorType, Operation, SpiDevice};

/// Most parts on one simulated bus.
pub const MAX_PARTS: usize = 8;

/// The error a simulated part returns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SimError;

impl embedded_hal::spi::Error for SimError {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Other
    }
}

/// What an injected fault does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultKind {
    /// Every transaction fails with a bus error.
    BusError,
    /// The part does not answer: MISO floats high (reads 0xFF), writes are lost, and when
    /// it comes back it has lost its configuration (power-on reset).
    Absent,
}

/// A fault on part `part` for sample indices `from..until`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fault {
    /// Part index.
    pub part: usize,
    /// First sample index affected.
    pub from: usize,
    /// First sample index no longer affected.
    pub until: usize,
    /// Behaviour.
    pub kind: FaultKind,
}

/// The shared state of the simulated bus.
pub struct SimBus<'d> {
    /// Recorded samples, `[sample * parts + part] = [gx, gy, gz, ax, ay, az]` (rad/s, m/s^2).
    data: &'d [[f32; 6]],
    /// Timestamps per sample, µs.
    times_us: &'d [u32],
    parts: usize,
    sample: usize,
    regs: [[u8; 128]; MAX_PARTS],
    was_absent: [bool; MAX_PARTS],
    faults: &'d [Fault],
    transactions: u32,
}

fn reset_regs(r: &mut [u8; 128]) {
    *r = [0; 128];
    r[reg::WHO_AM_I as usize] = WHO_AM_I_VALUE;
    r[reg::GYRO_CONFIG0 as usize] = 0x06;
    r[reg::ACCEL_CONFIG0 as usize] = 0x06;
    r[reg::GYRO_ACCEL_CONFIG0 as usize] = 0x11;
    r[reg::INT_SOURCE0 as usize] = 0x10;
    r[reg::INT_STATUS as usize] = INT_STATUS_RESET_DONE;
}

impl<'d> SimBus<'d> {
    /// A bus with `parts` parts replaying `data` (see the field layout above) at the
    /// given timestamps. `parts` is clamped to [`MAX_PARTS`].
    pub fn new(
        data: &'d [[f32; 6]],
        times_us: &'d [u32],
        parts: usize,
        faults: &'d [Fault],
    ) -> Self {
        let mut regs = [[0u8; 128]; MAX_PARTS];
        for r in regs.iter_mut() {
            reset_regs(r);
        }
        SimBus {
            data,
            times_us,
            parts: parts.min(MAX_PARTS),
            sample: 0,
            regs,
            was_absent: [false; MAX_PARTS],
            faults,
            transactions: 0,
        }
    }

    /// Number of samples available.
    pub fn len(&self) -> usize {
        self.data
            .len()
            .checked_div(self.parts)
            .unwrap_or(0)
            .min(self.times_us.len())
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The current sample index.
    pub fn sample_index(&self) -> usize {
        self.sample
    }

    /// SPI transactions served so far.
    pub fn transactions(&self) -> u32 {
        self.transactions
    }

    /// Moves to sample `index` and raises DATA_RDY on every powered part.
    pub fn advance(&mut self, index: usize) {
        self.sample = index;
        for p in 0..self.parts {
            let r = &mut self.regs[p];
            if r[reg::PWR_MGMT0 as usize] & 0x0F != 0 {
                r[reg::INT_STATUS as usize] |= INT_STATUS_DATA_RDY;
            }
        }
    }

    fn fault(&self, part: usize) -> Option<FaultKind> {
        self.faults
            .iter()
            .find(|f| f.part == part && (f.from..f.until).contains(&self.sample))
            .map(|f| f.kind)
    }

    fn refresh_data(&mut self, part: usize) {
        let r = &mut self.regs[part];
        let idx = self.sample * self.parts + part;
        let s = self.data.get(idx).copied().unwrap_or([0.0; 6]);
        let gfs =
            GyroRange::from_bits(r[reg::GYRO_CONFIG0 as usize] >> 5).unwrap_or(GyroRange::Dps2000);
        let afs =
            AccelRange::from_bits(r[reg::ACCEL_CONFIG0 as usize] >> 5).unwrap_or(AccelRange::G16);
        let g_lsb = 32768.0 / (gfs.dps() * (core::f32::consts::PI / 180.0));
        let a_lsb = 32768.0 / (afs.g() * STANDARD_GRAVITY);
        let on = r[reg::PWR_MGMT0 as usize] & 0x0F != 0;
        for k in 0..3 {
            let acc = if on {
                to_counts(s[3 + k] * a_lsb)
            } else {
                i16::MIN
            };
            let gyr = if on {
                to_counts(s[k] * g_lsb)
            } else {
                i16::MIN
            };
            let a = reg::ACCEL_DATA_X1 as usize + 2 * k;
            let g = reg::GYRO_DATA_X1 as usize + 2 * k;
            r[a..a + 2].copy_from_slice(&acc.to_be_bytes());
            r[g..g + 2].copy_from_slice(&gyr.to_be_bytes());
        }
    }

    fn write_reg(&mut self, part: usize, addr: u8, value: u8) {
        let r = &mut self.regs[part];
        match addr {
            reg::DEVICE_CONFIG if value & 1 != 0 => reset_regs(r),
            reg::WHO_AM_I | reg::INT_STATUS => {} // read-only
            a if (a as usize) < 128 => r[a as usize] = value,
            _ => {}
        }
    }

    fn transaction(&mut self, part: usize, ops: &mut [Operation<'_, u8>]) -> Result<(), SimError> {
        self.transactions = self.transactions.wrapping_add(1);
        if part >= self.parts {
            return Err(SimError);
        }
        match self.fault(part) {
            Some(FaultKind::BusError) => return Err(SimError),
            Some(FaultKind::Absent) => {
                self.was_absent[part] = true;
                for op in ops.iter_mut() {
                    match op {
                        Operation::Read(b) | Operation::TransferInPlace(b) => b.fill(0xFF),
                        Operation::Transfer(rd, _) => rd.fill(0xFF),
                        _ => {}
                    }
                }
                return Ok(());
            }
            None => {}
        }
        if core::mem::replace(&mut self.was_absent[part], false) {
            reset_regs(&mut self.regs[part]);
        }
        // The first byte clocked out is the address (bit 7 = read); the part then auto-
        // increments through the following bytes of the transaction.
        let mut addr: Option<u8> = None;
        let mut read = false;
        for op in ops.iter_mut() {
            match op {
                Operation::Write(w) => {
                    for &b in w.iter() {
                        match addr {
                            None => {
                                read = b & 0x80 != 0;
                                addr = Some(b & 0x7F);
                                if read {
                                    self.refresh_data(part);
                                }
                            }
                            Some(a) if !read => {
                                self.write_reg(part, a, b);
                                addr = Some(a.wrapping_add(1) & 0x7F);
                            }
                            Some(a) => addr = Some(a.wrapping_add(1) & 0x7F),
                        }
                    }
                }
                Operation::Read(buf) => {
                    for b in buf.iter_mut() {
                        *b = match addr {
                            Some(a) if read => {
                                let v = self.regs[part][a as usize];
                                if a == reg::INT_STATUS {
                                    self.regs[part][a as usize] = 0; // clear on read
                                }
                                addr = Some(a.wrapping_add(1) & 0x7F);
                                v
                            }
                            _ => 0xFF,
                        };
                    }
                }
                Operation::Transfer(_, _) | Operation::TransferInPlace(_) => return Err(SimError),
                Operation::DelayNs(_) => {}
            }
        }
        Ok(())
    }
}

fn to_counts(x: f32) -> i16 {
    if x.is_nan() {
        return i16::MIN;
    }
    // round half away from zero, then saturate like the ADC
    let r = if x >= 0.0 { x + 0.5 } else { x - 0.5 };
    if r >= 32767.0 {
        32767
    } else if r <= -32768.0 {
        -32768
    } else {
        r as i16
    }
}

/// One simulated ICM-42688-P (one chip select) on a [`SimBus`].
pub struct SimIcm42688<'b, 'd> {
    bus: &'b RefCell<SimBus<'d>>,
    part: usize,
}

impl<'b, 'd> SimIcm42688<'b, 'd> {
    /// Part `part` of `bus`.
    pub fn new(bus: &'b RefCell<SimBus<'d>>, part: usize) -> Self {
        SimIcm42688 { bus, part }
    }
}

impl ErrorType for SimIcm42688<'_, '_> {
    type Error = SimError;
}

impl SpiDevice for SimIcm42688<'_, '_> {
    fn transaction(&mut self, operations: &mut [Operation<'_, u8>]) -> Result<(), SimError> {
        match self.bus.try_borrow_mut() {
            Ok(mut bus) => bus.transaction(self.part, operations),
            Err(_) => Err(SimError),
        }
    }
}

/// A [`Clock`] reading the timestamp of the bus' current sample.
pub struct SimClock<'b, 'd> {
    bus: &'b RefCell<SimBus<'d>>,
}

impl<'b, 'd> SimClock<'b, 'd> {
    /// The clock of `bus`.
    pub fn new(bus: &'b RefCell<SimBus<'d>>) -> Self {
        SimClock { bus }
    }
}

impl Clock for SimClock<'_, '_> {
    fn now_us(&mut self) -> u64 {
        match self.bus.try_borrow() {
            Ok(b) => u64::from(b.times_us.get(b.sample).copied().unwrap_or(0)),
            Err(_) => 0,
        }
    }
}

/// A delay that returns at once (simulated parts need no settling time).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoDelay;

impl DelayNs for NoDelay {
    fn delay_ns(&mut self, _ns: u32) {}
}

//! Replays the embedded trial under QEMU (`mps2-an386`) through the real driver path and
//! the estimator ([`dynamocap_firmware::replay::run`]: simulated ICM-42688-P parts on a
//! simulated SPI bus, the driver, the hub, the SPSC queue, the IEKF over the generated
//! model, the link framing with a decode self-check).
//!
//! Prints one `step` line per sample set and a summary over semihosting. Measurements:
//! one icount window per `init_all`, first `hub.sample`, every estimator step, and one
//! `encode_frame` (in that order); the stack used by each step (repainted before it) and
//! the whole-program stack high-water.
//!
//! Exit status: 0 if every self-check passed and, when the build embedded the host's
//! reference checksum (`DYNAMOCAP_REPLAY_EXPECT=<hex>` at build time, as
//! `run-qemu-tests.sh` does), the run matched it bit for bit; 5 on a checksum mismatch,
//! 2 on a failed self-check, 1 on a panic, 3 on a HardFault.
#![no_std]
#![no_main]

use core::cell::RefCell;
use core::fmt::Arguments;
use cortex_m::interrupt::{self, Mutex};
use cortex_m_rt::{entry, exception, ExceptionFrame};
use cortex_m_semihosting::hprintln;
use dynamocap_firmware::hub::SampleSet;
use dynamocap_firmware::replay::{self, trial, Hooks, IMUS};
use dynamocap_firmware::replay_step::{StepOutput, Stepper, Storage};
use dynamocap_firmware::rt;

/// The filter's storage, in .bss (zero bytes), borrowed once for the whole run.
static STORAGE: Mutex<RefCell<Storage>> = Mutex::new(RefCell::new(Storage::new()));

/// The host's total checksum for this build's trial, model and configuration.
const EXPECT: Option<&str> = option_env!("DYNAMOCAP_REPLAY_EXPECT");

struct Qemu {
    step_stack: usize,
}

impl Hooks for Qemu {
    fn print(&mut self, line: Arguments<'_>) {
        hprintln!("{}", line);
    }
    fn step(&mut self, stepper: &mut Stepper<'_>, set: &SampleSet<IMUS>) -> StepOutput {
        let (out, used) = rt::stack_used_by(|| rt::measured(|| stepper.step(set)));
        self.step_stack = self.step_stack.max(used);
        out
    }
    fn measure<T>(&mut self, _what: &'static str, f: impl FnOnce() -> T) -> T {
        rt::measured(f)
    }
}

#[entry]
fn main() -> ! {
    let stack_at_main = rt::stack_high_water();
    hprintln!(
        "icount layout: window 0 init_all, 1 hub.sample, 2..={} steps 0..={}, {} encode_frame",
        trial::STEPS + 1,
        trial::STEPS - 1,
        trial::STEPS + 2
    );
    let mut hooks = Qemu { step_stack: 0 };
    let sum = interrupt::free(|cs| {
        let mut storage = STORAGE.borrow(cs).borrow_mut();
        replay::run(&mut storage, &mut hooks)
    });
    hprintln!(
        "stack: at main {} B, step peak {} B, high-water {} B",
        stack_at_main,
        hooks.step_stack,
        rt::stack_high_water()
    );
    if sum.failures != 0 {
        hprintln!("FAILED: {} self-check failures", sum.failures);
        rt::exit(2)
    }
    match EXPECT {
        Some(e) => {
            let want = u32::from_str_radix(e.trim(), 16).ok();
            if want != Some(sum.total_checksum) {
                hprintln!(
                    "FAILED: total checksum {:08x}, host reference {} (not bit-exact)",
                    sum.total_checksum,
                    e
                );
                rt::exit(5)
            }
            hprintln!("bit-exact: total checksum equals the host reference {}", e);
        }
        None => hprintln!("no host reference embedded (DYNAMOCAP_REPLAY_EXPECT unset)"),
    }
    hprintln!("qemu_replay: OK");
    rt::exit(0)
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

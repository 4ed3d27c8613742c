//! Target-only run-time helpers for QEMU and the boards: exit status through
//! semihosting, icount window markers, and the stack high-water mark (the reset handler
//! paints the stack with `0xCCCC_CCCC`, cortex-m-rt feature `paint-stack`).
//!
//! This is the only module with `unsafe` (the semihosting call and raw reads/writes of
//! the unused stack region).

use cortex_m_rt::STACK_PAINT_VALUE;

extern "C" {
    static _stack_start: u32;
    static _stack_end: u32;
}

/// Ends the QEMU run with `code` as the process exit status (semihosting
/// SYS_EXIT_EXTENDED, which QEMU 7.2 honours for any 32-bit code; plain SYS_EXIT can only
/// report 0 or 1). On hardware without a debugger this traps; only call it under QEMU.
pub fn exit(code: u32) -> ! {
    let block: [u32; 2] = [0x2_0026 /* ADP_Stopped_ApplicationExit */, code];
    // SAFETY: SYS_EXIT_EXTENDED (0x20) takes a pointer to a 2-word parameter block, which
    // lives on our stack for the duration of the call.
    unsafe {
        cortex_m_semihosting::syscall(0x20, &block);
    }
    loop {
        cortex_m::asm::nop();
    }
}

/// Opens an instruction-count window: the QEMU icount plugin
/// (`../shared/tools/icount.sh`) looks this symbol up and snapshots its counter when
/// the function executes.
#[no_mangle]
#[inline(never)]
pub extern "C" fn icount_start() {
    cortex_m::asm::nop();
}

/// Closes an instruction-count window (the plugin prints `icount window N: X`).
#[no_mangle]
#[inline(never)]
pub extern "C" fn icount_stop() {
    cortex_m::asm::nop();
    cortex_m::asm::nop();
}

/// Runs `f` inside one icount window.
#[inline(never)]
pub fn measured<T>(f: impl FnOnce() -> T) -> T {
    icount_start();
    let r = core::hint::black_box(f());
    icount_stop();
    r
}

fn stack_bounds() -> (usize, usize) {
    // Only the addresses of the linker-script symbols are taken (safe for extern statics).
    (
        core::ptr::addr_of!(_stack_end) as usize,
        core::ptr::addr_of!(_stack_start) as usize,
    )
}

/// Peak stack use since reset, bytes: the distance from the stack top to the lowest word
/// that no longer holds the paint value. A lower bound (slots reserved but never written
/// are not seen).
pub fn stack_high_water() -> usize {
    let (end, start) = stack_bounds();
    let mut p = end;
    while p < start {
        // SAFETY: `[_stack_end, _stack_start)` is RAM reserved for the stack; reading any
        // word of it is defined (it was painted at reset).
        let w = unsafe { core::ptr::read_volatile(p as *const u32) };
        if w != STACK_PAINT_VALUE {
            break;
        }
        p += 4;
    }
    start - p
}

/// Repaints the free stack below the current stack pointer (minus a 64-byte margin for
/// this function's own frame), runs `f`, and returns its result with the peak number of
/// bytes below the caller's stack pointer that `f` used.
#[inline(never)]
pub fn stack_used_by<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let (end, _) = stack_bounds();
    let sp = cortex_m::register::msp::read() as usize;
    let top = (sp - 64) & !3;
    let mut p = end;
    while p < top {
        // SAFETY: the words between `_stack_end` and 64 bytes below the live SP are unused
        // stack (interrupt handlers that run meanwhile push and pop above what they leave).
        unsafe { core::ptr::write_volatile(p as *mut u32, STACK_PAINT_VALUE) };
        p += 4;
    }
    let r = core::hint::black_box(f());
    let mut p = end;
    while p < top {
        // SAFETY: as above, reading words of the stack region.
        if unsafe { core::ptr::read_volatile(p as *const u32) } != STACK_PAINT_VALUE {
            break;
        }
        p += 4;
    }
    (r, sp - p)
}

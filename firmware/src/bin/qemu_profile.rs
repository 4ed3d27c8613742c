//! Where the estimator's instructions go, under QEMU with the icount plugin.
//!
//! Runs the first `PROFILE_STEPS` samples of the embedded trial straight into the
//! estimator (no hub) with the generated model wrapped so that every model call is one
//! icount window, and prints one label per window in order (`win <label>`), so a script
//! can attribute the windows: `derivatives` (forward dynamics + sensors with their exact
//! Jacobians: the generated derivative code), `forward_dynamics`, `sensors`
//! (line-search / cost evaluations), `mass_matrix`, `inverse_dynamics`. Then it measures
//! kernels alone: `step` (a whole step, for the total), `sinf+cosf x12` (the trig of one
//! kernel call on 6 joints), and `factor+inverse nx` (one equilibrated Cholesky
//! factorization plus inverse of an `nx x nx` information matrix). Everything between
//! model windows inside a step is the filter's own linear algebra.
#![no_std]
#![no_main]

use core::cell::RefCell;
use cortex_m::interrupt::{self, Mutex};
use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use dynamocap_estimator::linalg::{factor_equilibrated, inverse_equilibrated};
use dynamocap_estimator::DynamicsModel;
use dynamocap_firmware::replay::{recorded_set, trial};
use dynamocap_firmware::replay_step::{ReplayModel, Stepper, Storage, DIMS};
use dynamocap_firmware::rt;

const PROFILE_STEPS: usize = 40;
const NX: usize = DIMS.state_len();

static STORAGE: Mutex<RefCell<Storage>> = Mutex::new(RefCell::new(Storage::new()));

/// The generated model with every call in an icount window.
struct Windowed(ReplayModel);

fn win<T>(label: &str, f: impl FnOnce() -> T) -> T {
    hprintln!("win {}", label);
    rt::measured(f)
}

impl DynamicsModel<f32> for Windowed {
    fn dof(&self) -> usize {
        DynamicsModel::<f32>::dof(&self.0)
    }
    fn imu_count(&self) -> usize {
        DynamicsModel::<f32>::imu_count(&self.0)
    }
    fn marker_count(&self) -> usize {
        DynamicsModel::<f32>::marker_count(&self.0)
    }
    // One window per call; forward_dynamics_derivatives keeps its default (through
    // `derivatives`), as the generated model's own implementation does.
    dynamocap_estimator::forward_dynamics_methods!(required f32, |self| self.0, around win);
}

#[entry]
fn main() -> ! {
    let steps = PROFILE_STEPS.min(trial::STEPS);
    interrupt::free(|cs| {
        let mut storage = STORAGE.borrow(cs).borrow_mut();
        let Ok(mut s) = Stepper::with_model(Windowed(ReplayModel), &mut storage) else {
            hprintln!("filter construction failed");
            rt::exit(2)
        };
        for k in 0..steps {
            hprintln!("profile step {}", k);
            let out = s.step(&recorded_set(k));
            core::hint::black_box(out);
        }
    });
    // Whole steps of the plain model, for the totals.
    interrupt::free(|cs| {
        let mut storage = STORAGE.borrow(cs).borrow_mut();
        let Ok(mut s) = Stepper::new(&mut storage) else {
            rt::exit(2)
        };
        for k in 0..steps {
            let set = recorded_set(k);
            core::hint::black_box(win("step", || s.step(&set)));
        }
    });
    let q = core::hint::black_box([0.3f32, -0.7, 1.1, 0.2, -1.4, 0.9]);
    core::hint::black_box(win("sinf+cosf x12", || {
        let mut acc = 0.0f32;
        for x in q {
            acc += libm::sinf(x) + libm::cosf(x);
        }
        acc
    }));
    // A well-conditioned SPD matrix of the filter's size.
    let mut a = [0.0f32; NX * NX];
    for i in 0..NX {
        for j in 0..NX {
            a[i * NX + j] =
                1.0 / (1.0 + (i as f32 - j as f32).abs()) + if i == j { NX as f32 } else { 0.0 };
        }
    }
    let mut scale = [0.0f32; NX];
    let mut inv = [0.0f32; NX * NX];
    let mut col = [0.0f32; NX];
    let a = core::hint::black_box(a);
    let r = win("factor+inverse nx", || {
        let mut l = a;
        let ok = factor_equilibrated(&mut l, NX, &mut scale).is_ok();
        inverse_equilibrated(&l, NX, &scale, &mut inv, &mut col);
        ok
    });
    hprintln!("profile: nx={} steps={} ok={}", NX, steps, r);
    rt::exit(0)
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic: {}", info);
    rt::exit(1)
}

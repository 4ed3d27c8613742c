//! Link check: `dynamocap-estimator` and a generated model in a Cortex-M4F binary with
//! no global allocator. If anything in the estimator, the generated model code or this
//! crate uses `alloc`, linking fails with "no global memory allocator found". Not meant
//! to be run (it would run one filter step and exit under QEMU).
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use dynamocap_estimator::{FilterConfig, FilterDims, Iekf, Measurements};
use dynamocap_firmware::replay_step::model::replay_model::ReplayModel;
use dynamocap_firmware::replay_step::{Storage, DIMS, DOF};

#[entry]
fn main() -> ! {
    let mut storage = Storage::new();
    let dims: FilterDims = DIMS;
    let x0 = [0.0f32; 3 * DOF];
    if let Ok(mut f) = Iekf::new(
        ReplayModel,
        dims,
        FilterConfig::default_imu(),
        &mut storage.scalars,
        &mut storage.blocks,
        &x0,
    ) {
        let _ = f.step(0.0, &Measurements::none());
        core::hint::black_box(f.state());
    }
    dynamocap_firmware::rt::exit(0)
}

#[panic_handler]
fn panic(_info: &core::panic::PanicInfo) -> ! {
    dynamocap_firmware::rt::exit(1)
}

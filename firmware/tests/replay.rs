//! The replay loop on the host, over the same embedded trial, model and configuration as
//! the `qemu_replay` binary (same library code: `dynamocap_firmware::replay::run`).
//! Prints every `step` line and `host total checksum XXXXXXXX`; `run-qemu-tests.sh`
//! compares them with the firmware's output (host and Cortex-M4F must agree bit for bit)
//! and embeds the checksum in the firmware build as `DYNAMOCAP_REPLAY_EXPECT`.

use dynamocap_firmware::hub::flags;
use dynamocap_firmware::imu::ImuSample;
use dynamocap_firmware::replay::{self, trial, Hooks, IMUS};
use dynamocap_firmware::replay_step::{Stepper, Storage, DOF, MODEL_IMUS};
use std::fmt::Arguments;

struct Host;

impl Hooks for Host {
    fn print(&mut self, line: Arguments<'_>) {
        println!("{line}");
    }
}

#[test]
fn host_replay_matches_firmware_loop() {
    let mut storage = Box::new(Storage::new());
    let sum = replay::run(&mut storage, &mut Host);
    println!("host total checksum {:08x}", sum.total_checksum);
    assert_eq!(sum.failures, 0, "self-check failures");
    assert_eq!(sum.steps as usize, trial::STEPS);
    if trial::STEPS >= 80 {
        assert_eq!(
            sum.offline_sets, 20,
            "offline from sample 60, retried at 70 (fails) and 80"
        );
    }
    if trial::SOURCE.starts_with("simulated") {
        // The simulated trial starts at the true pose; the filter must track it.
        assert!(
            sum.rms_q_error < 0.02,
            "rms joint-angle error {} rad on the simulated trial",
            sum.rms_q_error
        );
    }
}

#[test]
fn offline_and_saturated_sensors_become_skipped_blocks() {
    let mut storage = Box::new(Storage::new());
    let mut s = Stepper::new(&mut storage).unwrap();
    let mut set = replay::recorded_set(0);
    let all = s.step(&set);
    assert_eq!(all.diag.blocks_used as usize, 2 * MODEL_IMUS);
    set.seq = 1;
    set.t_us = 10_000;
    set.flags[0] = flags::OFFLINE;
    set.samples[0] = ImuSample::NAN;
    set.flags[IMUS - 1] = flags::GYRO_SATURATED;
    let out = s.step(&set);
    assert_eq!(out.diag.blocks_used as usize, 2 * MODEL_IMUS - 3);
    assert!(out.q.iter().all(|v| v.is_finite()));
    assert_eq!(out.to_frame().q.len(), DOF);
}

/// The estimator directly on the trial's f32 readings (no register quantization, no
/// fault): prints its RMS joint-angle error for comparison with the replay's `truth:` line.
#[test]
fn estimator_on_unquantized_trial() {
    let mut storage = Box::new(Storage::new());
    let mut s = Stepper::new(&mut storage).unwrap();
    let (mut e2, mut n) = (0.0f64, 0usize);
    for k in 0..trial::STEPS {
        let out = s.step(&replay::recorded_set(k));
        assert!(out.error.is_none());
        if let Some(t) = trial::TRUTH_Q.get(k) {
            for (a, b) in out.q.iter().zip(t) {
                e2 += f64::from(a - b).powi(2);
                n += 1;
            }
        }
    }
    if n > 0 {
        println!(
            "unquantized: rms q error {} rad over {n} values",
            (e2 / n as f64).sqrt()
        );
    }
}

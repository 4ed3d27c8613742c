//! The checkpointed smoother (what `dynamocap run --smooth` uses) gives the same estimates
//! as the smoother over the whole record, bit for bit: with segments that do not divide the
//! trial, one segment, a segment longer than the trial, segments of one step, and the
//! automatic length; on a simulated arm6 trial (no ../shared) with a blackout of every IMU
//! (the motion lost and re-acquired) and a stuck accelerometer, so that the filter's
//! monitor state is carried through the copies, and with gyro-bias and registration states.

use dynamocap_codegen::{load_model_dir, LoadedModel};
use dynamocap_host::config::RunConfig;
use dynamocap_host::io::{EstimatesTable, Trial};
use dynamocap_host::pipeline::{
    run_trial, run_trial_smoothed, Precision, RunOptions, RunOutput, SmootherMemory,
};
use dynamocap_host::simulate::{simulate, Motion, NoiseModel, SimOptions};
use std::path::Path;

fn arm6() -> LoadedModel {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/arm6");
    load_model_dir(&dir, Default::default()).expect("models/arm6")
}

/// A 4 s arm6 trial at 100 Hz (401 steps) with every IMU reading NaN over 1.5-1.9 s and
/// the second IMU's accelerometer stuck over 3.0-3.8 s.
fn faulted_trial(model: &LoadedModel) -> Trial {
    let opts = SimOptions {
        motion: Motion::Sines,
        duration: 4.0,
        rate: 100.0,
        seed: 11,
        noise: NoiseModel::white(0.005, 0.05, 0.0),
        amplitude: 0.6,
        ..SimOptions::default()
    };
    let clean = simulate(model, &opts).expect("simulate");
    let stuck_imu = &model.imu_info[1].name;
    let columns = clean
        .columns()
        .iter()
        .zip(clean.data())
        .map(|(name, col)| {
            let mut col = col.clone();
            let imu = name.contains(".gyr_") || name.contains(".acc_");
            if imu {
                col[150..190].fill(f64::NAN);
            }
            if name.starts_with(&format!("{stuck_imu}.acc_")) {
                let held = col[300];
                col[300..380].fill(held);
            }
            (name.clone(), col)
        })
        .collect();
    Trial::from_columns(clean.t().to_vec(), columns).expect("trial")
}

fn config() -> RunConfig {
    let mut cfg = RunConfig::default();
    cfg.estimate.gyro_bias = true;
    cfg.estimate.imu_rotation = true;
    cfg
}

/// Every estimate column of `t`, joint after joint, as bits.
fn bits(t: &EstimatesTable) -> Vec<u64> {
    [&t.q, &t.qd, &t.tau, &t.q_std, &t.qd_std, &t.tau_std]
        .into_iter()
        .flatten()
        .flatten()
        .map(|v| v.to_bits())
        .collect()
}

fn smoothed(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    precision: Precision,
    memory: SmootherMemory,
) -> RunOutput {
    let opts = RunOptions {
        precision,
        ..RunOptions::default()
    };
    run_trial_smoothed(model, trial, cfg, &opts, memory, &mut |_, _| {}).expect("smoothed run")
}

#[test]
fn checkpointed_smoother_equals_the_whole_record_bit_for_bit() {
    let model = arm6();
    let trial = faulted_trial(&model);
    let cfg = config();
    let steps = trial.len();
    assert_eq!(steps, 401);
    let filtered = run_trial(&model, &trial, &cfg, &RunOptions::default()).expect("run");
    let c = filtered.counters;
    assert!(c.stuck_episodes >= 1 && c.skipped_blocks > 0, "{c:?}");
    let whole = smoothed(
        &model,
        &trial,
        &cfg,
        Precision::F64,
        SmootherMemory::WholeRecord,
    );
    let reference = bits(&whole.estimates);
    assert_ne!(
        reference,
        bits(&filtered.estimates),
        "the smoother must change the estimates"
    );
    let mut auto = None;
    for memory in [
        SmootherMemory::Segments(7), // 401 = 57 x 7 + 2
        SmootherMemory::Segments(1),
        SmootherMemory::Segments(steps),
        SmootherMemory::Segments(2 * steps),
        SmootherMemory::Checkpointed,
    ] {
        let out = smoothed(&model, &trial, &cfg, Precision::F64, memory);
        assert!(
            bits(&out.estimates) == reference,
            "{memory:?}: estimates differ from the whole record's"
        );
        let sm = out.smoother.expect("smoother report");
        let every = match memory {
            SmootherMemory::Segments(k) => k,
            _ => sm.segment_steps,
        };
        assert_eq!(sm.segment_steps, every, "{memory:?}");
        assert_eq!(sm.checkpoints, steps.div_ceil(every) + 1, "{memory:?}");
        assert!(sm.peak_bytes > 0 && sm.backward_seconds >= sm.rerun_seconds);
        if memory == SmootherMemory::Checkpointed {
            auto = Some(sm);
        }
    }
    // the automatic segment length holds far less than the whole record
    let (a, w) = (auto.unwrap(), whole.smoother.unwrap());
    assert!(a.peak_bytes * 3 < w.peak_bytes, "{a:?} vs {w:?}");
}

#[test]
fn checkpointed_smoother_equals_the_whole_record_in_f32() {
    let model = arm6();
    let trial = faulted_trial(&model);
    let cfg = config();
    let whole = smoothed(
        &model,
        &trial,
        &cfg,
        Precision::F32,
        SmootherMemory::WholeRecord,
    );
    let out = smoothed(
        &model,
        &trial,
        &cfg,
        Precision::F32,
        SmootherMemory::Segments(64),
    );
    assert!(bits(&out.estimates) == bits(&whole.estimates));
}

//! The daily-task motions (`simulate --motion reach|drink|comb|rom`) on the seated person's
//! arm of `model human-arm`: each runs on the right and the left model and stays within the
//! joint limits, the range-of-motion test passes within 5 deg of the shoulder's singular
//! configuration while the other tasks keep away from it, and a model without the person's
//! joints (or with a key pose outside its limits) is refused with a message.

use std::path::Path;

use dynamocap_codegen::{load_from_text, load_model_dir, LoadOptions, LoadedModel};
use dynamocap_host::human::{
    human_arm_files, Person, Sex, Side, JOINTS, SHOULDER_SINGULAR_ABDUCTION,
};
use dynamocap_host::simulate::{simulate_full, Motion, NoiseModel, SimOptions, SimOutput};

const TASKS: [Motion; 4] = [Motion::Reach, Motion::Drink, Motion::Comb, Motion::Rom];

fn person(side: Side, sex: Sex) -> LoadedModel {
    let p = Person {
        height: 1.72,
        mass: 68.0,
        sex,
        side,
    };
    let f = human_arm_files(&p).unwrap();
    load_from_text(
        Path::new("inline/person"),
        &f.model_toml,
        &f.urdf,
        LoadOptions { strict: true },
    )
    .unwrap()
}

fn run(model: &LoadedModel, motion: Motion, duration: f64) -> SimOutput {
    let opts = SimOptions {
        motion,
        duration,
        rate: 100.0,
        noise: NoiseModel::none(),
        ..SimOptions::default()
    };
    simulate_full(model, &opts).unwrap_or_else(|e| panic!("{motion}: {e}"))
}

/// The message of a simulation that must fail.
fn refusal(model: &LoadedModel, opts: &SimOptions) -> String {
    match simulate_full(model, opts) {
        Ok(_) => panic!("{} on {}: not refused", opts.motion, model.name),
        Err(e) => e.to_string(),
    }
}

#[test]
fn every_task_runs_within_the_joint_limits_on_both_sides() {
    for (side, sex) in [(Side::Right, Sex::Male), (Side::Left, Sex::Female)] {
        let model = person(side, sex);
        for motion in TASKS {
            // 30 s: more than one pass of every task
            let out = run(&model, motion, 30.0);
            let what = format!("{motion} {side:?}");
            assert!(
                out.report.warnings.is_empty(),
                "{what}: {:?}",
                out.report.warnings
            );
            let r = &out.report.ranges;
            for (i, j) in model.joint_info.iter().enumerate() {
                let (lo, hi) = j.limits.unwrap();
                assert!(
                    r.q_min[i] >= lo && r.q_max[i] <= hi,
                    "{what}: {} in [{}, {}], limits [{lo}, {hi}]",
                    j.name,
                    r.q_min[i],
                    r.q_max[i]
                );
                assert!(
                    r.tau_absmax[i].is_finite() && r.qd_absmax[i] < 10.0,
                    "{what}"
                );
            }
            // it moves the shoulder and the elbow, and starts at rest
            assert!(r.q_max[3] - r.q_min[3] > 0.5, "{what}: shoulder flexion");
            assert!(out.report.qd0.iter().all(|v| *v == 0.0), "{what}");
            let tau = out.trial.column("elbow_flexion.tau").unwrap();
            assert!(tau.iter().all(|t| t.is_finite()));
        }
    }
}

#[test]
fn only_the_rom_test_comes_near_the_shoulder_singularity() {
    let model = person(Side::Right, Sex::Male);
    for motion in TASKS {
        let out = run(&model, motion, 30.0);
        let abd = out.trial.column("shoulder_abduction.q").unwrap();
        let closest = abd
            .iter()
            .map(|a| (a.abs() - SHOULDER_SINGULAR_ABDUCTION).abs().to_degrees())
            .fold(f64::INFINITY, f64::min);
        if motion == Motion::Rom {
            assert!(closest < 5.0, "rom: closest {closest} deg");
            assert!(
                closest > 0.5,
                "rom: through the singularity ({closest} deg)"
            );
        } else {
            assert!(closest >= 25.0, "{motion}: {closest} deg from gimbal lock");
        }
    }
}

#[test]
fn a_model_without_the_persons_joints_is_refused() {
    let arm6 = load_model_dir(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/arm6"),
        LoadOptions::default(),
    )
    .unwrap();
    for motion in TASKS {
        let opts = SimOptions {
            motion,
            ..SimOptions::default()
        };
        let e = refusal(&arm6, &opts);
        assert!(
            e.contains(&format!(
                "{motion} moves the joints of `dynamocap model human-arm`; model \"arm6\" has no {}",
                JOINTS.join(", ")
            )),
            "{e}"
        );
    }
    // a person whose elbow bends less than the drinking task needs
    let f = human_arm_files(&Person {
        height: 1.8,
        mass: 80.0,
        sex: Sex::Male,
        side: Side::Right,
    })
    .unwrap();
    let stiff = f.urdf.replace(
        "upper=\"2.6179938779914944\"",
        "upper=\"1.7453292519943295\"",
    );
    assert_ne!(stiff, f.urdf);
    let model = load_from_text(
        Path::new("inline"),
        &f.model_toml,
        &stiff,
        Default::default(),
    )
    .unwrap();
    let opts = SimOptions {
        motion: Motion::Drink,
        ..SimOptions::default()
    };
    let e = refusal(&model, &opts);
    assert!(
        e.contains("drink: a key pose puts joint \"elbow_flexion\" at 140.0 deg, outside its limits [0.0, 100.0] deg"),
        "{e}"
    );
}

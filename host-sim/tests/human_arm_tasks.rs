//! Issue 19: the filter on the `model human-arm` model's daily tasks, through the binary with
//! the configuration the generator writes (filter.toml, no --config). Short simulated trials
//! (10-14 s, seed 1, simulate's default sensor errors, registration known); BENCHMARKS.md ("A
//! person's arm (issue 19)") has the 30 s measurements and the causes of what fails.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

fn output(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dynamocap"))
        .args(args)
        .output()
        .expect("runs dynamocap")
}

fn run(args: &[&str]) -> String {
    let o = output(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "dynamocap {args:?}: {err}");
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Simulates one task trial on the model in `dir`; its path.
fn simulate(dir: &Path, motion: &str, duration: &str) -> std::path::PathBuf {
    let trial = dir.join(format!("{motion}.csv"));
    run(&[
        "simulate",
        "--model-dir",
        s(dir),
        "--motion",
        motion,
        "--duration",
        duration,
        "--seed",
        "1",
        "--out",
        s(&trial),
    ]);
    trial
}

/// `run --format json` of one simulated task trial on the model in `dir`.
fn run_task(dir: &Path, motion: &str, duration: &str) -> Value {
    let trial = simulate(dir, motion, duration);
    let out = run(&[
        "run",
        "--model-dir",
        s(dir),
        "--trial",
        s(&trial),
        "--format",
        "json",
    ]);
    serde_json::from_str(&out).expect("run prints JSON")
}

/// The worst joint's angle RMSD after the first second, deg, and its name.
fn worst_joint(v: &Value) -> (f64, String) {
    let r = v["rmsd_after_1s"].as_object().expect("rmsd_after_1s");
    r.iter()
        .map(|(j, e)| (e["q_deg"].as_f64().unwrap(), j.clone()))
        .fold((0.0, String::new()), |a, b| if b.0 > a.0 { b } else { a })
}

fn model(tmp: &Path) -> std::path::PathBuf {
    let dir = tmp.join("arm");
    run(&[
        "model",
        "human-arm",
        "--height",
        "1.75",
        "--mass",
        "72",
        "--out",
        s(&dir),
    ]);
    assert!(
        dir.join("filter.toml").is_file(),
        "the generator writes filter.toml"
    );
    dir
}

/// Reach (12 s: the first 10 s hold no still second for the gyroscope biases) and drink
/// (10 s): every joint within 1.5 deg, no divergence. The bound: the worst joints measured
/// 0.83 (reach, shoulder_rotation) and 0.53 deg (drink, forearm_pronation); the 30 s trials
/// reach 2.3 deg (trunk_rotation: the heading's drift grows with time), and the filter that
/// started its biases at zero had 1.4 and 1.8 deg here. 1.5 deg keeps the gain.
#[test]
fn reach_and_drink_track_every_joint_within_1_5_deg() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = model(tmp.path());
    for (motion, duration) in [("reach", "12"), ("drink", "10")] {
        let v = run_task(&dir, motion, duration);
        assert_eq!(v["events"]["divergences"], 0, "{motion}: {}", v["events"]);
        let (worst, joint) = worst_joint(&v);
        assert!(worst <= 1.5, "{motion}: {joint} {worst:.2} deg");
    }
}

/// A trial without a still second is refused under the shipped configuration (its gyroscope
/// biases come from rest), with what to do, not run from zero biases.
#[test]
fn a_trial_without_rest_is_refused_with_what_to_do() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = model(tmp.path());
    let trial = simulate(&dir, "rom", "14");
    let o = output(&["run", "--model-dir", s(&dir), "--trial", s(&trial)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("start the recording with the person still"),
        "{err}"
    );
}

/// rom passes within 5 deg of the singular abduction (88 deg at about 11 s) without a
/// divergence, and comb and rom stay at today's level: the target is every joint
/// within 3 deg, not met (both lose a heading the IMUs cannot see without a magnetometer,
/// BENCHMARKS.md section 9, and the health monitor does not notice). The bounds are today's
/// worst joints with margin (measured: comb 10.5 deg shoulder abduction, rom 21.2 deg shoulder
/// rotation): regression bounds to lower as the filter improves, not the target.
#[test]
fn comb_and_rom_near_the_singular_pose_do_not_diverge() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = model(tmp.path());
    for (motion, duration, today) in [("comb", "20", 15.0), ("rom", "14", 30.0)] {
        // comb: 20 s for a still second; rom has none: its biases start at zero
        let trial = simulate(&dir, motion, duration);
        let cfg = std::fs::read_to_string(dir.join("filter.toml")).unwrap();
        let cfg = match motion {
            "rom" => cfg.replace("static_gyro_bias = true", "static_gyro_bias = false"),
            _ => cfg,
        };
        let cfg_p = dir.join(format!("{motion}.toml"));
        std::fs::write(&cfg_p, cfg).unwrap();
        let args = [
            "run",
            "--model-dir",
            s(&dir),
            "--trial",
            s(&trial),
            "--config",
        ];
        let mut args = args.to_vec();
        args.extend([s(&cfg_p), "--format", "json"]);
        let v: Value = serde_json::from_str(&run(&args)).unwrap();
        assert_eq!(v["events"]["divergences"], 0, "{motion}: {}", v["events"]);
        let (worst, joint) = worst_joint(&v);
        println!("{motion}: worst joint {joint} {worst:.2} deg (target 3 deg)");
        assert!(
            worst <= today,
            "{motion}: {joint} {worst:.2} deg, worse than today's {today} deg"
        );
    }
}

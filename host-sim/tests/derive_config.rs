//! `dynamocap config --trial` as a user runs it: on the simulated trials of ../shared/sim
//! (the KUKA, the KUKA with gyroscope biases, test_arm3), `config --model-dir M --trial T >
//! c.toml` then `run --config c.toml` meets the estimator issue's bounds after the first
//! second (q RMSD 0.5 deg, the KUKA's vertical joint 1 1.5 deg; torque max(0.1 N m, 5 % of the
//! joint's RMS)); `run` without `--config` on a model directory with neither a filter.toml nor
//! a shipped configuration derives the same configuration, says so in one line, and gives the
//! same numbers. Needs ../shared (SKIPPED without it; fails under `CI=true`).

use std::process::{Command, Output};

#[path = "support/mod.rs"]
mod support;
use support::shared;

use dynamocap_host::config::RunConfig;
use dynamocap_host::io::Trial;
use serde_json::Value;

fn dynamocap(args: &[&str]) -> Output {
    let o = Command::new(env!("CARGO_BIN_EXE_dynamocap"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {:?}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// The joint's torque RMS after `t_from` (the bound's 5 %).
fn torque_rms(trial: &Trial, joint: &str, t_from: f64) -> f64 {
    let tau = trial.column(&format!("{joint}.tau")).unwrap();
    let v: Vec<f64> = trial
        .t()
        .iter()
        .zip(tau)
        .filter(|(t, _)| **t >= t_from)
        .map(|(_, x)| x * x)
        .collect();
    (v.iter().sum::<f64>() / v.len() as f64).sqrt()
}

/// `config --trial` then `run --config`: within the bounds; `run` without a configuration the
/// same numbers.
fn derived_run(model_rel: &str, trial_name: &str, vertical_first_joint: bool, bias: bool) {
    let Some(sh) = shared() else { return };
    let model = sh.join(model_rel);
    let trial = sh.join("sim").join(trial_name);
    let (m, t) = (model.to_str().unwrap(), trial.to_str().unwrap());
    let dir = tempfile::tempdir().unwrap();
    let c = dir.path().join("c.toml");
    let text =
        String::from_utf8(dynamocap(&["config", "--model-dir", m, "--trial", t]).stdout).unwrap();
    std::fs::write(&c, &text).unwrap();
    // every derived value says where it came from, on the line above it
    let lines: Vec<&str> = text.lines().collect();
    for key in [
        "gyro",
        "acc",
        "tau_jerk",
        "tau_accel",
        "gyro_bias",
        "torque_rate",
    ] {
        let ok = lines
            .windows(2)
            .any(|w| w[0].starts_with("# derived: ") && w[1].starts_with(&format!("{key} = ")));
        assert!(ok, "{key}: no `# derived:` line above it in\n{text}");
    }
    let cfg = RunConfig::read(&c).unwrap();
    assert_eq!(
        cfg.estimate.gyro_bias, bias,
        "{trial_name}: gyro-bias states"
    );
    let json = |o: Output| -> Value { serde_json::from_slice(&o.stdout).unwrap() };
    let r = json(dynamocap(&[
        "run",
        "--model-dir",
        m,
        "--trial",
        t,
        "--config",
        c.to_str().unwrap(),
        "--format",
        "json",
    ]));
    let tr = Trial::read(&trial).unwrap();
    let rmsd = r["rmsd_after_1s"].as_object().unwrap();
    assert!(!rmsd.is_empty());
    for (j, (joint, v)) in rmsd.iter().enumerate() {
        let (q, tau) = (v["q_deg"].as_f64().unwrap(), v["tau_nm"].as_f64().unwrap());
        let q_bound = if vertical_first_joint && joint == "joint_1" {
            1.5
        } else {
            0.5
        };
        let tau_bound = (0.05 * torque_rms(&tr, joint, 1.0)).max(0.1);
        println!("{trial_name} {joint}: q {q:.3} deg (<= {q_bound}), tau {tau:.4} N m (<= {tau_bound:.3})");
        assert!(q <= q_bound, "{trial_name} {joint} (#{j}): q {q} deg");
        assert!(tau <= tau_bound, "{trial_name} {joint}: tau {tau} N m");
    }
    // without --config: derived the same way when nothing else is there
    if model_rel.starts_with("reference/") {
        let o = dynamocap(&["run", "--model-dir", m, "--trial", t, "--format", "json"]);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        let lines: Vec<&str> = err.lines().filter(|l| l.contains("derived")).collect();
        assert_eq!(lines.len(), 1, "{err}");
        assert_eq!(json(o)["rmsd"], r["rmsd"], "run without --config differs");
    }
}

#[test]
fn derived_config_meets_the_bounds_on_the_simulated_kuka() {
    derived_run("data/kuka_iiwa7", "kuka_iiwa7_track.csv", true, false);
}

#[test]
fn derived_config_meets_the_bounds_on_the_simulated_kuka_with_gyro_biases() {
    derived_run("data/kuka_iiwa7", "kuka_iiwa7_track_bias.csv", true, true);
}

#[test]
fn derived_config_meets_the_bounds_on_test_arm3_and_run_derives_it_alone() {
    derived_run("reference/test_arm3", "test_arm3_track.csv", false, false);
}

/// `--config` and a directory's filter.toml come before the derivation (no line about it); a
/// trial too short to derive from is bad input for `config --trial` (exit 2, naming the
/// length) and makes `run` say it uses the shipped default.
#[test]
fn config_and_filter_toml_win_and_a_short_trial_is_named() {
    let Some(sh) = shared() else { return };
    let model = sh.join("reference/test_arm3");
    let trial = sh.join("sim/test_arm3_track.csv");
    let dir = tempfile::tempdir().unwrap();
    let (m, t) = (model.to_str().unwrap(), trial.to_str().unwrap());
    let stderr = |o: &Output| String::from_utf8_lossy(&o.stderr).to_string();
    // --config
    let c = dir.path().join("c.toml");
    std::fs::write(&c, "[noise]\ngyro = 0.01\n").unwrap();
    let o = dynamocap(&[
        "run",
        "--model-dir",
        m,
        "--trial",
        t,
        "--config",
        c.to_str().unwrap(),
    ]);
    assert!(!stderr(&o).contains("derived"), "{}", stderr(&o));
    // a model directory with its own filter.toml
    let own = dir.path().join("test_arm3");
    std::fs::create_dir(&own).unwrap();
    for f in ["model.toml", "model.urdf"] {
        std::fs::copy(model.join(f), own.join(f)).unwrap();
    }
    std::fs::write(own.join("filter.toml"), "[noise]\ngyro = 0.01\n").unwrap();
    let o = dynamocap(&["run", "--model-dir", own.to_str().unwrap(), "--trial", t]);
    assert!(!stderr(&o).contains("derived"), "{}", stderr(&o));
    // a 0.3 s cut
    let text = std::fs::read_to_string(&trial).unwrap();
    let short = dir.path().join("short.csv");
    std::fs::write(
        &short,
        text.lines().take(31).collect::<Vec<_>>().join("\n") + "\n",
    )
    .unwrap();
    let s = short.to_str().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_dynamocap"))
        .args(["config", "--model-dir", m, "--trial", s])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("needs at least 4 s"), "{}", stderr(&o));
    let o = dynamocap(&["run", "--model-dir", m, "--trial", s]);
    assert!(
        stderr(&o).contains("none can be derived") && stderr(&o).contains("default.toml"),
        "{}",
        stderr(&o)
    );
}

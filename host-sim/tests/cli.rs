//! Integration tests of the `dynamocap` binary (run as a separate process).
//!
//! Tests that need `../shared` find it at `<CARGO_MANIFEST_DIR>/../../shared`; when it is
//! missing they panic under `CI=true` and otherwise print `SKIPPED: ../shared not found`.
//! Only a few full KUKA runs (about 1 s each in release): the bad-input cases use a short
//! cut of the simulated test_arm3 trial.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use dynamocap_host::config::RunConfig;
use dynamocap_host::io::{EstimatesTable, OpenSimTable};
use serde_json::Value;

#[path = "support/mod.rs"]
mod support;
use support::shared;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dynamocap"))
}

fn models_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
}

fn run(args: &[&str], cwd: Option<&Path>) -> Output {
    let mut c = bin();
    c.args(args);
    if let Some(d) = cwd {
        c.current_dir(d);
    }
    c.output().expect("run dynamocap")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).to_string()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        stdout(o),
        stderr(o)
    );
    stdout(o)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Checks `{"<joint>": {"q_deg", "qd_rad_s", "tau_nm"}}` with finite numbers for `joints`.
fn check_rmsd(v: &Value, joints: &[&str]) {
    let m = v.as_object().expect("rmsd object");
    let mut keys: Vec<&str> = m.keys().map(String::as_str).collect();
    keys.sort();
    assert_eq!(keys, joints);
    for (_, j) in m {
        let o = j.as_object().unwrap();
        let mut k: Vec<&str> = o.keys().map(String::as_str).collect();
        k.sort();
        assert_eq!(k, ["q_deg", "qd_rad_s", "tau_nm"]);
        for (_, x) in o {
            let x = x.as_f64().expect("number");
            assert!(x.is_finite() && x >= 0.0, "{x}");
        }
    }
}

fn check_run_json(text: &str, joints: &[&str]) -> Value {
    let v: Value = serde_json::from_str(text).unwrap_or_else(|e| panic!("{e}: {text}"));
    let o = v.as_object().unwrap();
    let mut keys: Vec<&str> = o.keys().map(String::as_str).collect();
    keys.sort();
    assert_eq!(
        keys,
        [
            "events",
            "filter_realtime_factor",
            "filter_seconds",
            "held_out",
            "realtime_factor",
            "rejected_blocks",
            "rmsd",
            "rmsd_after_1s",
            "seconds",
            "skipped_blocks",
            "smoother",
            "steps"
        ]
    );
    check_rmsd(&v["rmsd"], joints);
    check_rmsd(&v["rmsd_after_1s"], joints);
    assert!(v["steps"].as_u64().unwrap() > 0);
    for k in [
        "seconds",
        "realtime_factor",
        "filter_seconds",
        "filter_realtime_factor",
    ] {
        let x = v[k].as_f64().unwrap();
        assert!(x.is_finite() && x > 0.0, "{k} {x}");
    }
    // the whole run's time includes the smoother's backward pass
    let (total, forward) = (v["seconds"].as_f64(), v["filter_seconds"].as_f64());
    assert!(total >= forward, "{total:?} < {forward:?}");
    match &v["smoother"] {
        Value::Null => assert_eq!(total, forward),
        sm => {
            let backward = sm["backward_seconds"].as_f64().unwrap();
            assert!(backward > 0.0 && sm["rerun_seconds"].as_f64().unwrap() <= backward);
            assert!(sm["peak_bytes"].as_u64().unwrap() > 0, "{sm}");
        }
    }
    for k in ["skipped_blocks", "rejected_blocks"] {
        assert!(v[k].as_u64().is_some(), "{k}");
    }
    for k in [
        "time_gaps",
        "motion_lost",
        "reacquisitions",
        "divergences",
        "stuck_episodes",
    ] {
        assert!(v["events"][k].as_u64().is_some(), "events.{k}");
    }
    assert!(v["events"]["per_block"].is_object());
    v
}

const KUKA_JOINTS: [&str; 6] = [
    "joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6",
];

#[test]
fn run_kuka_trial_json_and_opensim_round_trip() {
    let Some(sh) = shared() else { return };
    let dir = tempfile::tempdir().unwrap();
    let model = sh.join("data/kuka_iiwa7");
    let trial = sh.join("data/kuka_iiwa7/trial_1.csv");
    let est = dir.path().join("est.csv");
    let mot = dir.path().join("est.mot");
    let o = run(
        &[
            "run",
            "--model-dir",
            s(&model),
            "--trial",
            s(&trial),
            "--format",
            "json",
            "--out",
            s(&est),
            "--mot",
            s(&mot),
        ],
        None,
    );
    let v = check_run_json(&ok(&o), &KUKA_JOINTS);
    assert_eq!(v["steps"].as_u64().unwrap(), 5541);
    // the paper's accuracy class: a sanity bound, not a benchmark
    for j in KUKA_JOINTS {
        assert!(v["rmsd"][j]["q_deg"].as_f64().unwrap() < 30.0);
    }
    let table = EstimatesTable::read_csv(&est).unwrap();
    assert_eq!(table.len(), 5541);
    for c in [
        "iterations",
        "cost_before",
        "blocks_used",
        "blocks_skipped",
        "blocks_rejected",
        "health",
        "nan_cells",
    ] {
        assert!(table.diagnostic(c).is_some(), "{c}");
    }
    let m = OpenSimTable::read(&mot).unwrap();
    assert!(m.is_degrees());
    assert_eq!(m.len(), table.len());
    for (j, name) in table.joint_names.iter().enumerate() {
        let col = m.column(name).unwrap_or_else(|| panic!("{name} in .mot"));
        for (k, (got, q)) in col.iter().zip(&table.q[j]).enumerate() {
            let want = q.to_degrees();
            assert!(
                (got - want).abs() <= 1e-9 * want.abs().max(1.0),
                "{name}[{k}]: {got} vs {want}"
            );
        }
        assert!((m.time[5] - table.t[5]).abs() < 1e-12);
    }
    let sto = OpenSimTable::read(mot.with_extension("sto")).unwrap();
    let tau = sto.column("joint_2_moment").unwrap();
    assert!((tau[100] - table.tau[1][100]).abs() < 1e-9 * table.tau[1][100].abs().max(1.0));
    // nothing else left in the directory (no temporaries)
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    names.sort();
    assert_eq!(names, ["est.csv", "est.mot", "est.sto"]);
}

#[test]
fn run_simulated_kuka_track_table() {
    let Some(sh) = shared() else { return };
    let o = run_on(
        &sh.join("data/kuka_iiwa7"),
        &sh.join("sim/kuka_iiwa7_track.csv"),
        &["--format", "json"],
    );
    let v = check_run_json(&ok(&o), &KUKA_JOINTS);
    // exact ground truth and a matching model: joints 2..6 are well observed
    for j in &KUKA_JOINTS[1..] {
        assert!(
            v["rmsd_after_1s"][j]["q_deg"].as_f64().unwrap() < 5.0,
            "{j}: {}",
            v["rmsd_after_1s"][j]
        );
    }
    let o = run_on(
        &sh.join("data/kuka_iiwa7"),
        &sh.join("sim/kuka_iiwa7_track.csv"),
        &["--precision", "f32"],
    );
    let out = ok(&o);
    assert!(
        out.contains("RMSD against ground truth")
            && out.contains("steps/s")
            && out.contains("real time"),
        "{out}"
    );
}

/// A short cut (header + `rows` rows) of the simulated test_arm3 trial, as lines.
fn arm3_lines(sh: &Path, rows: usize) -> Vec<String> {
    let text = std::fs::read_to_string(sh.join("sim/test_arm3_track.csv")).unwrap();
    text.lines().take(rows + 1).map(str::to_string).collect()
}

fn write_lines(dir: &Path, name: &str, lines: &[String]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
    p
}

/// Runs `run` on a trial expecting bad input: exit 2, `error:` naming the file and a
/// `:line` (and column where given), no output file left.
fn expect_bad(model: &Path, trial: &Path, extra: &[&str], want_line: &str) -> String {
    let out_dir = tempfile::tempdir().unwrap();
    let est = out_dir.path().join("est.csv");
    let mut args = vec!["--out", s(&est)];
    args.extend_from_slice(extra);
    let o = run_on(model, trial, &args);
    let err = stderr(&o);
    assert_eq!(
        o.status.code(),
        Some(2),
        "stdout {}\nstderr {err}",
        stdout(&o)
    );
    let name = trial.file_name().unwrap().to_string_lossy().to_string();
    let line = err
        .lines()
        .find(|l| l.starts_with("error: "))
        .unwrap_or_else(|| panic!("no error line: {err}"));
    assert!(
        line.contains(&format!("{name}{want_line}")),
        "want {name}{want_line} in: {line}"
    );
    assert!(
        std::fs::read_dir(out_dir.path()).unwrap().next().is_none(),
        "output left behind"
    );
    err
}

#[test]
fn bad_inputs_exit_2_with_location() {
    let Some(sh) = shared() else { return };
    let model = sh.join("reference/test_arm3");
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let base = arm3_lines(&sh, 60);
    let ncols = base[0].split(',').count();

    // truncated row (line 11 = row 10)
    let mut l = base.clone();
    let cells: Vec<&str> = l[10].split(',').collect();
    l[10] = cells[..ncols - 3].join(",");
    expect_bad(&model, &write_lines(d, "truncated.csv", &l), &[], ":11");

    // non-numeric cell at line 6, column 3
    let mut l = base.clone();
    let mut cells: Vec<String> = l[5].split(',').map(str::to_string).collect();
    cells[2] = "abc".into();
    l[5] = cells.join(",");
    expect_bad(&model, &write_lines(d, "nonnumeric.csv", &l), &[], ":6:3");

    // missing required column: drop imu_l3.gyr_y (a partial IMU block)
    let drop_col = |lines: &[String], name: &str| -> Vec<String> {
        let i = lines[0].split(',').position(|c| c == name).unwrap();
        lines
            .iter()
            .map(|r| {
                r.split(',')
                    .enumerate()
                    .filter(|(k, _)| *k != i)
                    .map(|(_, c)| c)
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect()
    };
    let l = drop_col(&base, "imu_l3.gyr_y");
    let e = expect_bad(&model, &write_lines(d, "missing.csv", &l), &[], ":1");
    assert!(e.contains("imu_l3.gyr_y"), "{e}");

    // unknown sensor name: the block of imu_tool renamed to imu_x
    let mut l = base.clone();
    l[0] = l[0].replace("imu_tool.", "imu_x.");
    let e = expect_bad(&model, &write_lines(d, "unknown.csv", &l), &[], ":1");
    assert!(e.contains("imu_tool") && e.contains("imu_x"), "{e}");

    // empty file
    expect_bad(&model, &write_lines(d, "empty.csv", &[]), &[], ":1");
    std::fs::write(d.join("empty0.csv"), "").unwrap();
    expect_bad(&model, &d.join("empty0.csv"), &[], "");

    // a model that does not match the trial
    let e = expect_bad(
        &sh.join("data/pendulum3"),
        &write_lines(d, "other_model.csv", &base),
        &[],
        ":1",
    );
    assert!(e.contains("model.toml"), "{e}");

    // non-monotonic time: a warning listing the line, or an error with --strict-time
    let mut l = base.clone();
    let (a, b) = (l[20].clone(), l[21].clone());
    l[20] = b;
    l[21] = a;
    let p = write_lines(d, "time.csv", &l);
    let o = run(&["run", "--model-dir", s(&model), "--trial", s(&p)], None);
    let out = ok(&o);
    let err = stderr(&o);
    assert!(
        err.contains("warning:") && err.contains("time.csv") && err.contains("22"),
        "{err}"
    );
    assert!(out.contains("time anomalies 1"), "{out}");
    expect_bad(&model, &p, &["--strict-time"], ":22:1");

    // an unknown IMU in the configuration's per-IMU noise
    let cfg = d.join("cfg.toml");
    std::fs::write(
        &cfg,
        "[noise]\ngyro = 0.01\n\n[noise.imu.nope]\ngyro = 0.1\n",
    )
    .unwrap();
    let o = run(
        &[
            "run",
            "--model-dir",
            s(&model),
            "--trial",
            s(&write_lines(d, "ok.csv", &base)),
            "--config",
            s(&cfg),
        ],
        None,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("cfg.toml:4:"), "{}", stderr(&o));

    // NaN cells are missing measurements, counted
    let mut l = base.clone();
    let mut cells: Vec<String> = l[30].split(',').map(str::to_string).collect();
    cells[1] = "NaN".into();
    cells[5] = "".into();
    l[30] = cells.join(",");
    let p = write_lines(d, "nan.csv", &l);
    let est = d.join("nan_est.csv");
    let out = ok(&run(
        &[
            "run",
            "--model-dir",
            s(&model),
            "--trial",
            s(&p),
            "--out",
            s(&est),
        ],
        None,
    ));
    assert!(out.contains("NaN measurement cells 2"), "{out}");
    let t = EstimatesTable::read_csv(&est).unwrap();
    assert_eq!(t.diagnostic("nan_cells").unwrap()[29], 2.0);
    assert!(t.q[0].iter().all(|v| v.is_finite()));
}

#[test]
fn model_eval_reproduces_reference() {
    let Some(sh) = shared() else { return };
    let r: Value = serde_json::from_str(
        &std::fs::read_to_string(sh.join("reference/ref_test_arm3.json")).unwrap(),
    )
    .unwrap();
    let samples = r["samples"].as_array().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = support::reference_states(samples, 20, dir.path());
    let model = sh.join("reference/test_arm3");
    let out = ok(&run(
        &["model", "eval", "--model-dir", s(&model), "--states", s(&p)],
        None,
    ));
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["joint_names"], r["meta"]["joint_names"]);
    let got = v["samples"].as_array().unwrap();
    assert_eq!(got.len(), 20);
    let cmp = |a: &Value, b: &Value, tol: f64, what: &str| {
        let (a, b) = (a.as_array().unwrap(), b.as_array().unwrap());
        assert_eq!(a.len(), b.len(), "{what}");
        for (x, y) in a.iter().zip(b) {
            let (x, y) = (x.as_array().unwrap(), y.as_array().unwrap());
            assert_eq!(x.len(), y.len());
            for (x, y) in x.iter().zip(y) {
                let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                assert!(
                    (x - y).abs() <= tol * y.abs().max(1.0),
                    "{what}: {x} vs {y}"
                );
            }
        }
    };
    for (g, w) in got.iter().zip(samples) {
        cmp(&g["M"], &w["M"], 1e-10, "M");
        cmp(&g["dy_dq"], &w["dy_dq"], 1e-7, "dy_dq");
        cmp(&g["dqdd_dtau"], &w["dqdd_dtau"], 1e-9, "dqdd_dtau");
        for k in ["bias", "qdd"] {
            cmp(
                &Value::Array(vec![g[k].clone()]),
                &Value::Array(vec![w[k].clone()]),
                1e-9,
                k,
            );
        }
        for name in ["imu_l3", "imu_mount", "imu_tool"] {
            for f in ["gyro", "acc"] {
                cmp(
                    &Value::Array(vec![g["imu"][name][f].clone()]),
                    &Value::Array(vec![w["imu"][name][f].clone()]),
                    1e-9,
                    f,
                );
            }
        }
        cmp(
            &Value::Array(vec![g["marker"]["m_tool"].clone()]),
            &Value::Array(vec![w["marker"]["m_tool"].clone()]),
            1e-10,
            "marker",
        );
    }
    // wrong vector length: a clear error
    std::fs::write(
        &p,
        r#"{"states": [{"q": [0, 0], "qd": [0, 0, 0], "tau": [0, 0, 0]}]}"#,
    )
    .unwrap();
    let o = run(
        &["model", "eval", "--model-dir", s(&model), "--states", s(&p)],
        None,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("states[0].q has 2 values, the model has 3 joints"),
        "{}",
        stderr(&o)
    );
    // malformed JSON: file:line:column
    std::fs::write(&p, "{\"states\": [\n  {\"q\": [0, 0, 0],\n  }]}").unwrap();
    let o = run(
        &["model", "eval", "--model-dir", s(&model), "--states", s(&p)],
        None,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("states.json:3:"), "{}", stderr(&o));
}

#[test]
fn calibrate_from_imu_columns_only() {
    let Some(sh) = shared() else { return };
    let text = std::fs::read_to_string(sh.join("data/kuka_iiwa7/trial_3.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = header
        .iter()
        .enumerate()
        .filter(|(_, c)| **c == "t" || c.contains(".gyr_") || c.contains(".acc_"))
        .map(|(i, _)| i)
        .collect();
    assert_eq!(keep.len(), 37);
    let mut out = String::new();
    let head = header.join(",");
    for l in std::iter::once(head.as_str()).chain(lines) {
        let cells: Vec<&str> = l.split(',').collect();
        out.push_str(&keep.iter().map(|&i| cells[i]).collect::<Vec<_>>().join(","));
        out.push('\n');
    }
    let dir = tempfile::tempdir().unwrap();
    let trial = dir.path().join("imu_only.csv");
    std::fs::write(&trial, out).unwrap();
    let cal = dir.path().join("cal");
    let model_dir = sh.join("data/kuka_iiwa7");
    let calibrate_with = |extra: &[&str]| {
        let mut a = vec![
            "calibrate",
            "--model-dir",
            s(&model_dir),
            "--trial",
            s(&trial),
            "--out",
            s(&cal),
        ];
        a.extend_from_slice(extra);
        run(&a, None)
    };
    // without --q0: the static start at the KUKA's home pose (arm upright) cannot tell joints
    // 3 and 5 apart from joint 1, and calibrate says so instead of calibrating from a wrong pose
    let o = calibrate_with(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", stdout(&o));
    let err = stderr(&o);
    assert!(
        err.contains("do not determine joint_3, joint_5") && err.contains("--q0"),
        "{err}"
    );
    assert!(!cal.join("model.toml").exists());
    // with the robot's start pose (here the encoders' first sample, as a robot's home pose)
    let q0: Vec<String> = {
        let first: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
        (1..=6)
            .map(|k| {
                let i = header
                    .iter()
                    .position(|c| *c == format!("joint_{k}.q"))
                    .unwrap();
                first[i].to_string()
            })
            .collect()
    };
    let q0_arg = format!("--q0={}", q0.join(","));
    let o = calibrate_with(&[&q0_arg]);
    let text = ok(&o);
    for k in 1..=6 {
        assert!(text.contains(&format!("imu_{k} ")), "{text}");
    }
    assert!(text.contains("undetermined:"), "{text}");
    assert!(cal.join("model.toml").is_file() && cal.join("model.urdf").is_file());
    // the calibrated directory is a model directory, with the configuration it was made with
    ok(&run(&["model", "show", "--model-dir", s(&cal)], None));
    let mut written = RunConfig::read(&cal.join("filter.toml")).unwrap();
    // per-IMU noise tables are written with their keys commented out
    written
        .noise
        .imu
        .retain(|_, v| v.gyro.is_some() || v.acc.is_some());
    let shipped =
        RunConfig::read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/kuka_iiwa7.toml"))
            .unwrap();
    assert_eq!(
        written, shipped,
        "calibrate writes the configuration it used"
    );
    let model = std::fs::read_to_string(cal.join("model.toml")).unwrap();
    assert_eq!(model.matches("rotation_std_deg =").count(), 6, "{model}");
    // the shipped KUKA configuration estimates the base tilt: printed, and written as gravity
    assert!(
        text.contains("gravity: [") && text.contains("base tilt"),
        "{text}"
    );
    let loaded =
        dynamocap_codegen::load_model_dir(&cal, Default::default()).expect("calibrated model");
    let g = loaded.gravity;
    let printed: Vec<f64> = text
        .lines()
        .find_map(|l| l.strip_prefix("gravity: ["))
        .and_then(|l| l.split(']').next())
        .map(|v| v.split(',').map(|x| x.trim().parse().unwrap()).collect())
        .unwrap();
    for i in 0..3 {
        assert!((printed[i] - g[i]).abs() < 1e-4, "{printed:?} vs {g:?}");
    }
    assert!(((g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt() - 9.81).abs() < 1e-9);
    let tilt = g[0].hypot(g[1]).atan2(-g[2]).to_degrees();
    assert!((1.0..1.5).contains(&tilt), "tilt {tilt} deg: {g:?}");
    // a second calibration into the same directory replaces its files only with --force
    let o = calibrate_with(&[&q0_arg]);
    assert_eq!(o.status.code(), Some(2), "{}", stdout(&o));
    let err = stderr(&o);
    assert!(
        err.contains("already holds model.toml, model.urdf, filter.toml")
            && err.contains("--force"),
        "{err}"
    );
    std::fs::write(cal.join("notes.txt"), "mine").unwrap();
    let before = std::fs::read_to_string(cal.join("model.toml")).unwrap();
    std::fs::write(cal.join("model.toml"), "# stale\n").unwrap();
    ok(&calibrate_with(&[&q0_arg, "--force"]));
    assert_eq!(
        std::fs::read_to_string(cal.join("model.toml")).unwrap(),
        before
    );
    assert_eq!(
        std::fs::read_to_string(cal.join("notes.txt")).unwrap(),
        "mine"
    );
    let left: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "staging left behind: {left:?}");
    // never into the model directory it reads, even with --force
    let o = run(
        &[
            "calibrate",
            "--model-dir",
            s(&cal),
            "--trial",
            s(&trial),
            "--out",
            s(&cal),
            "--force",
            &q0_arg,
        ],
        None,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stdout(&o));
    assert!(
        stderr(&o).contains("is the model directory"),
        "{}",
        stderr(&o)
    );
    // wrong --q0 length
    let o = calibrate_with(&["--q0", "0,-0.1"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn demo_runs_in_a_fresh_directory() {
    let dir = tempfile::tempdir().unwrap();
    let out = ok(&run(&["demo", "--duration", "8"], Some(dir.path())));
    assert!(out.contains("RMSD against ground truth"), "{out}");
    for f in ["trial.csv", "estimates.csv", "estimates.png"] {
        let p = dir.path().join("dynamocap-demo").join(f);
        assert!(p.is_file(), "{f}");
        assert!(out.contains(f), "{out}");
    }
}

/// The joint rows of an RMSD table (the lines between the header and `mean`, and `mean`).
fn rmsd_rows(text: &str) -> Vec<&str> {
    let start = text
        .find("RMSD against ground truth")
        .expect("an RMSD table");
    text[start..]
        .lines()
        .skip(3)
        .take_while(|l| l.contains('|'))
        .collect()
}

/// One behaviour: the `run` command `demo` prints, run from the repository root on the
/// demo's trial, gives the demo's numbers (the demo's configuration is the model
/// directory's filter.toml, which `run` takes too; nothing is set in code).
#[test]
fn demo_and_the_run_it_prints_agree() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("demo");
    let demo = ok(&run(
        &["demo", "--duration", "8", "--out-dir", s(&out_dir)],
        None,
    ));
    let line = demo
        .lines()
        .find_map(|l| l.strip_prefix("same run:"))
        .unwrap_or_else(|| panic!("no `same run:` line in {demo}"));
    let cmd = line.split("  (").next().unwrap().trim();
    let args: Vec<&str> = cmd.split_whitespace().collect();
    assert_eq!(args[0], "dynamocap", "{cmd}");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let again = ok(&run(&args[1..], Some(&root)));
    let (a, b) = (rmsd_rows(&demo), rmsd_rows(&again));
    assert_eq!(a.len(), 7, "{demo}");
    assert_eq!(a, b, "demo:\n{demo}\nrun:\n{again}");
}

/// `dynamocap run` of `trial` on `model` with the flags `extra`.
fn run_on(model: &Path, trial: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["run", "--model-dir", s(model), "--trial", s(trial)];
    args.extend_from_slice(extra);
    run(&args, None)
}

/// [`run_on`] with the configuration file `cfg`, then `extra`.
fn run_configured(model: &Path, trial: &Path, cfg: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["--config", s(cfg)];
    args.extend_from_slice(extra);
    run_on(model, trial, &args)
}

/// `dynamocap simulate` of a 4 s release at 100 Hz of `model` into `out`.
fn simulate_release(model: &Path, out: &Path, seed: u64) {
    let seed = seed.to_string();
    ok(&run(
        &[
            "simulate",
            "--model-dir",
            s(model),
            "--motion",
            "release",
            "--duration",
            "4",
            "--rate",
            "100",
            "--seed",
            &seed,
            "--out",
            s(out),
        ],
        None,
    ));
}

#[test]
fn simulate_then_run_builtin_model() {
    let dir = tempfile::tempdir().unwrap();
    let model = models_dir().join("pendulum3");
    let trial = dir.path().join("sim.csv");
    simulate_release(&model, &trial, 3);
    let plot = dir.path().join("p.svg");
    let out = ok(&run_on(&model, &trial, &["--plot", s(&plot)]));
    assert!(out.contains("free swing"), "{out}");
    assert!(plot.is_file());
    // smoothed: the speed counts the backward pass, and says so
    let v = check_run_json(
        &ok(&run_on(&model, &trial, &["--smooth", "--format", "json"])),
        &["pin1", "pin2", "pin3"],
    );
    assert!(v["smoother"]["checkpoints"].as_u64().unwrap() > 1, "{v}");
    let out = ok(&run_on(&model, &trial, &["--smooth"]));
    assert!(
        out.contains("smoothed") && out.contains("backward pass"),
        "{out}"
    );
    // an invalid option is bad input
    let o = run(
        &[
            "simulate",
            "--model-dir",
            s(&model),
            "--duration",
            "-1",
            "--out",
            s(&trial),
        ],
        None,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn decode_link_stream_counts_corrupt_frames() {
    // the shipped capture's frames, one corrupted
    let mut bytes = Vec::new();
    for (k, f) in support::link_capture_frames().iter().enumerate() {
        let start = bytes.len();
        bytes.extend_from_slice(f);
        if k == 10 {
            bytes[start + 3] ^= 0x55;
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("link.bin");
    std::fs::write(&input, &bytes).unwrap();
    let est = dir.path().join("est.csv");
    let o = run(
        &[
            "decode",
            "--input",
            s(&input),
            "--out",
            s(&est),
            "--joints",
            "a,b,c",
        ],
        None,
    );
    ok(&o);
    let summary = stderr(&o);
    assert!(
        summary.contains("decoded 49 frames") && summary.contains("dropped frames: 1 (crc 1)"),
        "{summary}"
    );
    let t = EstimatesTable::read_csv(&est).unwrap();
    assert_eq!(t.joint_names, ["a", "b", "c"]);
    assert_eq!(t.len(), 49);
    assert_eq!(t.tau[2][0], -3.0);
    // not a link stream
    std::fs::write(&input, b"hello\n").unwrap();
    let o = run(&["decode", "--input", s(&input), "--out", s(&est)], None);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn codegen_show_config_and_help() {
    let dir = tempfile::tempdir().unwrap();
    let model = models_dir().join("arm6");
    let rs = dir.path().join("arm6.rs");
    ok(&run(
        &[
            "codegen",
            "--model-dir",
            s(&model),
            "--out",
            s(&rs),
            "--type-name",
            "Arm6",
        ],
        None,
    ));
    let code = std::fs::read_to_string(&rs).unwrap();
    assert!(code.contains("pub struct Arm6"));
    let show = ok(&run(&["model", "show", "--model-dir", s(&model)], None));
    assert!(!show.is_empty());
    let cfg = ok(&run(&["config", "--model-dir", s(&model)], None));
    let parsed = dynamocap_host::config::RunConfig::parse(&cfg).unwrap();
    assert!(!parsed.noise.imu.is_empty(), "{cfg}");
    assert!(cfg
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('['))
        .all(|l| l.starts_with('#') || l.contains('=')));
    let help = ok(&run(&["--help"], None));
    assert!(
        help.contains("Exit status") && help.contains("2  bad input"),
        "{help}"
    );
    for sub in [
        &["run"][..],
        &["evaluate"],
        &["simulate"],
        &["demo"],
        &["config"],
        &["model", "show"],
        &["model", "eval"],
        &["codegen"],
        &["calibrate"],
        &["decode"],
    ] {
        let mut a = sub.to_vec();
        a.push("--help");
        let h = ok(&run(&a, None));
        assert!(h.contains("Example:\n  dynamocap "), "{sub:?}: {h}");
    }
    // usage errors are bad input
    assert_eq!(run(&["run"], None).status.code(), Some(2));
    // a model directory that does not exist
    let o = run(
        &["model", "show", "--model-dir", "/nonexistent/model"],
        None,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).starts_with("error: "), "{}", stderr(&o));
}

/// A pendulum trial driven by the filter's own process model (`simulate --motion walk`, an
/// inertia-shaped torque walk of 0.5 rad/s^2/sqrt(s)), white sensor noise only (gyro 0.005
/// rad/s, acc 0.05 m/s^2): written to `dir/<name>.csv` with its `.meta.json`.
fn walk_trial(dir: &Path, name: &str, seed: u64, duration: f64) -> (PathBuf, PathBuf) {
    let model = models_dir().join("pendulum3");
    let trial = dir.join(format!("{name}.csv"));
    let meta = dir.join(format!("{name}.meta.json"));
    let (seed, duration) = (seed.to_string(), duration.to_string());
    let mut args = vec![
        "simulate",
        "--model-dir",
        s(&model),
        "--motion",
        "walk",
        "--torque-walk-accel",
        "0.5",
        "--duration",
        &duration,
        "--seed",
        &seed,
        "--out",
        s(&trial),
        "--meta",
        s(&meta),
    ];
    // no sensor errors but white noise
    for flag in [
        "--gyro-bias",
        "--acc-bias",
        "--gyro-bias-walk",
        "--acc-bias-walk",
        "--scale-error",
        "--misalignment",
        "--gyro-lsb",
        "--acc-lsb",
        "--gyro-range",
        "--acc-range",
    ] {
        args.extend([flag, "0"]);
    }
    ok(&run(&args, None));
    (trial, meta)
}

/// The filter told the truth about a [`walk_trial`].
const WALK_CONFIG: &str =
    "[filter]\njerk_step = true\nblock_nis = true\n[noise]\ngyro = 0.005\nacc = 0.05\n\
     [process]\nqd = 0.0\ntau = 0.0\ntau_accel = 0.5\n";

#[test]
fn walk_trial_run_writes_per_block_nis_and_checks_new_keys() {
    let dir = tempfile::tempdir().unwrap();
    let model = models_dir().join("pendulum3");
    let (trial, meta) = walk_trial(dir.path(), "walk", 1, 10.0);
    let report: Value = serde_json::from_str(&std::fs::read_to_string(&meta).unwrap()).unwrap();
    assert_eq!(report["motion"], "walk");
    assert_eq!(report["torque_walk"][1].as_f64(), Some(0.5));
    // the filter told the truth, with the per-block NIS in the estimates
    let cfg = dir.path().join("walk.toml");
    std::fs::write(&cfg, WALK_CONFIG).unwrap();
    let est = dir.path().join("est.csv");
    let out = ok(&run_configured(&model, &trial, &cfg, &["--out", s(&est)]));
    assert!(out.contains("mean NIS per block"), "{out}");
    let table = EstimatesTable::read_csv(&est).unwrap();
    for imu in ["imu_bar1", "imu_bar2", "imu_bar3", "imu_bracket"] {
        for kind in ["gyro", "acc"] {
            let c = table
                .diagnostic(&format!("{imu}.{kind}.nis"))
                .unwrap_or_else(|| panic!("{imu}.{kind}.nis missing"));
            let v: Vec<f64> = c[100..].to_vec();
            assert!(v.iter().all(|x| x.is_finite() && *x >= 0.0));
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            // 900 white chi2(3) values: 3 +- 0.35 at 99.9%
            assert!((mean - 3.0).abs() < 0.35, "{imu}.{kind}: mean NIS {mean}");
            // S = H P H^T + R: its log-determinant is at least R's (3 ln sigma^2), and with
            // the state well estimated not much more (within 2, a factor 2 per axis)
            let ld = table
                .diagnostic(&format!("{imu}.{kind}.log_det_s"))
                .unwrap_or_else(|| panic!("{imu}.{kind}.log_det_s missing"));
            let sigma: f64 = if kind == "gyro" { 0.005 } else { 0.05 };
            let floor = 6.0 * sigma.ln();
            let ld: Vec<f64> = ld[100..].to_vec();
            let ld_mean = ld.iter().sum::<f64>() / ld.len() as f64;
            eprintln!("{imu}.{kind}: mean ln det S {ld_mean:.3}, ln det R {floor:.3}");
            assert!(ld.iter().all(|x| *x >= floor - 1e-9), "{imu}.{kind}");
            assert!(ld_mean < floor + 2.0, "{imu}.{kind}: {ld_mean} vs {floor}");
        }
    }
    // the new keys are validated like the others
    let run_with_config = || run_configured(&model, &trial, &cfg, &[]);
    std::fs::write(&cfg, "[process]\ntau_pose = -1.0\n").unwrap();
    let o = run_with_config();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("process.tau_pose"), "{}", stderr(&o));
    std::fs::write(&cfg, "[filter]\njerk_step = 1\n").unwrap();
    let o = run_with_config();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("jerk_step"), "{}", stderr(&o));
}

#[test]
fn run_hold_out_predicts_the_left_out_sensor() {
    let dir = tempfile::tempdir().unwrap();
    let model = models_dir().join("pendulum3");
    let (trial, _) = walk_trial(dir.path(), "walk", 2, 10.0);
    let cfg = dir.path().join("walk.toml");
    std::fs::write(&cfg, WALK_CONFIG).unwrap();
    let est = dir.path().join("est.csv");
    let run_held = |block: &str, extra: &[&str]| {
        let mut args = vec!["--hold-out", block];
        args.extend_from_slice(extra);
        run_configured(&model, &trial, &cfg, &args)
    };
    let v: Value = serde_json::from_str(&ok(&run_held(
        "imu_bar2.gyro",
        &["--format", "json", "--out", s(&est)],
    )))
    .unwrap();
    // the prediction does not see the reading, so the residual holds at least the sensor's
    // own noise (sqrt(3) 0.005 rad/s for the norm), and little more where the other sensors
    // determine the state
    let rms = v["held_out"]["imu_bar2.gyro"]["rms_after_1s"]
        .as_f64()
        .unwrap();
    let floor = 3f64.sqrt() * 0.005;
    eprintln!("held-out imu_bar2.gyro residual RMS {rms:.5} rad/s, sensor noise {floor:.5}");
    assert!(rms > 0.9 * floor && rms < 1.5 * floor, "{rms} vs {floor}");
    assert!(v["skipped_blocks"].as_u64().unwrap() >= 900, "{v}");
    let table = EstimatesTable::read_csv(&est).unwrap();
    for axis in ["x", "y", "z"] {
        let c = table
            .diagnostic(&format!("imu_bar2.gyro.held_out_{axis}"))
            .unwrap_or_else(|| panic!("imu_bar2.gyro.held_out_{axis} missing"));
        assert!(c[100..].iter().all(|x| x.is_finite()));
    }
    // unknown blocks, a block twice and the smoother are refused with a message
    for (block, extra, want) in [
        ("imu_nope.acc", &[][..], "imu_bar1, imu_bar2"),
        ("imu_bar2.mag", &[][..], "<imu>.gyro or <imu>.acc"),
        (
            "imu_bar2.acc",
            &["--hold-out", "imu_bar2.acc"][..],
            "given twice",
        ),
        ("imu_bar2.acc", &["--smooth"][..], "--smooth"),
    ] {
        let o = run_held(block, extra);
        assert_eq!(o.status.code(), Some(2), "{block} {extra:?}");
        assert!(stderr(&o).contains(want), "{block}: {}", stderr(&o));
    }
}

#[test]
fn tune_writes_the_most_consistent_setting_and_needs_two_trials() {
    let dir = tempfile::tempdir().unwrap();
    let model = models_dir().join("pendulum3");
    let (a, _) = walk_trial(dir.path(), "a", 1, 10.0);
    let (b, _) = walk_trial(dir.path(), "b", 2, 10.0);
    let cfg = dir.path().join("walk.toml");
    std::fs::write(&cfg, WALK_CONFIG).unwrap();
    let tuned = dir.path().join("tuned.toml");
    let tune = |trials: &[&PathBuf], grid: &str, extra: &[&str]| {
        let mut args = vec!["tune", "--model-dir", s(&model), "--config", s(&cfg)];
        for t in trials {
            args.extend(["--trial", s(t)]);
        }
        args.extend(["--grid", grid]);
        args.extend_from_slice(extra);
        run(&args, None)
    };
    let v: Value = serde_json::from_str(&ok(&tune(
        &[&a, &b],
        "process.tau_accel=0.05,0.5",
        &["--format", "json", "--out", s(&tuned)],
    )))
    .unwrap();
    let scores = v["scores"].as_array().unwrap();
    assert_eq!(scores.len(), 2);
    for sc in scores {
        assert!(sc["score_deg"].as_f64().unwrap() >= 0.0, "{sc}");
        for imu in ["imu_bar1", "imu_bar2", "imu_bar3"] {
            assert!(sc["per_imu_deg"][imu].is_number(), "{sc}");
        }
        assert!(
            sc["per_imu_deg"]["imu_bracket"].is_null(),
            "the base IMU is not scored"
        );
    }
    assert!(scores[0]["score_deg"].as_f64() <= scores[1]["score_deg"].as_f64());
    assert_eq!(v["best"], scores[0]["setting"]);
    let best = v["best"]["process.tau_accel"].as_f64().unwrap();
    let written = RunConfig::read(&tuned).unwrap();
    assert_eq!(written.process.tau_accel, best);
    // everything else as in the base configuration
    assert_eq!(written.noise.gyro, 0.005);
    assert!(written.filter.jerk_step);
    let text = std::fs::read_to_string(&tuned).unwrap();
    assert!(
        text.starts_with("# Filter configuration chosen by `dynamocap tune`"),
        "{text}"
    );
    assert_eq!(v["grid_size"], 2);
    assert!(v["sweeps"].is_null(), "{v}");
    // the coordinate search over the same axis scores it alike and says how it searched
    let c: Value = serde_json::from_str(&ok(&tune(
        &[&a, &b],
        "process.tau_accel=0.05,0.5",
        &["--format", "json", "--search", "coordinate"],
    )))
    .unwrap();
    assert_eq!(c["best"], v["best"]);
    assert_eq!(c["scores"][0]["score_deg"], scores[0]["score_deg"]);
    assert_eq!(c["grid_size"], 2);
    assert_eq!(c["sweeps"], 1, "{c}");

    for (trials, grid, want) in [
        (&[&a][..], "process.tau=1", "two or more trials"),
        (&[&a, &b][..], "process.nope=1,2", "process.nope"),
        (&[&a, &b][..], "process.tau", "section.key=v1,v2"),
        (&[&a, &b][..], "noise.gyro=-1", "noise.gyro"),
    ] {
        let o = tune(trials, grid, &[]);
        assert_eq!(o.status.code(), Some(2), "{grid}");
        assert!(stderr(&o).contains(want), "{grid}: {}", stderr(&o));
    }
}

#[test]
fn evaluate_shows_the_readme_numbers_and_scores_past_a_bad_trial() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let model = data.join("pendulum3");
    std::fs::create_dir_all(&model).unwrap();
    for f in ["model.toml", "model.urdf"] {
        std::fs::copy(models_dir().join("pendulum3").join(f), model.join(f)).unwrap();
    }
    let trial = model.join("trial_7.csv");
    simulate_release(&model, &trial, 5);
    let readme = data.join("README.md");
    let table = "| trial | q RMSD per joint (deg) | tau RMSD per joint (N m) |\n|---|---|---|\n";
    std::fs::write(
        &readme,
        format!("The paper's IMU-only results:\n\n{table}| pendulum 7 | 9.1 9.2 9.3 | 1 2 3 |\n"),
    )
    .unwrap();
    let out = ok(&run(
        &["evaluate", "--data", s(&data), "--format", "markdown"],
        None,
    ));
    let row = out
        .lines()
        .find(|l| l.starts_with("| pendulum3 | 7 | imu | calibrated | pin2 |"))
        .unwrap_or_else(|| panic!("{out}"));
    assert!(
        row.contains("| 9.20 |") && row.contains("| 2.00 |"),
        "{row}"
    );
    // a table row that does not read stops evaluate before it runs, naming the line
    std::fs::write(
        &readme,
        format!("The paper's IMU-only results:\n\n{table}| pendulum seven | 9.1 | 1 |\n"),
    )
    .unwrap();
    let o = run(&["evaluate", "--data", s(&data)], None);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("README.md: line 5") && stderr(&o).contains("trial number"),
        "{}",
        stderr(&o)
    );
    // a trial that does not read fails its own row only: the others are still scored
    std::fs::remove_file(&readme).unwrap();
    std::fs::write(model.join("trial_8.csv"), "t,pin1.q\n0.0,zero\n").unwrap();
    let o = run(&["evaluate", "--data", s(&data), "--format", "json"], None);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("1 of 5 runs failed") && stderr(&o).contains("trial_8.csv"),
        "{}",
        stderr(&o)
    );
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).expect("the JSON is printed");
    let runs = doc["trials"].as_array().unwrap();
    let failed: Vec<_> = runs.iter().filter(|r| !r["error"].is_null()).collect();
    assert_eq!(failed.len(), 1, "{doc}");
    assert_eq!(failed[0]["trial"], 8);
    assert!(failed[0]["error"].as_str().unwrap().contains("trial_8.csv"));
    assert!(runs
        .iter()
        .any(|r| r["trial"] == 7 && r["registration"] == "calibrated" && r["rmsd"].is_object()));
}

//! "Never silently wrong", the host side: no command writes over one of its inputs or twice
//! to one file, every reader refuses what it cannot hold with the limit in the message, bad
//! configuration values are named, and `decode` loses only the bad frames. Every case is a
//! run of the binary on a copy of the built-in pendulum model (no `../shared` needed).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use dynamocap_firmware::link::{encode_frame, EstimateFrame, MAX_FRAME_LEN};
use dynamocap_host::io::EstimatesTable;
use serde_json::Value;

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dynamocap"))
        .args(args)
        .output()
        .expect("run dynamocap")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// Expects exit status 2 and a message holding every one of `parts`; the message.
fn refused(o: &Output, parts: &[&str]) -> String {
    let e = err(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {e}");
    for p in parts {
        assert!(e.contains(p), "missing {p:?} in: {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
    e
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "stderr: {}", err(o));
    String::from_utf8_lossy(&o.stdout).to_string()
}

/// A copy of the built-in pendulum model in `dir/model` and a 2 s simulated trial of it.
fn model_and_trial(dir: &Path) -> (PathBuf, PathBuf) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/pendulum3");
    let model = dir.join("model");
    std::fs::create_dir(&model).unwrap();
    for f in ["model.toml", "model.urdf"] {
        std::fs::copy(src.join(f), model.join(f)).unwrap();
    }
    let trial = dir.join("trial.csv");
    ok(&run(&[
        "simulate",
        "--model-dir",
        s(&model),
        "--motion",
        "release",
        "--duration",
        "2",
        "--rate",
        "100",
        "--seed",
        "1",
        "--out",
        s(&trial),
    ]));
    (model, trial)
}

/// `<command> --model-dir <model> --trial <trial>` and `extra`.
fn command_args<'a>(
    command: &'a str,
    model: &'a Path,
    trial: &'a Path,
    extra: &[&'a str],
) -> Vec<&'a str> {
    let mut a = vec![command, "--model-dir", s(model), "--trial", s(trial)];
    a.extend_from_slice(extra);
    a
}

fn run_args<'a>(model: &'a Path, trial: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    command_args("run", model, trial, extra)
}

#[test]
fn no_command_writes_over_its_inputs_or_twice_to_one_file() {
    let d = tempfile::tempdir().unwrap();
    let (model, trial) = model_and_trial(d.path());
    let before = std::fs::read(&trial).unwrap();
    // run --out onto its trial, directly, through a symlink and a hard link
    refused(
        &run(&run_args(&model, &trial, &["--out", s(&trial)])),
        &["--out", "--trial", "trial.csv", "never writes over"],
    );
    #[cfg(unix)]
    {
        let link = d.path().join("link.csv");
        std::os::unix::fs::symlink(&trial, &link).unwrap();
        refused(
            &run(&run_args(&model, &trial, &["--out", s(&link)])),
            &["--trial"],
        );
        let hard = d.path().join("hard.csv");
        std::fs::hard_link(&trial, &hard).unwrap();
        refused(
            &run(&run_args(&model, &trial, &["--mot", s(&hard)])),
            &["--mot"],
        );
    }
    // onto the model's files or a configuration it reads
    let urdf = model.join("model.urdf");
    refused(
        &run(&run_args(&model, &trial, &["--out", s(&urdf)])),
        &["URDF"],
    );
    let cfg = d.path().join("cfg.svg");
    std::fs::write(&cfg, "[filter]\niterations = 2\n").unwrap();
    refused(
        &run(&run_args(
            &model,
            &trial,
            &["--config", s(&cfg), "--plot", s(&cfg)],
        )),
        &["--plot", "--config"],
    );
    // colliding outputs: --out and --mot's .sto, --out and --plot
    let est = d.path().join("est.sto");
    let mot = d.path().join("est.mot");
    refused(
        &run(&run_args(
            &model,
            &trial,
            &["--out", s(&est), "--mot", s(&mot)],
        )),
        &["--out", "--mot", "same file"],
    );
    assert!(!est.exists() && !mot.exists());
    // simulate, codegen and tune onto their inputs
    refused(
        &run(&["simulate", "--model-dir", s(&model), "--out", s(&urdf)]),
        &["--out", "URDF"],
    );
    refused(
        &run(&[
            "simulate",
            "--model-dir",
            s(&model),
            "--out",
            s(&est),
            "--clean",
            s(&est),
        ]),
        &["--clean", "--out"],
    );
    let toml = model.join("model.toml");
    refused(
        &run(&["codegen", "--model-dir", s(&model), "--out", s(&toml)]),
        &["model.toml"],
    );
    let tune = command_args(
        "tune",
        &model,
        &trial,
        &[
            "--trial",
            s(&trial),
            "--grid",
            "noise.gyro=0.01,0.02",
            "--out",
            s(&trial),
        ],
    );
    refused(&run(&tune), &["--out", "--trial"]);
    assert_eq!(
        std::fs::read(&trial).unwrap(),
        before,
        "the trial is untouched"
    );
    // calibrate: never into the model directory, not even with --force
    let calibrate = |extra: &[&str]| {
        let mut a = command_args("calibrate", &model, &trial, &["--q0", "0,0,0"]);
        a.extend_from_slice(extra);
        run(&a)
    };
    refused(
        &calibrate(&["--out", s(&model), "--force"]),
        &["model directory", "--force"],
    );
    // nor over files of another directory without --force
    let other = d.path().join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("filter.toml"), "# mine\n").unwrap();
    refused(
        &calibrate(&["--out", s(&other)]),
        &["already holds", "filter.toml", "--force"],
    );
    assert_eq!(
        std::fs::read_to_string(other.join("filter.toml")).unwrap(),
        "# mine\n"
    );
    // a valid run with every output still works
    let (out, mot, plot) = (
        d.path().join("e.csv"),
        d.path().join("e.mot"),
        d.path().join("e.svg"),
    );
    ok(&run(&run_args(
        &model,
        &trial,
        &["--out", s(&out), "--mot", s(&mot), "--plot", s(&plot)],
    )));
    assert!(out.is_file() && mot.is_file() && d.path().join("e.sto").is_file() && plot.is_file());
}

#[test]
fn readers_refuse_devices_and_name_the_real_problem() {
    let d = tempfile::tempdir().unwrap();
    let (model, trial) = model_and_trial(d.path());
    #[cfg(unix)]
    {
        refused(
            &run(&run_args(&model, Path::new("/dev/zero"), &[])),
            &["/dev/zero", "character device"],
        );
        refused(
            &run(&run_args(&model, &trial, &["--config", "/dev/zero"])),
            &["/dev/zero", "configuration", "character device"],
        );
        let bad = d.path().join("zero_urdf");
        std::fs::create_dir(&bad).unwrap();
        let toml = std::fs::read_to_string(model.join("model.toml")).unwrap();
        let toml = toml.replace("urdf = \"model.urdf\"", "urdf = \"/dev/zero\"");
        std::fs::write(bad.join("model.toml"), toml).unwrap();
        refused(
            &run(&run_args(&bad, &trial, &[])),
            &["/dev/zero", "URDF", "character device"],
        );
    }
    refused(&run(&run_args(&model, d.path(), &[])), &["directory"]);
    // CR-only line ends
    let text = std::fs::read_to_string(&trial).unwrap().replace('\n', "\r");
    let cr = d.path().join("cr.csv");
    std::fs::write(&cr, text).unwrap();
    refused(&run(&run_args(&model, &cr, &[])), &["cr.csv:1", "CR-only"]);
    // a NaN joint axis
    let nan_axis = d.path().join("nan_axis");
    std::fs::create_dir(&nan_axis).unwrap();
    std::fs::copy(model.join("model.toml"), nan_axis.join("model.toml")).unwrap();
    let urdf = std::fs::read_to_string(model.join("model.urdf")).unwrap();
    let i = urdf.find("<axis xyz=\"").unwrap() + "<axis xyz=\"".len();
    let urdf = format!(
        "{}NaN {}",
        &urdf[..i],
        &urdf[i..].split_once(' ').unwrap().1
    );
    std::fs::write(nan_axis.join("model.urdf"), urdf).unwrap();
    refused(
        &run(&run_args(&nan_axis, &trial, &[])),
        &["axis", "not finite"],
    );
    // configuration values: named, NaN refused, absurd sub-steps refused
    for (text, key) in [
        ("[filter]\nmax_substep = 1e-9\n", "filter.max_substep"),
        (
            "[filter]\nmax_substeps = 1000000000\n",
            "filter.max_substeps",
        ),
        ("[filter]\ngyro_range = nan\n", "filter.gyro_range"),
        ("[noise]\nacc = nan\n", "noise.acc"),
    ] {
        let cfg = d.path().join("bad.toml");
        std::fs::write(&cfg, text).unwrap();
        refused(
            &run(&run_args(&model, &trial, &["--config", s(&cfg)])),
            &[key, "bad.toml"],
        );
    }
}

fn encode(frames: &[EstimateFrame]) -> Vec<u8> {
    let mut bytes = Vec::new();
    for f in frames {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(f, &mut buf).unwrap();
        bytes.extend_from_slice(&buf[..n]);
    }
    bytes
}

fn link_frame(seq: u32, t: f32, joints: usize) -> EstimateFrame {
    let mut f = EstimateFrame {
        model_hash: 7,
        seq,
        t,
        health: 1,
        filter_health: 0,
        q: Default::default(),
        qd: Default::default(),
        tau: Default::default(),
    };
    for j in 0..joints {
        f.q.push(0.1 * j as f32).unwrap();
        f.qd.push(0.2).unwrap();
        f.tau.push(-1.5).unwrap();
    }
    f
}

#[test]
fn decode_loses_only_the_bad_frames_and_says_what_it_dropped() {
    let d = tempfile::tempdir().unwrap();
    // a first frame with another joint count, a NaN time, a NaN value, a corrupt frame, a gap
    let mut frames = vec![link_frame(0, 0.0, 2)];
    for k in 1..100u32 {
        if k == 60 || k == 61 {
            continue;
        }
        let mut f = link_frame(k, k as f32 * 0.01, 3);
        if k == 20 {
            f.t = f32::NAN;
        }
        if k == 30 {
            f.q[1] = f32::NAN;
        }
        frames.push(f);
    }
    let mut bytes = encode(&frames);
    // corrupt the frame of seq 40 (the 40th frame starts after 39 others)
    let starts: Vec<usize> = std::iter::once(0)
        .chain(
            bytes
                .iter()
                .enumerate()
                .filter(|(_, b)| **b == 0)
                .map(|(i, _)| i + 1),
        )
        .collect();
    bytes[starts[40] + 3] ^= 0x55;
    let input = d.path().join("link.bin");
    std::fs::write(&input, &bytes).unwrap();
    let out = d.path().join("est.csv");
    let o = run(&[
        "decode",
        "--input",
        s(&input),
        "--out",
        s(&out),
        "--format",
        "json",
    ]);
    let j: Value = serde_json::from_str(&ok(&o)).unwrap();
    let text = err(&o);
    assert_eq!(j["frames"], 1 + 99 - 2 - 2, "{j}");
    assert_eq!(j["dropped"]["nan_time"], 1, "{j}");
    assert_eq!(j["dropped"]["crc"], 1, "{j}");
    assert_eq!(j["frames_with_nan"], 1, "{j}");
    assert_eq!(j["segments"].as_array().unwrap().len(), 2, "{j}");
    // gaps: 19 -> 21 (NaN time), 39 -> 41 (CRC), 59 -> 62 (lost)
    assert_eq!(
        (j["gaps"].as_u64(), j["missing_frames"].as_u64()),
        (Some(3), Some(4)),
        "{j}"
    );
    assert!(
        text.contains("dropped frames: 2 (crc 1, nan_time 1)"),
        "{text}"
    );
    assert!(text.contains("after seq 59"), "{text}");
    let first = EstimatesTable::read_csv(&out).unwrap();
    assert_eq!((first.joint_names.len(), first.len()), (2, 1));
    let rest = EstimatesTable::read_csv(d.path().join("est.seg2.csv")).unwrap();
    assert_eq!((rest.joint_names.len(), rest.len()), (3, 95));
    assert_eq!(
        rest.diagnostic("nan_fields").unwrap().iter().sum::<f64>(),
        1.0
    );
    // the output may not be the input; garbage is bad input
    refused(
        &run(&["decode", "--input", s(&input), "--out", s(&input)]),
        &["--out", "--input"],
    );
    std::fs::write(&input, b"hello\n").unwrap();
    refused(
        &run(&["decode", "--input", s(&input), "--out", s(&out)]),
        &["no valid frame"],
    );
}

/// A model the filter cannot estimate in the asked arithmetic is refused before the run,
/// naming the limit: a 48-joint chain in f32 (its mass matrix too ill-conditioned), while the
/// same model and trial run in f64.
#[test]
fn run_refuses_a_model_beyond_what_the_precision_resolves() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("chain48");
    dynamocap_host::testing::write_chain_model(&model, 48);
    let trial = dir.path().join("trial.csv");
    ok(&run(&[
        "simulate",
        "--model-dir",
        s(&model),
        "--motion",
        "walk",
        "--release-pose",
        &vec!["0"; 48].join(","),
        "--torque-walk-accel",
        "0.1",
        "--duration",
        "0.1",
        "--out",
        s(&trial),
    ]));
    let mut args = run_args(&model, &trial, &["--precision", "f32"]);
    refused(
        &run(&args),
        &[
            "too ill-conditioned for f32",
            "joint \"j48\"",
            "--precision f64",
        ],
    );
    args.truncate(args.len() - 2);
    ok(&run(&args));
}

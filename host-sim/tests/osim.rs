//! The `dynamocap` binary on OpenSim model directories (`osim = ..` in model.toml): `model
//! show`, `model eval` against OpenSim 4.6's reference values, malformed `.osim` files (exit
//! 2 naming the element), and `run` on the pendulum trials with the authors' own
//! `Pendulum.osim` (`tests/osim/pendulum3`) against the URDF directory
//! `../shared/data/pendulum3`.
//!
//! Needs `../shared`: without it each test prints `SKIPPED` and passes, under `CI=true` it
//! fails.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use dynamocap_host::io::EstimatesTable;
use serde_json::Value;

fn shared() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared");
    if dir.join("reference/osim").is_dir() {
        return Some(dir.canonicalize().unwrap());
    }
    if std::env::var("CI").map(|v| v == "true").unwrap_or(false) {
        panic!(
            "../shared/reference/osim not found at {} (required when CI=true)",
            dir.display()
        );
    }
    println!("SKIPPED: ../shared/reference/osim not found");
    None
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dynamocap"))
        .args(args)
        .output()
        .expect("run dynamocap")
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn osim_model_show_names_coordinates_frames_and_what_is_ignored() {
    let Some(sh) = shared() else { return };
    let out = ok(&run(&[
        "model",
        "show",
        "--model-dir",
        s(&sh.join("reference/osim/arm26")),
    ]));
    for want in [
        "joint \"r_shoulder_elev\" CustomJoint: \"ground\" -> \"r_humerus\"",
        "joint \"r_elbow_flex\" CustomJoint: \"r_humerus\" -> \"r_ulna_radius_hand\"",
        "links merged into the root: base",
        "ignored (in the model file, not modelled):",
        "ForceSet: 6 forces (muscles, actuators, springs): 6 Thelen2003Muscle",
        "display geometry:",
    ] {
        assert!(out.contains(want), "missing {want:?} in\n{out}");
    }
}

#[test]
fn osim_model_eval_reproduces_opensim() {
    let Some(sh) = shared() else { return };
    let dir = sh.join("reference/osim");
    let r: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("ref_tcma_pendulum3.json")).unwrap(),
    )
    .unwrap();
    let samples = r["samples"].as_array().unwrap();
    let states: Vec<Value> = samples
        .iter()
        .map(|s| serde_json::json!({"q": s["q"], "qd": s["qd"], "tau": s["tau"]}))
        .collect();
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("states.json");
    std::fs::write(&p, serde_json::json!({ "states": states }).to_string()).unwrap();
    let model = dir.join("tcma_pendulum3");
    let out = ok(&run(&[
        "model",
        "eval",
        "--model-dir",
        s(&model),
        "--states",
        s(&p),
    ]));
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["joint_names"], r["meta"]["joint_names"]);
    let flat = |v: &Value| -> Vec<f64> {
        let mut out = Vec::new();
        let mut stack = vec![v];
        while let Some(x) = stack.pop() {
            match x {
                Value::Array(a) => stack.extend(a.iter().rev()),
                x => out.push(x.as_f64().unwrap()),
            }
        }
        out
    };
    let got = v["samples"].as_array().unwrap();
    assert_eq!(got.len(), samples.len());
    for (g, w) in got.iter().zip(samples) {
        let mut fields: Vec<(Value, Value, f64)> = ["M", "bias", "qdd"]
            .iter()
            .map(|k| (g[k].clone(), w[k].clone(), 1e-8))
            .chain(
                ["dqdd_dq", "dqdd_dqd", "dy_dq", "dy_dqd", "dy_dtau"]
                    .iter()
                    .map(|k| (g[k].clone(), w[k].clone(), 1e-6)),
            )
            .collect();
        for name in ["upper_imu", "middle_imu", "lower_imu", "static_imu"] {
            for f in ["gyro", "acc"] {
                fields.push((g["imu"][name][f].clone(), w["imu"][name][f].clone(), 1e-8));
            }
        }
        for (a, b, tol) in fields {
            let (a, b) = (flat(&a), flat(&b));
            assert_eq!(a.len(), b.len());
            let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() <= tol * scale, "{x} vs OpenSim {y}");
            }
        }
    }
}

/// A model directory in `tmp` whose `.osim` is the double pendulum's with `edit` applied.
fn edited_double_pendulum(sh: &Path, tmp: &Path, edit: impl Fn(&str) -> String) -> PathBuf {
    let src = sh.join("reference/osim/double_pendulum");
    let text = std::fs::read_to_string(src.join("double_pendulum.osim")).unwrap();
    let edited = edit(&text);
    assert_ne!(edited, text, "the edit changes the file");
    std::fs::write(tmp.join("double_pendulum.osim"), edited).unwrap();
    std::fs::copy(src.join("model.toml"), tmp.join("model.toml")).unwrap();
    tmp.to_path_buf()
}

#[test]
fn osim_malformed_files_exit_2_naming_the_element() {
    let Some(sh) = shared() else { return };
    let cases: [(&str, Box<dyn Fn(&str) -> String>, &[&str]); 4] = [
        (
            "not XML",
            Box::new(|t: &str| t[..t.len() / 2].to_string()),
            &["not a well-formed XML file", "line"],
        ),
        (
            "a body missing",
            Box::new(|t: &str| {
                t.replace(
                    "<socket_parent>/bodyset/rod2</socket_parent>",
                    "<socket_parent>/bodyset/rod3</socket_parent>",
                )
            }),
            &[
                "<socket_child_frame>",
                "\"/bodyset/rod3\"",
                "not a body or frame",
            ],
        ),
        (
            "a joint whose parent does not exist",
            Box::new(|t: &str| {
                t.replace(
                    "<socket_parent_frame>/bodyset/rod1</socket_parent_frame>",
                    "<socket_parent_frame>/bodyset/nothing</socket_parent_frame>",
                )
            }),
            &[
                "<socket_parent_frame> of /jointset/pin2",
                "parent frame \"/bodyset/nothing\" does not name",
            ],
        ),
        (
            "a cycle",
            Box::new(|t: &str| {
                t.replacen(
                    "<socket_parent>/ground</socket_parent>",
                    "<socket_parent>/bodyset/rod2</socket_parent>",
                    1,
                )
            }),
            &["<Body name=\"rod1\">", "not connected to ground", "cycle"],
        ),
    ];
    for (what, edit, want) in cases {
        let tmp = tempfile::tempdir().unwrap();
        let dir = edited_double_pendulum(&sh, tmp.path(), edit);
        let o = run(&["model", "show", "--model-dir", s(&dir)]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains("double_pendulum.osim"), "{what}: {err}");
        for w in want {
            assert!(err.contains(w), "{what}: {w:?} not in {err}");
        }
        assert!(err.contains("(line "), "{what}: no line in {err}");
    }
}

/// RMS over the samples of `a - b`, in degrees.
fn rms_deg(a: &[f64], b: &[f64]) -> f64 {
    let ss: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    (ss / a.len() as f64).sqrt().to_degrees()
}

#[test]
fn osim_pendulum_runs_like_the_urdf_on_every_trial() {
    let Some(sh) = shared() else { return };
    let urdf_dir = sh.join("data/pendulum3");
    let osim_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/osim/pendulum3");
    let cfg = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/pendulum3.toml");
    let tmp = tempfile::tempdir().unwrap();
    for k in [1, 3, 5] {
        let trial = urdf_dir.join(format!("trial_{k}.csv"));
        // the trials name the ground truth by the URDF's joints j1..j3, the .osim's
        // coordinates are q1..q3 (the start pose is the ground truth's first sample)
        let text = std::fs::read_to_string(&trial).unwrap();
        let (header, rest) = text.split_once('\n').unwrap();
        let renamed = header
            .split(',')
            .map(|c| match c.strip_prefix('j') {
                Some(t) if t.starts_with(['1', '2', '3']) && t[1..].starts_with('.') => {
                    format!("q{t}")
                }
                _ => c.to_string(),
            })
            .collect::<Vec<_>>()
            .join(",");
        let osim_trial = tmp.path().join(format!("trial_{k}.csv"));
        std::fs::write(&osim_trial, format!("{renamed}\n{rest}")).unwrap();
        let mut est = Vec::new();
        for (dir, t, name) in [
            (&urdf_dir, &trial, "urdf"),
            (&osim_dir, &osim_trial, "osim"),
        ] {
            let out = tmp.path().join(format!("{name}_{k}.csv"));
            ok(&run(&[
                "run",
                "--model-dir",
                s(dir),
                "--trial",
                s(t),
                "--config",
                s(&cfg),
                "--out",
                s(&out),
            ]));
            est.push(EstimatesTable::read_csv(&out).unwrap());
        }
        assert_eq!(est[0].joint_names, ["j1", "j2", "j3"]);
        assert_eq!(est[1].joint_names, ["q1", "q2", "q3"]);
        assert_eq!(est[0].t, est[1].t);
        for j in 0..3 {
            let col = |e: &EstimatesTable| e.q.iter().map(|r| r[j]).collect::<Vec<f64>>();
            let d = rms_deg(&col(&est[0]), &col(&est[1]));
            println!(
                "trial {k} joint {}: q RMS difference .osim vs URDF {d:.2e} deg",
                j + 1
            );
            assert!(d < 0.01, "trial {k} joint {}: {d} deg", j + 1);
        }
    }
}

//! The `dynamocap` binary on OpenSim model directories (`osim = ..` in model.toml): `model
//! show`, `model eval` against OpenSim 4.6's reference values, malformed `.osim` files (exit
//! 2 naming the element), and `run` on the pendulum trials with the authors' own
//! `Pendulum.osim` (`tests/osim/pendulum3`) against the URDF directory
//! `../shared/data/pendulum3`.
//!
//! With the `opensim` Python package (`DYNAMOCAP_OPENSIM_PYTHON`, else `python3`; `.ci/run`
//! installs it): the joint conventions against OpenSim's own dynamics, and a written `.mot`
//! read by OpenSim against its model (`tests/osim/opensim_check.py`).
//!
//! Needs `../shared` (and those the package): without it each test prints `SKIPPED` and
//! passes, under `CI=true` it fails.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use dynamocap_host::io::EstimatesTable;
use serde_json::Value;

mod support;

/// `../shared` (see [`support::shared`]), which must hold the OpenSim references.
fn shared() -> Option<PathBuf> {
    let dir = support::shared()?;
    assert!(
        dir.join("reference/osim").is_dir(),
        "{}/reference/osim is missing",
        dir.display()
    );
    Some(dir)
}

/// The Python interpreter that has the `opensim` package, if any (under `CI=true` it must).
fn opensim_python() -> Option<String> {
    support::python_with("opensim", "DYNAMOCAP_OPENSIM_PYTHON", "pip install opensim")
}

/// `dynamocap model eval` of `model` at the states file `states`, parsed.
fn model_eval(model: &Path, states: &Path) -> Value {
    let args = [
        "model",
        "eval",
        "--model-dir",
        s(model),
        "--states",
        s(states),
    ];
    serde_json::from_str(&ok(&run(&args))).unwrap()
}

/// `tests/osim/opensim_check.py args..` under `py`: its last stdout line as JSON.
fn opensim_check(py: &str, args: &[&str]) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/osim/opensim_check.py");
    let o = Command::new(py)
        .arg(&script)
        .args(args)
        .output()
        .expect("run python");
    let out = ok(&o);
    serde_json::from_str(out.lines().last().unwrap_or("")).unwrap_or_else(|e| panic!("{e}: {out}"))
}

use support::run;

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
    let tmp = tempfile::tempdir().unwrap();
    let p = support::reference_states(samples, samples.len(), tmp.path());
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

/// A malformed case: what it is, the edit of the double pendulum's .osim, what the message says.
type Case = (&'static str, fn(&str) -> String, &'static [&'static str]);

#[test]
fn osim_malformed_files_exit_2_naming_the_element() {
    let Some(sh) = shared() else { return };
    let cases: [Case; 4] = [
        (
            "not XML",
            (|t: &str| t[..t.len() / 2].to_string()),
            &["not a well-formed XML file", "line"],
        ),
        (
            "a body missing",
            (|t: &str| {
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
            (|t: &str| {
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
            (|t: &str| {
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
    let osim_dir = test_model("pendulum3");
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/pendulum3.toml");
    let tmp = tempfile::tempdir().unwrap();
    // the shipped configuration, and (trial 1) the same with the markers fused too
    let text = std::fs::read_to_string(&shipped).unwrap();
    let with_markers = tmp.path().join("markers.toml");
    let markers_on = text.replace("\nmarkers = false", "\nmarkers = true");
    assert_ne!(markers_on, text);
    std::fs::write(&with_markers, markers_on).unwrap();
    for (k, cfg) in [
        (1, &shipped),
        (3, &shipped),
        (5, &shipped),
        (1, &with_markers),
    ] {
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
            let cfg: &Path = cfg;
            ok(&run(&[
                "run",
                "--model-dir",
                s(dir),
                "--trial",
                s(t),
                "--config",
                s(cfg),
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
            let c = cfg.file_name().unwrap().to_string_lossy();
            println!(
                "trial {k} ({c}) joint {}: q RMS difference .osim vs URDF {d:.2e} deg",
                j + 1
            );
            assert!(d < 0.01, "trial {k} joint {}: {d} deg", j + 1);
        }
    }
}

/// A repository model directory of `tests/osim`.
fn test_model(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/osim")
        .join(name)
}

#[test]
fn osim_joint_conventions_match_opensim() {
    let Some(py) = opensim_python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let dir = test_model("joints");
    // states in the model's CoordinateSet order
    let names = ["ax", "ay", "az", "bu", "bv", "cs", "dr", "dt"];
    let state = |k: usize| -> (Vec<f64>, Vec<f64>) {
        let f = |i: usize, a: f64| (a * (1.0 + i as f64 + 3.0 * k as f64)).sin();
        (
            (0..8).map(|i| f(i, 0.7)).collect(),
            (0..8).map(|i| 2.0 * f(i, 1.3)).collect(),
        )
    };
    let states: Vec<Value> = (0..3)
        .map(|k| serde_json::json!({"q": state(k).0, "qd": state(k).1, "tau": vec![0.0; 8]}))
        .collect();
    let p = tmp.path().join("states.json");
    std::fs::write(&p, serde_json::json!({ "states": states }).to_string()).unwrap();
    let want = opensim_check(&py, &["dynamics", s(&dir.join("joints.osim")), s(&p)]);
    assert_eq!(want["coordinates"], serde_json::json!(names));
    // the project's order: a CustomJoint's translation before its rotation
    let ours = ["ax", "ay", "az", "bu", "bv", "cs", "dt", "dr"];
    let perm: Vec<usize> = ours
        .iter()
        .map(|n| names.iter().position(|m| m == n).unwrap())
        .collect();
    let permuted: Vec<Value> = (0..3)
        .map(|k| {
            let (q, qd) = state(k);
            let q: Vec<f64> = perm.iter().map(|&i| q[i]).collect();
            let qd: Vec<f64> = perm.iter().map(|&i| qd[i]).collect();
            serde_json::json!({"q": q, "qd": qd, "tau": vec![0.0; 8]})
        })
        .collect();
    std::fs::write(&p, serde_json::json!({ "states": permuted }).to_string()).unwrap();
    let got = model_eval(&dir, &p);
    assert_eq!(got["joint_names"], serde_json::json!(ours));
    for (g, w) in got["samples"]
        .as_array()
        .unwrap()
        .iter()
        .zip(want["samples"].as_array().unwrap())
    {
        let m = |i: usize, j: usize| w["M"][perm[i]][perm[j]].as_f64().unwrap();
        let scale = (0..8).map(|i| m(i, i).abs()).fold(1.0, f64::max);
        for i in 0..8 {
            for j in 0..8 {
                let x = g["M"][i][j].as_f64().unwrap();
                assert!(
                    (x - m(i, j)).abs() <= 1e-10 * scale,
                    "M[{i}][{j}] {x} vs OpenSim {}",
                    m(i, j)
                );
            }
            let (x, y) = (
                g["bias"][i].as_f64().unwrap(),
                w["bias"][perm[i]].as_f64().unwrap(),
            );
            assert!(
                (x - y).abs() <= 1e-10 * scale.max(y.abs()),
                "bias[{i}] {x} vs OpenSim {y}"
            );
        }
    }
}

/// Simulates 3 s of `model`, runs it writing `est.csv` and `est.mot` in `tmp`, and asks
/// OpenSim what it reads from the .mot against `osim`: every coordinate in `moving` has its
/// column and gets the estimate (SI) to 1e-8, the others (held) none.
fn mot_in_opensim(py: &str, model: &Path, osim: &Path, tmp: &Path, moving: &[(&str, &str)]) {
    let (trial, csv, mot) = (
        tmp.join("trial.csv"),
        tmp.join("est.csv"),
        tmp.join("est.mot"),
    );
    let m = s(model);
    ok(&run(&[
        "simulate",
        "--model-dir",
        m,
        "--duration",
        "3",
        "--out",
        s(&trial),
    ]));
    ok(&run(&[
        "run",
        "--model-dir",
        m,
        "--trial",
        s(&trial),
        "--out",
        s(&csv),
        "--mot",
        s(&mot),
    ]));
    let v = opensim_check(py, &["mot", s(osim), s(&mot), s(&csv)]);
    assert!(v["rows"].as_u64().unwrap() > 100, "{v}");
    for (name, c) in v["coordinates"].as_object().unwrap() {
        match moving.iter().find(|(n, _)| n == name) {
            Some((_, motion)) => {
                assert_eq!(c["in_mot"], true, "{name}: {v}");
                assert_eq!(c["motion"], *motion, "{name}");
                let d = c["max_diff"].as_f64().unwrap();
                println!(
                    "{}: {name} ({motion}) OpenSim's value vs the estimate: {d:.1e}",
                    osim.display()
                );
                assert!(d < 1e-8, "{name}: {d}");
            }
            None => assert_eq!(c["in_mot"], false, "{name} is held, not in the .mot"),
        }
    }
}

#[test]
fn osim_mot_loads_in_opensim_and_moves_the_coordinates() {
    let Some(py) = opensim_python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let cart = test_model("cart_pole");
    let moving = [("cart_x", "translational"), ("pole_angle", "rotational")];
    mot_in_opensim(
        &py,
        &cart,
        &cart.join("cart_pole.osim"),
        tmp.path(),
        &moving,
    );
    // the authors' pendulum: q1..q3 move, the six locked FreeJoint coordinates are not written
    let Some(sh) = shared() else { return };
    let osim = sh.join("reference/osim/tcma_pendulum3/Pendulum.osim");
    let moving = [
        ("q1", "rotational"),
        ("q2", "rotational"),
        ("q3", "rotational"),
    ];
    mot_in_opensim(&py, &test_model("pendulum3"), &osim, tmp.path(), &moving);
}

/// Finite-difference check of `model eval`'s exact derivatives at `states` (central steps of
/// 1e-6 in q, qd and tau, each a `model eval` of its own).
fn derivatives_match_differences(model: &Path, states: &[Value], tmp: &Path) {
    let n = states[0]["q"].as_array().unwrap().len();
    let h = 1e-6;
    let mut probes = Vec::new();
    for st in states {
        for field in ["q", "qd", "tau"] {
            for i in 0..n {
                for sign in [1.0, -1.0] {
                    let mut p = st.clone();
                    let x = p[field][i].as_f64().unwrap();
                    p[field][i] = serde_json::json!(x + sign * h);
                    probes.push(p);
                }
            }
        }
    }
    let all: Vec<Value> = states.iter().cloned().chain(probes).collect();
    let p = tmp.join("fd_states.json");
    std::fs::write(&p, serde_json::json!({ "states": all }).to_string()).unwrap();
    let out = model_eval(model, &p);
    let got = out["samples"].as_array().unwrap();
    let y = |v: &Value| -> Vec<f64> {
        let mut imus: Vec<(&String, &Value)> = v["imu"].as_object().unwrap().iter().collect();
        imus.sort_by_key(|(k, _)| k.as_str());
        imus.iter()
            .flat_map(|(_, r)| ["gyro", "acc"].map(|f| r[f].clone()))
            .flat_map(|a| a.as_array().unwrap().clone())
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let ns = states.len();
    for k in 0..ns {
        let base = &got[k];
        for (f, field) in ["q", "qd", "tau"].iter().enumerate() {
            for i in 0..n {
                let at = ns + ((k * 3 + f) * n + i) * 2;
                let (plus, minus) = (&got[at], &got[at + 1]);
                for r in 0..n {
                    let d = (plus["qdd"][r].as_f64().unwrap() - minus["qdd"][r].as_f64().unwrap())
                        / (2.0 * h);
                    let exact = base[format!("dqdd_d{field}")][r][i].as_f64().unwrap();
                    assert!(
                        (d - exact).abs() <= 1e-5 * (1.0 + exact.abs()),
                        "state {k}: dqdd[{r}]/d{field}[{i}] exact {exact} vs difference {d}"
                    );
                }
                // the readings, rows in model.toml order (imu_a.. sorted is that order here)
                let (yp, ym) = (y(plus), y(minus));
                for r in 0..yp.len() {
                    let d = (yp[r] - ym[r]) / (2.0 * h);
                    let exact = base[format!("dy_d{field}")][r][i].as_f64().unwrap();
                    assert!(
                        (d - exact).abs() <= 1e-5 * (1.0 + exact.abs()),
                        "state {k}: dy[{r}]/d{field}[{i}] exact {exact} vs difference {d}"
                    );
                }
            }
        }
    }
}

#[test]
fn osim_coupled_coordinates_match_opensim() {
    let dir = test_model("coupled");
    let tmp = tempfile::tempdir().unwrap();
    // states of the independent coordinates pa, sb, td
    let states: Vec<Value> = (0..4)
        .map(|k| {
            let f = |i: usize, a: f64| (a * (1.0 + i as f64 + 3.0 * k as f64)).sin();
            serde_json::json!({
                "q": (0..3).map(|i| f(i, 0.7)).collect::<Vec<_>>(),
                "qd": (0..3).map(|i| 2.0 * f(i, 1.3)).collect::<Vec<_>>(),
                "tau": (0..3).map(|i| f(i, 2.1)).collect::<Vec<_>>(),
            })
        })
        .collect();
    // the exact derivatives of the reduced dynamics and readings, without OpenSim
    derivatives_match_differences(&dir, &states, tmp.path());
    let p = tmp.path().join("states.json");
    std::fs::write(&p, serde_json::json!({ "states": states }).to_string()).unwrap();
    let got = model_eval(&dir, &p);
    assert_eq!(got["joint_names"], serde_json::json!(["pa", "sb", "td"]));
    // the straight-line code generator refuses it, naming why
    let o = run(&[
        "codegen",
        "--model-dir",
        s(&dir),
        "--out",
        s(&tmp.path().join("m.rs")),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("slopes or couplers") && err.contains("run it on the host"),
        "{err}"
    );
    let Some(py) = opensim_python() else { return };
    let imus = ["a_imu", "b_imu", "d_imu", "e_imu"];
    std::fs::write(
        &p,
        serde_json::json!({ "names": ["pa", "sb", "td"], "imus": imus, "states": states })
            .to_string(),
    )
    .unwrap();
    let want = opensim_check(&py, &["reduced", s(&dir.join("coupled.osim")), s(&p)]);
    for (g, w) in got["samples"]
        .as_array()
        .unwrap()
        .iter()
        .zip(want["samples"].as_array().unwrap())
    {
        let mut pairs: Vec<(Value, Value, String)> = ["M", "bias", "qdd"]
            .iter()
            .map(|k| (g[*k].clone(), w[*k].clone(), k.to_string()))
            .collect();
        for (ours, theirs) in ["imu_a", "imu_b", "imu_d", "imu_e"].iter().zip(imus) {
            for f in ["gyro", "acc"] {
                pairs.push((
                    g["imu"][ours][f].clone(),
                    w["imu"][theirs][f].clone(),
                    format!("{ours}.{f}"),
                ));
            }
        }
        for (a, b, what) in pairs {
            let flat = |v: &Value| -> Vec<f64> {
                match v {
                    Value::Array(a) if a.first().is_some_and(Value::is_array) => a
                        .iter()
                        .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
                        .collect(),
                    Value::Array(a) => a.iter().map(|x| x.as_f64().unwrap()).collect(),
                    _ => panic!("{what}: {v}"),
                }
            };
            let (a, b) = (flat(&a), flat(&b));
            assert_eq!(a.len(), b.len(), "{what}");
            let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() <= 1e-10 * scale, "{what}: {x} vs OpenSim {y}");
            }
        }
    }
    // simulate, run and export: OpenSim reads the .mot's independent coordinates (sb and td
    // are "coupled" to OpenSim: several axes, a slope; their values are not converted)
    let moving = [("pa", "rotational"), ("sb", "coupled"), ("td", "coupled")];
    mot_in_opensim(&py, &dir, &dir.join("coupled.osim"), tmp.path(), &moving);
}

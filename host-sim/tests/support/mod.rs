//! What the `dynamocap` binary's test files share (included by `#[path]`: each test file is
//! its own crate).

#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// `../shared` beside the workspace, canonical; `None` (printing `SKIPPED`) when it is missing,
/// a panic when it is missing under `CI=true`.
pub fn shared() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared");
    if dir.is_dir() {
        return Some(dir.canonicalize().unwrap());
    }
    if std::env::var("CI").map(|v| v == "true").unwrap_or(false) {
        panic!(
            "../shared not found at {} (required when CI=true)",
            dir.display()
        );
    }
    println!("SKIPPED: ../shared not found");
    None
}

/// Writes the states `(q, qd, tau)` of the first `take` samples of a reference file (the
/// `samples` of `../shared/reference/*.json`) as `dir/states.json`, for `model eval
/// --states`, and returns its path.
pub fn reference_states(samples: &[serde_json::Value], take: usize, dir: &Path) -> PathBuf {
    let states: Vec<serde_json::Value> = samples
        .iter()
        .take(take)
        .map(|s| serde_json::json!({"q": s["q"], "qd": s["qd"], "tau": s["tau"]}))
        .collect();
    let p = dir.join("states.json");
    std::fs::write(&p, serde_json::json!({ "states": states }).to_string()).unwrap();
    p
}

/// The frames of the link capture `host-sim/tests/data/link_capture.bin` (the `decode`
/// examples read it), each as `dynamocap_firmware::link` encodes it: 50 frames of three
/// joints (j1, j2, j3), 10 ms apart, torques -1.5 j N m.
pub fn link_capture_frames() -> Vec<Vec<u8>> {
    use dynamocap_firmware::link::{encode_frame, EstimateFrame, MAX_FRAME_LEN};
    (0..50u32)
        .map(|k| {
            let mut f = EstimateFrame {
                model_hash: 0x5eed,
                seq: k,
                t: k as f32 * 0.01,
                health: 1,
                filter_health: 0,
                q: Default::default(),
                qd: Default::default(),
                tau: Default::default(),
            };
            for j in 0..3 {
                let w = 1.0 + j as f32;
                f.q.push(0.5 * (w * f.t).sin()).unwrap();
                f.qd.push(0.5 * w * (w * f.t).cos()).unwrap();
                f.tau.push(-1.5 * j as f32).unwrap();
            }
            let mut buf = [0u8; MAX_FRAME_LEN];
            let n = encode_frame(&f, &mut buf).unwrap();
            buf[..n].to_vec()
        })
        .collect()
}

/// The Python interpreter with `package` (env `var`, else `python3`), if any; under
/// `CI=true` it must exist (`install` says how). Prints `SKIPPED` when it is missing.
pub fn python_with(package: &str, var: &str, install: &str) -> Option<String> {
    let py = std::env::var(var).unwrap_or_else(|_| "python3".into());
    let found = std::process::Command::new(&py)
        .args(["-c", &format!("import {package}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if found {
        return Some(py);
    }
    if std::env::var("CI").map(|v| v == "true").unwrap_or(false) {
        panic!("{py} has no {package} package ({install}, or set {var}), required when CI=true");
    }
    println!("SKIPPED: no {package} Python package ({py}; set {var})");
    None
}

/// The `dynamocap` binary of this build on `args`, its output collected.
pub fn run(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_dynamocap"))
        .args(args)
        .output()
        .expect("run dynamocap")
}

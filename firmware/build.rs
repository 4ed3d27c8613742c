//! Build script of the firmware crate.
//!
//! 1. Linker: copies `memory/$FW_BOARD.x` (default `mps2-an386`, or `stm32f405` when the
//!    `board-stm32f405` feature is on) to OUT_DIR as `memory.x`
//!    and, only when building for a bare-metal target (`target_os = "none"`), passes
//!    `-Tlink.x` to the binaries. Host builds and tests are unaffected.
//! 2. Replay trial: writes `OUT_DIR/trial.rs` with the IMU data the `qemu_replay` binary
//!    embeds. `DYNAMOCAP_REPLAY_TRIAL=path.csv` selects a recorded trial (columns `t` in
//!    s, `<imu>.gyr_x/y/z` in rad/s, `<imu>.acc_x/y/z` in m/s^2, found by name; the IMUs
//!    are the `<imu>` prefixes in header order, or the comma-separated list in
//!    `DYNAMOCAP_REPLAY_IMUS`); unset, a deterministic synthetic trial of 3 IMUs is
//!    generated. `DYNAMOCAP_REPLAY_MAX_STEPS` (default 200) limits the samples embedded.

use std::env;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

const MAX_IMUS: usize = 8;

struct Trial {
    names: Vec<String>,
    times_s: Vec<f64>,
    /// [sample][imu] = gx gy gz ax ay az
    data: Vec<Vec<[f32; 6]>>,
    source: String,
}

fn synthetic(max_steps: usize) -> Trial {
    // 400 samples at 200 Hz of a leg swinging in the sagittal plane: gyro about z,
    // specific force = gravity rotated into the segment plus a centripetal term. The
    // shank gets a short spike above ±2000 °/s (34.9 rad/s) at samples 50-52 to exercise
    // the saturation flag.
    let n = 400.min(max_steps);
    let names = vec![
        "pelvis".to_string(),
        "thigh".to_string(),
        "shank".to_string(),
    ];
    let mut times_s = Vec::new();
    let mut data = Vec::new();
    for k in 0..n {
        let t = k as f64 / 200.0;
        times_s.push(t);
        let mut row = Vec::new();
        for (i, amp) in [0.2f64, 0.8, 1.2].iter().enumerate() {
            let w = 2.0 * std::f64::consts::PI * 1.1;
            let ph = i as f64 * 0.7;
            let ang = amp * (w * t + ph).sin();
            let mut rate = amp * w * (w * t + ph).cos();
            if i == 2 && (50..53).contains(&k) {
                rate = 40.0;
            }
            let g = 9.81;
            let r = 0.2;
            let ax = g * ang.sin() + r * rate * rate * 0.1;
            let ay = g * ang.cos() + 0.3 * (3.0 * w * t).sin();
            let az = 0.05 * (5.0 * t + i as f64).sin();
            let gx = 0.02 * (7.0 * t).sin();
            let gy = -0.01 * (3.0 * t + 1.0).cos();
            row.push([
                gx as f32,
                gy as f32,
                rate as f32,
                ax as f32,
                ay as f32,
                az as f32,
            ]);
        }
        data.push(row);
    }
    Trial {
        names,
        times_s,
        data,
        source: "synthetic (build.rs)".into(),
    }
}

fn from_csv(path: &str, max_steps: usize) -> Result<Trial, String> {
    let text = fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let mut lines = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    let header: Vec<String> = lines
        .next()
        .ok_or("empty CSV")?
        .split(',')
        .map(|s| s.trim().trim_matches('"').to_string())
        .collect();
    let col = |name: &str| header.iter().position(|h| h == name);
    let names: Vec<String> = match env::var("DYNAMOCAP_REPLAY_IMUS") {
        Ok(list) => list
            .split(',')
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty())
            .collect(),
        Err(_) => header
            .iter()
            .filter_map(|h| h.strip_suffix(".gyr_x").map(str::to_string))
            .collect(),
    };
    if names.is_empty() || names.len() > MAX_IMUS {
        return Err(format!(
            "{path}: need 1..={MAX_IMUS} IMUs, found {}",
            names.len()
        ));
    }
    let tcol = col("t").ok_or(format!("{path}: no column `t`"))?;
    let mut cols = Vec::new();
    for n in &names {
        let mut c = [0usize; 6];
        for (j, s) in ["gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z"]
            .iter()
            .enumerate()
        {
            c[j] = col(&format!("{n}.{s}")).ok_or(format!("{path}: no column `{n}.{s}`"))?;
        }
        cols.push(c);
    }
    let mut times_s = Vec::new();
    let mut data = Vec::new();
    for (ln, line) in lines.enumerate() {
        if data.len() >= max_steps {
            break;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |i: usize| -> Result<f64, String> {
            let s = f
                .get(i)
                .ok_or(format!("{path}: row {}: too few fields", ln + 2))?;
            if s.is_empty() || s.eq_ignore_ascii_case("nan") {
                return Ok(f64::NAN);
            }
            s.parse::<f64>()
                .map_err(|e| format!("{path}: row {}: `{s}`: {e}", ln + 2))
        };
        times_s.push(num(tcol)?);
        let mut row = Vec::new();
        for c in &cols {
            let mut v = [0f32; 6];
            for j in 0..6 {
                v[j] = num(c[j])? as f32;
            }
            row.push(v);
        }
        data.push(row);
    }
    if data.is_empty() {
        return Err(format!("{path}: no data rows"));
    }
    Ok(Trial {
        names,
        times_s,
        data,
        source: path.to_string(),
    })
}

fn write_trial(t: &Trial, out: &Path) {
    let n = t.data.len();
    let k = t.names.len();
    let t0 = t.times_s.first().copied().unwrap_or(0.0);
    let mut s = String::new();
    writeln!(
        s,
        "// Generated by build.rs from {}. Do not edit.",
        t.source
    )
    .unwrap();
    writeln!(
        s,
        "/// Number of IMUs in the trial.\npub const IMUS: usize = {k};"
    )
    .unwrap();
    writeln!(
        s,
        "/// Number of samples embedded.\npub const STEPS: usize = {n};"
    )
    .unwrap();
    let names: Vec<String> = t.names.iter().map(|n| format!("{n:?}")).collect();
    writeln!(
        s,
        "/// IMU names, in part order.\npub static NAMES: [&str; IMUS] = [{}];",
        names.join(", ")
    )
    .unwrap();
    writeln!(
        s,
        "/// Sample times relative to the first, µs.\npub static TIMES_US: [u32; STEPS] = ["
    )
    .unwrap();
    for (i, tt) in t.times_s.iter().enumerate() {
        let us = ((tt - t0) * 1e6).round().max(0.0) as u32;
        write!(s, "{us},{}", if i % 16 == 15 { "\n" } else { "" }).unwrap();
    }
    writeln!(s, "];").unwrap();
    writeln!(
        s,
        "/// `[sample * IMUS + imu] = [gx, gy, gz, ax, ay, az]` (rad/s, m/s^2), exact f32 bits."
    )
    .unwrap();
    writeln!(s, "pub static DATA: [[f32; 6]; STEPS * IMUS] = [").unwrap();
    for row in &t.data {
        for v in row {
            let bits: Vec<String> = v
                .iter()
                .map(|x| format!("f32::from_bits({:#010x})", x.to_bits()))
                .collect();
            writeln!(s, "[{}],", bits.join(", ")).unwrap();
        }
    }
    writeln!(s, "];").unwrap();
    fs::write(out.join("trial.rs"), s).unwrap();
}

fn main() {
    let out = PathBuf::from(env::var("OUT_DIR").unwrap());

    let default_board = if env::var_os("CARGO_FEATURE_BOARD_STM32F405").is_some() {
        "stm32f405"
    } else {
        "mps2-an386"
    };
    let board = env::var("FW_BOARD").unwrap_or_else(|_| default_board.into());
    let mem = format!("memory/{board}.x");
    fs::copy(&mem, out.join("memory.x"))
        .unwrap_or_else(|e| panic!("FW_BOARD={board}: cannot copy {mem}: {e}"));
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-env-changed=FW_BOARD");
    println!("cargo:rerun-if-changed=memory");
    if env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("none") {
        println!("cargo:rustc-link-arg-bins=-Tlink.x");
    }

    println!("cargo:rerun-if-env-changed=DYNAMOCAP_REPLAY_TRIAL");
    println!("cargo:rerun-if-env-changed=DYNAMOCAP_REPLAY_MAX_STEPS");
    println!("cargo:rerun-if-env-changed=DYNAMOCAP_REPLAY_IMUS");
    let max_steps = env::var("DYNAMOCAP_REPLAY_MAX_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200usize);
    let trial = match env::var("DYNAMOCAP_REPLAY_TRIAL") {
        Ok(path) if !path.is_empty() => {
            println!("cargo:rerun-if-changed={path}");
            from_csv(&path, max_steps).unwrap_or_else(|e| panic!("DYNAMOCAP_REPLAY_TRIAL: {e}"))
        }
        _ => synthetic(max_steps),
    };
    write_trial(&trial, &out);
}

//! Build script of the firmware crate.
//!
//! 1. Linker: copies `memory/$FW_BOARD.x` (default `mps2-an386`, or `stm32f405` when the
//!    `board-stm32f405` feature is on) to OUT_DIR as `memory.x` and, only when building
//!    for a bare-metal target (`target_os = "none"`), passes `-Tlink.x` to the binaries.
//!    Host builds and tests are unaffected.
//! 2. The estimator's model: runs `dynamocap_codegen::emit::emit_rust` on the model
//!    directory `DYNAMOCAP_REPLAY_MODEL_DIR` (default: the project's `models/arm6`) into
//!    `OUT_DIR/replay_model.rs` (module `replay_model`, type `ReplayModel`).
//! 3. The replay trial, `OUT_DIR/trial.rs`: `DYNAMOCAP_REPLAY_TRIAL=trial.csv` (columns
//!    `t`, `<imu>.gyr_x/y/z`, `<imu>.acc_x/y/z` for the model's IMUs, looked up by name;
//!    optional `<joint>.q` ground truth), or, unset, a simulated trial of the model
//!    (smooth sums-of-sines joint motion with analytic velocities and accelerations, the
//!    model's IMU readings plus a little deterministic noise). `DYNAMOCAP_REPLAY_MAX_STEPS`
//!    (default 300) limits the samples embedded. The simulated IMUs get, per IMU, the
//!    finest ICM-42688-P ranges that hold the trial's readings with 25 % margin.
//! 4. The filter configuration, `OUT_DIR/replay_config.rs`: the TOML file
//!    `DYNAMOCAP_REPLAY_CONFIG` (default `host-sim/configs/<model dir name>.toml` when it
//!    exists, else codegen's defaults with noise gyro 0.02 rad/s, acc 0.3 m/s^2, process
//!    qd 0, tau 5), optionally `DYNAMOCAP_REPLAY_ITERATIONS`; the initial state as the host
//!    pipeline builds it (q0 per `initial.pose`, qd0 = 0, tau0 = the gravity torque at q0
//!    by inverse dynamics in f64), converted to f32 the way `convert_config::<f32>` does.
//!
//! Relative paths in these variables are taken relative to the workspace root.

#[cfg(feature = "replay")]
use dynamocap_codegen::{load_model_dir, HostModel, LoadOptions, LoadedModel};
#[cfg(feature = "replay")]
use dynamocap_estimator::DynamicsModel;
#[cfg(feature = "replay")]
use dynamocap_host::config::{InitialPose, RunConfig, ZeroTorqueMode};
use std::env;
#[cfg(feature = "replay")]
use std::fmt::Write as _;
use std::fs;
#[cfg(feature = "replay")]
use std::path::Path;
use std::path::PathBuf;

#[cfg(feature = "replay")]
/// Most IMUs the simulated bus serves.
const MAX_IMUS: usize = 8;
#[cfg(feature = "replay")]
/// Type name of the generated model.
const TYPE_NAME: &str = "ReplayModel";

#[cfg(feature = "replay")]
struct Trial {
    times_s: Vec<f64>,
    /// [sample][imu] = gx gy gz ax ay az
    data: Vec<Vec<[f32; 6]>>,
    /// [sample][joint] ground-truth angles, when the trial has them.
    truth_q: Option<Vec<Vec<f64>>>,
    source: String,
}

#[cfg(feature = "replay")]
fn fnv1a(bytes: &[u8]) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    for &b in bytes {
        h ^= u32::from(b);
        h = h.wrapping_mul(0x0100_0193);
    }
    h
}

#[cfg(feature = "replay")]
/// Deterministic noise: xorshift64* mapped to a sum of uniforms (approximately normal,
/// unit variance).
struct Noise(u64);
#[cfg(feature = "replay")]
impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11;
        v as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        // Irwin-Hall with 12 terms: mean 6, variance 1.
        (0..12).map(|_| self.uniform()).sum::<f64>() - 6.0
    }
}

#[cfg(feature = "replay")]
/// A simulated trial of `model`: joint j follows
/// `q_j(t) = c_j + a_j sin(w_j t + p_j) + a_j/3 sin(2.3 w_j t + 2 p_j)` at 100 Hz, with the
/// exact derivatives; the sensor readings come from the host model (f64) plus noise
/// (gyro 0.005 rad/s, acc 0.05 m/s^2).
fn simulate(model: &LoadedModel, samples: usize) -> Trial {
    let n = model.dof();
    let k = model.imus.len();
    let mut hm = HostModel::<f64>::from_loaded(model);
    let ny = hm.sensor_len();
    let mut noise = Noise(0x9E37_79B9_7F4A_7C15);
    let mut times_s = Vec::new();
    let mut data = Vec::new();
    let mut truth = Vec::new();
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut y = vec![0.0; ny];
    for s in 0..samples {
        let t = s as f64 / 100.0;
        for j in 0..n {
            let jf = j as f64;
            let c = if j % 2 == 0 { 0.2 } else { -0.3 } * (1.0 + 0.2 * jf);
            let a = 0.35 + 0.05 * jf;
            let w = 2.0 * std::f64::consts::PI * (0.35 + 0.13 * jf);
            let p = 0.9 * jf;
            let (w2, p2, a2) = (2.3 * w, 2.0 * p, a / 3.0);
            q[j] = c + a * (w * t + p).sin() + a2 * (w2 * t + p2).sin();
            qd[j] = a * w * (w * t + p).cos() + a2 * w2 * (w2 * t + p2).cos();
            qdd[j] = -a * w * w * (w * t + p).sin() - a2 * w2 * w2 * (w2 * t + p2).sin();
        }
        hm.sensors(&q, &qd, &qdd, &mut y)
            .unwrap_or_else(|e| panic!("simulating the trial: sensors: {e}"));
        let mut row = Vec::with_capacity(k);
        for i in 0..k {
            let mut v = [0f32; 6];
            for a in 0..3 {
                v[a] = (y[6 * i + a] + 0.005 * noise.normal()) as f32;
                v[3 + a] = (y[6 * i + 3 + a] + 0.05 * noise.normal()) as f32;
            }
            row.push(v);
        }
        times_s.push(t);
        data.push(row);
        truth.push(q.clone());
    }
    Trial {
        times_s,
        data,
        truth_q: Some(truth),
        source: format!(
            "simulated trial of {} (build.rs, {samples} samples at 100 Hz)",
            model.dir.display()
        ),
    }
}

#[cfg(feature = "replay")]
fn from_csv(path: &Path, model: &LoadedModel, max_steps: usize) -> Result<Trial, String> {
    let p = path.display();
    let text = fs::read_to_string(path).map_err(|e| format!("{p}: {e}"))?;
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
    let tcol = col("t").ok_or(format!("{p}: no column `t`"))?;
    let mut cols = Vec::new();
    for s in &model.imu_info {
        let mut c = [0usize; 6];
        for (j, f) in ["gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z"]
            .iter()
            .enumerate()
        {
            let name = format!("{}.{f}", s.name);
            c[j] = col(&name).ok_or(format!(
                "{p}: no column `{name}` (the model has IMU `{}`)",
                s.name
            ))?;
        }
        cols.push(c);
    }
    let qcols: Option<Vec<usize>> = model
        .joint_info
        .iter()
        .map(|j| col(&format!("{}.q", j.name)))
        .collect();
    let mut times_s = Vec::new();
    let mut data = Vec::new();
    let mut truth = Vec::new();
    for (ln, line) in lines.enumerate() {
        if data.len() >= max_steps {
            break;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |i: usize| -> Result<f64, String> {
            let s = f
                .get(i)
                .ok_or(format!("{p}: row {}: too few fields", ln + 2))?;
            if s.is_empty() || s.eq_ignore_ascii_case("nan") {
                return Ok(f64::NAN);
            }
            s.parse::<f64>()
                .map_err(|e| format!("{p}: row {}: `{s}`: {e}", ln + 2))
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
        if let Some(qc) = &qcols {
            truth.push(qc.iter().map(|&c| num(c)).collect::<Result<Vec<_>, _>>()?);
        }
    }
    if data.is_empty() {
        return Err(format!("{p}: no data rows"));
    }
    Ok(Trial {
        times_s,
        data,
        truth_q: qcols.map(|_| truth),
        source: p.to_string(),
    })
}

#[cfg(feature = "replay")]
/// Finest range (index into `ranges`, finest last) holding `max` with 25 % margin.
fn pick_range(max: f64, ranges: &[(u8, f64)]) -> u8 {
    let mut best = ranges[0].0;
    for &(bits, fs) in ranges {
        if max * 1.25 < fs {
            best = bits;
        }
    }
    best
}

#[cfg(feature = "replay")]
fn write_trial(t: &Trial, names: &[String], dof: usize, out: &Path) {
    let n = t.data.len();
    let k = names.len();
    let t0 = t.times_s.first().copied().unwrap_or(0.0);
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(
        w,
        "// Generated by build.rs from {}. Do not edit.",
        t.source
    );
    let _ = writeln!(
        w,
        "/// Where the trial came from.\npub const SOURCE: &str = {:?};",
        t.source
    );
    let _ = writeln!(
        w,
        "/// Number of IMUs in the trial.\npub const IMUS: usize = {k};"
    );
    let _ = writeln!(
        w,
        "/// Number of samples embedded.\npub const STEPS: usize = {n};"
    );
    let quoted: Vec<String> = names.iter().map(|n| format!("{n:?}")).collect();
    let _ = writeln!(
        w,
        "/// IMU names, model order.\npub static NAMES: [&str; IMUS] = [{}];",
        quoted.join(", ")
    );
    let mut dts: Vec<f64> = t.times_s.windows(2).map(|p| p[1] - p[0]).collect();
    dts.sort_by(f64::total_cmp);
    let period_us = dts
        .get(dts.len() / 2)
        .map(|d| (d * 1e6).round() as u32)
        .unwrap_or(10_000)
        .max(1);
    let _ = writeln!(
        w,
        "/// Median sample period, µs.\npub const PERIOD_US: u32 = {period_us};"
    );
    let _ = writeln!(
        w,
        "/// Sample times relative to the first, µs.\npub static TIMES_US: [u32; STEPS] = ["
    );
    for (i, tt) in t.times_s.iter().enumerate() {
        let us = ((tt - t0) * 1e6).round().max(0.0) as u32;
        let _ = write!(w, "{us},{}", if i % 16 == 15 { "\n" } else { "" });
    }
    let _ = writeln!(w, "];");
    // Per-IMU ranges (ICM-42688-P FS_SEL codes) that hold the data.
    let gyro_ranges = [
        (0u8, 2000.0f64),
        (1, 1000.0),
        (2, 500.0),
        (3, 250.0),
        (4, 125.0),
    ];
    let acc_ranges = [(0u8, 16.0f64), (1, 8.0), (2, 4.0), (3, 2.0)];
    let mut gsel = Vec::new();
    let mut asel = Vec::new();
    for i in 0..k {
        let mut gmax = 0.0f64;
        let mut amax = 0.0f64;
        for row in &t.data {
            for a in 0..3 {
                if row[i][a].is_finite() {
                    gmax = gmax.max(f64::from(row[i][a].abs()).to_degrees());
                }
                if row[i][3 + a].is_finite() {
                    amax = amax.max(f64::from(row[i][3 + a].abs()) / 9.80665);
                }
            }
        }
        gsel.push(pick_range(gmax, &gyro_ranges).to_string());
        asel.push(pick_range(amax, &acc_ranges).to_string());
    }
    let _ = writeln!(
        w,
        "/// GYRO_FS_SEL per IMU (finest range holding the trial with 25 % margin).\npub const GYRO_FS_SEL: [u8; IMUS] = [{}];",
        gsel.join(", ")
    );
    let _ = writeln!(
        w,
        "/// ACCEL_FS_SEL per IMU (finest range holding the trial with 25 % margin).\npub const ACCEL_FS_SEL: [u8; IMUS] = [{}];",
        asel.join(", ")
    );
    let _ = writeln!(
        w,
        "/// `[sample * IMUS + imu] = [gx, gy, gz, ax, ay, az]` (rad/s, m/s^2), exact f32 bits."
    );
    let _ = writeln!(w, "pub static DATA: [[f32; 6]; STEPS * IMUS] = [");
    for row in &t.data {
        for v in row {
            let bits: Vec<String> = v
                .iter()
                .map(|x| format!("f32::from_bits({:#010x})", x.to_bits()))
                .collect();
            let _ = writeln!(w, "[{}],", bits.join(", "));
        }
    }
    let _ = writeln!(w, "];");
    let truth = t.truth_q.as_deref().unwrap_or(&[]);
    let _ = writeln!(
        w,
        "/// Ground-truth joint angles per sample (empty when the trial has none), rad.\npub static TRUTH_Q: [[f32; {dof}]; {}] = [",
        truth.len()
    );
    for row in truth {
        let bits: Vec<String> = row
            .iter()
            .map(|x| format!("f32::from_bits({:#010x})", (*x as f32).to_bits()))
            .collect();
        let _ = writeln!(w, "[{}],", bits.join(", "));
    }
    let _ = writeln!(w, "];");
    fs::write(out.join("trial.rs"), s).unwrap();
}

#[cfg(feature = "replay")]
fn f32_lit(x: f64) -> String {
    format!("f32::from_bits({:#010x})", (x as f32).to_bits())
}

#[cfg(feature = "replay")]
/// Replaces every float literal (a number token with `.` or an exponent) in Debug text
/// by `f32::from_bits(..)` of the f64 value rounded to f32; integers stay.
fn floats_to_f32_bits(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::new();
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        let prev_ident = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        let starts_num =
            c.is_ascii_digit() || (c == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        if starts_num && !prev_ident {
            let mut j = i + 1;
            while j < b.len()
                && (b[j].is_ascii_digit()
                    || b[j] == b'.'
                    || b[j] == b'e'
                    || (b[j] == b'-' && b[j - 1] == b'e'))
            {
                j += 1;
            }
            let tok = &text[i..j];
            if tok.contains('.') || tok.contains('e') {
                let v: f64 = tok
                    .parse()
                    .unwrap_or_else(|e| panic!("filter config literal `{tok}`: {e}"));
                out.push_str(&f32_lit(v));
            } else {
                out.push_str(tok);
            }
            i = j;
        } else {
            out.push(c as char);
            i += 1;
        }
    }
    out
}

#[cfg(feature = "replay")]
fn resolve(root: &Path, p: &str) -> PathBuf {
    let p = PathBuf::from(p);
    if p.is_absolute() {
        p
    } else {
        root.join(p)
    }
}

fn main() {
    let out = PathBuf::from(env::var("OUT_DIR").unwrap());
    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap());
    let root = manifest.parent().unwrap_or(&manifest).to_path_buf();

    // 1. linker script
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
    println!("cargo:rerun-if-changed=build.rs");
    if env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("none") {
        println!("cargo:rustc-link-arg-bins=-Tlink.x");
        if env::var_os("CARGO_FEATURE_DEFMT").is_some() {
            println!("cargo:rustc-link-arg-bins=-Tdefmt.x");
        }
    }

    #[cfg(feature = "replay")]
    replay(&out, &root);
    #[cfg(not(feature = "replay"))]
    let _ = root;
}

/// Steps 2 to 4: model code, trial and filter configuration (feature `replay`).
#[cfg(feature = "replay")]
fn replay(out: &Path, root: &Path) {
    for v in [
        "DYNAMOCAP_REPLAY_MODEL_DIR",
        "DYNAMOCAP_REPLAY_TRIAL",
        "DYNAMOCAP_REPLAY_CONFIG",
        "DYNAMOCAP_REPLAY_MAX_STEPS",
        "DYNAMOCAP_REPLAY_ITERATIONS",
    ] {
        println!("cargo:rerun-if-env-changed={v}");
    }
    let var = |k: &str| env::var(k).ok().filter(|s| !s.trim().is_empty());

    // 2. model
    let model_dir = var("DYNAMOCAP_REPLAY_MODEL_DIR")
        .map(|p| resolve(root, &p))
        .unwrap_or_else(|| root.join("models/arm6"));
    for f in ["model.toml", "model.urdf"] {
        println!("cargo:rerun-if-changed={}", model_dir.join(f).display());
    }
    let model = load_model_dir(&model_dir, LoadOptions::default())
        .unwrap_or_else(|e| panic!("DYNAMOCAP_REPLAY_MODEL_DIR={}: {e}", model_dir.display()));
    let n = model.dof();
    let nimu = model.imus.len();
    assert!(
        (1..=MAX_IMUS).contains(&nimu),
        "the replay model needs 1..={MAX_IMUS} IMUs, {} has {nimu}",
        model_dir.display()
    );
    assert!(
        n <= 16,
        "the link frame carries at most 16 joints, the model has {n}"
    );
    let code = dynamocap_codegen::emit::emit_rust(&model, TYPE_NAME);
    let model_hash = fnv1a(code.as_bytes());
    let model_file = out.join("replay_model.rs");
    if fs::read_to_string(&model_file).ok().as_deref() != Some(code.as_str()) {
        fs::write(&model_file, &code).unwrap();
    }
    let model_name = model_dir
        .canonicalize()
        .ok()
        .and_then(|p| p.file_name().map(|s| s.to_string_lossy().into_owned()))
        .unwrap_or_else(|| model.name.clone());

    // 3. trial
    let max_steps = var("DYNAMOCAP_REPLAY_MAX_STEPS")
        .map(|s| {
            s.parse()
                .unwrap_or_else(|e| panic!("DYNAMOCAP_REPLAY_MAX_STEPS={s}: {e}"))
        })
        .unwrap_or(300usize)
        .max(1);
    let trial = match var("DYNAMOCAP_REPLAY_TRIAL") {
        Some(p) => {
            let path = resolve(root, &p);
            println!("cargo:rerun-if-changed={}", path.display());
            from_csv(&path, &model, max_steps)
                .unwrap_or_else(|e| panic!("DYNAMOCAP_REPLAY_TRIAL: {e}"))
        }
        None => simulate(&model, max_steps),
    };
    let names: Vec<String> = model.imu_info.iter().map(|s| s.name.clone()).collect();
    write_trial(&trial, &names, n, out);

    // 4. filter configuration and initial state
    let default_cfg = root.join(format!("host-sim/configs/{model_name}.toml"));
    println!("cargo:rerun-if-changed={}", default_cfg.display());
    let (mut cfg, cfg_source) = match var("DYNAMOCAP_REPLAY_CONFIG") {
        Some(p) => {
            let path = resolve(root, &p);
            println!("cargo:rerun-if-changed={}", path.display());
            let c =
                RunConfig::read(&path).unwrap_or_else(|e| panic!("DYNAMOCAP_REPLAY_CONFIG: {e}"));
            (c, path.display().to_string())
        }
        None if default_cfg.is_file() => {
            let c = RunConfig::read(&default_cfg).unwrap_or_else(|e| panic!("{e}"));
            (c, default_cfg.display().to_string())
        }
        None => {
            let mut c = RunConfig::default();
            c.noise.gyro = 0.02;
            c.noise.acc = 0.3;
            c.process.qd = 0.0;
            c.process.tau = 5.0;
            (
                c,
                "RunConfig::default() with noise gyro 0.02, acc 0.3, process qd 0, tau 5".into(),
            )
        }
    };
    if let Some(s) = var("DYNAMOCAP_REPLAY_ITERATIONS") {
        cfg.filter.iterations = s
            .parse()
            .unwrap_or_else(|e| panic!("DYNAMOCAP_REPLAY_ITERATIONS={s}: {e}"));
    }
    cfg.validate()
        .unwrap_or_else(|e| panic!("filter configuration {cfg_source}: {e}"));
    if cfg.measurements.encoders || cfg.measurements.markers {
        println!("cargo:warning=replay: encoders and markers are not replayed (IMU only)");
    }
    if cfg.estimate.imu_rotation {
        // The firmware runs with the registration it is built with: calibrate on the host
        // and build from the calibrated model directory. Online registration states (3 per IMU,
        // nx 36 -> 54 for the KUKA) would not fit the MCU budget (1.25 M of 1.5 M at nx 36).
        println!(
            "cargo:warning=replay: estimate.imu_rotation is a host option; the firmware uses the model's registration as built (run `dynamocap calibrate` and build from its output)"
        );
        cfg.estimate.imu_rotation = false;
    }
    let zero_torque = match ZeroTorqueMode::parse(&cfg.measurements.zero_torque) {
        Ok(ZeroTorqueMode::None) => "ZeroTorque::Never".to_string(),
        Ok(ZeroTorqueMode::Always) => "ZeroTorque::Always".to_string(),
        Ok(ZeroTorqueMode::Window(a, b)) => format!("ZeroTorque::Window({a:?}, {b:?})"),
        Ok(ZeroTorqueMode::Flag(c)) => {
            println!(
                "cargo:warning=replay: zero_torque = flag:{c} is not replayed (never applied)"
            );
            "ZeroTorque::Never".to_string()
        }
        Err(e) => panic!("{e}"),
    };
    let q0: Vec<f64> = match &cfg.initial.pose {
        InitialPose::Values(v) => {
            assert_eq!(
                v.len(),
                n,
                "initial.pose has {} values, the model {n} joints",
                v.len()
            );
            v.clone()
        }
        InitialPose::Named(s) if s == "zero" => vec![0.0; n],
        InitialPose::Named(s) => {
            if s == "static" {
                println!("cargo:warning=replay: initial.pose = \"static\" is not supported at build time; using the trial's first `<joint>.q` row (or zeros)");
            }
            match trial.truth_q.as_ref().and_then(|t| t.first()) {
                Some(row) if row.iter().all(|v| v.is_finite()) => row.clone(),
                _ => vec![0.0; n],
            }
        }
    };
    // the start velocity as the host pipeline chooses it (initial.velocity)
    let qd0 = if cfg.initial.velocity == "gyros" && cfg.measurements.gyro {
        let gyro: Vec<Option<[f64; 3]>> = trial
            .data
            .first()
            .map(|row| {
                row.iter()
                    .map(|s| {
                        let g = [s[0] as f64, s[1] as f64, s[2] as f64];
                        // saturated readings are left out, as in the host pipeline
                        let sat = g.iter().any(|v| v.abs() >= cfg.filter.gyro_range);
                        (!sat).then_some(g)
                    })
                    .collect()
            })
            .unwrap_or_default();
        dynamocap_codegen::velocity_from_gyros(&model, &q0, &gyro).unwrap_or_else(|| vec![0.0; n])
    } else {
        vec![0.0; n]
    };
    let mut hm = HostModel::<f64>::from_loaded(&model);
    let mut tau0 = vec![0.0; n];
    hm.inverse_dynamics(&q0, &qd0, &vec![0.0; n], &mut tau0)
        .unwrap_or_else(|e| panic!("torque at q0, qd0: {e}"));
    let x0: Vec<String> = q0
        .iter()
        .chain(qd0.iter())
        .chain(tau0.iter())
        .map(|v| f32_lit(*v))
        .collect();
    let fc = cfg.filter_config();
    let mut noise = Vec::new();
    for s in &model.imu_info {
        let ov = cfg.noise.imu.get(&s.name);
        let g = ov.and_then(|o| o.gyro).unwrap_or(cfg.noise.gyro);
        let a = ov.and_then(|o| o.acc).unwrap_or(cfg.noise.acc);
        noise.push(format!("[{}, {}]", f32_lit(g), f32_lit(a)));
    }
    for name in cfg.noise.imu.keys() {
        assert!(
            names.contains(name),
            "noise.imu.{name}: the model has no IMU \"{name}\""
        );
    }
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(w, "// Generated by build.rs. Do not edit.");
    let _ = writeln!(
        w,
        "/// The model directory's name.\npub const MODEL_NAME: &str = {model_name:?};"
    );
    let _ = writeln!(w, "/// FNV-1a (32 bit) of the generated model source (`EstimateFrame::model_hash`).\npub const MODEL_HASH: u32 = {model_hash:#010x};");
    let _ = writeln!(w, "/// Where the filter configuration came from.\npub const CONFIG_SOURCE: &str = {cfg_source:?};");
    let _ = writeln!(w, "/// Degrees of freedom.\npub const DOF: usize = {n};");
    let _ = writeln!(
        w,
        "/// Filter dimensions.\npub const DIMS: FilterDims = FilterDims {{ dof: {n}, imus: {nimu}, markers: {}, gyro_bias: {}, imu_rotation: {}, torque_rate: {}, acc_bias: {} }};",
        model.markers.len(),
        cfg.estimate.gyro_bias,
        cfg.estimate.imu_rotation,
        cfg.estimate.torque_rate,
        cfg.estimate.acc_bias
    );
    let _ = writeln!(w, "/// Storage the filter needs, f32 elements.\npub const BUFFER_LEN: usize = DIMS.buffer_len();");
    let _ = writeln!(w, "/// Initial state `[q0, qd0 (initial.velocity), tau0 = torque holding q0, qd0 without acceleration]`.\npub static X0: [f32; 3 * DOF] = [{}];", x0.join(", "));
    let _ = writeln!(w, "/// Per-IMU `[gyro std, acc std]` (defaults or `noise.imu` overrides).\npub static IMU_NOISE: [[f32; 2]; {nimu}] = [{}];", noise.join(", "));
    let _ = writeln!(
        w,
        "/// Use the gyroscopes.\npub const USE_GYRO: bool = {};",
        cfg.measurements.gyro
    );
    let _ = writeln!(
        w,
        "/// Use the accelerometers.\npub const USE_ACC: bool = {};",
        cfg.measurements.acc
    );
    let _ = writeln!(
        w,
        "/// Zero-torque pseudo-measurements.\npub const ZERO_TORQUE: ZeroTorque = {zero_torque};"
    );
    // The f64 configuration's Debug text is a Rust struct expression; every float
    // literal in it becomes the exact bits of `value as f32` (what `R::from_f64` does),
    // so new fields of `FilterConfig` are carried over without changes here.
    let mut fc32 = fc;
    fc32.variance_floor = 1e-10; // the host's convert_config::<f32> floor
    fc32.block_nis = false; // a host diagnostic; the hub does not report it
    let _ = writeln!(
        w,
        "/// The filter configuration in f32 (as the host's `convert_config::<f32>`).\npub const fn filter_config() -> FilterConfig<f32> {{\n    {}\n}}",
        floats_to_f32_bits(&format!("{fc32:?}"))
    );
    fs::write(out.join("replay_config.rs"), s).unwrap();
}

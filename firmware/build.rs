//! Build script of the firmware crate.
//!
//! 1. Linker: copies `memory/$FW_BOARD.x` (default `mps2-an386`, or `stm32f405` when the
//!    `board-stm32f405` feature is on) to OUT_DIR as `memory.x` and, only when building
//!    for a bare-metal target (`target_os = "none"`), passes `-Tlink.x` to the binaries.
//!    Host builds and tests are unaffected.
//! 2. The estimator's model: runs `dynamocap_codegen::emit::emit_rust` on the model
//!    directory `DYNAMOCAP_REPLAY_MODEL_DIR` (default: the project's `models/arm6`) into
//!    `OUT_DIR/replay_model.rs` (module `replay_model`, type `ReplayModel`).
//! 3. The replay trial, `OUT_DIR/trial.rs`: `DYNAMOCAP_REPLAY_TRIAL=trial.csv`, read with
//!    the host library's trial reader (the model's IMUs looked up by name; optional
//!    `<joint>.q` ground truth), or, unset, a trial of the model simulated by the host
//!    library (`dynamocap_host::simulate`: for the repository's `models/arm6` and
//!    `models/pendulum3` the trial `dynamocap demo` simulates, which their `filter.toml` is
//!    for; else `dynamocap simulate`'s defaults). `DYNAMOCAP_REPLAY_MAX_STEPS` (default 300) limits the
//!    samples embedded; the IMU readings are embedded in f32. The IMUs get, per IMU, the
//!    finest ICM-42688-P ranges that hold the trial's readings with 25 % margin.
//! 4. The filter configuration, `OUT_DIR/replay_config.rs`: the TOML file
//!    `DYNAMOCAP_REPLAY_CONFIG`, else what `dynamocap run` takes for the directory and trial
//!    (its `filter.toml`, else the shipped `host-sim/configs/<model dir name>.toml`, else one
//!    derived from the trial), optionally `DYNAMOCAP_REPLAY_ITERATIONS`; the filter's setup (start pose,
//!    velocity and torque, per-IMU noise, the f32 configuration) is the host library's
//!    `dynamocap_host::setup` on the embedded trial, so the firmware starts exactly where
//!    `dynamocap run` on that trial does.
//!
//! Relative paths in these variables are taken relative to the workspace root.

#[cfg(feature = "replay")]
use dynamocap_codegen::{load_model_dir, LoadOptions, LoadedModel};
#[cfg(feature = "replay")]
use dynamocap_host::config::{RunConfig, ZeroTorqueMode};
#[cfg(feature = "replay")]
use dynamocap_host::io::Trial;
#[cfg(feature = "replay")]
use dynamocap_host::setup::{convert_config, f32_literal, render_filter_config, FilterSetup};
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
/// Sample rate of the simulated default trial, Hz.
const SIM_RATE_HZ: f64 = 100.0;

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
/// The trial the firmware replays: `DYNAMOCAP_REPLAY_TRIAL` or a simulated one, with its
/// description.
fn source_trial(model: &LoadedModel, path: Option<PathBuf>, max_steps: usize) -> (Trial, String) {
    match path {
        Some(path) => {
            let trial =
                Trial::read(&path).unwrap_or_else(|e| panic!("DYNAMOCAP_REPLAY_TRIAL: {e}"));
            (trial, path.display().to_string())
        }
        None => {
            // the trial `dynamocap demo` simulates for a built-in model (what its filter.toml
            // is for), else `dynamocap simulate`'s default, cut to the replayed samples
            let duration = max_steps as f64 / SIM_RATE_HZ;
            let builtin = dynamocap_host::workflow::demo::BuiltinModel::ALL
                .into_iter()
                .find(|b| is_builtin_dir(&model.dir, b.name()));
            let opts = match builtin {
                Some(b) => {
                    dynamocap_host::workflow::demo::Demo::new(b, duration, DEMO_SEED)
                        .unwrap_or_else(|e| panic!("the demo of {}: {e}", b.name()))
                        .sim
                }
                None => dynamocap_host::simulate::SimOptions {
                    duration,
                    rate: SIM_RATE_HZ,
                    ..Default::default()
                },
            };
            let trial = dynamocap_host::simulate::simulate(model, &opts)
                .unwrap_or_else(|e| panic!("simulating the replay trial: {e}"));
            let what = match builtin {
                Some(b) => format!("dynamocap demo --model {} --seed {DEMO_SEED}", b.name()),
                None => "dynamocap simulate, defaults".into(),
            };
            let source = format!(
                "simulated trial of {} ({what}, {max_steps} samples at 100 Hz)",
                model.dir.display()
            );
            (trial, source)
        }
    }
}

/// The seed of `dynamocap demo` (its default), for the built-in models' replay trial.
#[cfg(feature = "replay")]
const DEMO_SEED: u64 = 1;

/// Whether `dir` is the repository's `models/<name>`.
#[cfg(feature = "replay")]
fn is_builtin_dir(dir: &Path, name: &str) -> bool {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    match (
        dir.canonicalize(),
        root.join("models").join(name).canonicalize(),
    ) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

#[cfg(feature = "replay")]
/// The trial as the firmware sees it: the first `max_steps` samples of the model's IMU
/// columns rounded to f32 (what is embedded), and the `<joint>.q` ground truth when the
/// trial has it for every joint.
fn replay_trial(model: &LoadedModel, source: &Trial, max_steps: usize) -> Trial {
    let m = source.len().min(max_steps);
    let cut = |c: &[f64]| c[..m].to_vec();
    let f32_cut = |c: &[f64]| c[..m].iter().map(|v| f64::from(*v as f32)).collect();
    let imus = source
        .require_imus(&model.imu_names())
        .unwrap_or_else(|e| panic!("DYNAMOCAP_REPLAY_TRIAL: {e}"));
    let mut columns = Vec::new();
    for imu in &imus {
        let fields = imu.gyr.iter().chain(imu.acc.iter());
        for (c, f) in fields.zip(dynamocap_host::io::trial::IMU_FIELDS) {
            columns.push((format!("{}.{f}", imu.name), f32_cut(c)));
        }
    }
    let truth: Option<Vec<(String, Vec<f64>)>> = model
        .coordinates()
        .iter()
        .map(|j| {
            let name = format!("{}.q", j.name);
            source.column(&name).map(|c| (name, cut(c)))
        })
        .collect();
    columns.extend(truth.into_iter().flatten());
    Trial::from_columns(cut(source.t()), columns)
        .unwrap_or_else(|e| panic!("DYNAMOCAP_REPLAY_TRIAL: {e}"))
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
fn write_trial(t: &Trial, model: &LoadedModel, source: &str, out: &Path) {
    let names = model.imu_names();
    let imus = t.require_imus(&names).unwrap_or_else(|e| panic!("{e}"));
    let truth: Vec<&[f64]> = model
        .coordinates()
        .iter()
        .filter_map(|j| t.column(&format!("{}.q", j.name)))
        .collect();
    let n = t.len();
    let k = names.len();
    let times = t.t();
    let t0 = times.first().copied().unwrap_or(0.0);
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(w, "// Generated by build.rs from {source}. Do not edit.");
    let _ = writeln!(
        w,
        "/// Where the trial came from.\npub const SOURCE: &str = {source:?};"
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
    let mut dts: Vec<f64> = times.windows(2).map(|p| p[1] - p[0]).collect();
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
    for (i, tt) in times.iter().enumerate() {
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
    for imu in &imus {
        let mut gmax = 0.0f64;
        let mut amax = 0.0f64;
        for r in 0..n {
            for (g, a) in imu.gyr_at(r).into_iter().zip(imu.acc_at(r)) {
                if g.is_finite() {
                    gmax = gmax.max(g.abs().to_degrees());
                }
                if a.is_finite() {
                    amax = amax.max(a.abs() / 9.80665);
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
    let lits = |v: &mut dyn Iterator<Item = f64>| {
        v.map(|x| f32_literal(x as f32))
            .collect::<Vec<_>>()
            .join(", ")
    };
    for r in 0..n {
        for imu in &imus {
            let mut v = imu.gyr_at(r).into_iter().chain(imu.acc_at(r));
            let _ = writeln!(w, "[{}],", lits(&mut v));
        }
    }
    let _ = writeln!(w, "];");
    let rows = if truth.len() == model.dof() { n } else { 0 };
    let dof = model.dof();
    let _ = writeln!(
        w,
        "/// Ground-truth joint angles per sample (empty when the trial has none), rad.\npub static TRUTH_Q: [[f32; {dof}]; {rows}] = ["
    );
    for r in 0..rows {
        let _ = writeln!(w, "[{}],", lits(&mut truth.iter().map(|c| c[r])));
    }
    let _ = writeln!(w, "];");
    fs::write(out.join("trial.rs"), s).unwrap();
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
    println!(
        "cargo:rerun-if-changed={}",
        model_dir.join("model.toml").display()
    );
    let model = load_model_dir(&model_dir, LoadOptions::default())
        .unwrap_or_else(|e| panic!("DYNAMOCAP_REPLAY_MODEL_DIR={}: {e}", model_dir.display()));
    // the URDF, or the .osim model.toml names (anywhere)
    println!("cargo:rerun-if-changed={}", model.urdf_path.display());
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
    let code =
        dynamocap_codegen::emit::emit_rust(&model, TYPE_NAME).unwrap_or_else(|e| panic!("{e}"));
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
    let trial_path = var("DYNAMOCAP_REPLAY_TRIAL").map(|p| resolve(root, &p));
    if let Some(p) = &trial_path {
        println!("cargo:rerun-if-changed={}", p.display());
    }
    let (source, trial_source) = source_trial(&model, trial_path, max_steps);
    let trial = replay_trial(&model, &source, max_steps);
    write_trial(&trial, &model, &trial_source, out);

    // 4. filter configuration and initial state
    let (cfg, cfg_source) = replay_config(root, &model, &model_name, (&source, &trial_source), var);
    let setup = FilterSetup::new(&model, &trial, &cfg, None)
        .unwrap_or_else(|e| panic!("replay filter setup ({cfg_source}): {e}"));
    write_config(
        &setup,
        &cfg,
        &model,
        &model_name,
        model_hash,
        &cfg_source,
        out,
    );
}

/// The filter configuration the firmware runs, with where it came from: the configuration
/// file, `DYNAMOCAP_REPLAY_ITERATIONS`, and the firmware's limits (IMU only, the model's
/// registration as built).
#[cfg(feature = "replay")]
fn replay_config(
    root: &Path,
    model: &LoadedModel,
    model_name: &str,
    (trial, trial_source): (&Trial, &str),
    var: impl Fn(&str) -> Option<String>,
) -> (RunConfig, String) {
    // without DYNAMOCAP_REPLAY_CONFIG, what `dynamocap run --model-dir DIR --trial T` takes:
    // DIR/filter.toml, else the shipped file for DIR's name, else one derived from the trial
    for f in [
        model.dir.join(dynamocap_host::inputs::MODEL_DIR_CONFIG),
        root.join(format!("host-sim/configs/{model_name}.toml")),
    ] {
        println!("cargo:rerun-if-changed={}", f.display());
    }
    let (mut cfg, cfg_source) = match var("DYNAMOCAP_REPLAY_CONFIG") {
        Some(p) => {
            let path = resolve(root, &p);
            println!("cargo:rerun-if-changed={}", path.display());
            let c =
                RunConfig::read(&path).unwrap_or_else(|e| panic!("DYNAMOCAP_REPLAY_CONFIG: {e}"));
            (c, path.display().to_string())
        }
        None if dynamocap_host::workflow::derive_config::derives_for(&model.dir) => {
            let mut quiet = dynamocap_host::observer::Quiet;
            let c = dynamocap_host::workflow::derive_config::derived_for_trial(
                model,
                trial,
                Path::new(trial_source),
                &mut quiet,
            )
            .unwrap_or_else(|e| panic!("deriving the replay configuration: {e}"));
            (c, format!("derived from {trial_source} (dynamocap config)"))
        }
        None => {
            let own = model.dir.join(dynamocap_host::inputs::MODEL_DIR_CONFIG);
            let c = dynamocap_host::inputs::default_config(&model.dir)
                .unwrap_or_else(|e| panic!("the configuration of {}: {e}", model.dir.display()));
            let from = if own.is_file() {
                own.display().to_string()
            } else {
                format!("the shipped configuration for {model_name}")
            };
            (c, from)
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
    if cfg.initial.static_gyro_bias {
        // the replay does not look for the trial's still intervals
        println!(
            "cargo:warning=replay: initial.static_gyro_bias is a host option; the firmware starts its gyroscope biases at zero"
        );
        cfg.initial.static_gyro_bias = false;
    }
    if let ZeroTorqueMode::Flag(c) = &cfg.measurements.zero_torque {
        println!("cargo:warning=replay: zero_torque = flag:{c} is not replayed (never applied)");
    }
    (cfg, cfg_source)
}

/// `OUT_DIR/replay_config.rs`: the filter's dimensions, initial state, per-IMU noise,
/// measurement switches and f32 configuration, from the host library's setup.
#[cfg(feature = "replay")]
fn write_config(
    setup: &FilterSetup,
    cfg: &RunConfig,
    model: &LoadedModel,
    model_name: &str,
    model_hash: u32,
    cfg_source: &str,
    out: &Path,
) {
    let d = &setup.dims;
    let x0: Vec<String> = setup.x0_in::<f32>().into_iter().map(f32_literal).collect();
    let noise: Vec<String> = setup
        .imu_noise
        .iter()
        .map(|[g, a]| format!("[{}, {}]", f32_literal(*g as f32), f32_literal(*a as f32)))
        .collect();
    // per joint (lo, hi); a joint without limits gets (-inf, inf), i.e. none
    let limits: Vec<String> = setup
        .joint_limits
        .iter()
        .map(|l| {
            let (lo, hi) = l.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
            format!("({}, {})", f32_literal(lo as f32), f32_literal(hi as f32))
        })
        .collect();
    let zero_torque = match &cfg.measurements.zero_torque {
        ZeroTorqueMode::None | ZeroTorqueMode::Flag(_) => "ZeroTorque::Never".to_string(),
        ZeroTorqueMode::Always => "ZeroTorque::Always".to_string(),
        ZeroTorqueMode::Window(a, b) => format!("ZeroTorque::Window({a:?}, {b:?})"),
    };
    // The per-block NIS is a host diagnostic; the hub does not report it.
    let mut fc = setup.config;
    fc.block_nis = false;
    let fc32 = convert_config::<f32>(&fc);
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(w, "// Generated by build.rs. Do not edit.");
    let _ = writeln!(
        w,
        "/// The model directory's name.\npub const MODEL_NAME: &str = {model_name:?};"
    );
    let _ = writeln!(w, "/// FNV-1a (32 bit) of the generated model source (`EstimateFrame::model_hash`).\npub const MODEL_HASH: u32 = {model_hash:#010x};");
    let _ = writeln!(w, "/// Where the filter configuration came from.\npub const CONFIG_SOURCE: &str = {cfg_source:?};");
    let _ = writeln!(
        w,
        "/// Degrees of freedom.\npub const DOF: usize = {};",
        d.dof
    );
    let _ = writeln!(
        w,
        "/// Filter dimensions.\npub const DIMS: dynamocap_estimator::FilterDims = dynamocap_estimator::FilterDims {{ dof: {}, imus: {}, markers: {}, gyro_bias: {}, imu_rotation: {}, torque_rate: {}, acc_bias: {} }};",
        d.dof, d.imus, d.markers, d.gyro_bias, d.imu_rotation, d.torque_rate, d.acc_bias
    );
    let _ = writeln!(w, "/// Storage the filter needs, f32 elements.\npub const BUFFER_LEN: usize = DIMS.buffer_len();");
    let _ = writeln!(w, "/// Initial state `[q0, qd0 (initial.velocity), tau0 = torque holding q0, qd0 without acceleration]`.\npub static X0: [f32; 3 * DOF] = [{}];", x0.join(", "));
    let _ = writeln!(w, "/// Per-IMU `[gyro std, acc std]` (defaults or `noise.imu` overrides).\npub static IMU_NOISE: [[f32; 2]; {}] = [{}];", model.imus.len(), noise.join(", "));
    let _ = writeln!(w, "/// Per-joint URDF position limits `(lo, hi)` for the health monitor (infinite: none).\npub static JOINT_LIMITS: [(f32, f32); DOF] = [{}];", limits.join(", "));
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
    let _ = writeln!(
        w,
        "/// The filter configuration in f32 (as the host's `convert_config::<f32>`).\npub const fn filter_config() -> dynamocap_estimator::FilterConfig<f32> {{\n{}\n}}",
        render_filter_config(&fc32)
    );
    fs::write(out.join("replay_config.rs"), s).unwrap();
}

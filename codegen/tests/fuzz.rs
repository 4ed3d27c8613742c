//! Fuzz target of the model loader ([`load_from_text`]: URDF + model.toml text): arbitrary
//! text, and the project's own models (`models/pendulum3`, `models/arm6`) with numbers,
//! quoted names and whole lines of either file replaced, removed or repeated. The property:
//! no panic, no hang; a rejection is an error naming a file; a model that loads can be
//! described (`model show`), generated as code, and evaluated (mass matrix, inverse and
//! forward dynamics, sensors, derivatives, in f64 and f32) without a panic, and its finite
//! results at rest are what the dynamics says (a forward-dynamics result that is `Ok` is
//! finite). `fuzz_osim_loader` does the same with the `.osim` test models (`tests/osim`:
//! `coupled`, `cart_pole`). The runner and its environment variables: `tests/fuzz/runner.rs`.

#[path = "../../tests/fuzz/runner.rs"]
mod runner;

use dynamocap_codegen::emit::emit_rust;
use dynamocap_codegen::{describe, load_from_text, DerivativeBuffers, HostModel, LoadedModel};
use dynamocap_estimator::{DynamicsModel, Real};
use proptest::prelude::*;
use runner::fuzz;
use std::path::Path;

fn model_files(name: &str) -> (String, String) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../models")
        .join(name);
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    (read("model.toml"), read("model.urdf"))
}

/// Byte ranges of the numbers in `text` (`-?digits` and what follows of `.eE+-digits`).
fn numbers(text: &str) -> Vec<std::ops::Range<usize>> {
    let b = text.as_bytes();
    let (mut out, mut i) = (Vec::new(), 0);
    while i < b.len() {
        let starts = b[i].is_ascii_digit()
            || (b[i] == b'-' && b.get(i + 1).is_some_and(|c| c.is_ascii_digit()));
        if starts && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')) {
            let s = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_digit() || b"eE.+-".contains(&b[i])) {
                i += 1;
            }
            out.push(s..i);
        } else {
            i += 1;
        }
    }
    out
}

/// Byte ranges of the insides of the double-quoted strings in `text`.
fn quoted(text: &str) -> Vec<std::ops::Range<usize>> {
    let idx: Vec<usize> = text.match_indices('"').map(|(i, _)| i).collect();
    idx.chunks_exact(2).map(|p| p[0] + 1..p[1]).collect()
}

/// One edit of a model file.
#[derive(Clone, Debug)]
enum Edit {
    /// The k-th number becomes this text.
    Number(usize, String),
    /// The k-th quoted string becomes this text.
    Quoted(usize, String),
    /// Line k is removed.
    DropLine(usize),
    /// Line k is repeated.
    RepeatLine(usize),
    /// The text ends at this fraction of its length.
    Truncate(u16),
}

fn number_text() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => any::<f64>().prop_map(|v| format!("{v}")),
        2 => prop::sample::select(vec![
            "0", "-0", "1", "-1", "1e-300", "-1e-300", "1e300", "-1e300", "1e400", "nan", "NaN",
            "inf", "-inf", "1e-12", "1e12", "0.5", "2", "3.14159", "-3.14159", "", "x", "1 2",
            "1e", "9999999999999999999999", "0 0 0 0",
        ])
        .prop_map(String::from),
        1 => (-2.0f64..2.0).prop_map(|v| format!("{v}")),
    ]
}

fn name_text() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "bracket",
            "bar1",
            "bar2",
            "bar3",
            "base",
            "link1",
            "link2",
            "link3",
            "link4",
            "link5",
            "link6",
            "pin1",
            "pin2",
            "joint1",
            "revolute",
            "continuous",
            "prismatic",
            "fixed",
            "floating",
            "planar",
            "",
            " ",
            "0 0 1",
            "0 0 0",
            "1 1 1",
            "nan 0 1",
            "imu_bar1",
            "model.urdf",
            "<",
            "&amp;",
            "\\\"",
        ])
        .prop_map(String::from),
        "[a-z0-9_ .]{0,8}",
    ]
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    let edit = prop_oneof![
        5 => (any::<usize>(), number_text()).prop_map(|(k, s)| Edit::Number(k, s)),
        3 => (any::<usize>(), name_text()).prop_map(|(k, s)| Edit::Quoted(k, s)),
        1 => any::<usize>().prop_map(Edit::DropLine),
        1 => any::<usize>().prop_map(Edit::RepeatLine),
        1 => any::<u16>().prop_map(Edit::Truncate),
    ];
    proptest::collection::vec(edit, 1..4)
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut s = text.to_string();
    for e in edits {
        let replace =
            |s: &mut String, find: fn(&str) -> Vec<std::ops::Range<usize>>, k: usize, by: &str| {
                let ranges = find(s);
                if !ranges.is_empty() {
                    s.replace_range(ranges[k % ranges.len()].clone(), by);
                }
            };
        match e {
            Edit::Number(k, by) => replace(&mut s, numbers, *k, by),
            Edit::Quoted(k, by) => replace(&mut s, quoted, *k, by),
            Edit::DropLine(k) | Edit::RepeatLine(k) => {
                let mut lines: Vec<&str> = s.lines().collect();
                if !lines.is_empty() {
                    let k = k % lines.len();
                    if matches!(e, Edit::DropLine(_)) {
                        lines.remove(k);
                    } else {
                        lines.insert(k, lines[k]);
                    }
                }
                s = lines.join("\n");
            }
            Edit::Truncate(f) => {
                let mut at = s.len() * *f as usize / (u16::MAX as usize + 1);
                while !s.is_char_boundary(at) {
                    at -= 1;
                }
                s.truncate(at);
            }
        }
    }
    s
}

/// Evaluates every dynamics entry point of a loaded model in scalar `R` at rest and at a
/// moving state; an `Ok` forward dynamics at rest must be finite.
fn evaluate<R: Real>(m: &LoadedModel, x: &[f64]) -> Result<(), TestCaseError> {
    let mut hm = HostModel::<R>::from_loaded(m);
    let n = m.dof();
    let ny = hm.sensor_len();
    let r = |v: &[f64]| v.iter().map(|x| R::from_f64(*x)).collect::<Vec<R>>();
    let zero = vec![R::from_f64(0.0); n];
    let moving = r(&x[..3 * n.min(x.len() / 3)]);
    for (q, qd, tau) in [
        (zero.clone(), zero.clone(), zero.clone()),
        if moving.len() == 3 * n {
            (
                moving[..n].to_vec(),
                moving[n..2 * n].to_vec(),
                moving[2 * n..].to_vec(),
            )
        } else {
            (zero.clone(), zero.clone(), zero.clone())
        },
    ] {
        let mut mm = vec![R::from_f64(0.0); n * n];
        let _ = hm.mass_matrix(&q, &mut mm);
        let mut out = vec![R::from_f64(0.0); n];
        let _ = hm.inverse_dynamics(&q, &qd, &tau, &mut out);
        let mut qdd = vec![R::from_f64(0.0); n];
        let fd = hm.forward_dynamics(&q, &qd, &tau, &mut qdd);
        let mut y = vec![R::from_f64(0.0); ny];
        let _ = hm.sensors(&q, &qd, &qdd, &mut y);
        let mut d = DerivativeBuffers::<R>::new(n, ny);
        let _ = hm.derivatives(&q, &qd, &tau, &mut d.view());
        let _ = hm.forward_dynamics_derivatives(&q, &qd, &tau, &mut d.view());
        if q == zero && qd == zero && tau == zero && fd.is_ok() {
            prop_assert!(
                qdd.iter().all(|v| v.to_f64().is_finite()),
                "forward dynamics at rest: Ok but {:?}",
                qdd.iter().map(|v| v.to_f64()).collect::<Vec<_>>()
            );
        }
    }
    Ok(())
}

/// The property on one (model.toml, URDF) pair.
fn check(toml: &str, urdf: &str, x: &[f64]) -> Result<bool, TestCaseError> {
    let dir = Path::new("fuzz");
    match load_from_text(dir, toml, urdf, Default::default()) {
        Err(e) => {
            let msg = e.to_string();
            prop_assert!(msg.contains("model.toml") || msg.contains("fuzz"), "{msg}");
            Ok(false)
        }
        Ok(m) => {
            prop_assert_eq!(m.joints.len(), m.dof());
            prop_assert_eq!(m.joint_info.len(), m.dof());
            let _ = describe(&m);
            let code = emit_rust(&m, "FuzzModel").expect("a URDF model has no coupling");
            prop_assert!(code.contains("FuzzModel"));
            evaluate::<f64>(&m, x)?;
            evaluate::<f32>(&m, x)?;
            Ok(true)
        }
    }
}

#[test]
fn fuzz_model_loader() {
    let seeds = [model_files("pendulum3"), model_files("arm6")];
    let tomls = [seeds[0].0.clone(), seeds[1].0.clone()];
    let state = proptest::collection::vec(-3.0f64..3.0, 0..30);
    let input = prop_oneof![
        1 => ("[ -~\n]{0,120}", "[ -~\n]{0,200}").prop_map(|(t, u)| (t, u)),
        1 => (0..2usize, "[ -~\n]{0,300}").prop_map(move |(k, u)| (tomls[k].clone(), u)),
        8 => (0..2usize, edits(), edits(), any::<bool>()).prop_map(move |(k, et, eu, both)| {
            let (t, u) = &seeds[k];
            let t = if both { apply(t, &et) } else { t.clone() };
            (t, apply(u, &eu))
        }),
    ];
    let loaded = std::cell::Cell::new(0u64);
    fuzz("model_loader", 400, (input, state), |((toml, urdf), x)| {
        if check(&toml, &urdf, &x)? {
            loaded.set(loaded.get() + 1);
        }
        Ok(())
    });
    println!("fuzz model_loader: {} models loaded", loaded.get());
}

/// The `.osim` test models (`tests/osim/<name>`): model.toml and the `.osim` text.
fn osim_files(name: &str) -> (String, String) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/osim")
        .join(name);
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    (read("model.toml"), read(&format!("{name}.osim")))
}

/// The property on one (model.toml, `.osim`) pair: as [`check`], except that a model with
/// coupled coordinates is refused by the code generator (naming why) instead of generated.
fn check_osim(toml: &str, osim: &str, x: &[f64]) -> Result<bool, TestCaseError> {
    let dir = Path::new("fuzz");
    match load_from_text(dir, toml, osim, Default::default()) {
        Err(e) => {
            let msg = e.to_string();
            prop_assert!(msg.contains("model.toml") || msg.contains("fuzz"), "{msg}");
            Ok(false)
        }
        Ok(m) => {
            prop_assert_eq!(m.coordinates().len(), m.dof());
            prop_assert_eq!(m.joint_info.len(), m.joints.len());
            let _ = describe(&m);
            match (emit_rust(&m, "FuzzModel"), &m.coupling) {
                (Ok(code), None) => prop_assert!(code.contains("FuzzModel")),
                (Err(e), Some(_)) => prop_assert!(e.to_string().contains("couplers")),
                (r, c) => prop_assert!(false, "emit {:?} with coupling {:?}", r.is_ok(), c),
            }
            evaluate::<f64>(&m, x)?;
            evaluate::<f32>(&m, x)?;
            Ok(true)
        }
    }
}

#[test]
fn fuzz_osim_loader() {
    let seeds = [osim_files("coupled"), osim_files("cart_pole")];
    let state = proptest::collection::vec(-3.0f64..3.0, 0..30);
    let input = prop_oneof![
        1 => (0..2usize, "[ -~\n]{0,300}").prop_map({
            let t = [seeds[0].0.clone(), seeds[1].0.clone()];
            move |(k, u)| (t[k].clone(), u)
        }),
        8 => (0..2usize, edits()).prop_map(move |(k, e)| {
            let (t, u) = &seeds[k];
            (t.clone(), apply(u, &e))
        }),
    ];
    let loaded = std::cell::Cell::new(0u64);
    fuzz("osim_loader", 300, (input, state), |((toml, osim), x)| {
        if check_osim(&toml, &osim, &x)? {
            loaded.set(loaded.get() + 1);
        }
        Ok(())
    });
    println!("fuzz osim_loader: {} models loaded", loaded.get());
}

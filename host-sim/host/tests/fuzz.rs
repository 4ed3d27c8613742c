//! Fuzz targets of the host library's readers: the trial CSV reader ([`Trial::read`]) on
//! arbitrary bytes and on CSV-shaped text, and the filter configuration
//! ([`RunConfig::parse`]) on arbitrary text and on the shipped files with keys set to
//! arbitrary values, each configuration that parses then run through the filter
//! (`RunConfig` -> `FilterConfig` -> setup -> steps) on a short simulated pendulum trial. The
//! property: no panic, no hang; an error names the file (the CSV) or the key; what is
//! accepted is consistent (the trial's columns have one value per time stamp, no infinite
//! value, and write back bit for bit; the configuration writes back to itself; the run's
//! estimates are finite with positive standard deviations). The runner and its environment
//! variables: `tests/fuzz/runner.rs`.

#[path = "../../../tests/fuzz/runner.rs"]
mod runner;

use dynamocap_codegen::{load_model_dir, LoadedModel};
use dynamocap_host::config::RunConfig;
use dynamocap_host::io::Trial;
use dynamocap_host::pipeline::{run_trial, RunOptions};
use dynamocap_host::simulate::{simulate, SimOptions};
use proptest::prelude::*;
use runner::fuzz;
use std::path::Path;

// ---------------------------------------------------------------------------------------
// The trial CSV reader
// ---------------------------------------------------------------------------------------

/// A cell: numbers in every spelling `f64::from_str` takes or refuses, NaN, infinities,
/// blanks, text.
fn cell() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => any::<f64>().prop_map(|v| format!("{v}")),
        2 => (-1000.0f64..1000.0).prop_map(|v| format!("{v:e}")),
        1 => prop::sample::select(vec![
            "", " ", "nan", "NaN", "NAN", "-nan", "inf", "-inf", "infinity", "1e400", "-1e400",
            "1e-400", "0x10", "+3", "-0", "1_0", ".", "-", "e5", "1e", " 2 ", "\t3", "abc",
            "\u{661}", "1,5", "\"1\"", "0.", ".5", "00012", "9007199254740993",
        ])
        .prop_map(String::from),
        1 => "[ -~]{0,6}",
    ]
}

/// A column name: the ones a trial has, `t` (also twice), blanks and odd characters.
fn column() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => prop::sample::select(vec![
            "t", "imu1.gyr_x", "imu1.acc_z", "pin1.q", "m.x", "free_swing", " t", "t ", "",
            "\u{feff}t", "T", "a b", "\u{e9}",
        ])
        .prop_map(String::from),
        2 => "[a-z][a-z0-9_.]{0,8}",
    ]
}

/// CSV-shaped text: a header, rows of cells (their width off by one at times), LF, CRLF or
/// CR line ends, blank lines, a byte order mark.
fn csv_text() -> impl Strategy<Value = Vec<u8>> {
    let header = proptest::collection::vec(column(), 0..6);
    let rows = proptest::collection::vec(proptest::collection::vec(cell(), 0..7), 0..12);
    let ends = prop::sample::select(vec!["\n", "\n", "\n", "\r\n", "\r", "\n\n", "\n \n"]);
    (any::<bool>(), header, rows, ends, any::<bool>()).prop_map(
        |(bom, header, rows, end, last_end)| {
            let mut s = if bom {
                "\u{feff}".to_string()
            } else {
                String::new()
            };
            s += &header.join(",");
            for r in &rows {
                s += end;
                s += &r.join(",");
            }
            if last_end {
                s += end;
            }
            s.into_bytes()
        },
    )
}

fn any_bytes() -> impl Strategy<Value = Vec<u8>> {
    let byte = prop_oneof![
        4 => any::<u8>(),
        2 => prop::sample::select(b",\n\r0123456789.-+eEtnaNi ".to_vec()),
    ];
    proptest::collection::vec(byte, 0..400)
}

#[test]
fn fuzz_trial_csv() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trial.csv");
    let back = dir.path().join("back.csv");
    fuzz(
        "trial_csv",
        1500,
        prop_oneof![1 => any_bytes(), 3 => csv_text()],
        |bytes| {
            std::fs::write(&path, &bytes).unwrap();
            let trial = match Trial::read(&path) {
                Ok(t) => t,
                Err(e) => {
                    prop_assert!(
                        e.to_string().starts_with(&path.display().to_string()),
                        "{e}"
                    );
                    return Ok(());
                }
            };
            let n = trial.len();
            prop_assert!(n > 0);
            prop_assert!(trial.t().iter().all(|t| t.is_finite()));
            prop_assert_eq!(trial.columns().len(), trial.data().len());
            for (name, col) in trial.columns().iter().zip(trial.data()) {
                prop_assert_eq!(col.len(), n);
                prop_assert!(col.iter().all(|v| !v.is_infinite()));
                let nans = col.iter().filter(|v| v.is_nan()).count();
                prop_assert_eq!(trial.nan_count(name), Some(nans));
                // the column by name is this one (compared by address: NaN != NaN)
                prop_assert_eq!(trial.column(name).map(|c| c.as_ptr()), Some(col.as_ptr()));
            }
            for p in trial.check_time() {
                prop_assert!(p.line > p.prev_line);
            }
            // every accepted trial writes back to one that reads back bit for bit
            trial
                .write_csv(&back)
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            let again = Trial::read(&back).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(again.columns(), trial.columns());
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(again.t()), bits(trial.t()));
            for (a, b) in again.data().iter().zip(trial.data()) {
                prop_assert_eq!(bits(a), bits(b));
            }
            Ok(())
        },
    );
}

// ---------------------------------------------------------------------------------------
// The filter configuration
// ---------------------------------------------------------------------------------------

fn shipped(name: &str) -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../configs")
        .join(name);
    std::fs::read_to_string(p).unwrap()
}

/// Every leaf key of a TOML table, as paths.
fn leaves(t: &toml::Table, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    for (k, v) in t {
        prefix.push(k.clone());
        match v {
            toml::Value::Table(sub) => leaves(sub, prefix, out),
            _ => out.push(prefix.clone()),
        }
        prefix.pop();
    }
}

/// A TOML value of any type, and the values the configuration's keys sit near their limits.
fn toml_value() -> impl Strategy<Value = toml::Value> {
    let float = prop_oneof![
        any::<f64>(),
        prop::sample::select(vec![
            0.0,
            -0.0,
            -1.0,
            1.0,
            1e-300,
            1e-9,
            1e-5,
            0.011,
            1.0 + 1e-12,
            20.0,
            1e300,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ]),
    ];
    let int = prop_oneof![
        any::<i64>(),
        prop::sample::select(vec![0i64, -1, 1, 2, 20, 21, 1000, 1001, i64::MAX, i64::MIN]),
    ];
    let text = prop_oneof![
        prop::sample::select(vec![
            "first_sample",
            "zero",
            "static",
            "gyros",
            "none",
            "always",
            "flag:free_swing",
            "flag:",
            "window:0:0.1",
            "window:1:0",
            "window:nan:1",
            "window:0:inf",
            "window:",
            "window:a:b",
            "",
        ])
        .prop_map(String::from),
        "[ -~]{0,12}",
    ];
    prop_oneof![
        3 => float.prop_map(toml::Value::Float),
        2 => int.prop_map(toml::Value::Integer),
        2 => text.prop_map(toml::Value::String),
        1 => any::<bool>().prop_map(toml::Value::Boolean),
        1 => proptest::collection::vec(-4.0f64..4.0, 0..5)
            .prop_map(|v| toml::Value::Array(v.into_iter().map(toml::Value::Float).collect())),
    ]
}

/// One edit of a configuration: set a leaf (by index) to a value, remove it, or add a key.
#[derive(Clone, Debug)]
enum ConfigEdit {
    Set(usize, toml::Value),
    Remove(usize),
    Add(usize, String, toml::Value),
}

fn config_edits() -> impl Strategy<Value = Vec<ConfigEdit>> {
    let edit = prop_oneof![
        6 => (any::<usize>(), toml_value()).prop_map(|(i, v)| ConfigEdit::Set(i, v)),
        1 => any::<usize>().prop_map(ConfigEdit::Remove),
        1 => (any::<usize>(), "[a-z_]{1,8}", toml_value())
            .prop_map(|(i, k, v)| ConfigEdit::Add(i, k, v)),
    ];
    proptest::collection::vec(edit, 0..4)
}

/// Applies `edits` to `text`'s tables (leaf indices modulo the count).
fn edited(text: &str, edits: &[ConfigEdit]) -> String {
    let mut table: toml::Table = toml::from_str(text).unwrap();
    for e in edits {
        let mut keys = Vec::new();
        leaves(&table, &mut Vec::new(), &mut keys);
        if keys.is_empty() {
            break;
        }
        let (ConfigEdit::Set(i, _) | ConfigEdit::Remove(i) | ConfigEdit::Add(i, _, _)) = e;
        let path = keys[*i % keys.len()].clone();
        let (last, parents) = path.split_last().unwrap();
        let mut t = &mut table;
        for p in parents {
            t = t.get_mut(p).and_then(|v| v.as_table_mut()).unwrap();
        }
        match e {
            ConfigEdit::Set(_, v) => {
                t.insert(last.clone(), v.clone());
            }
            ConfigEdit::Remove(_) => {
                t.remove(last);
            }
            ConfigEdit::Add(_, k, v) => {
                t.insert(k.clone(), v.clone());
            }
        }
    }
    toml::to_string(&table).unwrap()
}

fn pendulum() -> LoadedModel {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/pendulum3");
    load_model_dir(&dir, Default::default()).unwrap()
}

/// Runs an accepted configuration on `trial`: it writes back to itself, and a run either
/// refuses with a message or gives finite estimates with positive standard deviations.
fn check_accepted(
    model: &LoadedModel,
    trial: &Trial,
    cfg: &RunConfig,
    ran: &std::cell::Cell<u64>,
) -> Result<(), TestCaseError> {
    let again = RunConfig::parse(&cfg.to_toml())
        .map_err(|e| TestCaseError::fail(format!("to_toml does not parse back: {e}")))?;
    prop_assert_eq!(&again.to_toml(), &cfg.to_toml());
    let fc = cfg.filter_config();
    prop_assert!(fc.max_substeps >= 1 && fc.max_substep > 0.0);
    let out = match run_trial(model, trial, cfg, &RunOptions::default()) {
        Ok(out) => out,
        Err(e) => {
            prop_assert!(!e.to_string().is_empty());
            return Ok(());
        }
    };
    ran.set(ran.get() + 1);
    let est = &out.estimates;
    prop_assert_eq!(est.t.len(), trial.len());
    for j in 0..model.dof() {
        for (what, v) in [("q", &est.q[j]), ("qd", &est.qd[j]), ("tau", &est.tau[j])] {
            prop_assert!(
                v.iter().all(|x| x.is_finite()),
                "{} of joint {} not finite",
                what,
                j
            );
        }
        for (what, v) in [
            ("q_std", &est.q_std[j]),
            ("qd_std", &est.qd_std[j]),
            ("tau_std", &est.tau_std[j]),
        ] {
            prop_assert!(
                v.iter().all(|x| x.is_finite() && *x > 0.0),
                "{} of joint {}: {:?}",
                what,
                j,
                v
            );
        }
    }
    Ok(())
}

#[test]
fn fuzz_config() {
    let model = pendulum();
    let sim = SimOptions {
        duration: 0.25,
        ..SimOptions::default()
    };
    let trial = simulate(&model, &sim).unwrap();
    let files: Vec<String> = ["default.toml", "pendulum3.toml", "kuka_iiwa7.toml"]
        .iter()
        .map(|f| shipped(f))
        .collect();
    let text = prop_oneof![
        1 => "[ -~\n]{0,200}",
        1 => "(\\[[a-z]{1,10}\\]\n|[a-z_]{1,14} = [-+0-9.e]{1,8}\n|[a-z_]{1,14} = \"[a-z_:0-9.]{0,12}\"\n){0,6}",
        8 => (0..files.len(), config_edits()).prop_map(move |(k, e)| edited(&files[k], &e)),
    ];
    let (accepted, ran) = (std::cell::Cell::new(0u64), std::cell::Cell::new(0u64));
    fuzz("config", 300, text, |text| match RunConfig::parse(&text) {
        Ok(cfg) => {
            accepted.set(accepted.get() + 1);
            cfg.validate().map_err(|e| TestCaseError::fail(e.0))?;
            check_accepted(&model, &trial, &cfg, &ran)
        }
        Err(e) => {
            prop_assert!(!e.0.is_empty());
            Ok(())
        }
    });
    println!(
        "fuzz config: {} configurations accepted, {} of them ran",
        accepted.get(),
        ran.get()
    );
}

//! The runner of the workspace's fuzz targets (`fuzz_*` tests), shared by path
//! (`#[path = ".../tests/fuzz/runner.rs"] mod runner;`) so that every crate's fuzz test counts,
//! seeds and reports the same way.
//!
//! A target is a proptest strategy (arbitrary bytes, text or values) and a property; the
//! runner draws `cases` inputs from a seeded generator (deterministic: the bounded run in the
//! test suite is the same every time), fails on a panic, on a property that fails and on a
//! case slower than [`CASE_LIMIT_S`] (a hang), shrinks the failing input, and prints
//! `fuzz <target>: <n> executions in <s> s (<n/s>/s), slowest case <ms> ms`.
//!
//! Environment: `DYNAMOCAP_FUZZ_CASES` (cases per batch, default the target's bounded count),
//! `DYNAMOCAP_FUZZ_SECONDS` (keep running batches, each with the next seed, for this long),
//! `DYNAMOCAP_FUZZ_SEED` (the first seed, default 0).

use proptest::strategy::Strategy;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use std::cell::Cell;
use std::time::Instant;

/// The longest one case may take, s (a slower one fails: a hang or a quadratic blow-up).
pub const CASE_LIMIT_S: f64 = 10.0;

fn env_number<T: std::str::FromStr>(name: &str) -> Option<T> {
    let v = std::env::var(name).ok()?;
    match v.trim().parse() {
        Ok(x) => Some(x),
        Err(_) => panic!("{name}={v:?} is not a number"),
    }
}

/// Runs fuzz target `name`: `cases` inputs from `strategy` through `property` (see the module
/// documentation for the environment variables); panics with the shrunk input on a failure.
pub fn fuzz<S: Strategy>(
    name: &str,
    cases: u32,
    strategy: S,
    property: impl Fn(S::Value) -> Result<(), TestCaseError>,
) {
    let cases = env_number("DYNAMOCAP_FUZZ_CASES").unwrap_or(cases);
    let seconds: f64 = env_number("DYNAMOCAP_FUZZ_SECONDS").unwrap_or(0.0);
    let first_seed: u64 = env_number("DYNAMOCAP_FUZZ_SEED").unwrap_or(0);
    let slowest = Cell::new(0.0f64);
    let executions = Cell::new(0u64);
    let timed = |v: S::Value| {
        let t0 = Instant::now();
        let r = property(v);
        let s = t0.elapsed().as_secs_f64();
        executions.set(executions.get() + 1);
        slowest.set(slowest.get().max(s));
        if s > CASE_LIMIT_S {
            return Err(TestCaseError::fail(format!(
                "one case took {s:.1} s (limit {CASE_LIMIT_S} s)"
            )));
        }
        r
    };
    let start = Instant::now();
    let mut seed = first_seed;
    let result = loop {
        let mut key = [0u8; 32];
        key[..8].copy_from_slice(&seed.to_le_bytes());
        let config = Config {
            cases,
            failure_persistence: None,
            max_shrink_iters: 2048,
            ..Config::default()
        };
        let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &key);
        let r = TestRunner::new_with_rng(config, rng).run(&strategy, timed);
        seed += 1;
        if r.is_err() || start.elapsed().as_secs_f64() >= seconds {
            break r;
        }
    };
    let s = start.elapsed().as_secs_f64();
    let n = executions.get();
    println!(
        "fuzz {name}: {n} executions in {s:.1} s ({:.0}/s), slowest case {:.1} ms, seeds {first_seed}..{}",
        n as f64 / s.max(1e-9),
        slowest.get() * 1e3,
        seed - 1
    );
    if let Err(e) = result {
        panic!("fuzz {name} (seed {}): {e}", seed - 1);
    }
}

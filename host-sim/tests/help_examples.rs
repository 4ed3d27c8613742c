//! Every example in every command's `--help` runs as printed from the repository root.
//!
//! The rule for a help example (an indented line starting with `dynamocap`, a trailing `\`
//! continuing it): it runs from the repository root, reading only the repository, ../shared
//! (the project's shared data) and the outputs of the examples before it in the same help
//! text, and it writes only under `/tmp/` (every `--out`, `--out-dir`, `--mot`, `--plot`,
//! `--meta`, `--clean` and `>` target), so copying one never writes into a checkout. The test
//! runs each help text's examples in order, in a fresh temporary directory that stands for
//! `/tmp/` (every argument starting with `/tmp/` is mapped into it), and `demo` without
//! `--out-dir` is given one there (its default is the current directory). An example that
//! needs ../shared prints `SKIPPED` without it, and fails under `CI=true`; one that needs a
//! serial device (`/dev/tty*`, `stty`) prints `SKIPPED` always. An example must exit 0, or
//! 3 for `faults` (a fault over its bound: the command's finding, e.g. the pendulum's known
//! dead-IMU cases in `tests/tests/faults_recorded.rs`). The repository root's
//! entries must be the same after the examples as before.

use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "support/mod.rs"]
mod support;

/// The flags whose value is a file or directory a command writes.
const OUTPUT_FLAGS: [&str; 6] = ["--out", "--out-dir", "--mot", "--plot", "--meta", "--clean"];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .canonicalize()
        .unwrap()
}

fn help(path: &[String]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_dynamocap"))
        .args(path)
        .arg("--help")
        .output()
        .unwrap();
    assert!(o.status.success(), "{path:?} --help");
    String::from_utf8(o.stdout).unwrap()
}

/// The subcommand names a help text lists under `Commands:` (without `help`).
fn subcommands(text: &str) -> Vec<String> {
    text.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .filter(|n| n != "help")
        .collect()
}

/// Every command path with its help text, depth first from the top level.
fn all_helps() -> Vec<(Vec<String>, String)> {
    let mut out = Vec::new();
    let mut todo = vec![Vec::<String>::new()];
    while let Some(path) = todo.pop() {
        let text = help(&path);
        for sub in subcommands(&text).into_iter().rev() {
            let mut p = path.clone();
            p.push(sub);
            todo.push(p);
        }
        out.push((path, text));
    }
    out
}

/// The examples of a help text: indented lines starting with `dynamocap` or `stty`, with
/// `\` continuations joined.
fn examples(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut lines = text.lines();
    while let Some(l) = lines.next() {
        let t = l.trim_start();
        if !(l.starts_with("  ") && (t.starts_with("dynamocap ") || t.starts_with("stty "))) {
            continue;
        }
        let mut ex = t.to_string();
        while ex.ends_with('\\') {
            ex.pop();
            ex.push(' ');
            ex.push_str(lines.next().expect("a continued line").trim());
        }
        out.push(ex.split_whitespace().collect::<Vec<_>>().join(" "));
    }
    out
}

/// Runs one example in `tmp` (standing for `/tmp/`); `Err` says why it was skipped.
fn run_example(ex: &str, tmp: &Path, shared: bool) -> Result<(), String> {
    if ex.contains("/dev/tty") || ex.starts_with("stty ") {
        return Err("needs the hub on a serial port".into());
    }
    if ex.contains("../shared") && !shared {
        return Err("needs ../shared".into());
    }
    let mut words: Vec<&str> = ex.split_whitespace().collect();
    assert_eq!(words.remove(0), "dynamocap", "{ex}");
    let mut stdout_to = None;
    if let Some(k) = words.iter().position(|w| *w == ">") {
        assert_eq!(k + 2, words.len(), "{ex}: one redirect, at the end");
        stdout_to = Some(words[k + 1]);
        words.truncate(k);
    }
    let map = |w: &str| match w.strip_prefix("/tmp/") {
        Some(rest) => tmp.join(rest).to_string_lossy().to_string(),
        None => w.to_string(),
    };
    for (k, w) in words.iter().enumerate() {
        if OUTPUT_FLAGS.contains(w) {
            let v = words.get(k + 1).copied().unwrap_or("");
            assert!(v.starts_with("/tmp/"), "{ex}: {w} {v} is not under /tmp/");
        }
    }
    let mut args: Vec<String> = words.iter().map(|w| map(w)).collect();
    if args[0] == "demo" && !args.iter().any(|a| a == "--out-dir") {
        args.push("--out-dir".into());
        args.push(map("/tmp/dynamocap-demo"));
    }
    let o = Command::new(env!("CARGO_BIN_EXE_dynamocap"))
        .args(&args)
        .current_dir(root())
        .output()
        .unwrap();
    // `faults` exits 3 when an injected fault fails its bound: its finding, not a failure
    let finding = args[0] == "faults" && o.status.code() == Some(3);
    assert!(
        o.status.success() || finding,
        "`{ex}` failed ({:?}):\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    if let Some(to) = stdout_to {
        assert!(to.starts_with("/tmp/"), "{ex}: > {to} is not under /tmp/");
        std::fs::write(map(to), &o.stdout).unwrap();
    }
    Ok(())
}

fn root_entries() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(root())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    v.sort();
    v
}

#[test]
fn every_help_example_runs_from_the_repository_root() {
    let shared = support::shared().is_some();
    let before = root_entries();
    let mut ran = 0;
    for (path, text) in all_helps() {
        let tmp = tempfile::tempdir().unwrap();
        for ex in examples(&text) {
            let t0 = std::time::Instant::now();
            match run_example(&ex, tmp.path(), shared) {
                Ok(()) => {
                    ran += 1;
                    println!(
                        "ok ({:.1} s) [{}] {ex}",
                        t0.elapsed().as_secs_f64(),
                        path.join(" ")
                    );
                }
                Err(why) => println!("SKIPPED ({why}): {ex}"),
            }
        }
    }
    assert!(
        ran >= if shared { 25 } else { 8 },
        "only {ran} examples ran"
    );
    assert_eq!(
        root_entries(),
        before,
        "an example wrote into the repository root"
    );
}

/// The shipped capture is what the link encodes today (a protocol change must rewrite it).
#[test]
fn shipped_link_capture_is_current() {
    let p = root().join("host-sim/tests/data/link_capture.bin");
    let want = support::link_capture_frames().concat();
    if std::env::var("DYNAMOCAP_BLESS").is_ok_and(|v| v == "1") {
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, &want).unwrap();
    }
    let have = std::fs::read(&p).unwrap_or_default();
    assert!(
        have == want,
        "{} differs from what the link encodes today: DYNAMOCAP_BLESS=1 rewrites it",
        p.display()
    );
}

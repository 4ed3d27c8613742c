//! Helpers for this workspace's tests: where `../shared` is, with the skip-or-fail policy
//! (a visible SKIPPED line without it, a failure under `CI=true`).

use std::path::{Path, PathBuf};

/// `../shared` next to the repository (`<manifest>/../../../shared`), or `None` after printing a
/// visible SKIPPED line; panics when `CI=true` and it is missing.
pub fn shared_dir() -> Option<PathBuf> {
    let ci = std::env::var("CI").map(|v| v == "true").unwrap_or(false);
    shared_dir_at(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared"),
        ci,
    )
}

/// [`shared_dir`] for a given directory and CI setting.
pub fn shared_dir_at(dir: &Path, ci: bool) -> Option<PathBuf> {
    if dir.is_dir() {
        return Some(dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf()));
    }
    if ci {
        panic!(
            "../shared not found at {} (required when CI=true)",
            dir.display()
        );
    }
    println!("SKIPPED: ../shared not found ({})", dir.display());
    eprintln!("SKIPPED: ../shared not found ({})", dir.display());
    None
}

/// Writes `text` into `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Asserts that the text of `shown` (an error, a problem) contains each of `parts`, and shows
/// the text when it does not.
#[track_caller]
pub fn assert_mentions(shown: &dyn std::fmt::Display, parts: &[&str]) {
    let text = shown.to_string();
    for part in parts {
        assert!(text.contains(part), "{text:?} does not mention {part:?}");
    }
}

/// The names of a directory's entries, sorted (a test's check that a write left no
/// temporaries behind).
pub fn file_names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    v.sort();
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_shared_skips_or_panics_on_ci() {
        let missing = Path::new("/nonexistent/shared");
        assert_eq!(shared_dir_at(missing, false), None);
        let r = std::panic::catch_unwind(|| shared_dir_at(missing, true));
        assert!(r.is_err());
    }
}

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

/// A hanging serial chain of `joints` revolute joints with an IMU on every link, as
/// `(model.toml, URDF)` texts: the large-model case of the tests and benchmarks. Each link is
/// a 0.1 m rod of 0.2 kg (radius 1 cm) hanging along -z from the joint above it; the joint
/// axes alternate x, y, x, ... (a spatial chain: every joint swings under gravity); link
/// `l<i>` carries IMU `imu<i>` at its middle, 2 cm off the rod's axis; joints `j1..`, limits
/// +-3 rad. Gravity -z, the base fixed.
pub fn chain_model_text(joints: usize) -> (String, String) {
    const L: f64 = 0.1;
    const M: f64 = 0.2;
    const R: f64 = 0.01;
    let ixx = M * (3.0 * R * R + L * L) / 12.0;
    let izz = M * R * R / 2.0;
    let mut urdf = format!(
        "<?xml version=\"1.0\"?>\n<robot name=\"chain{joints}\">\n<link name=\"base\"><inertial>\
         <origin xyz=\"0 0 0\"/><mass value=\"1\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" \
         iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial></link>\n"
    );
    let mut toml = String::from("urdf = \"model.urdf\"\ngravity = [0.0, 0.0, -9.81]\n");
    for i in 1..=joints {
        let parent = if i == 1 {
            "base".to_string()
        } else {
            format!("l{}", i - 1)
        };
        let z = if i == 1 { 0.0 } else { -L };
        let axis = if i % 2 == 1 { "1 0 0" } else { "0 1 0" };
        urdf += &format!(
            "<link name=\"l{i}\"><inertial><origin xyz=\"0 0 {c}\"/><mass value=\"{M}\"/>\
             <inertia ixx=\"{ixx}\" ixy=\"0\" ixz=\"0\" iyy=\"{ixx}\" iyz=\"0\" izz=\"{izz}\"/>\
             </inertial></link>\n<joint name=\"j{i}\" type=\"revolute\"><parent link=\"{parent}\"/>\
             <child link=\"l{i}\"/><origin xyz=\"0 0 {z}\" rpy=\"0 0 0\"/><axis xyz=\"{axis}\"/>\
             <limit lower=\"-3\" upper=\"3\" effort=\"50\" velocity=\"20\"/></joint>\n",
            c = -L / 2.0
        );
        toml += &format!(
            "\n[[imu]]\nname = \"imu{i}\"\nlink = \"l{i}\"\nxyz = [0.02, 0.0, {c}]\nrpy = [0.0, 0.0, 0.0]\n",
            c = -L / 2.0
        );
    }
    urdf += "</robot>\n";
    (toml, urdf)
}

/// [`chain_model_text`] loaded (its directory in messages: `chain<joints>`).
pub fn chain_model(joints: usize) -> dynamocap_codegen::LoadedModel {
    let (toml, urdf) = chain_model_text(joints);
    dynamocap_codegen::load_from_text(
        Path::new(&format!("chain{joints}")),
        &toml,
        &urdf,
        Default::default(),
    )
    .expect("the chain model loads")
}

/// Writes [`chain_model_text`] as `model.toml` and `model.urdf` into `dir` (created).
pub fn write_chain_model(dir: &Path, joints: usize) {
    let (toml, urdf) = chain_model_text(joints);
    std::fs::create_dir_all(dir).unwrap();
    write(dir, "model.toml", &toml);
    write(dir, "model.urdf", &urdf);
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

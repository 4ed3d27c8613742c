//! Generates the dynamics code of the reference models in `../shared` (test_arm3,
//! kuka_iiwa7, pendulum3, and the OpenSim models arm26, double_pendulum and the authors'
//! Pendulum.osim) into `$OUT_DIR/shared_models.rs` for `tests/generated.rs`, and sets
//! `cfg(shared_models)` when it did. Without `../shared` nothing is generated and the tests
//! report a skip (or fail under `CI=true`). The repository's own `.osim` test model
//! `tests/osim/cart_pole` is always generated (`$OUT_DIR/cart_pole.rs`).

use std::path::PathBuf;

const SHARED_MODELS: [(&str, &str); 6] = [
    ("reference/test_arm3", "TestArm3"),
    ("data/kuka_iiwa7", "KukaIiwa7"),
    ("data/pendulum3", "Pendulum3"),
    ("reference/osim/arm26", "Arm26Osim"),
    ("reference/osim/double_pendulum", "DoublePendulumOsim"),
    ("reference/osim/tcma_pendulum3", "PendulumOsim"),
];

fn main() {
    println!("cargo::rustc-check-cfg=cfg(shared_models)");
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("CARGO_MANIFEST_DIR"));
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR"));
    let cart = root.join("osim/cart_pole");
    dynamocap_codegen::emit::generate_for_build_script(
        &cart,
        &out.join("cart_pole.rs"),
        Some("CartPoleOsim"),
    );
    let shared = root.join("../../shared");
    println!("cargo:rerun-if-changed={}", shared.display());
    let mut text = String::new();
    for (rel, ty) in SHARED_MODELS {
        let dir = shared.join(rel);
        if !dir.join("model.toml").is_file() {
            println!(
                "cargo:warning=../shared model {} not found: generated-code reference tests will skip",
                dir.display()
            );
            return;
        }
        let file = out.join(format!(
            "{}.rs",
            dynamocap_codegen::emit::module_name_for(ty)
        ));
        dynamocap_codegen::emit::generate_for_build_script(&dir, &file, Some(ty));
        text.push_str(&format!("include!({:?});\n", file.display().to_string()));
    }
    std::fs::write(out.join("shared_models.rs"), text).expect("write shared_models.rs");
    println!("cargo:rustc-cfg=shared_models");
}

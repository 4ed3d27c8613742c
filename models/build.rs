//! Generates the dynamics code of every shipped model, `models/<name>/{model.urdf,model.toml}`,
//! into `$OUT_DIR/<name>.rs` (included by `src/lib.rs`).

use std::path::PathBuf;

const MODELS: [&str; 2] = ["pendulum3", "arm6"];

fn main() {
    println!("cargo::rustc-check-cfg=cfg(shared_kuka)");
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("CARGO_MANIFEST_DIR"));
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR"));
    for name in MODELS {
        let dir = root.join(name);
        let file = out.join(format!("{name}.rs"));
        dynamocap_codegen::emit::generate_for_build_script(&dir, &file, None);
    }
    if std::env::var_os("CARGO_FEATURE_SHARED_REFERENCE").is_some() {
        let dir = root.join("../../shared/data/kuka_iiwa7");
        println!("cargo:rerun-if-changed={}", dir.display());
        if dir.join("model.toml").is_file() {
            let file = out.join("kuka_iiwa7.rs");
            dynamocap_codegen::emit::generate_for_build_script(&dir, &file, Some("KukaIiwa7"));
            println!("cargo:rustc-cfg=shared_kuka");
        } else {
            println!(
                "cargo:warning=feature shared-reference: {} not found, no KUKA model",
                dir.display()
            );
        }
    }
}

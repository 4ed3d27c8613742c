//! Generates the dynamics code of every shipped model, `models/<name>/{model.urdf,model.toml}`,
//! into `$OUT_DIR/<name>.rs` (included by `src/lib.rs`).

use std::path::PathBuf;

const MODELS: [&str; 2] = ["pendulum3", "arm6"];

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("CARGO_MANIFEST_DIR"));
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR"));
    for name in MODELS {
        let dir = root.join(name);
        println!(
            "cargo:rerun-if-changed={}",
            dir.join("model.urdf").display()
        );
        println!(
            "cargo:rerun-if-changed={}",
            dir.join("model.toml").display()
        );
        let file = out.join(format!("{name}.rs"));
        if let Err(e) = dynamocap_codegen::emit::generate_file(&dir, &file, None) {
            panic!("generating {}: {e}", dir.display());
        }
    }
}

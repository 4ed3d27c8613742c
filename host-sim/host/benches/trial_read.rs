//! Reading a recorded trial: the KUKA iiwa trial 1 of ../shared/data (5541 rows x 55
//! columns), parsed and validated by `Trial::read`. Run with
//! `cargo bench -p dynamocap-host --bench trial_read`; without ../shared it prints SKIPPED.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use dynamocap_host::io::Trial;
use std::path::Path;

fn trial_read(c: &mut Criterion) {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/kuka_iiwa7/trial_1.csv");
    if !path.is_file() {
        println!("SKIPPED: {} not found", path.display());
        return;
    }
    c.bench_function("trial_read/kuka_iiwa7_trial_1", |b| {
        b.iter(|| Trial::read(black_box(&path)).expect("the KUKA trial reads"))
    });
}

criterion_group!(benches, trial_read);
criterion_main!(benches);

//! The generic multibody core against Pinocchio reference values
//! (../shared/reference/ref_*.json): dynamics and readings to 1e-10 relative,
//! Jacobians to 1e-7 absolute.

use dynamocap_codegen::{load_model_dir, HostModel, LoadOptions};
use dynamocap_tests::{check_reference, shared_dir};

fn check_generic(model_rel: &str, ref_name: &str) {
    let Some(shared) = shared_dir(ref_name) else {
        return;
    };
    let model =
        load_model_dir(&shared.join(model_rel), LoadOptions::default()).expect("model loads");
    let names = model.joint_names();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let mut dm = HostModel::<f64>::from_loaded(&model);
    check_reference(&mut dm, &names, &shared, ref_name, None);
}

#[test]
fn generic_core_matches_reference_test_arm3() {
    check_generic("reference/test_arm3", "ref_test_arm3.json");
}

#[test]
fn generic_core_matches_reference_kuka_iiwa7() {
    check_generic("data/kuka_iiwa7", "ref_kuka_iiwa7.json");
}

#[test]
fn generic_core_matches_reference_pendulum3() {
    check_generic("data/pendulum3", "ref_pendulum3.json");
}

//! The generic multibody core against Pinocchio reference values
//! (../shared/reference/ref_*.json): dynamics and readings to 1e-10 relative,
//! Jacobians to 1e-7 absolute.

use dynamocap_codegen::{load_model_dir, DerivativeBuffers, HostModel, LoadOptions};
use dynamocap_estimator::DynamicsModel;
use dynamocap_tests::{close_abs, close_rel, mat_f64, read_json, shared_dir, vec_f64};

fn check_reference(model_rel: &str, ref_name: &str) {
    let Some(shared) = shared_dir(ref_name) else {
        return;
    };
    let model =
        load_model_dir(&shared.join(model_rel), LoadOptions::default()).expect("model loads");
    let r = read_json(&shared.join("reference").join(ref_name));
    let names: Vec<String> = r["meta"]["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    assert_eq!(model.joint_names(), names, "joint order");
    let n = model.dof();
    let ny = model.imus.len() * 6 + model.markers.len() * 3;
    assert_eq!(ny as u64, r["meta"]["ny"].as_u64().unwrap());
    let mut dm = HostModel::<f64>::from_loaded(&model);
    let mut buf = DerivativeBuffers::<f64>::new(n, ny);
    for (k, s) in r["samples"].as_array().unwrap().iter().enumerate() {
        let q = vec_f64(&s["q"]);
        let qd = vec_f64(&s["qd"]);
        let tau = vec_f64(&s["tau"]);
        let mut m = vec![0.0; n * n];
        dm.mass_matrix(&q, &mut m).unwrap();
        close_rel(&format!("sample {k} M"), &m, &mat_f64(&s["M"]), 1e-10);
        let mut b = vec![0.0; n];
        dm.inverse_dynamics(&q, &qd, &vec![0.0; n], &mut b).unwrap();
        close_rel(&format!("sample {k} bias"), &b, &vec_f64(&s["bias"]), 1e-10);
        let mut t2 = vec![0.0; n];
        dm.inverse_dynamics(&q, &qd, &vec_f64(&s["qdd_given"]), &mut t2)
            .unwrap();
        close_rel(
            &format!("sample {k} rnea"),
            &t2,
            &vec_f64(&s["rnea_tau"]),
            1e-10,
        );
        let mut qdd = vec![0.0; n];
        dm.forward_dynamics(&q, &qd, &tau, &mut qdd).unwrap();
        close_rel(&format!("sample {k} qdd"), &qdd, &vec_f64(&s["qdd"]), 1e-10);
        let mut y = vec![0.0; ny];
        dm.sensors(&q, &qd, &qdd, &mut y).unwrap();
        close_rel(
            &format!("sample {k} y"),
            &y,
            &vec_f64(&s["sensor_y"]),
            1e-10,
        );
        dm.derivatives(&q, &qd, &tau, &mut buf.view()).unwrap();
        close_rel(
            &format!("sample {k} d.qdd"),
            &buf.qdd,
            &vec_f64(&s["qdd"]),
            1e-10,
        );
        close_rel(
            &format!("sample {k} d.y"),
            &buf.y,
            &vec_f64(&s["sensor_y"]),
            1e-10,
        );
        close_abs(
            &format!("sample {k} dqdd_dq"),
            &buf.dqdd_dq,
            &mat_f64(&s["dqdd_dq"]),
            1e-7,
        );
        close_abs(
            &format!("sample {k} dqdd_dqd"),
            &buf.dqdd_dqd,
            &mat_f64(&s["dqdd_dqd"]),
            1e-7,
        );
        close_abs(
            &format!("sample {k} dqdd_dtau"),
            &buf.dqdd_dtau,
            &mat_f64(&s["dqdd_dtau"]),
            1e-7,
        );
        close_abs(
            &format!("sample {k} dy_dq"),
            &buf.dy_dq,
            &mat_f64(&s["dy_dq"]),
            1e-7,
        );
        close_abs(
            &format!("sample {k} dy_dqd"),
            &buf.dy_dqd,
            &mat_f64(&s["dy_dqd"]),
            1e-7,
        );
        close_abs(
            &format!("sample {k} dy_dtau"),
            &buf.dy_dtau,
            &mat_f64(&s["dy_dtau"]),
            1e-7,
        );
    }
}

#[test]
fn generic_core_matches_reference_test_arm3() {
    check_reference("reference/test_arm3", "ref_test_arm3.json");
}

#[test]
fn generic_core_matches_reference_kuka_iiwa7() {
    check_reference("data/kuka_iiwa7", "ref_kuka_iiwa7.json");
}

#[test]
fn generic_core_matches_reference_pendulum3() {
    check_reference("data/pendulum3", "ref_pendulum3.json");
}

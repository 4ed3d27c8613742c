//! OpenSim models read from their `.osim` (../shared/reference/osim) against OpenSim 4.6's own
//! values: M, bias, gravity torque, inverse dynamics, forward dynamics and the IMU readings to
//! 1e-8 relative, and the exact derivatives (the estimator's dual-number route) against the
//! reference's finite differences (good to ~1e-9) to 1e-6 relative. Each maximum error is
//! printed (`-- --nocapture`).

use dynamocap_codegen::{load_model_dir, DerivativeBuffers, HostModel, LoadOptions};
use dynamocap_estimator::DynamicsModel;
use dynamocap_tests::shared_dir;
use serde_json::Value;
use std::collections::BTreeMap;

/// Numbers of a JSON vector or a nested matrix, flattened row-major.
fn flat(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(flat).collect(),
        v => vec![v.as_f64().expect("a number")],
    }
}

/// `max |a - b| / max(1, max |b|)`.
fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(1.0f64, |s, x| s.max(x.abs()));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / scale
}

/// Loads `reference/osim/<key>/` and compares it with `reference/osim/ref_<key>.json`; returns
/// the largest relative error per quantity.
fn compare(key: &str) -> Option<BTreeMap<&'static str, f64>> {
    let shared = shared_dir(&format!("osim reference {key}"))?;
    let dir = shared.join("reference/osim");
    let model = load_model_dir(&dir.join(key), LoadOptions::default()).expect("model loads");
    let r: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join(format!("ref_{key}.json"))).unwrap(),
    )
    .unwrap();
    let names: Vec<String> = model.joint_names();
    assert_eq!(
        Value::from(names.clone()),
        r["meta"]["joint_names"],
        "joint order"
    );
    let imus: Vec<Value> = model.imu_names().into_iter().map(Value::from).collect();
    let ref_imus: Vec<Value> = r["meta"]["imus"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["name"].clone())
        .collect();
    assert_eq!(imus, ref_imus, "IMU order");
    let n = model.dof();
    let mut hm = HostModel::<f64>::from_loaded(&model);
    let ny = hm.sensor_len();
    let mut buf = DerivativeBuffers::<f64>::new(n, ny);
    let mut worst = BTreeMap::new();
    let mut note = |what: &'static str, a: &[f64], b: &Value| {
        let e = rel_err(a, &flat(b));
        let w = worst.entry(what).or_insert(0.0f64);
        *w = w.max(e);
    };
    for s in r["samples"].as_array().unwrap() {
        let (q, qd, tau) = (flat(&s["q"]), flat(&s["qd"]), flat(&s["tau"]));
        let zero = vec![0.0; n];
        let mut m = vec![0.0; n * n];
        hm.mass_matrix(&q, &mut m).unwrap();
        note("M", &m, &s["M"]);
        let mut v = vec![0.0; n];
        hm.inverse_dynamics(&q, &qd, &zero, &mut v).unwrap();
        note("bias", &v, &s["bias"]);
        hm.inverse_dynamics(&q, &zero, &zero, &mut v).unwrap();
        note("gravity_torque", &v, &s["gravity_torque"]);
        hm.inverse_dynamics(&q, &qd, &flat(&s["qdd_given"]), &mut v)
            .unwrap();
        note("rnea_tau", &v, &s["rnea_tau"]);
        let mut qdd = vec![0.0; n];
        hm.forward_dynamics(&q, &qd, &tau, &mut qdd).unwrap();
        note("qdd", &qdd, &s["qdd"]);
        let mut y = vec![0.0; ny];
        hm.sensors(&q, &qd, &qdd, &mut y).unwrap();
        for (k, name) in model.imu_names().iter().enumerate() {
            note("gyro", &y[6 * k..6 * k + 3], &s["imu"][name]["gyro"]);
            note("acc", &y[6 * k + 3..6 * k + 6], &s["imu"][name]["acc"]);
        }
        hm.derivatives(&q, &qd, &tau, &mut buf.view()).unwrap();
        note("qdd (derivatives route)", &buf.qdd, &s["qdd"]);
        note("y (derivatives route)", &buf.y, &s["sensor_y"]);
        note("dqdd_dq", &buf.dqdd_dq, &s["dqdd_dq"]);
        note("dqdd_dqd", &buf.dqdd_dqd, &s["dqdd_dqd"]);
        note("dqdd_dtau", &buf.dqdd_dtau, &s["dqdd_dtau"]);
        note("dy_dq", &buf.dy_dq, &s["dy_dq"]);
        note("dy_dqd", &buf.dy_dqd, &s["dy_dqd"]);
        note("dy_dtau", &buf.dy_dtau, &s["dy_dtau"]);
    }
    for (what, e) in &worst {
        println!("{key}: {what} max relative error {e:.2e}");
    }
    Some(worst)
}

/// [`compare`] with the bounds: 1e-8 on what OpenSim computes, 1e-6 on its finite
/// differences (the `d*` fields; `dqdd_dtau` is `M^-1` from OpenSim's M).
fn check(key: &str) {
    let Some(worst) = compare(key) else { return };
    assert_eq!(worst.len(), 15, "every quantity compared");
    for (what, e) in worst {
        let fd = what.starts_with("dqdd_") || what.starts_with("dy_");
        let bound = if fd { 1e-6 } else { 1e-8 };
        assert!(
            e <= bound,
            "{key}: {what} off by {e:.2e} (bound {bound:.0e})"
        );
    }
}

#[test]
fn osim_arm26_matches_opensim() {
    check("arm26");
}

#[test]
fn osim_double_pendulum_matches_opensim() {
    check("double_pendulum");
}

#[test]
fn osim_tcma_pendulum3_matches_opensim() {
    check("tcma_pendulum3");
}

#[test]
fn osim_pendulum_places_the_sensors_as_the_urdf() {
    let Some(shared) = shared_dir("osim pendulum placements") else {
        return;
    };
    let osim_dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("osim/pendulum3");
    let o = load_model_dir(&osim_dir, LoadOptions::default()).expect("the .osim directory loads");
    let u = load_model_dir(&shared.join("data/pendulum3"), LoadOptions::default()).expect("URDF");
    assert_eq!(o.imu_names(), u.imu_names());
    assert_eq!(o.marker_names(), u.marker_names());
    assert_eq!(o.root_link, "static");
    let mut worst = [0.0f64; 3];
    for (a, b) in o.imus.iter().zip(&u.imus) {
        assert_eq!(a.body, b.body);
        worst[0] = worst[0].max(rel_err(&a.r_link_sensor.0, &b.r_link_sensor.0));
        let (ra, rb) = (a.rot_link_sensor.0.concat(), b.rot_link_sensor.0.concat());
        worst[1] = worst[1].max(rel_err(&ra, &rb));
    }
    for (a, b) in o.markers.iter().zip(&u.markers) {
        assert_eq!(a.body, b.body);
        worst[2] = worst[2].max(rel_err(&a.r_link_marker.0, &b.r_link_marker.0));
    }
    println!(
        "pendulum .osim vs URDF: IMU positions {:.1e} m, rotations {:.1e}, markers {:.1e} m",
        worst[0], worst[1], worst[2]
    );
    // the two files' placements: the URDF's numbers are the .osim's rounded to 12 digits
    assert!(worst.iter().all(|&w| w < 1e-6), "{worst:?}");
}

//! The run-time model of the host on a bundled model: `velocity_from_gyros` recovers the
//! joint velocities that produced a sample of gyroscope readings.

use dynamocap_codegen::{load_model_dir, velocity_from_gyros, HostModel};
use dynamocap_estimator::DynamicsModel;

#[test]
fn velocity_from_gyros_recovers_the_velocity_of_a_moving_arm() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/arm6");
    let model = load_model_dir(&dir, Default::default()).expect("arm6");
    let n = model.dof();
    let q0: Vec<f64> = (0..n).map(|i| 0.3 - 0.1 * i as f64).collect();
    let qd: Vec<f64> = (0..n).map(|i| 1.5 - 0.4 * i as f64).collect();
    let mut hm = HostModel::<f64>::from_loaded(&model);
    let mut qdd = vec![0.0; n];
    let mut y = vec![0.0; 6 * model.imu_info.len() + 3 * model.marker_info.len()];
    hm.forward_dynamics(&q0, &qd, &vec![0.0; n], &mut qdd)
        .unwrap();
    hm.sensors(&q0, &qd, &qdd, &mut y).unwrap();
    let gyro: Vec<Option<[f64; 3]>> = (0..model.imu_info.len())
        .map(|k| Some([y[6 * k], y[6 * k + 1], y[6 * k + 2]]))
        .collect();
    let got = velocity_from_gyros(&model, &q0, &gyro).expect("determined");
    for (g, w) in got.iter().zip(&qd) {
        assert!((g - w).abs() < 1e-9, "{got:?} vs {qd:?}");
    }
    // no usable readings: undetermined
    let none = vec![None; model.imu_info.len()];
    assert_eq!(velocity_from_gyros(&model, &q0, &none), None);
    let nan = vec![Some([f64::NAN, 0.0, 0.0]); model.imu_info.len()];
    assert_eq!(velocity_from_gyros(&model, &q0, &nan), None);
}

//! The fault-injection issue's test over the recorded trials in ../shared/data: every
//! standard fault ([`dynamocap_host::faults::standard_faults`]) on every trial, run with the
//! shipped configuration, must finish with finite estimates, be reported in the run's
//! summary, and keep the mean q RMSD from 2 s (1.5 s on the short pendulum trials) after
//! the fault within 1.25 x the clean run's + 0.1 deg (a dead IMU: 2 x the clean whole-trial
//! RMSD). This is what `dynamocap faults --data ../shared/data` prints.
//!
//! The faults that do not meet it yet are listed in [`KNOWN_FAILURES`] with why: the test
//! fails when a listed fault starts to pass (take it off the list) and when any other fault
//! fails.

use dynamocap_host::observer::Quiet;
use dynamocap_host::workflow::faults::faults_over_data;

/// `(model, trial, fault name, why)` of the faults that fail their bound today.
const KNOWN_FAILURES: &[(&str, u32, &str, &str)] = &[
    (
        "kuka_iiwa7",
        3,
        "blackout 3 s (NaN)",
        "the heading (joint 1) is lost, as it should be, but the base stands 1.2 deg off \
         level, so the wrong heading tilts gravity for the other joints: joint 5 stays 1.5 \
         to 2 deg off for 8 s (longer pinning of the registrations at the re-acquisition \
         halves it, not enough)",
    ),
    ("kuka_iiwa7", 3, "blackout 3 s (rows)", "as above"),
    (
        "pendulum3",
        1,
        "dead imu_upper",
        "a planar chain without its first IMU sees only q1 + q2 (both reported \
         undetermined, with their deviation at 1 rad); their split drifts under the torque \
         random walk to 90 deg and more, and the wrong geometry takes q3 off by 18 deg",
    ),
    (
        "pendulum3",
        3,
        "blackout 1 s (NaN)",
        "re-acquisition in the free swing lands in a local minimum (q2 and q3 off by \
         opposite angles) and converges over 3 s",
    ),
    (
        "pendulum3",
        3,
        "blackout 1 s (rows)",
        "as above (the gap is now carried for \
      monitor.hold like the NaN blackout, and fails with it)",
    ),
    (
        "pendulum3",
        3,
        "acc x3 1 s imu_lower",
        "the adaptive noise takes the scaled readings in (a few are rejected) and raises \
         that accelerometer's noise a hundredfold; after the fault it decays over seconds, \
         and q3 drifts meanwhile (capping one sample's weight in the adaptation fixes this \
         trial and costs others: measured, not shipped)",
    ),
    ("pendulum3", 5, "acc x3 1 s imu_middle", "as above"),
];

#[test]
fn faults_on_recorded_trials() {
    let Some(shared) = dynamocap_tests::shared_dir("faults_on_recorded_trials") else {
        return;
    };
    let data = shared.join("data");
    // the shipped configurations, as `dynamocap faults` uses them
    let report = faults_over_data(&data, None, &mut Quiet).unwrap();
    let mut unexpected = Vec::new();
    let mut fixed = Vec::new();
    let mut count = 0;
    for (model, trial, table) in &report.tables {
        assert!(
            table.clean_deg.is_finite() && table.clean_deg < 1.5,
            "{model} {trial}"
        );
        for r in &table.results {
            count += 1;
            let known = KNOWN_FAILURES
                .iter()
                .any(|(m, t, f, _)| m == model && t == trial && *f == r.fault.name);
            // never silently wrong: finite estimates and the event in the summary, always
            assert!(
                r.finite,
                "{model} {trial} {}: estimates not finite",
                r.fault.name
            );
            assert!(r.reported, "{model} {trial} {}: not reported", r.fault.name);
            match (r.pass(), known) {
                (false, false) => unexpected.push(format!(
                    "{model} {trial} {}: after {:.3} deg, bound {:.3} deg, left out {:?}",
                    r.fault.name, r.after.faulted, r.bound_deg, r.left_out.joints
                )),
                (true, true) => fixed.push(format!("{model} {trial} {}", r.fault.name)),
                _ => {}
            }
        }
    }
    println!("{count} faults, {} known failures", KNOWN_FAILURES.len());
    assert!(count >= 150, "every standard fault ran ({count})");
    assert!(
        unexpected.is_empty(),
        "faults over their bound: {unexpected:#?}"
    );
    assert!(
        fixed.is_empty(),
        "these pass now: take them off KNOWN_FAILURES: {fixed:#?}"
    );
}

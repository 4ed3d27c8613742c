//! The accuracy issue's bounds on the authors' recorded trials (../shared/data), with the
//! shipped configurations, through the same `evaluate_all` that `dynamocap evaluate` runs:
//!
//! - calibrated registration, IMU only, start pose from the first sample: KUKA q RMSD mean at
//!   most 1.0 deg per trial, every joint at or below the larger of the paper's value and
//!   2.0 deg, torque at or below the paper's on every joint; pendulum every joint at or below
//!   the larger of the paper's value and the authors'-filter value;
//! - registration as given: at or below the authors' filter on every listed joint, angles and
//!   torques; where the model itself cannot reach the authors' torque on a joint (the
//!   inverse dynamics of the ground-truth motion misses the torque sensor by more than it,
//!   [`model_torque_floor`]), within 10% of that floor instead, and the check says so.
//!
//! Both the whole trial and the trial without its first second are checked. Needs ../shared.

use dynamocap_host::evaluate::{evaluate_all, Entry, MeasurementSet};
use dynamocap_host::io::Trial;
use dynamocap_host::pipeline::{JointRmsd, Precision};
use dynamocap_host::reference_numbers::References;
use dynamocap_tests::{calibrated_bounds, model_torque_floor, shared_dir};

/// Every (whole trial, after 1 s) score of an entry, labelled.
fn scores(e: &Entry) -> Vec<(&'static str, &Vec<JointRmsd>)> {
    assert!(
        e.error.is_none(),
        "{} trial {}: {:?}",
        e.model,
        e.trial,
        e.error
    );
    let mut v = Vec::new();
    if let Some(w) = &e.rmsd.whole {
        v.push(("whole trial", w));
    }
    if let Some(a) = &e.rmsd.after_1s {
        v.push(("after 1 s", a));
    }
    assert_eq!(v.len(), 2, "{} trial {}: no ground truth", e.model, e.trial);
    v
}

#[test]
fn recorded_trials_meet_the_accuracy_bounds() {
    let Some(shared) = shared_dir("recorded_trials_meet_the_accuracy_bounds") else {
        return;
    };
    let refs = References::for_data(&shared.join("data")).expect("the data README reads");
    let entries = evaluate_all(&shared.join("data"), None, Precision::F64).expect("evaluate");
    let mut failures = Vec::new();
    let mut checked = 0;
    for e in entries
        .iter()
        .filter(|e| e.measurements == MeasurementSet::Imu)
    {
        let authors = refs.authors(&e.model, e.trial);
        if refs.paper(&e.model, e.trial).is_none() && e.calibrated {
            // a held-back trial the README does not list: what needs no numbers is checked
            eprintln!(
                "note {} trial {}: no paper numbers (README.md or built in): only the bounds that need none",
                e.model, e.trial
            );
        }
        // the model's own torque floor (whole trial, after 1 s) where the authors' torques are
        // listed: one read of the trial per entry
        let floors = match authors.as_ref().and_then(|a| a.tau_nm.as_ref()) {
            Some(_) if !e.calibrated => {
                let model_dir = shared.join("data").join(&e.model);
                let trial = Trial::read(model_dir.join(format!("trial_{}.csv", e.trial)))
                    .expect("trial reads");
                [0.0, 1.0].map(|t_from| model_torque_floor(&model_dir, &trial, t_from))
            }
            _ => [Vec::new(), Vec::new()],
        };
        for (span, r) in scores(e) {
            let label = format!(
                "{} trial {} ({}, {span})",
                e.model,
                e.trial,
                if e.calibrated { "calibrated" } else { "given" }
            );
            let mut check = |ok: bool, what: String| {
                checked += 1;
                eprintln!("{} {label}: {what}", if ok { "ok  " } else { "FAIL" });
                if !ok {
                    failures.push(format!("{label}: {what}"));
                }
            };
            if !e.calibrated {
                if let Some(q) = authors.as_ref().and_then(|a| a.q_deg.as_ref()) {
                    for (j, b) in r.iter().zip(q) {
                        check(
                            j.q_deg <= *b,
                            format!("{} q {:.3} deg vs authors' filter {b}", j.joint, j.q_deg),
                        );
                    }
                }
                if let Some(tau) = authors.as_ref().and_then(|a| a.tau_nm.as_ref()) {
                    let floor = &floors[usize::from(span == "after 1 s")];
                    for ((j, b), &f) in r.iter().zip(tau).zip(floor) {
                        let what = format!(
                            "{} tau {:.3} N m vs authors' filter {b} (model floor {f:.3})",
                            j.joint, j.tau_nm
                        );
                        if f <= *b {
                            check(j.tau_nm <= *b, what);
                        } else {
                            check(
                                j.tau_nm <= 1.1 * f,
                                format!("{what}: the floor is above theirs, bound 1.1 x floor"),
                            );
                        }
                    }
                }
                continue;
            }
            for (ok, what) in calibrated_bounds(&e.model, e.trial, r, &refs) {
                check(ok, what);
            }
        }
    }
    assert!(checked > 100, "only {checked} checks: trials missing?");
    assert!(
        failures.is_empty(),
        "{} of {checked} bounds not met:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

//! The accuracy issue's bounds on the recorded trials, as checks of an evaluated run: the
//! calibrated registration against the paper's numbers (and the authors' filter for the
//! pendulum), the registration as given against the authors' filter. The accuracy tests and
//! `dynamocap evaluate --bounds` (which `scripts/tune-check` reads) apply the same checks.

use crate::evaluate::{Entry, MeasurementSet};
use crate::pipeline::JointRmsd;
use crate::reference_numbers::References;

/// One bound on one number of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct Check {
    /// What is bounded, without numbers: `mean q`, `joint_1 q`, `joint_2 tau`.
    pub name: String,
    /// The run's value (deg or N m).
    pub value: f64,
    /// The bound it must not exceed.
    pub bound: f64,
    /// `value <= bound`.
    pub met: bool,
    /// The check with its numbers, e.g. `joint_1 q 1.234 deg vs 2`.
    pub text: String,
}

impl Check {
    fn new(name: String, value: f64, bound: f64, text: String) -> Self {
        Check {
            name,
            value,
            bound,
            met: value <= bound,
            text,
        }
    }
}

/// The KUKA iiwa's model directory name: its bounds differ from the pendulum's.
const KUKA: &str = "kuka_iiwa7";

/// The bounds for a run with the calibrated registration, IMU only, on recorded trial
/// `trial` of `model` (`kuka_iiwa7` or `pendulum3`): KUKA q mean at most 1.0 deg, every joint
/// at most the larger of the paper's and 2.0 deg, torque at most the paper's on every joint;
/// pendulum every joint at most the larger of the paper's and the authors'-filter value.
/// Numbers from `refs` (a data README's table, else built in); for a trial without them (a
/// held-back trial whose README does not list it) only the bounds that need none are
/// checked: the KUKA mean and 2.0 deg per joint.
pub fn calibrated_bounds(
    model: &str,
    trial: u32,
    r: &[JointRmsd],
    refs: &References,
) -> Vec<Check> {
    let paper = refs.paper(model, trial).unwrap_or_default();
    let authors = refs.authors(model, trial).unwrap_or_default();
    let at = |v: Option<&[f64]>, j: usize| v.and_then(|v| v.get(j).copied());
    let q_check = |j: &JointRmsd, b: f64| {
        let text = format!("{} q {:.3} deg vs {b}", j.joint, j.q_deg);
        Check::new(format!("{} q", j.joint), j.q_deg, b, text)
    };
    let mut out = Vec::new();
    if model == KUKA {
        let mean = r.iter().map(|j| j.q_deg).sum::<f64>() / r.len() as f64;
        let text = format!("mean q {mean:.3} deg vs 1.0");
        out.push(Check::new("mean q".into(), mean, 1.0, text));
        for (k, j) in r.iter().enumerate() {
            out.push(q_check(
                j,
                at(paper.values(true), k).unwrap_or(0.0).max(2.0),
            ));
            if let Some(p) = at(paper.values(false), k) {
                let text = format!("{} tau {:.3} N m vs paper {p}", j.joint, j.tau_nm);
                out.push(Check::new(format!("{} tau", j.joint), j.tau_nm, p, text));
            }
        }
    } else {
        for (k, j) in r.iter().enumerate() {
            let b = match (at(paper.values(true), k), at(authors.values(true), k)) {
                (Some(p), Some(a)) => p.max(a),
                (Some(v), None) | (None, Some(v)) => v,
                (None, None) => continue,
            };
            out.push(q_check(j, b));
        }
    }
    out
}

/// The bounds for a run with the registration as given, IMU only: every joint's q and tau
/// at most the authors' filter's where `refs` lists them.
pub fn given_bounds(model: &str, trial: u32, r: &[JointRmsd], refs: &References) -> Vec<Check> {
    let authors = refs.authors(model, trial).unwrap_or_default();
    let mut out = Vec::new();
    for (q, values) in [(true, authors.values(true)), (false, authors.values(false))] {
        for (j, &b) in r.iter().zip(values.unwrap_or_default()) {
            let (what, value, unit) = if q {
                ("q", j.q_deg, "deg")
            } else {
                ("tau", j.tau_nm, "N m")
            };
            let text = format!(
                "{} {what} {value:.3} {unit} vs authors' filter {b}",
                j.joint
            );
            out.push(Check::new(format!("{} {what}", j.joint), value, b, text));
        }
    }
    out
}

/// The scoring windows of an evaluated run, named as in `evaluate`'s JSON.
pub const WINDOWS: [&str; 2] = ["whole", "after_1s"];

/// The bounds of an evaluated run, per scoring window (`whole`, `after_1s`): the IMU-only
/// runs' ([`calibrated_bounds`] or [`given_bounds`]); none for the other measurement sets, a
/// failed run or one without ground truth.
pub fn entry_checks(e: &Entry, refs: &References) -> Vec<(&'static str, Check)> {
    if e.measurements != MeasurementSet::Imu {
        return Vec::new();
    }
    let bounds = if e.calibrated {
        calibrated_bounds
    } else {
        given_bounds
    };
    let mut out = Vec::new();
    for (window, r) in WINDOWS.into_iter().zip([&e.rmsd.whole, &e.rmsd.after_1s]) {
        for c in r.iter().flat_map(|r| bounds(&e.model, e.trial, r, refs)) {
            out.push((window, c));
        }
    }
    out
}

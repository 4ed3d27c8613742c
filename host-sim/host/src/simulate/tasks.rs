//! Daily tasks of the seated person's arm (`dynamocap model human-arm`, [`crate::human`]):
//! reaching, drinking from a cup, combing the hair and a shoulder range-of-motion test, as
//! joint-space trajectories: minimum-jerk moves (`10 s^3 - 15 s^4 + 6 s^5`, at rest at both
//! ends) between key poses given by the model's joint names, with holds between them. A
//! task starts and ends at its start pose, at rest, and repeats to fill the trial. Each move
//! stays between its two poses, so a task whose key poses are within the joint limits stays
//! within them.
//!
//! The shoulder's sequence (flexion, abduction, internal rotation) is singular at abduction
//! +-90 deg. The range-of-motion test abducts the straight arm to 88 deg, 2 deg from it;
//! reaching, drinking and combing keep abduction at or below 60 deg (30 deg away).

use dynamocap_codegen::LoadedModel;

use super::error::SimError;
use super::options::Motion;

/// A joint's value in a key pose, deg.
type Angle = (&'static str, f64);

/// One step of a task: move in `move_s` to the task's start pose changed by `pose`, then
/// hold it `hold_s`.
struct Step {
    move_s: f64,
    pose: &'static [Angle],
    hold_s: f64,
}

const fn step(move_s: f64, pose: &'static [Angle], hold_s: f64) -> Step {
    Step {
        move_s,
        pose,
        hold_s,
    }
}

/// The hand resting on the thigh, palm down.
const REST: &[Angle] = &[
    ("shoulder_flexion", 10.0),
    ("shoulder_abduction", 10.0),
    ("shoulder_rotation", 15.0),
    ("elbow_flexion", 80.0),
    ("forearm_pronation", 60.0),
];

/// Reaching forward to three targets: ahead at shoulder height, across the body at table
/// height, up and out to the side.
const REACH: &[Step] = &[
    step(
        1.2,
        &[
            ("trunk_flexion", 10.0),
            ("shoulder_flexion", 80.0),
            ("shoulder_abduction", 5.0),
            ("shoulder_rotation", 0.0),
            ("elbow_flexion", 20.0),
            ("forearm_pronation", 50.0),
            ("wrist_flexion", -10.0),
        ],
        0.5,
    ),
    step(1.2, &[], 0.5),
    step(
        1.2,
        &[
            ("trunk_flexion", 15.0),
            ("trunk_rotation", 15.0),
            ("shoulder_flexion", 50.0),
            ("shoulder_abduction", -30.0),
            ("shoulder_rotation", 20.0),
            ("elbow_flexion", 40.0),
            ("forearm_pronation", 70.0),
            ("wrist_deviation", 10.0),
        ],
        0.5,
    ),
    step(1.2, &[], 0.5),
    step(
        1.2,
        &[
            ("trunk_lateral_bending", -5.0),
            ("shoulder_flexion", 115.0),
            ("shoulder_abduction", 35.0),
            ("shoulder_rotation", -10.0),
            ("elbow_flexion", 15.0),
            ("forearm_pronation", 30.0),
            ("wrist_flexion", -20.0),
        ],
        0.5,
    ),
    step(1.2, &[], 1.0),
];

/// The cup grasped on the table in front.
const CUP_ON_TABLE: &[Angle] = &[
    ("trunk_flexion", 10.0),
    ("shoulder_flexion", 40.0),
    ("shoulder_abduction", 10.0),
    ("shoulder_rotation", 0.0),
    ("elbow_flexion", 70.0),
    ("forearm_pronation", 0.0),
    ("wrist_flexion", -15.0),
    ("wrist_deviation", 5.0),
];

/// The cup at the mouth.
const CUP_AT_MOUTH: &[Angle] = &[
    ("trunk_flexion", 5.0),
    ("shoulder_flexion", 55.0),
    ("shoulder_abduction", 10.0),
    ("shoulder_rotation", 55.0),
    ("elbow_flexion", 140.0),
    ("forearm_pronation", 10.0),
    ("wrist_flexion", -20.0),
];

/// Drinking from a cup: grasp it on the table, bring it to the mouth, tilt it and sip, put
/// it back.
const DRINK: &[Step] = &[
    step(1.2, CUP_ON_TABLE, 0.6),
    step(1.3, CUP_AT_MOUTH, 0.3),
    step(
        0.8,
        &[
            ("trunk_flexion", -5.0),
            ("shoulder_flexion", 60.0),
            ("shoulder_abduction", 10.0),
            ("shoulder_rotation", 50.0),
            ("elbow_flexion", 135.0),
            ("forearm_pronation", -20.0),
            ("wrist_flexion", -25.0),
        ],
        1.0,
    ),
    step(0.8, CUP_AT_MOUTH, 0.2),
    step(1.3, CUP_ON_TABLE, 0.5),
    step(1.2, &[], 1.0),
];

/// The comb at the front of the head.
const COMB_FRONT: &[Angle] = &[
    ("shoulder_flexion", 140.0),
    ("shoulder_abduction", 35.0),
    ("shoulder_rotation", 30.0),
    ("elbow_flexion", 135.0),
    ("forearm_pronation", 20.0),
    ("wrist_flexion", 10.0),
];

/// The comb at the back of the head.
const COMB_BACK: &[Angle] = &[
    ("trunk_lateral_bending", -5.0),
    ("shoulder_flexion", 110.0),
    ("shoulder_abduction", 60.0),
    ("shoulder_rotation", 0.0),
    ("elbow_flexion", 140.0),
    ("forearm_pronation", 10.0),
    ("wrist_flexion", -20.0),
];

/// Combing the hair: the hand to the head, two strokes front to back, back to rest.
const COMB: &[Step] = &[
    step(1.5, COMB_FRONT, 0.3),
    step(0.9, COMB_BACK, 0.1),
    step(0.9, COMB_FRONT, 0.1),
    step(0.9, COMB_BACK, 0.1),
    step(0.9, COMB_FRONT, 0.1),
    step(1.5, &[], 1.0),
];

/// The straight arm hanging at the side (the range-of-motion test's start).
const HANGING: &[Angle] = &[("elbow_flexion", 5.0)];

/// A shoulder range-of-motion test from the hanging arm: flexion, extension, abduction to
/// the horizontal (88 deg: 2 deg from the sequence's singular configuration), external and
/// internal rotation with the elbow at 90 deg, horizontal abduction and adduction with the
/// arm forward.
const ROM: &[Step] = &[
    step(2.5, &[("shoulder_flexion", 170.0)], 0.5),
    step(2.5, &[], 0.5),
    step(1.5, &[("shoulder_flexion", -50.0)], 0.5),
    step(1.5, &[], 0.5),
    step(2.0, &[("shoulder_abduction", 88.0)], 0.5),
    step(2.0, &[], 0.5),
    step(
        1.5,
        &[("elbow_flexion", 90.0), ("shoulder_rotation", -80.0)],
        0.3,
    ),
    step(
        2.0,
        &[("elbow_flexion", 90.0), ("shoulder_rotation", 65.0)],
        0.3,
    ),
    step(1.5, &[], 0.5),
    step(1.5, &[("shoulder_flexion", 90.0)], 0.3),
    step(
        1.2,
        &[("shoulder_flexion", 90.0), ("shoulder_abduction", 40.0)],
        0.3,
    ),
    step(
        1.5,
        &[("shoulder_flexion", 90.0), ("shoulder_abduction", -40.0)],
        0.3,
    ),
    step(1.8, &[], 1.0),
];

/// The start pose and the steps of a task motion; `None` for the other motions.
fn task(motion: Motion) -> Option<(&'static [Angle], &'static [Step])> {
    match motion {
        Motion::Reach => Some((REST, REACH)),
        Motion::Drink => Some((REST, DRINK)),
        Motion::Comb => Some((REST, COMB)),
        Motion::Rom => Some((HANGING, ROM)),
        Motion::Sines | Motion::Track | Motion::Release | Motion::Walk => None,
    }
}

/// A task on a model: the key poses in the model's joint order, rad, and per step its move
/// and hold durations.
pub(crate) struct Plan {
    /// The start pose, then the pose each step moves to.
    poses: Vec<Vec<f64>>,
    /// (move, hold) per step, s.
    steps: Vec<(f64, f64)>,
}

/// The joints a task names (every one of the human-arm model's).
const TASK_JOINTS: [&str; 10] = crate::human::JOINTS;

/// The plan of the task `motion` on `model`: refused when the model lacks a joint of
/// `dynamocap model human-arm`, or a key pose leaves a joint's limits (the model's other
/// joints are held at 0, which must be within their limits).
pub(crate) fn plan(model: &LoadedModel, motion: Motion) -> Result<Plan, SimError> {
    let (start, steps) = task(motion).ok_or_else(|| SimError::InvalidOption {
        name: "motion",
        detail: format!("{motion} is not a task motion"),
    })?;
    let names = model.joint_names();
    let missing: Vec<&str> = TASK_JOINTS
        .iter()
        .copied()
        .filter(|j| !names.iter().any(|n| n == j))
        .collect();
    if !missing.is_empty() {
        return Err(SimError::InvalidOption {
            name: "motion",
            detail: format!(
                "{motion} moves the joints of `dynamocap model human-arm`; model \"{}\" has no \
                 {}",
                model.name,
                missing.join(", ")
            ),
        });
    }
    let pose = |changes: &[Angle]| -> Result<Vec<f64>, SimError> {
        let mut q = vec![0.0; names.len()];
        for (name, deg) in start.iter().chain(changes) {
            let i = names.iter().position(|n| n == name).expect("checked above");
            q[i] = deg.to_radians();
        }
        for (i, j) in model.joint_info.iter().enumerate() {
            if let Some((lo, hi)) = j.limits {
                if q[i] < lo || q[i] > hi {
                    return Err(SimError::InvalidOption {
                        name: "motion",
                        detail: format!(
                            "{motion}: a key pose puts joint \"{}\" at {:.1} deg, outside its \
                             limits [{:.1}, {:.1}] deg",
                            j.name,
                            q[i].to_degrees(),
                            lo.to_degrees(),
                            hi.to_degrees()
                        ),
                    });
                }
            }
        }
        Ok(q)
    };
    let mut poses = vec![pose(&[])?];
    for s in steps {
        poses.push(pose(s.pose)?);
    }
    Ok(Plan {
        poses,
        steps: steps.iter().map(|s| (s.move_s, s.hold_s)).collect(),
    })
}

impl Plan {
    /// One pass of the task, s.
    pub(crate) fn cycle(&self) -> f64 {
        self.steps.iter().map(|(m, h)| m + h).sum()
    }

    /// Position, velocity and acceleration of every joint at `t` (the task repeating).
    pub(crate) fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let mut tc = t.rem_euclid(self.cycle());
        for (k, &(move_s, hold_s)) in self.steps.iter().enumerate() {
            let (from, to) = (&self.poses[k], &self.poses[k + 1]);
            if tc < move_s {
                // minimum jerk: s = tc / T, q = from + (to - from) (10 s^3 - 15 s^4 + 6 s^5)
                let s = tc / move_s;
                let p = s * s * s * (10.0 + s * (-15.0 + 6.0 * s));
                let v = 30.0 * s * s * (1.0 - s) * (1.0 - s) / move_s;
                let a = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (move_s * move_s);
                for i in 0..q.len() {
                    let d = to[i] - from[i];
                    q[i] = from[i] + d * p;
                    qd[i] = d * v;
                    qdd[i] = d * a;
                }
                return;
            }
            tc -= move_s;
            if tc < hold_s || k + 1 == self.steps.len() {
                q.copy_from_slice(to);
                qd.fill(0.0);
                qdd.fill(0.0);
                return;
            }
            tc -= hold_s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_jerk_derivatives_are_consistent_and_rest_at_key_poses() {
        let p = Plan {
            poses: vec![vec![0.0], vec![1.0], vec![0.0]],
            steps: vec![(1.0, 0.5), (2.0, 0.5)],
        };
        assert_eq!(p.cycle(), 4.0);
        let at = |t: f64| {
            let (mut q, mut qd, mut qdd) = ([0.0], [0.0], [0.0]);
            p.eval(t, &mut q, &mut qd, &mut qdd);
            (q[0], qd[0], qdd[0])
        };
        let h = 1e-6;
        for t in [0.1, 0.37, 0.5, 0.9, 1.7, 2.6, 3.3] {
            let ((q0, v0, a0), (q1, v1, _)) = (at(t), at(t + h));
            assert!(((q1 - q0) / h - v0).abs() < 1e-4, "qd at {t}");
            assert!(((v1 - v0) / h - a0).abs() < 1e-3, "qdd at {t}");
        }
        assert_eq!(at(1.2), (1.0, 0.0, 0.0));
        assert!((at(0.5).0 - 0.5).abs() < 1e-12);
        assert_eq!(at(4.0 + 1.2), (1.0, 0.0, 0.0));
        assert_eq!(at(3.9), (0.0, 0.0, 0.0));
    }
}

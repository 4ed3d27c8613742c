//! Ground truth of a trial's joints as plots and comparisons draw it: per joint the angle and
//! torque columns it has, on the trial's time stamps.

use super::Trial;

/// Ground truth to draw next to the estimates.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Truth {
    /// Sample times, s.
    pub t: Vec<f64>,
    /// Per-joint truth, matched to the estimates by name.
    pub joints: Vec<TruthJoint>,
}

/// Ground truth of one joint; either series may be absent.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TruthJoint {
    /// Joint name (as in [`super::EstimatesTable::joint_names`]).
    pub name: String,
    /// Angle, rad (`t.len()` values).
    pub q: Option<Vec<f64>>,
    /// Torque, N m (`t.len()` values).
    pub tau: Option<Vec<f64>>,
}

impl Truth {
    /// The `<joint>.q` and `<joint>.tau` columns of every joint of `trial` that has either.
    pub fn from_trial(trial: &Trial) -> Self {
        let joints = trial
            .joint_names()
            .into_iter()
            .map(|name| TruthJoint {
                q: trial.column(&format!("{name}.q")).map(<[f64]>::to_vec),
                tau: trial.column(&format!("{name}.tau")).map(<[f64]>::to_vec),
                name,
            })
            .collect();
        Truth {
            t: trial.t().to_vec(),
            joints,
        }
    }

    /// The truth of joint `name`.
    pub fn joint(&self, name: &str) -> Option<&TruthJoint> {
        self.joints.iter().find(|j| j.name == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_from_trial() {
        let tr = Trial::from_columns(
            vec![0.0, 0.1],
            vec![
                ("a.q".into(), vec![1.0, 2.0]),
                ("a.qd".into(), vec![0.0, 0.0]),
                ("b.tau".into(), vec![3.0, 4.0]),
            ],
        )
        .unwrap();
        let t = Truth::from_trial(&tr);
        assert_eq!(t.t, vec![0.0, 0.1]);
        assert_eq!(t.joint("a").unwrap().q, Some(vec![1.0, 2.0]));
        assert_eq!(t.joint("a").unwrap().tau, None);
        assert_eq!(t.joint("b").unwrap().tau, Some(vec![3.0, 4.0]));
    }
}

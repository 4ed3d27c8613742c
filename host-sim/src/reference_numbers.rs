//! Published and measured reference numbers for the trials of `../shared/data`, shown by
//! `dynamocap evaluate` beside the project's results. Data only.
//!
//! - [`PAPER_IMU_ONLY`]: the paper's IMU-only RMSD per joint (Osman et al., as listed in
//!   `../shared/data/README.md`).
//! - [`AUTHORS_FILTER`]: the authors' filter (their MATLAB code, ported), measured by the team
//!   on the same trials; KUKA with the registration of model.toml as given.
//!
//! Joint order is the model's tool order (joint_1..joint_6, j1..j3); q in degrees, tau in N m.

/// Reference RMSD per joint for one trial; `None` where no number is known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrialNumbers {
    /// Model directory name (`kuka_iiwa7`, `pendulum3`).
    pub model: &'static str,
    /// Trial number N of `trial_N.csv`.
    pub trial: u32,
    /// Joint angle RMSD per joint, degrees.
    pub q_deg: Option<&'static [f64]>,
    /// Torque RMSD per joint, N m.
    pub tau_nm: Option<&'static [f64]>,
}

/// The paper's IMU-only results.
pub const PAPER_IMU_ONLY: &[TrialNumbers] = &[
    TrialNumbers {
        model: "kuka_iiwa7",
        trial: 1,
        q_deg: Some(&[2.72, 1.86, 3.01, 2.06, 1.52, 1.73]),
        tau_nm: Some(&[0.66, 2.33, 0.82, 0.45, 0.08, 0.23]),
    },
    TrialNumbers {
        model: "kuka_iiwa7",
        trial: 3,
        q_deg: Some(&[1.23, 0.87, 2.12, 1.24, 0.86, 1.77]),
        tau_nm: Some(&[0.46, 1.65, 0.33, 0.36, 0.07, 0.22]),
    },
    TrialNumbers {
        model: "pendulum3",
        trial: 1,
        q_deg: Some(&[1.27, 0.91, 3.49]),
        tau_nm: Some(&[1.05, 0.39, 0.07]),
    },
    TrialNumbers {
        model: "pendulum3",
        trial: 3,
        q_deg: Some(&[1.34, 0.76, 1.64]),
        tau_nm: Some(&[1.23, 0.63, 0.14]),
    },
    TrialNumbers {
        model: "pendulum3",
        trial: 5,
        q_deg: Some(&[1.05, 1.24, 2.67]),
        tau_nm: Some(&[1.85, 1.02, 0.26]),
    },
];

/// The authors' filter, ported and run by the team (IMU only, registration as given).
pub const AUTHORS_FILTER: &[TrialNumbers] = &[
    TrialNumbers {
        model: "kuka_iiwa7",
        trial: 1,
        q_deg: Some(&[7.41, 3.23, 11.38, 7.69, 15.42, 1.91]),
        tau_nm: Some(&[1.09, 2.25, 1.29, 1.73, 0.07, 0.27]),
    },
    TrialNumbers {
        model: "kuka_iiwa7",
        trial: 3,
        q_deg: Some(&[4.97, 3.73, 16.40, 7.89, 20.11, 2.04]),
        tau_nm: None,
    },
    TrialNumbers {
        model: "pendulum3",
        trial: 1,
        q_deg: Some(&[1.07, 0.88, 2.95]),
        tau_nm: Some(&[0.74, 0.38, 0.06]),
    },
    TrialNumbers {
        model: "pendulum3",
        trial: 3,
        q_deg: Some(&[0.97, 1.13, 1.97]),
        tau_nm: None,
    },
    TrialNumbers {
        model: "pendulum3",
        trial: 5,
        q_deg: Some(&[0.98, 1.12, 1.98]),
        tau_nm: None,
    },
];

/// The entry of `table` for `model`/`trial`, if any.
pub fn lookup(
    table: &'static [TrialNumbers],
    model: &str,
    trial: u32,
) -> Option<&'static TrialNumbers> {
    table.iter().find(|e| e.model == model && e.trial == trial)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_match_the_models() {
        for e in PAPER_IMU_ONLY.iter().chain(AUTHORS_FILTER) {
            let n = if e.model == "kuka_iiwa7" { 6 } else { 3 };
            for v in [e.q_deg, e.tau_nm].into_iter().flatten() {
                assert_eq!(v.len(), n, "{} trial {}", e.model, e.trial);
            }
        }
        assert!(lookup(PAPER_IMU_ONLY, "kuka_iiwa7", 2).is_none());
        assert_eq!(
            lookup(AUTHORS_FILTER, "pendulum3", 3)
                .unwrap()
                .q_deg
                .unwrap()[2],
            1.97
        );
    }
}

//! Published and measured reference numbers for the trials of `../shared/data`, shown by
//! `dynamocap evaluate` beside the project's results. Data only.
//!
//! - [`PAPER_IMU_ONLY`]: the paper's IMU-only RMSD per joint (Osman et al., as listed in
//!   `../shared/data/README.md`).
//! - [`AUTHORS_FILTER`]: the authors' filter (their MATLAB code, ported), measured by the team
//!   on the same trials; KUKA with the registration of model.toml as given.
//!
//! Joint order is the model's tool order (joint_1..joint_6, j1..j3); q in degrees, tau in N m.
//!
//! A data folder's README.md may list the paper's numbers for more trials (the held-back
//! ones): [`References::for_data`] reads its table ([`paper_table_from_readme`]) and
//! prefers it to the built-in [`PAPER_IMU_ONLY`].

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

/// The KUKA model directory.
const KUKA: &str = "kuka_iiwa7";
/// The pendulum model directory.
const PENDULUM: &str = "pendulum3";

/// Angle and torque numbers of one trial (the tables' rows, one a line).
const fn both(
    model: &'static str,
    trial: u32,
    q: &'static [f64],
    tau: &'static [f64],
) -> TrialNumbers {
    TrialNumbers {
        model,
        trial,
        q_deg: Some(q),
        tau_nm: Some(tau),
    }
}

/// Angle numbers only (no torque number known).
const fn angles(model: &'static str, trial: u32, q: &'static [f64]) -> TrialNumbers {
    TrialNumbers {
        model,
        trial,
        q_deg: Some(q),
        tau_nm: None,
    }
}

/// The paper's IMU-only results.
#[rustfmt::skip] // one trial a line, as a table
pub const PAPER_IMU_ONLY: &[TrialNumbers] = &[
    both(KUKA, 1, &[2.72, 1.86, 3.01, 2.06, 1.52, 1.73], &[0.66, 2.33, 0.82, 0.45, 0.08, 0.23]),
    both(KUKA, 3, &[1.23, 0.87, 2.12, 1.24, 0.86, 1.77], &[0.46, 1.65, 0.33, 0.36, 0.07, 0.22]),
    both(PENDULUM, 1, &[1.27, 0.91, 3.49], &[1.05, 0.39, 0.07]),
    both(PENDULUM, 3, &[1.34, 0.76, 1.64], &[1.23, 0.63, 0.14]),
    both(PENDULUM, 5, &[1.05, 1.24, 2.67], &[1.85, 1.02, 0.26]),
];

/// The authors' filter, ported and run by the team (IMU only, registration as given).
#[rustfmt::skip] // one trial a line, as a table
pub const AUTHORS_FILTER: &[TrialNumbers] = &[
    both(KUKA, 1, &[7.41, 3.23, 11.38, 7.69, 15.42, 1.91], &[1.09, 2.25, 1.29, 1.73, 0.07, 0.27]),
    angles(KUKA, 3, &[4.97, 3.73, 16.40, 7.89, 20.11, 2.04]),
    both(PENDULUM, 1, &[1.07, 0.88, 2.95], &[0.74, 0.38, 0.06]),
    angles(PENDULUM, 3, &[0.97, 1.13, 1.97]),
    angles(PENDULUM, 5, &[0.98, 1.12, 1.98]),
];

/// The entry of `table` for `model`/`trial`, if any.
pub fn lookup(
    table: &'static [TrialNumbers],
    model: &str,
    trial: u32,
) -> Option<&'static TrialNumbers> {
    table.iter().find(|e| e.model == model && e.trial == trial)
}

/// Reference RMSD per joint of one trial, owned (read from a README or copied from a
/// built-in table).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Numbers {
    /// Joint angle RMSD per joint, degrees.
    pub q_deg: Option<Vec<f64>>,
    /// Torque RMSD per joint, N m.
    pub tau_nm: Option<Vec<f64>>,
}

impl Numbers {
    /// The angles (`angles`) or else the torques per joint, where known.
    pub fn values(&self, angles: bool) -> Option<&[f64]> {
        if angles { &self.q_deg } else { &self.tau_nm }.as_deref()
    }
}

impl From<&TrialNumbers> for Numbers {
    fn from(t: &TrialNumbers) -> Self {
        Numbers {
            q_deg: t.q_deg.map(|v| v.to_vec()),
            tau_nm: t.tau_nm.map(|v| v.to_vec()),
        }
    }
}

/// One row of a README's table of the paper's results.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadmeRow {
    /// The row's system word, lower case (`kuka`, `pendulum`): it names every model
    /// directory whose name starts with it.
    pub system: String,
    /// Trial number N of `trial_N.csv`.
    pub trial: u32,
    /// The row's numbers.
    pub numbers: Numbers,
}

/// The table of the paper's IMU-only results in a data README (`../shared/data/README.md`):
/// the first Markdown table after a line that mentions "paper's IMU-only results", one row
/// per trial, `| <system> <N> [anything] | q per joint (deg) | tau per joint (N m) |` with
/// the numbers separated by spaces. No such line: no rows. A row of the table that does not
/// read is an error naming its line (a table that is there but unreadable must not be
/// silently replaced by the built-in numbers).
pub fn paper_table_from_readme(text: &str) -> Result<Vec<ReadmeRow>, String> {
    let mut lines = text.lines().enumerate();
    if !lines
        .by_ref()
        .any(|(_, l)| l.contains("paper's IMU-only results"))
    {
        return Ok(Vec::new());
    }
    let mut rows = Vec::new();
    let mut in_table = false;
    for (i, line) in lines {
        let l = line.trim();
        if !l.starts_with('|') {
            if in_table {
                break;
            }
            continue;
        }
        in_table = true;
        let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
        // the header and the separator row
        if cells
            .iter()
            .all(|c| c.chars().all(|ch| ch == '-' || ch == ':'))
            || cells
                .first()
                .is_some_and(|c| c.eq_ignore_ascii_case("trial"))
        {
            continue;
        }
        let bad = |what: &str| format!("line {}: {what}: {l}", i + 1);
        if cells.len() < 3 {
            return Err(bad("expected 3 cells (trial, q, tau)"));
        }
        let mut words = cells[0].split_whitespace();
        let system = words.next().unwrap_or_default().to_ascii_lowercase();
        let trial: u32 = words
            .next()
            .and_then(|w| w.parse().ok())
            .ok_or_else(|| bad("the first cell must be \"<system> <trial number>\""))?;
        let numbers = |c: &str| -> Result<Option<Vec<f64>>, String> {
            if c.is_empty() {
                return Ok(None);
            }
            c.split_whitespace()
                .map(|w| w.parse::<f64>().ok().filter(|v| v.is_finite() && *v >= 0.0))
                .collect::<Option<Vec<f64>>>()
                .map(Some)
                .ok_or_else(|| bad("a number that does not read"))
        };
        rows.push(ReadmeRow {
            system,
            trial,
            numbers: Numbers {
                q_deg: numbers(cells[1])?,
                tau_nm: numbers(cells[2])?,
            },
        });
    }
    Ok(rows)
}

/// The reference numbers `dynamocap evaluate` and the accuracy tests compare against: the
/// paper's (from the data folder's README where it lists the trial, else built in) and the
/// authors' filter's (built in). `References::default()`: the built-in numbers only.
#[derive(Clone, Debug, Default)]
pub struct References {
    readme: Vec<ReadmeRow>,
}

/// Largest data folder README.md read for the paper's numbers: 16 MiB.
pub const README_LIMIT: u64 = 16 << 20;

impl References {
    /// The numbers for the data folder `data`: its README.md's table of the paper's results,
    /// if it has one, before the built-in numbers. A README whose table does not read is an
    /// error.
    pub fn for_data(data: &std::path::Path) -> Result<Self, String> {
        let path = data.join("README.md");
        let readme = if path.exists() {
            let text = dynamocap_codegen::files::read_text_capped(&path, README_LIMIT, "README.md")
                .map_err(|e| format!("{}: {e}", path.display()))?;
            paper_table_from_readme(&text).map_err(|e| format!("{}: {e}", path.display()))?
        } else {
            Vec::new()
        };
        Ok(References { readme })
    }

    /// The paper's IMU-only numbers for trial `trial` of the model directory `model`.
    pub fn paper(&self, model: &str, trial: u32) -> Option<Numbers> {
        let m = model.to_ascii_lowercase();
        self.readme
            .iter()
            .find(|r| r.trial == trial && !r.system.is_empty() && m.starts_with(&r.system))
            .map(|r| r.numbers.clone())
            .or_else(|| lookup(PAPER_IMU_ONLY, model, trial).map(Numbers::from))
    }

    /// The authors' filter's numbers (registration as given) for the trial.
    pub fn authors(&self, model: &str, trial: u32) -> Option<Numbers> {
        lookup(AUTHORS_FILTER, model, trial).map(Numbers::from)
    }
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

    #[test]
    fn the_readme_table_is_read_and_preferred() {
        let text = "intro\n\nThe paper's IMU-only results on the same trials (RMSD):\n\n\
            | trial | q RMSD per joint (deg) | tau RMSD per joint (N m) |\n\
            |---|---|---|\n\
            | kuka 1 (paper T2) | 2.72 1.86 3.01 2.06 1.52 1.73 | 0.66 2.33 0.82 0.45 0.08 0.23 |\n\
            | kuka 2 (paper T3) | 1 2 3 4 5 6 | |\n\
            | pendulum 4 | 1.5 0.5 2.5 | 1 0.5 0.1 |\n\nafter\n| not | the | table |\n";
        let rows = paper_table_from_readme(text).unwrap();
        assert_eq!(rows.len(), 3);
        assert_eq!(rows[1].system, "kuka");
        assert_eq!(rows[1].trial, 2);
        assert_eq!(rows[1].numbers.tau_nm, None);
        let refs = References { readme: rows };
        let k2 = refs.paper("kuka_iiwa7", 2).unwrap();
        assert_eq!(k2.q_deg.unwrap(), vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(refs.paper("pendulum3", 4).unwrap().q_deg.unwrap()[2], 2.5);
        // not in the README: the built-in numbers; in neither: none
        assert_eq!(refs.paper("kuka_iiwa7", 3).unwrap().q_deg.unwrap()[1], 0.87);
        assert!(refs.paper("kuka_iiwa7", 7).is_none());
        assert!(refs.authors("kuka_iiwa7", 2).is_none());
        // no table: nothing; an unreadable row: an error naming its line
        assert!(paper_table_from_readme("no numbers here")
            .unwrap()
            .is_empty());
        for (text, line, what) in [
            (
                "The paper's IMU-only results:\n| trial | q | tau |\n|---|---|---|\n| kuka x | 1 | 2 |\n",
                "line 4",
                "trial number",
            ),
            (
                "The paper's IMU-only results:\n| trial | q | tau |\n| kuka 1 | 1 two | 2 |\n",
                "line 3",
                "does not read",
            ),
        ] {
            let err = paper_table_from_readme(text).unwrap_err();
            assert!(err.contains(line) && err.contains(what), "{err}");
        }
    }

    #[test]
    fn the_shared_readme_agrees_with_the_built_in_numbers() {
        let Some(shared) = crate::testing::shared_dir() else {
            return;
        };
        let refs = References::for_data(&shared.join("data")).expect("README reads");
        assert_eq!(refs.readme.len(), PAPER_IMU_ONLY.len(), "{:?}", refs.readme);
        for e in PAPER_IMU_ONLY {
            assert_eq!(
                refs.paper(e.model, e.trial),
                Some(Numbers::from(e)),
                "{} {}",
                e.model,
                e.trial
            );
        }
    }
}

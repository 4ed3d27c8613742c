//! `dynamocap demo`'s workflow: a trial of a built-in model simulated, estimated and
//! written (the trial and the estimates; the binary adds its plot).

use std::path::{Path, PathBuf};

use super::run::write_estimates;
use super::simulate::sim_error;
use crate::config::RunConfig;
use crate::error::{Error, Result};
use crate::io::staged::Staged;
use crate::io::{EstimatesTable, Trial};
use crate::observer::Observer;
use crate::pipeline::{RunOptions, RunOutput};
use crate::score::{estimates_table, run_with_progress, RmsdSet};
use crate::simulate::{simulate_full, Motion, SimOptions};
use dynamocap_codegen::{load_from_text, LoadOptions, LoadedModel};

/// The built-in models (the repository's `models/`, embedded at build time).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BuiltinModel {
    /// A 6-DoF arm, one IMU per link; tracked sums of sines.
    Arm6,
    /// A 3-link pendulum; held, then released to swing freely.
    Pendulum3,
    /// A seated person's trunk and right arm (`dynamocap model human-arm --height 1.75
    /// --mass 75`, committed as `models/human_arm`); reaching for a cup and drinking.
    HumanArm,
}

impl BuiltinModel {
    /// Every built-in model.
    pub const ALL: [BuiltinModel; 3] = [
        BuiltinModel::Arm6,
        BuiltinModel::Pendulum3,
        BuiltinModel::HumanArm,
    ];

    /// Directory name in `models/`.
    pub fn name(self) -> &'static str {
        match self {
            BuiltinModel::Arm6 => "arm6",
            BuiltinModel::Pendulum3 => "pendulum3",
            BuiltinModel::HumanArm => "human_arm",
        }
    }

    /// `(model.toml, model.urdf)` text.
    pub fn texts(self) -> (&'static str, &'static str) {
        match self {
            BuiltinModel::Arm6 => (
                include_str!("../../../../models/arm6/model.toml"),
                include_str!("../../../../models/arm6/model.urdf"),
            ),
            BuiltinModel::Pendulum3 => (
                include_str!("../../../../models/pendulum3/model.toml"),
                include_str!("../../../../models/pendulum3/model.urdf"),
            ),
            BuiltinModel::HumanArm => (
                include_str!("../../../../models/human_arm/model.toml"),
                include_str!("../../../../models/human_arm/model.urdf"),
            ),
        }
    }

    /// The model's filter configuration, `models/<name>/filter.toml` (embedded): what the
    /// demo runs and what `dynamocap run --model-dir models/<name>` takes without `--config`.
    pub fn filter_toml(self) -> &'static str {
        match self {
            BuiltinModel::Arm6 => include_str!("../../../../models/arm6/filter.toml"),
            BuiltinModel::Pendulum3 => include_str!("../../../../models/pendulum3/filter.toml"),
            // the generator's filter.toml (host-sim/configs/human_arm.toml)
            BuiltinModel::HumanArm => include_str!("../../../../models/human_arm/filter.toml"),
        }
    }

    /// The parsed [`Self::filter_toml`] (a failure is a bug: it is tested).
    pub fn config(self) -> Result<RunConfig> {
        RunConfig::parse(self.filter_toml()).map_err(|e| {
            Error::internal(format!(
                "models/{}/filter.toml (built in): {e}",
                self.name()
            ))
        })
    }

    /// The loaded model.
    pub fn load(self) -> Result<LoadedModel> {
        let (toml, urdf) = self.texts();
        let dir = PathBuf::from(format!("<built-in>/models/{}", self.name()));
        load_from_text(&dir, toml, urdf, LoadOptions::default())
            .map_err(|e| Error::internal(format!("built-in model: {e}")))
    }

    /// The motion the demo simulates for this model.
    pub fn motion(self) -> Motion {
        match self {
            BuiltinModel::Arm6 => Motion::Track,
            BuiltinModel::Pendulum3 => Motion::Release,
            // grasp the cup on the table (a reach), to the mouth, sip, put it back
            BuiltinModel::HumanArm => Motion::Drink,
        }
    }
}

/// A demo to run: the model and the simulation.
pub struct Demo {
    /// Which built-in model.
    pub builtin: BuiltinModel,
    /// The model.
    pub model: LoadedModel,
    /// The simulation (100 Hz, the model's motion).
    pub sim: SimOptions,
}

/// What a demo produced; its files are staged, not yet in place.
pub struct DemoRun {
    /// The simulated trial.
    pub trial: Trial,
    /// The filter's output.
    pub out: RunOutput,
    /// The estimates table.
    pub table: EstimatesTable,
    /// RMSD against the simulated truth.
    pub rmsd: RmsdSet,
    /// The trial and estimates CSVs, staged (the caller may add files, then commits).
    pub staged: Staged,
    /// Where the trial goes.
    pub trial_path: PathBuf,
    /// Where the estimates go.
    pub estimates_path: PathBuf,
}

impl Demo {
    /// The demo of `builtin`: `duration` s simulated with `seed`.
    pub fn new(builtin: BuiltinModel, duration: f64, seed: u64) -> Result<Self> {
        Ok(Demo {
            builtin,
            model: builtin.load()?,
            sim: SimOptions {
                motion: builtin.motion(),
                duration,
                rate: 100.0,
                seed,
                ..SimOptions::default()
            },
        })
    }

    /// Simulates, estimates (progress as the task `demo`) and stages `out_dir/trial.csv`
    /// and `out_dir/estimates.csv` (the directory is created if needed).
    pub fn run(&self, out_dir: &Path, observer: &mut dyn Observer) -> Result<DemoRun> {
        let model = &self.model;
        let trial = simulate_full(model, &self.sim).map_err(sim_error)?.trial;
        std::fs::create_dir_all(out_dir)
            .map_err(|e| Error::bad(format!("{}: {e}", out_dir.display())))?;
        let cfg = self.builtin.config()?;
        let opts = RunOptions::default();
        let out = run_with_progress(model, &trial, &cfg, &opts, "demo", observer)?;
        let table = estimates_table(model, &trial, &cfg, &out);
        let (trial_path, estimates_path) =
            (out_dir.join("trial.csv"), out_dir.join("estimates.csv"));
        let mut staged = Staged::new();
        staged.write_file(&trial_path, |tmp| {
            trial.write_csv(tmp).map_err(|e| e.message)
        })?;
        write_estimates(&mut staged, &table, Some(&estimates_path), None)?;
        let rmsd = RmsdSet::of(model, &trial, &out);
        Ok(DemoRun {
            trial,
            out,
            table,
            rmsd,
            staged,
            trial_path,
            estimates_path,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The built-in configurations parse and differ from the shipped file they start from
    /// only where their header says (the gyroscope-bias states of the simulated MEMS IMUs).
    #[test]
    fn builtin_configs_are_the_shipped_ones_with_gyro_bias() {
        for b in [BuiltinModel::Arm6, BuiltinModel::Pendulum3] {
            let cfg = b.config().unwrap();
            assert!(cfg.estimate.gyro_bias, "{}", b.name());
            let mut shipped = crate::shipped::parse_shipped(b.name()).unwrap();
            shipped.estimate.gyro_bias = true;
            let mut c = cfg.clone();
            c.noise.imu.clear();
            assert_eq!(c, shipped, "{}", b.name());
        }
    }

    /// The committed models/human_arm is what the generator writes today (model and
    /// filter.toml), so the demo runs the configuration `model human-arm` ships.
    #[test]
    fn builtin_human_arm_is_the_generated_one() {
        use crate::human::{human_arm_files, Person, Sex, Side};
        let p = Person {
            height: 1.75,
            mass: 75.0,
            sex: Sex::Male,
            side: Side::Right,
        };
        let files = human_arm_files(&p).unwrap();
        let (toml, urdf) = BuiltinModel::HumanArm.texts();
        assert_eq!(files.model_toml, toml);
        assert_eq!(files.urdf, urdf);
        assert_eq!(
            crate::workflow::human_arm::FILTER_TOML,
            BuiltinModel::HumanArm.filter_toml()
        );
        BuiltinModel::HumanArm.config().unwrap();
    }
}

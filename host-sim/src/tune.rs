//! Choosing filter noise without ground truth: cross-trial consistency of the calibrated
//! registration (`dynamocap tune`).
//!
//! An IMU's rotation on its link and the base's tilt are physical constants of a recording
//! session. `calibrate` estimates them from each trial's IMU columns alone, through the
//! filter: where the filter's noise settings make it absorb unmodelled motion into the state,
//! the estimates it leaves for these constants differ from trial to trial (each trial moves
//! differently), and where the settings are right, trials agree. The score of a setting is
//! the RMS, over every pair of trials and every IMU on a moving link (and the gravity
//! direction when it is estimated), of the angle between the two trials' estimates. It needs
//! two or more trials of one sensor mounting and reads no ground truth (the start pose may
//! come from each trial's first-sample joint angles, as `evaluate` does).
//!
//! Measured on the authors' recordings (BENCHMARKS.md section 2): its ranking follows the
//! ground-truth angle error (rank correlation 0.95 over a 27-setting KUKA grid, 0.44 over the
//! 300-setting pendulum grid, where the best five by the score all meet every bound), while
//! the innovation likelihood (scripts/noise-ml) rewards settings that chase unmodelled motion.
//! It separates bad settings from good ones, not the best of the good. It does not see a
//! velocity noise that is too large (the registration stays consistent while the angles
//! degrade): keep `process.qd` at its a-priori value (0: the dynamics carry the velocity) and
//! do not put it on the grid. Where the model is exact, too little process noise shows
//! clearly and too much only as lost precision.

use crate::calibrate::{calibrate, Calibration};
use crate::config::RunConfig;
use crate::io::Trial;
use crate::pipeline::RunError;
use dynamocap_codegen::LoadedModel;
use dynamocap_estimator::BodyRef;

/// One axis of a grid: a configuration key (`section.key`, e.g. `process.tau`, or a deeper
/// path such as `noise.imu.imu_1.gyro`) and the values to try, as TOML literals.
#[derive(Clone, Debug, PartialEq)]
pub struct GridAxis {
    /// Dotted key path into the configuration file.
    pub key: String,
    /// TOML values, e.g. `0.3`, `true`, `"none"`.
    pub values: Vec<toml::Value>,
}

impl GridAxis {
    /// Parses `section.key=v1,v2,..`; an error names what is malformed.
    pub fn parse(s: &str) -> Result<Self, String> {
        let (key, vals) = s
            .split_once('=')
            .ok_or_else(|| format!("grid \"{s}\": expected section.key=v1,v2,.."))?;
        let key = key.trim();
        if !key.contains('.') || key.split('.').any(|p| p.trim().is_empty()) {
            return Err(format!(
                "grid \"{s}\": the key must be section.key (e.g. process.tau)"
            ));
        }
        if vals.trim().is_empty() {
            return Err(format!("grid \"{s}\": no values"));
        }
        let mut values = Vec::new();
        for v in vals.split(',') {
            let v = v.trim();
            let parsed: toml::Table = toml::from_str(&format!("v = {v}"))
                .map_err(|_| format!("grid \"{s}\": \"{v}\" is not a TOML value"))?;
            values.push(parsed["v"].clone());
        }
        Ok(GridAxis {
            key: key.to_string(),
            values,
        })
    }
}

/// `base` with `key` (a dotted path) set to `value`; an error names an unknown key or a value
/// the configuration rejects.
pub fn with_value(base: &RunConfig, key: &str, value: &toml::Value) -> Result<RunConfig, String> {
    let mut doc = toml::Value::try_from(base).map_err(|e| e.to_string())?;
    let parts: Vec<&str> = key.split('.').collect();
    let mut node = &mut doc;
    for p in &parts[..parts.len() - 1] {
        let table = node
            .as_table_mut()
            .ok_or_else(|| format!("{key}: \"{p}\" is not a table"))?;
        node = table
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    }
    node.as_table_mut()
        .ok_or_else(|| format!("{key}: not a table"))?
        .insert(parts[parts.len() - 1].to_string(), value.clone());
    let cfg: RunConfig = doc
        .try_into()
        .map_err(|e: toml::de::Error| format!("{key} = {value}: {}", e.message().trim()))?;
    cfg.validate()
        .map_err(|e| format!("{key} = {value}: {}", e.0))?;
    Ok(cfg)
}

/// One setting of a grid: the axes' values and `base` with them applied.
#[derive(Clone, Debug)]
pub struct Setting {
    /// One value per axis, in the axes' order.
    pub values: Vec<toml::Value>,
    /// The configuration.
    pub cfg: RunConfig,
}

/// Every combination of the axes' values (the last axis fastest), applied to `base`.
pub fn settings(base: &RunConfig, axes: &[GridAxis]) -> Result<Vec<Setting>, String> {
    let mut out = vec![Setting {
        values: Vec::new(),
        cfg: base.clone(),
    }];
    for axis in axes {
        let mut next = Vec::with_capacity(out.len() * axis.values.len());
        for s in &out {
            for v in &axis.values {
                let mut values = s.values.clone();
                values.push(v.clone());
                next.push(Setting {
                    values,
                    cfg: with_value(&s.cfg, &axis.key, v)?,
                });
            }
        }
        out = next;
    }
    Ok(out)
}

/// The score of one setting.
#[derive(Clone, Debug)]
pub struct SettingScore {
    /// Its index in the settings given to [`tune`].
    pub setting: usize,
    /// The axis values as TOML text.
    pub labels: Vec<String>,
    /// RMS angle between the trials' estimates over pairs and constants, deg; infinite when a
    /// calibration failed.
    pub score_deg: f64,
    /// Per scored IMU: its name and the RMS over trial pairs of the angle between its
    /// calibrated rotations, deg.
    pub per_imu: Vec<(String, f64)>,
    /// RMS over trial pairs of the angle between the estimated gravity directions, deg, when
    /// every trial's tilt was estimated and accepted.
    pub gravity_deg: Option<f64>,
    /// Why a calibration failed, if one did.
    pub error: Option<String>,
}

fn angle_between_deg(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    let nb = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    (dot / (na * nb)).clamp(-1.0, 1.0).acos().to_degrees()
}

/// The indices of the IMUs whose readings depend on the joint state (not on the root link).
pub fn moving_imus(model: &LoadedModel) -> Vec<usize> {
    (0..model.imus.len())
        .filter(|&k| model.imus[k].body != BodyRef::Root)
        .collect()
}

/// The consistency score of setting `setting` (axis values `labels`) from its calibrations
/// (one per trial, same order).
pub fn consistency(
    model: &LoadedModel,
    setting: usize,
    labels: Vec<String>,
    cals: &[Calibration],
) -> SettingScore {
    let imus = moving_imus(model);
    let mut per_imu = Vec::new();
    let mut all = Vec::new();
    for &k in &imus {
        let mut sq = Vec::new();
        for a in 0..cals.len() {
            for b in a + 1..cals.len() {
                // the rotations are R_model C_a and R_model C_b: their difference is C_a^T C_b
                let ca = &cals[a].imus[k].correction;
                let cb = &cals[b].imus[k].correction;
                sq.push(
                    ca.transpose()
                        .mul_mat(cb)
                        .to_rotation_vector()
                        .norm()
                        .to_degrees()
                        .powi(2),
                );
            }
        }
        all.extend_from_slice(&sq);
        let rms = (sq.iter().sum::<f64>() / sq.len() as f64).sqrt();
        per_imu.push((model.imu_info[k].name.clone(), rms));
    }
    let grav: Option<Vec<[f64; 3]>> = cals
        .iter()
        .map(|c| c.accepted_gravity().map(|g| g.gravity))
        .collect();
    let gravity_deg = grav.map(|g| {
        let mut sq = Vec::new();
        for a in 0..g.len() {
            for b in a + 1..g.len() {
                sq.push(angle_between_deg(&g[a], &g[b]).powi(2));
            }
        }
        all.extend_from_slice(&sq);
        (sq.iter().sum::<f64>() / sq.len() as f64).sqrt()
    });
    let score_deg = (all.iter().sum::<f64>() / all.len().max(1) as f64).sqrt();
    SettingScore {
        setting,
        labels,
        score_deg,
        per_imu,
        gravity_deg,
        error: None,
    }
}

/// Scores every setting on the trials (two or more, one sensor mounting), `threads` at a
/// time; `q0` per trial as for [`calibrate`]. `progress(done, total)` is called as
/// calibrations finish. Returns the scores sorted best first.
pub fn tune(
    model: &LoadedModel,
    trials: &[Trial],
    q0: &[Option<Vec<f64>>],
    settings: &[Setting],
    threads: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<SettingScore>, RunError> {
    if trials.len() < 2 {
        return Err(RunError(format!(
            "tune compares calibrations across trials: give two or more trials of the same sensor mounting (got {})",
            trials.len()
        )));
    }
    if q0.len() != trials.len() {
        return Err(RunError(format!(
            "{} start poses for {} trials",
            q0.len(),
            trials.len()
        )));
    }
    if moving_imus(model).is_empty() {
        return Err(RunError(
            "the model has no IMU on a moving link: nothing to compare".into(),
        ));
    }
    let nt = trials.len();
    let results = crate::jobs::run_jobs(
        settings.len() * nt,
        threads,
        |job| {
            let (si, ti) = (job / nt, job % nt);
            calibrate(model, &trials[ti], &settings[si].cfg, q0[ti].as_deref())
        },
        progress,
    );
    let mut scores = Vec::with_capacity(settings.len());
    for (si, setting) in settings.iter().enumerate() {
        let labels: Vec<String> = setting.values.iter().map(|v| v.to_string()).collect();
        let mut cals = Vec::with_capacity(nt);
        let mut error = None;
        for ti in 0..nt {
            match &results[si * nt + ti] {
                Some(Ok(c)) => cals.push(c.clone()),
                Some(Err(e)) => error = Some(format!("trial {}: {e}", ti + 1)),
                // its thread panicked (a bug)
                None => error = Some(format!("trial {}: the calibration failed", ti + 1)),
            }
        }
        scores.push(match error {
            None => consistency(model, si, labels, &cals),
            Some(e) => SettingScore {
                setting: si,
                labels,
                score_deg: f64::INFINITY,
                per_imu: Vec::new(),
                gravity_deg: None,
                error: Some(e),
            },
        });
    }
    scores.sort_by(|a, b| a.score_deg.total_cmp(&b.score_deg));
    Ok(scores)
}

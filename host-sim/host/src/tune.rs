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

/// The value of the dotted `key` in `cfg`, if the configuration has one there.
pub fn value_of(cfg: &RunConfig, key: &str) -> Option<toml::Value> {
    let mut node = toml::Value::try_from(cfg).ok()?;
    for p in key.split('.') {
        node = node.as_table()?.get(p)?.clone();
    }
    Some(node)
}

/// Whether two TOML values are the same setting (numbers compared as numbers: `1` is `1.0`).
fn same_value(a: &toml::Value, b: &toml::Value) -> bool {
    let num = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    match (num(a), num(b)) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

/// Where a coordinate search starts: per axis the index of `base`'s own value of the key
/// where the axis has it, else the axis's middle value.
pub fn start_indices(base: &RunConfig, axes: &[GridAxis]) -> Vec<usize> {
    axes.iter()
        .map(|ax| {
            value_of(base, &ax.key)
                .and_then(|v| ax.values.iter().position(|x| same_value(x, &v)))
                .unwrap_or(ax.values.len() / 2)
        })
        .collect()
}

/// A coordinate search over the grid: the scores of the settings it visited, best first
/// ([`SettingScore::setting`] indexes the grid), and the number of sweeps.
#[derive(Clone, Debug)]
pub struct SearchResult {
    /// The visited settings' scores, best first.
    pub scores: Vec<SettingScore>,
    /// Sweeps over the axes, the last of which moved nothing.
    pub sweeps: usize,
}

/// The flat index of the grid point `at` (one index per axis of lengths `lens`), the last axis
/// fastest, as [`settings`] orders the grid.
fn flat_index(at: &[usize], lens: &[usize]) -> usize {
    at.iter().zip(lens).fold(0, |acc, (i, n)| acc * n + i)
}

/// The search of [`coordinate_search`] over any scorer: grid points are index vectors (one
/// index per axis, axis `k` of length `lens[k]`) and `score(points)` scores a batch of them
/// (lower is better; infinite for a failure), each point once. Returns the scores of every
/// visited point by its flat index (the last axis fastest) and the number of sweeps.
pub fn pattern_search<E, F>(
    lens: &[usize],
    start: &[usize],
    mut score: F,
) -> Result<(Vec<Option<f64>>, usize), E>
where
    F: FnMut(&[Vec<usize>]) -> Result<Vec<f64>, E>,
{
    let index = |at: &[usize]| flat_index(at, lens);
    let mut scored: Vec<Option<f64>> = vec![None; lens.iter().product()];
    let mut score_points =
        |points: &[Vec<usize>], scored: &mut Vec<Option<f64>>| -> Result<(), E> {
            let mut todo: Vec<Vec<usize>> = Vec::new();
            for p in points {
                if scored[index(p)].is_none() && !todo.contains(p) {
                    todo.push(p.clone());
                }
            }
            if todo.is_empty() {
                return Ok(());
            }
            for (p, v) in todo.iter().zip(score(&todo)?) {
                scored[index(p)] = Some(v);
            }
            Ok(())
        };
    let score_at = |scored: &[Option<f64>], p: &[usize]| scored[index(p)].unwrap_or(f64::INFINITY);
    // the best of `points` if strictly better than `at`
    let better = |scored: &[Option<f64>], at: &[usize], points: &[Vec<usize>]| {
        let mut best = at.to_vec();
        for p in points {
            if score_at(scored, p) < score_at(scored, &best) {
                best = p.clone();
            }
        }
        (best != at).then_some(best)
    };
    let mut at = start.to_vec();
    let mut sweeps = 0;
    loop {
        sweeps += 1;
        let mut moved = false;
        for ax in 0..lens.len() {
            let line: Vec<Vec<usize>> = (0..lens[ax])
                .map(|v| {
                    let mut p = at.clone();
                    p[ax] = v;
                    p
                })
                .collect();
            score_points(&line, &mut scored)?;
            if let Some(b) = better(&scored, &at, &line) {
                moved = true;
                at = b;
            }
        }
        if !moved {
            // no axis alone improves: one step along two axes at once (a valley along a
            // ratio, such as gyro against accelerometer noise, that single axes cannot follow)
            let mut diagonal = Vec::new();
            for i in 0..lens.len() {
                for j in i + 1..lens.len() {
                    for (di, dj) in [(-1i64, -1i64), (-1, 1), (1, -1), (1, 1)] {
                        let (a, b) = (at[i] as i64 + di, at[j] as i64 + dj);
                        if a >= 0 && b >= 0 && (a as usize) < lens[i] && (b as usize) < lens[j] {
                            let mut p = at.clone();
                            p[i] = a as usize;
                            p[j] = b as usize;
                            diagonal.push(p);
                        }
                    }
                }
            }
            score_points(&diagonal, &mut scored)?;
            if let Some(b) = better(&scored, &at, &diagonal) {
                moved = true;
                at = b;
            }
        }
        if !moved || sweeps >= 10 {
            return Ok((scored, sweeps));
        }
    }
}

/// Coordinate search over `grid` (= [`settings`]`(base, axes)`, the last axis fastest) from
/// the indices `start`: each sweep takes the axes in turn and scores every value of one axis
/// with the others at the current best (a setting is scored once), moving to a strictly better
/// one. After a sweep that moved nothing it scores the diagonal neighbours (one step along
/// each of two axes) and goes on from the best if it is better; it stops when they are not,
/// or after 10 sweeps. Far fewer calibrations than the whole grid (about the sum of the
/// axes' lengths per sweep instead of their product), at the risk of stopping at a local
/// best. Arguments otherwise as [`tune`].
#[allow(clippy::too_many_arguments)]
pub fn coordinate_search(
    model: &LoadedModel,
    trials: &[Trial],
    q0: &[Option<Vec<f64>>],
    axes: &[GridAxis],
    grid: &[Setting],
    start: &[usize],
    threads: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SearchResult, RunError> {
    let lens: Vec<usize> = axes.iter().map(|a| a.values.len()).collect();
    if start.len() != axes.len() || start.iter().zip(&lens).any(|(s, n)| s >= n) {
        return Err(RunError("the search's start is not on the grid".into()));
    }
    if grid.len() != lens.iter().product::<usize>() {
        return Err(RunError("the settings are not the axes' grid".into()));
    }
    let mut kept: Vec<Option<SettingScore>> = vec![None; grid.len()];
    let mut done = 0;
    let (_, sweeps) = pattern_search(&lens, start, &mut |points: &[Vec<usize>]| {
        let todo: Vec<usize> = points.iter().map(|p| flat_index(p, &lens)).collect();
        let batch: Vec<Setting> = todo.iter().map(|&i| grid[i].clone()).collect();
        let offset = done;
        let scores = tune(model, trials, q0, &batch, threads, &|d, t| {
            progress(offset + d, offset + t)
        })?;
        done += batch.len() * trials.len();
        let mut values = vec![f64::INFINITY; todo.len()];
        for mut s in scores {
            values[s.setting] = s.score_deg;
            s.setting = todo[s.setting];
            let i = s.setting;
            kept[i] = Some(s);
        }
        Ok(values)
    })?;
    let mut scores: Vec<SettingScore> = kept.into_iter().flatten().collect();
    scores.sort_by(|a, b| a.score_deg.total_cmp(&b.score_deg));
    Ok(SearchResult { scores, sweeps })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs the search on `f`, recording every point scored.
    fn search(
        lens: &[usize],
        start: &[usize],
        f: impl Fn(&[usize]) -> f64,
    ) -> (Vec<Option<f64>>, usize, Vec<Vec<usize>>) {
        let mut seen = Vec::new();
        let (scores, sweeps) = pattern_search::<(), _>(lens, start, |pts: &[Vec<usize>]| {
            seen.extend(pts.iter().cloned());
            Ok(pts.iter().map(|p| f(p)).collect())
        })
        .unwrap();
        (scores, sweeps, seen)
    }

    fn best(scores: &[Option<f64>], lens: &[usize]) -> Vec<usize> {
        let (mut i, _) = scores
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.map(|v| (i, v)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        let mut p = vec![0; lens.len()];
        for k in (0..lens.len()).rev() {
            p[k] = i % lens[k];
            i /= lens[k];
        }
        p
    }

    #[test]
    fn the_search_finds_a_separable_minimum_with_a_few_points_each_scored_once() {
        let lens = [7, 5, 6, 4];
        let target = [5usize, 1, 3, 2];
        let f = |p: &[usize]| {
            p.iter()
                .zip(&target)
                .map(|(a, b)| (*a as f64 - *b as f64).powi(2))
                .sum()
        };
        let (scores, sweeps, seen) = search(&lens, &[0, 4, 0, 0], f);
        assert_eq!(best(&scores, &lens), target);
        let mut unique = seen.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), seen.len(), "a point was scored twice");
        assert!(seen.len() < 60, "{} of 840 points", seen.len());
        assert_eq!(sweeps, 2);
    }

    #[test]
    fn diagonal_steps_follow_a_valley_no_single_axis_can() {
        // every single-axis step from the diagonal climbs; the minimum is at (6, 6)
        let f = |p: &[usize]| {
            let (i, j) = (p[0] as f64, p[1] as f64);
            10.0 * (i - j).abs() + (12.0 - i - j).abs()
        };
        let (scores, sweeps, _) = search(&[8, 8], &[0, 0], f);
        assert_eq!(best(&scores, &[8, 8]), vec![6, 6]);
        // one diagonal step per sweep (the axes alone never move), then a sweep that stops
        assert_eq!(sweeps, 7);
        // a scorer's error ends the search with it
        let r = pattern_search::<&str, _>(&[3, 3], &[1, 1], |_: &[Vec<usize>]| Err("no"));
        assert_eq!(r.unwrap_err(), "no");
    }
}

//! `dynamocap faults`: the standard faults ([`crate::faults::standard_faults`]) on every
//! trial of every model under a data directory, scored and rendered as a Markdown table or
//! JSON.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::{json, Value};

use crate::error::Result;
use crate::evaluate::{model_config, model_dirs};
use crate::faults::{model_dir_fault_tables, FaultResult, FaultTable};
use crate::observer::Observer;

/// Every trial's fault table.
#[derive(Clone, Debug)]
pub struct FaultReport {
    /// `(model directory name, trial number, table)`.
    pub tables: Vec<(String, u32, FaultTable)>,
}

/// Runs the standard faults on every trial of every model directory under `data`
/// (configuration per model as `evaluate` chooses it: `<config_dir>/<name>.toml`, else the
/// shipped one).
pub fn faults_over_data(
    data: &Path,
    config_dir: Option<&Path>,
    observer: &mut dyn Observer,
) -> Result<FaultReport> {
    let mut tables = Vec::new();
    for dir in model_dirs(data)? {
        let name = crate::inputs::dir_name(&dir);
        let cfg = model_config(config_dir, &name, observer)?;
        for (n, t) in model_dir_fault_tables(&dir, &cfg, observer)? {
            tables.push((name.clone(), n, t));
        }
    }
    Ok(FaultReport { tables })
}

fn opt(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.2}"))
}

impl FaultReport {
    /// Whether every fault of every trial passes ([`crate::faults::FaultResult::pass`]).
    pub fn all_pass(&self) -> bool {
        self.tables
            .iter()
            .all(|(_, _, t)| t.results.iter().all(|r| r.pass()))
    }

    /// The failing faults as `model trial N: fault: why`.
    pub fn failures(&self) -> Vec<String> {
        let mut v = Vec::new();
        for (m, n, t) in &self.tables {
            for r in t.results.iter().filter(|r| !r.pass()) {
                let mut why = Vec::new();
                if !r.finite {
                    why.push("estimates not finite".to_string());
                }
                if !r.reported {
                    why.push("not reported in the summary".to_string());
                }
                if r.after
                    .faulted
                    .partial_cmp(&r.bound_deg)
                    .is_none_or(|o| o.is_gt())
                {
                    why.push(format!(
                        "after {:.3} deg > bound {:.3} deg",
                        r.after.faulted, r.bound_deg
                    ));
                }
                if !r.excluded_ok() {
                    why.push(format!(
                        "left-out joints off by {:.3} deg with std {:.3} rad, which does not say they are lost",
                        r.left_out.after_deg.unwrap_or(f64::NAN),
                        r.left_out.std.unwrap_or(f64::NAN)
                    ));
                }
                v.push(format!(
                    "{m} trial {n}: {}: {}",
                    r.fault.name,
                    why.join("; ")
                ));
            }
        }
        v
    }

    /// The report as Markdown: per trial, the clean run and one row per fault, the same
    /// fault on every IMU in one row (its runs, how many passed, the mean RMSD during it, the
    /// worst run after it with that run's bound and events, the joints left out); the JSON
    /// has every run.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        for (m, n, t) in &self.tables {
            let _ = writeln!(
                s,
                "### {m} trial {n}: clean {:.3} deg mean q RMSD; scored from {} s after each fault\n",
                t.clean_deg, t.settle
            );
            let _ = writeln!(
                s,
                "| fault | runs | passed | during deg (clean) | after deg, worst run (clean) | bound deg | events reported (worst run) | left out |\n|---|---|---|---|---|---|---|---|"
            );
            let mut groups: Vec<(&str, Vec<&FaultResult>)> = Vec::new();
            for r in &t.results {
                match groups.iter_mut().find(|(g, _)| *g == r.fault.group) {
                    Some((_, v)) => v.push(r),
                    None => groups.push((&r.fault.group, vec![r])),
                }
            }
            for (g, rs) in groups {
                let mean = |f: &dyn Fn(&FaultResult) -> Option<f64>| {
                    let v: Vec<f64> = rs.iter().filter_map(|r| f(r)).collect();
                    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
                };
                let during = mean(&|r| r.during.faulted);
                let clean = mean(&|r| r.during.clean);
                let Some(w) = rs.iter().max_by(|a, b| {
                    (a.after.faulted - a.bound_deg).total_cmp(&(b.after.faulted - b.bound_deg))
                }) else {
                    continue;
                };
                let mut left: Vec<&str> = rs
                    .iter()
                    .flat_map(|r| r.left_out.joints.iter())
                    .map(|s| s.as_str())
                    .collect();
                left.sort();
                left.dedup();
                let passed = rs.iter().filter(|r| r.pass()).count();
                let _ = writeln!(
                    s,
                    "| {g} | {} | {}{} | {} | {:.3} ({:.3}) | {:.3} | {} | {} |",
                    rs.len(),
                    passed,
                    if passed < rs.len() { " **!**" } else { "" },
                    during.map_or("-".into(), |d| format!("{d:.2} ({})", opt(clean))),
                    w.after.faulted,
                    w.after.clean,
                    w.bound_deg,
                    w.events.words(),
                    if left.is_empty() {
                        "-".to_string()
                    } else {
                        left.join(" ")
                    }
                );
            }
            s.push('\n');
        }
        let f = self.failures();
        let _ = writeln!(
            s,
            "{} of {} faults within their bounds",
            self.count() - f.len(),
            self.count()
        );
        for line in f {
            let _ = writeln!(s, "- {line}");
        }
        s
    }

    /// Faults run, over every trial.
    pub fn count(&self) -> usize {
        self.tables.iter().map(|(_, _, t)| t.results.len()).sum()
    }

    /// The report as JSON: `{"trials": [{"model", "trial", "clean_deg", "settle_s",
    /// "faults": [{"name", "start", "end", "during_deg", "clean_during_deg", "after_deg",
    /// "clean_after_deg", "bound_deg", "finite", "reported", "events": {..}, "left_out",
    /// "left_out_std_rad", "pass"}]}], "pass"}`.
    pub fn json(&self) -> Value {
        let trials: Vec<Value> = self
            .tables
            .iter()
            .map(|(m, n, t)| {
                let faults: Vec<Value> = t
                    .results
                    .iter()
                    .map(|r| {
                        let e = &r.events;
                        json!({
                            "name": r.fault.name, "start": r.fault.start, "end": r.fault.end,
                            "during_deg": r.during.faulted, "clean_during_deg": r.during.clean,
                            "after_deg": r.after.faulted, "clean_after_deg": r.after.clean,
                            "bound_deg": r.bound_deg, "finite": r.finite, "reported": r.reported,
                            "events": {
                                "time_gaps": e.time_gaps, "motion_lost": e.motion_lost,
                                "reacquisitions": e.reacquisitions, "divergences": e.divergences,
                                "skipped_blocks": e.skipped_blocks,
                                "rejected_blocks": e.rejected_blocks,
                                "stuck_episodes": e.stuck_episodes,
                                "undetermined_steps": e.undetermined_steps,
                                "time_anomalies": e.time_anomalies,
                            },
                            "left_out": r.left_out.joints, "left_out_std_rad": r.left_out.std,
                            "pass": r.pass(),
                        })
                    })
                    .collect();
                json!({"model": m, "trial": n, "clean_deg": t.clean_deg, "settle_s": t.settle,
                       "faults": faults})
            })
            .collect();
        json!({"trials": trials, "pass": self.all_pass()})
    }
}

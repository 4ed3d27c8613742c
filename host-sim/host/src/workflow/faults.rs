//! `dynamocap faults`: the standard faults ([`crate::faults::standard_faults`]) on every
//! trial of every model under a data directory, scored and rendered as a Markdown table or
//! JSON.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::{json, Value};

use crate::error::Result;
use crate::evaluate::{model_config, model_dirs};
use crate::faults::{model_dir_fault_tables, FaultTable};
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
                // NaN counts as over the bound
                if !r
                    .after_deg
                    .partial_cmp(&r.bound_deg)
                    .is_some_and(|o| o.is_le())
                {
                    why.push(format!(
                        "after {:.3} deg > bound {:.3} deg",
                        r.after_deg, r.bound_deg
                    ));
                }
                if !r.excluded_ok() {
                    why.push(format!(
                        "left-out joints off by {:.3} deg with std {:.3} rad, which does not say they are lost",
                        r.excluded_after_deg.unwrap_or(f64::NAN),
                        r.excluded_std.unwrap_or(f64::NAN)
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

    /// The report as Markdown: per trial, the clean run and one row per fault.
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
                "| fault | during (clean) deg | after (clean) deg | bound deg | events reported | left out | pass |\n|---|---|---|---|---|---|---|"
            );
            for r in &t.results {
                let left = if r.excluded.is_empty() {
                    "-".to_string()
                } else {
                    format!(
                        "{} (std {})",
                        r.excluded.join(" "),
                        opt(r.excluded_std.map(f64::to_degrees))
                    )
                };
                let _ = writeln!(
                    s,
                    "| {} | {} ({}) | {:.3} ({:.3}) | {:.3} | {} | {} | {} |",
                    r.fault.name,
                    opt(r.during_deg),
                    opt(r.clean_during_deg),
                    r.after_deg,
                    r.clean_after_deg,
                    r.bound_deg,
                    r.events.words(),
                    left,
                    if r.pass() { "yes" } else { "**no**" }
                );
            }
            s.push('\n');
        }
        s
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
                            "during_deg": r.during_deg, "clean_during_deg": r.clean_during_deg,
                            "after_deg": r.after_deg, "clean_after_deg": r.clean_after_deg,
                            "bound_deg": r.bound_deg, "finite": r.finite, "reported": r.reported,
                            "events": {
                                "time_gaps": e.time_gaps, "motion_lost": e.motion_lost,
                                "reacquisitions": e.reacquisitions, "divergences": e.divergences,
                                "skipped_blocks": e.skipped_blocks,
                                "rejected_blocks": e.rejected_blocks,
                                "stuck_episodes": e.stuck_episodes,
                                "time_anomalies": e.time_anomalies,
                            },
                            "left_out": r.excluded, "left_out_std_rad": r.excluded_std,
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

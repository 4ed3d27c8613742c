//! What a run says about itself, for the summaries of `run` and `evaluate`: the health
//! events counted over the run (gaps, lost and re-acquired motion, divergences, skipped,
//! rejected and stuck blocks per sensor) in words and JSON, the warning a run that lost its
//! motion or diverged gives, the JSON of the RMSD and held-out blocks, and the speed (the
//! smoother's backward pass included).

use serde_json::{json, Map, Value};

pub mod evaluation;

use crate::pipeline::{JointRmsd, Precision, RunOutput};
use crate::score::duration;

/// What the run's summary reported, counted over the run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Events {
    /// Sample intervals longer than `monitor.hold` (not integrated).
    pub time_gaps: u64,
    /// Times the motion was lost.
    pub motion_lost: u64,
    /// Re-acquisitions of the motion.
    pub reacquisitions: u64,
    /// Divergence episodes.
    pub divergences: u64,
    /// Blocks skipped (NaN, saturated, stuck).
    pub skipped_blocks: u64,
    /// Blocks rejected by the gate.
    pub rejected_blocks: u64,
    /// Stuck or dead episodes.
    pub stuck_episodes: u64,
    /// Steps in which a stuck or dead accelerometer left some joint angles undetermined
    /// (their standard deviation then reports `monitor.lost_q_std` at least).
    pub undetermined_steps: u64,
    /// Steps whose time did not increase.
    pub time_anomalies: u64,
    /// Steps with a numerical repair (a boosted prior, a failed update or dynamics, a
    /// restored state).
    pub recoveries: u64,
}

impl Events {
    /// The events of a run.
    pub fn of(out: &RunOutput) -> Self {
        let c = out.counters;
        Events {
            time_gaps: c.time_gaps,
            motion_lost: c.motion_lost,
            reacquisitions: c.reacquisitions,
            divergences: c.divergences,
            skipped_blocks: c.skipped_blocks,
            rejected_blocks: c.rejected_blocks,
            stuck_episodes: c.stuck_episodes,
            undetermined_steps: c.undetermined_steps,
            time_anomalies: c.time_anomalies,
            recoveries: c.recoveries,
        }
    }

    /// The events in words, e.g. `2 gaps, motion lost 1x, re-acquired 1x`; `none`.
    pub fn words(&self) -> String {
        let mut v = Vec::new();
        let mut add = |n: u64, what: &str| {
            if n > 0 {
                v.push(format!("{what} {n}"));
            }
        };
        add(self.time_gaps, "time gaps");
        add(self.motion_lost, "motion lost");
        add(self.reacquisitions, "re-acquired");
        add(self.divergences, "diverged");
        add(self.stuck_episodes, "stuck/dead episodes");
        add(self.undetermined_steps, "steps with undetermined angles");
        add(self.rejected_blocks, "rejected blocks");
        add(self.skipped_blocks, "skipped blocks");
        add(self.time_anomalies, "time anomalies");
        add(self.recoveries, "numerical repairs");
        if v.is_empty() {
            "none".into()
        } else {
            v.join(", ")
        }
    }
}

impl Events {
    /// The events as JSON, with the per-block counts of `out` (blocks with any).
    pub fn json(&self, out: Option<&RunOutput>) -> Value {
        let mut per_block = Map::new();
        for b in out.map(|o| o.block_events.as_slice()).unwrap_or(&[]) {
            if b.skipped + b.rejected + b.stuck > 0 {
                per_block.insert(
                    b.name.clone(),
                    json!({"skipped": b.skipped, "rejected": b.rejected, "stuck": b.stuck}),
                );
            }
        }
        json!({
            "time_gaps": self.time_gaps, "motion_lost": self.motion_lost,
            "reacquisitions": self.reacquisitions, "divergences": self.divergences,
            "skipped_blocks": self.skipped_blocks, "rejected_blocks": self.rejected_blocks,
            "stuck_episodes": self.stuck_episodes,
            "undetermined_steps": self.undetermined_steps, "time_anomalies": self.time_anomalies,
            "recoveries": self.recoveries, "per_block": per_block,
        })
    }
}

/// The per-block counts of `out` in words, e.g. `imu_3.acc rejected 100; imu_5.gyro stuck
/// 12`; empty when no block was skipped, rejected or stuck.
pub fn block_events_words(out: &RunOutput) -> String {
    let mut v = Vec::new();
    for b in &out.block_events {
        let mut parts = Vec::new();
        for (n, what) in [
            (b.skipped, "skipped"),
            (b.rejected, "rejected"),
            (b.stuck, "stuck"),
        ] {
            if n > 0 {
                parts.push(format!("{what} {n}"));
            }
        }
        if !parts.is_empty() {
            v.push(format!("{} {}", b.name, parts.join(", ")));
        }
    }
    v.join("; ")
}

/// The warning of a run that lost its motion, diverged, or had joint angles that a dead
/// accelerometer left undetermined (`None` otherwise): how often and the first time, so
/// nobody takes its table for a clean run's.
pub fn run_warning(out: &RunOutput) -> Option<String> {
    use dynamocap_estimator::filter::health;
    let e = Events::of(out);
    let first = |flags: u16| {
        out.diagnostics
            .iter()
            .position(|d| d.health & flags != 0)
            .and_then(|k| out.estimates.t.get(k).copied())
            .unwrap_or(f64::NAN)
    };
    let mut parts = Vec::new();
    if e.motion_lost > 0 || e.divergences > 0 {
        parts.push(format!(
            "the filter lost the motion {}x (blackout, time gap or divergence; first at t = {:.3} s), \
             re-acquired it {}x, diverged {}x: the estimates around those times are re-acquired from \
             the measurements",
            e.motion_lost,
            first(health::MOTION_LOST | health::DIVERGED),
            e.reacquisitions,
            e.divergences,
        ));
    }
    if e.undetermined_steps > 0 {
        parts.push(format!(
            "a stuck or dead accelerometer left joint angles undetermined in {} steps (first at \
             t = {:.3} s): no other sensor's gravity direction gives them, their estimates rest on \
             the model alone and their standard deviation says so",
            e.undetermined_steps,
            first(health::ANGLE_UNDETERMINED),
        ));
    }
    if parts.is_empty() {
        return None;
    }
    Some(format!(
        "{} (health column of --out; events: {})",
        parts.join("; "),
        e.words()
    ))
}

/// `{"<joint>": {"q_deg", "qd_rad_s", "tau_nm"}}` (empty without truth; NaN is null).
pub fn rmsd_json(r: &Option<Vec<JointRmsd>>) -> Value {
    let mut m = Map::new();
    for j in r.iter().flatten() {
        m.insert(
            j.joint.clone(),
            json!({"q_deg": j.q_deg, "qd_rad_s": j.qd_rad_s, "tau_nm": j.tau_nm}),
        );
    }
    Value::Object(m)
}

/// `{"<block>": {"rms", "rms_after_1s"}}` of the held-out blocks (the residual norm's RMS,
/// rad/s or m/s^2; null where no sample had a residual).
pub fn held_out_json(out: &RunOutput) -> Value {
    let num = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
    let mut m = Map::new();
    for h in &out.held_out {
        let (whole, after_1s) = h.rms_whole_and_after_1s(&out.estimates.t);
        m.insert(
            h.name.clone(),
            json!({"rms": num(whole), "rms_after_1s": num(after_1s)}),
        );
    }
    Value::Object(m)
}

/// The speed line of a run's summary: steps per second and times real time over all the
/// run's wall-clock time; with the smoother that includes its backward pass (the filter's
/// re-runs and the recursion), and the forward filter and the backward pass follow apart,
/// with the smoother's memory.
pub fn speed_text(out: &RunOutput, precision: Precision) -> String {
    let steps = out.estimates.len();
    let dur = duration(out);
    let total = out.total_seconds();
    let rate = |secs: f64| dur / secs.max(1e-12);
    let mut s =
        format!(
        "speed: {steps} steps in {total:.3} s ({precision:?}{}): {:.0} steps/s, {:.1}x real time",
        if out.smoother.is_some() { ", smoothed" } else { "" },
        steps as f64 / total.max(1e-12),
        rate(total)
    );
    if let Some(sm) = &out.smoother {
        let recursion = sm.backward_seconds - sm.rerun_seconds;
        s.push_str(&format!(
            "\n  forward filter {:.3} s ({:.1}x); backward pass {:.3} s ({:.1}x: filter re-runs \
             {:.3} s, recursion {recursion:.3} s); smoother memory {:.1} MB ({} checkpoints, \
             segments of {} steps)",
            out.filter_seconds,
            rate(out.filter_seconds),
            sm.backward_seconds,
            rate(sm.backward_seconds),
            sm.rerun_seconds,
            sm.peak_bytes as f64 / 1e6,
            sm.checkpoints,
            sm.segment_steps
        ));
    }
    s
}

/// The speed fields of a run's JSON summary: `seconds` and `realtime_factor` over all the
/// run's wall-clock time (with the smoother, its backward pass too), `filter_seconds` and
/// `filter_realtime_factor` of the forward filter alone, and `smoother` (null without):
/// `backward_seconds`, `rerun_seconds`, `peak_bytes`, `checkpoints`, `segment_steps`,
/// `record_step_bytes`, `checkpoint_bytes`.
pub fn speed_json(out: &RunOutput) -> Map<String, Value> {
    let dur = duration(out);
    let rate = |secs: f64| if secs > 0.0 { dur / secs } else { 0.0 };
    let total = out.total_seconds();
    let smoother = out.smoother.map_or(Value::Null, |sm| {
        json!({
            "backward_seconds": sm.backward_seconds,
            "rerun_seconds": sm.rerun_seconds,
            "peak_bytes": sm.peak_bytes,
            "checkpoints": sm.checkpoints,
            "segment_steps": sm.segment_steps,
            "record_step_bytes": sm.record_step_bytes,
            "checkpoint_bytes": sm.checkpoint_bytes,
        })
    });
    let v = json!({
        "seconds": total,
        "realtime_factor": rate(total),
        "filter_seconds": out.filter_seconds,
        "filter_realtime_factor": rate(out.filter_seconds),
        "smoother": smoother,
    });
    match v {
        Value::Object(m) => m,
        _ => Map::new(),
    }
}

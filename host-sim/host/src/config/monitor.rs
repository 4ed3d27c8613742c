//! `[monitor]`: the health monitor's settings in the configuration file.

use dynamocap_estimator::filter::MonitorConfig;
use serde::{Deserialize, Serialize};

/// `[monitor]`: the health monitor (see `dynamocap_estimator::filter::MonitorConfig`, whose
/// defaults these are).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MonitorSection {
    /// Longest blind time (no IMU, marker or encoder block used) or sample interval over
    /// which the motion is predicted, s; beyond it the motion is lost, held and re-acquired
    /// from the next measurements. 0: never lost (every interval integrated).
    pub hold: f64,
    /// Joint-angle standard deviation when the motion is lost, rad.
    pub lost_q_std: f64,
    /// The acceleration that bounds how far a joint moves while the motion is lost, rad/s^2
    /// (an angle's deviation becomes |qd| T + lost_accel T^2 / 2, at most lost_q_std).
    pub lost_accel: f64,
    /// Joint-velocity standard deviation when the motion is lost, rad/s.
    pub lost_qd_std: f64,
    /// Torque standard deviation when the motion is lost, N m.
    pub lost_tau_std: f64,
    /// Gauss-Newton iterations of a re-acquisition step (the gate is off in it).
    pub reacquire_iterations: usize,
    /// Steps after a re-acquisition that still run as one.
    pub reacquire_steps: usize,
    /// Repeats of a bit-identical reading (while its prediction moved) after which a
    /// sensor is stuck and skipped until it changes; 0 disables.
    pub stuck_samples: usize,
    /// How far the prediction must move, in noise standard deviations, for a repeating
    /// reading to count as stuck.
    pub stuck_sigma: f64,
    /// The gate rejects a block only above this many times its windowed NIS too (0: the
    /// chi-square gate alone).
    pub gate_ratio: f64,
    /// Steps of the window of the block statistics.
    pub window: usize,
    /// Windowed fraction of IMU blocks rejected by the gate above which the filter counts as
    /// diverged and re-acquires the motion; 0 disables.
    pub diverged_rejection: f64,
    /// Largest plausible joint speed, rad/s; beyond it: diverged. 0 disables.
    pub max_speed: f64,
    /// How far beyond its URDF limits a joint angle may go before the filter counts as
    /// diverged, rad.
    pub limit_margin: f64,
}

impl Default for MonitorSection {
    fn default() -> Self {
        let m = MonitorConfig::<f64>::standard();
        MonitorSection {
            hold: m.hold,
            lost_q_std: m.lost_q_std,
            lost_accel: m.lost_accel,
            lost_qd_std: m.lost_qd_std,
            lost_tau_std: m.lost_tau_std,
            reacquire_iterations: m.reacquire_iterations,
            reacquire_steps: m.reacquire_steps,
            stuck_samples: m.stuck_samples,
            stuck_sigma: m.stuck_sigma,
            gate_ratio: m.gate_ratio,
            window: m.window,
            diverged_rejection: m.diverged_rejection,
            max_speed: m.max_speed,
            limit_margin: m.limit_margin,
        }
    }
}

impl MonitorSection {
    /// The estimator's settings.
    pub fn monitor_config(&self) -> MonitorConfig<f64> {
        MonitorConfig {
            hold: self.hold,
            lost_q_std: self.lost_q_std,
            lost_accel: self.lost_accel,
            lost_qd_std: self.lost_qd_std,
            lost_tau_std: self.lost_tau_std,
            reacquire_iterations: self.reacquire_iterations,
            reacquire_steps: self.reacquire_steps,
            stuck_samples: self.stuck_samples,
            stuck_sigma: self.stuck_sigma,
            gate_ratio: self.gate_ratio,
            window: self.window,
            diverged_rejection: self.diverged_rejection,
            max_speed: self.max_speed,
            limit_margin: self.limit_margin,
        }
    }
}

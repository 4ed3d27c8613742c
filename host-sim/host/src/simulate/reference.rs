//! The sums of sines that prescribe (sines) or are tracked by (track) the joint motion.

use serde::{Deserialize, Serialize};

/// The sums of sines used as the joint reference (sines, track):
/// `q_i(t) = center_i + sum_k amp[i][k] sin(2 pi freq_hz[i][k] t + phase[i][k])`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SinesReference {
    /// Centre per joint.
    pub center: Vec<f64>,
    /// Amplitudes, rad (m), per joint and component.
    pub amp: Vec<Vec<f64>>,
    /// Frequencies, Hz.
    pub freq_hz: Vec<Vec<f64>>,
    /// Phases, rad.
    pub phase: Vec<Vec<f64>>,
}

impl SinesReference {
    /// Reference position, velocity and acceleration of every joint at `t`.
    pub fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        for i in 0..self.center.len() {
            let (mut p, mut v, mut a) = (self.center[i], 0.0, 0.0);
            for k in 0..self.amp[i].len() {
                let w = 2.0 * std::f64::consts::PI * self.freq_hz[i][k];
                let (s, c) = (w * t + self.phase[i][k]).sin_cos();
                let am = self.amp[i][k];
                p += am * s;
                v += am * w * c;
                a -= am * w * w * s;
            }
            q[i] = p;
            qd[i] = v;
            qdd[i] = a;
        }
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sines_reference_derivatives_are_consistent() {
        let r = SinesReference {
            center: vec![0.1],
            amp: vec![vec![0.3, 0.2]],
            freq_hz: vec![vec![0.2, 0.7]],
            phase: vec![vec![0.4, 1.1]],
        };
        let (mut q, mut qd, mut qdd) = ([0.0], [0.0], [0.0]);
        let (mut q2, mut qd2, mut qdd2) = ([0.0], [0.0], [0.0]);
        let h = 1e-5;
        r.eval(1.3, &mut q, &mut qd, &mut qdd);
        r.eval(1.3 + h, &mut q2, &mut qd2, &mut qdd2);
        assert!(((q2[0] - q[0]) / h - qd[0]).abs() < 1e-4);
        assert!(((qd2[0] - qd[0]) / h - qdd[0]).abs() < 1e-4);
    }
}

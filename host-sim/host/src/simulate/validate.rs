//! Checks of the options against the model, before anything is simulated: every error is a
//! [`SimError`] naming the flag.

use dynamocap_codegen::LoadedModel;

use super::error::SimError;
use super::options::{
    suggested_sim_rate, Motion, NoiseModel, SensorModel, SimOptions, MAX_SAMPLES,
};
use super::reference::SinesReference;

impl NoiseModel {
    /// Every value finite and non-negative, the drop rate a probability, the scale and
    /// misalignment errors small.
    fn check(&self) -> Result<(), SimError> {
        let fields: [(&'static str, f64); 15] = [
            ("gyro-noise", self.gyro_noise),
            ("acc-noise", self.acc_noise),
            ("gyro-bias", self.gyro_bias),
            ("gyro-bias-walk", self.gyro_bias_walk),
            ("acc-bias", self.acc_bias),
            ("acc-bias-walk", self.acc_bias_walk),
            ("scale-error", self.scale_error),
            ("misalignment", self.misalignment),
            ("gyro-lsb", self.gyro_lsb),
            ("acc-lsb", self.acc_lsb),
            ("gyro-range", self.gyro_range),
            ("acc-range", self.acc_range),
            ("drop-rate", self.drop_rate),
            ("jitter", self.jitter),
            ("marker-noise", self.marker_noise),
        ];
        for (name, v) in fields {
            if !v.is_finite() || v < 0.0 {
                return Err(SimError::InvalidOption {
                    name,
                    detail: format!("must be a finite number >= 0, got {v}"),
                });
            }
        }
        if self.drop_rate > 1.0 {
            return Err(SimError::InvalidOption {
                name: "drop-rate",
                detail: format!("is a probability in [0, 1], got {}", self.drop_rate),
            });
        }
        if self.scale_error >= 0.2 {
            return Err(SimError::InvalidOption {
                name: "scale-error",
                detail: format!(
                    "std {} is not a small fraction (use < 0.2)",
                    self.scale_error
                ),
            });
        }
        if self.misalignment >= 0.2 {
            return Err(SimError::InvalidOption {
                name: "misalignment",
                detail: format!("std {} rad is not small (use < 0.2)", self.misalignment),
            });
        }
        Ok(())
    }
}

impl SinesReference {
    fn check(&self, n: usize) -> Result<(), SimError> {
        let bad = |detail: String| {
            Err(SimError::InvalidOption {
                name: "reference",
                detail,
            })
        };
        if self.center.len() != n
            || self.amp.len() != n
            || self.freq_hz.len() != n
            || self.phase.len() != n
        {
            return bad(format!("needs one row per joint ({n})"));
        }
        for i in 0..n {
            let k = self.amp[i].len();
            if self.freq_hz[i].len() != k || self.phase[i].len() != k {
                return bad(format!(
                    "joint {i}: amp, freq_hz and phase differ in length"
                ));
            }
            let vals = std::iter::once(&self.center[i])
                .chain(&self.amp[i])
                .chain(&self.freq_hz[i])
                .chain(&self.phase[i]);
            if vals.into_iter().any(|v| !v.is_finite()) {
                return bad(format!("joint {i}: values must be finite"));
            }
        }
        Ok(())
    }
}

/// Validated timing.
pub(crate) struct Timing {
    /// Output samples.
    pub(crate) samples: usize,
    /// Integration steps per sample.
    pub(crate) substeps: usize,
    /// Integration rate, Hz.
    pub(crate) sim_rate: f64,
}

/// Validates `opts` for `model`: the timing, or the first problem.
pub(crate) fn check_options(model: &LoadedModel, opts: &SimOptions) -> Result<Timing, SimError> {
    let bad = |name: &'static str, detail: String| Err(SimError::InvalidOption { name, detail });
    if model.dof() == 0 {
        return Err(SimError::NoJoints {
            model: model.name.clone(),
        });
    }
    if model.imus.is_empty() {
        return Err(SimError::NoImus {
            model: model.name.clone(),
        });
    }
    if !(opts.duration.is_finite() && opts.duration > 0.0) {
        return bad(
            "duration",
            format!(
                "must be a positive number of seconds, got {}",
                opts.duration
            ),
        );
    }
    if !(opts.rate.is_finite() && opts.rate > 0.0) {
        return bad(
            "rate",
            format!("must be a positive rate in Hz, got {}", opts.rate),
        );
    }
    if opts.skin.sensor_model == SensorModel::Icm42688 && opts.noise != NoiseModel::default() {
        return bad(
            "skin",
            "icm42688 sets every sensor error itself: leave the error flags (--gyro-noise, \
             --acc-noise, biases, scale, misalignment, lsb, range, drops, jitter, marker noise, \
             --no-noise) at their defaults"
                .into(),
        );
    }
    let samples_f = (opts.duration * opts.rate + 1e-9).floor() + 1.0;
    if samples_f > MAX_SAMPLES as f64 {
        return Err(SimError::TooManySamples { samples: samples_f });
    }
    let samples = samples_f as usize;
    if samples < 2 {
        return bad(
            "duration",
            format!(
                "{} s at {} Hz gives a single sample; make it at least one sample period",
                opts.duration, opts.rate
            ),
        );
    }
    let sim_rate = match opts.sim_rate {
        None => suggested_sim_rate(opts.rate),
        Some(r) => {
            if !(r.is_finite() && r > 0.0) {
                return bad(
                    "sim-rate",
                    format!("must be a positive rate in Hz, got {r}"),
                );
            }
            r
        }
    };
    let ratio = sim_rate / opts.rate;
    let substeps = ratio.round();
    if substeps < 1.0 || (ratio - substeps).abs() > 1e-9 * ratio.max(1.0) {
        return Err(SimError::SimRateNotMultiple {
            rate: opts.rate,
            sim_rate,
        });
    }
    if substeps * samples_f > 1e10 {
        return Err(SimError::TooManySamples {
            samples: substeps * samples_f,
        });
    }
    opts.noise.check()?;
    if !(opts.damping.is_finite() && opts.damping >= 0.0) {
        return bad(
            "damping",
            format!("must be a finite number >= 0, got {}", opts.damping),
        );
    }
    match opts.motion {
        Motion::Sines | Motion::Track => {
            if !(opts.amplitude.is_finite() && opts.amplitude >= 0.0) {
                return bad(
                    "amplitude",
                    format!("must be a finite number >= 0, got {}", opts.amplitude),
                );
            }
            if !(opts.freq_min.is_finite() && opts.freq_min > 0.0) {
                return bad(
                    "freq-min",
                    format!("must be a positive frequency, got {}", opts.freq_min),
                );
            }
            if !(opts.freq_max.is_finite() && opts.freq_max >= opts.freq_min) {
                return bad(
                    "freq-max",
                    format!(
                        "must be a frequency >= --freq-min {}, got {}",
                        opts.freq_min, opts.freq_max
                    ),
                );
            }
            if opts.freq_max >= 0.5 * opts.rate {
                return bad(
                    "freq-max",
                    format!(
                        "{} Hz is not below the Nyquist frequency of --rate {} Hz",
                        opts.freq_max, opts.rate
                    ),
                );
            }
            if let Some(r) = &opts.reference {
                r.check(model.dof())?;
            }
            if opts.components == 0 || opts.components > 64 {
                return bad(
                    "components",
                    format!("must be 1..=64, got {}", opts.components),
                );
            }
            if opts.motion == Motion::Track {
                let bw = opts.track_bandwidth;
                if !(bw.is_finite() && bw > 0.0) {
                    return bad(
                        "track-bandwidth",
                        format!("must be a positive frequency, got {bw}"),
                    );
                }
                // RK4 on the closed loop is stable for omega h < ~2.5; keep a wide margin.
                if 2.0 * std::f64::consts::PI * bw / sim_rate > 0.5 {
                    return bad(
                        "track-bandwidth",
                        format!(
                            "{bw} Hz is too high for --sim-rate {sim_rate} Hz (keep 2 pi f / sim_rate <= 0.5)"
                        ),
                    );
                }
            }
        }
        Motion::Reach | Motion::Drink | Motion::Comb | Motion::Rom => {
            super::tasks::plan(model, opts.motion)?;
        }
        Motion::Release | Motion::Walk => {
            if opts.motion == Motion::Walk {
                for (name, v) in [
                    ("torque-walk", opts.torque_walk),
                    ("torque-walk-accel", opts.torque_walk_accel),
                ] {
                    if !(v.is_finite() && v >= 0.0) {
                        return bad(name, format!("must be a finite number >= 0, got {v}"));
                    }
                }
            }
            if !(opts.hold.is_finite() && opts.hold >= 0.0) {
                return bad(
                    "hold",
                    format!("must be a finite number of seconds >= 0, got {}", opts.hold),
                );
            }
            if let Some(p) = &opts.release_pose {
                let n = model.dof();
                if p.len() != n {
                    return Err(SimError::ReleasePose(format!(
                        "{} values given, the model has {n} joints ({})",
                        p.len(),
                        model.joint_names().join(", ")
                    )));
                }
                for (v, j) in p.iter().zip(model.coordinates()) {
                    if !v.is_finite() {
                        return Err(SimError::ReleasePose(format!(
                            "joint \"{}\": {v} is not finite",
                            j.name
                        )));
                    }
                    if let Some((lo, hi)) = j.limits {
                        if *v < lo || *v > hi {
                            return Err(SimError::ReleasePose(format!(
                                "joint \"{}\": {v} is outside its limits [{lo}, {hi}]",
                                j.name
                            )));
                        }
                    }
                }
            }
        }
    }
    Ok(Timing {
        samples,
        substeps: substeps as usize,
        sim_rate,
    })
}

//! IMU blocks held out of the filter's update (`RunOptions::hold_out` of
//! [`crate::pipeline`]): their names resolved against the model, and per sample the reading
//! predicted from the state the other blocks estimated.

use crate::config::RunConfig;
use crate::setup::RunError;
use dynamocap_codegen::LoadedModel;
use dynamocap_estimator::{DynamicsModel, FilterDims, Iekf, Real};

/// An IMU block held out of the filter's update and predicted from its state.
#[derive(Clone, Debug)]
pub struct HeldOutBlock {
    /// `<imu>.gyro` or `<imu>.acc`.
    pub name: String,
    /// Measured minus predicted per sample (rad/s or m/s^2, sensor frame), the prediction
    /// at the state after the sample's update with the other blocks; NaN where the reading
    /// is missing or saturated, or the state's dynamics failed.
    pub residual: Vec<[f64; 3]>,
}

impl HeldOutBlock {
    /// The residual's RMS over the whole run and from one second after its first sample at
    /// times `t` (see [`Self::rms_from`]).
    pub fn rms_whole_and_after_1s(&self, t: &[f64]) -> (f64, f64) {
        let t0 = t.first().copied().unwrap_or(0.0);
        (
            self.rms_from(t, f64::NEG_INFINITY),
            self.rms_from(t, t0 + 1.0),
        )
    }

    /// Root mean square of the residual's norm over the samples at or after `t_from` (s)
    /// with a finite residual; NaN if there are none.
    pub fn rms_from(&self, t: &[f64], t_from: f64) -> f64 {
        let (mut sum, mut cnt) = (0.0, 0usize);
        for (r, tk) in self.residual.iter().zip(t) {
            if *tk >= t_from && r.iter().all(|v| v.is_finite()) {
                sum += r.iter().map(|v| v * v).sum::<f64>();
                cnt += 1;
            }
        }
        if cnt == 0 {
            f64::NAN
        } else {
            (sum / cnt as f64).sqrt()
        }
    }
}

/// The (IMU index, is accelerometer) of each held-out block name; an error naming a name
/// that is not `<imu>.gyro` or `<imu>.acc` of one of the model's IMUs, or one given twice.
pub(crate) fn held_out_blocks(
    model: &LoadedModel,
    names: &[String],
) -> Result<Vec<(usize, bool)>, RunError> {
    let mut out: Vec<(usize, bool)> = Vec::new();
    for name in names {
        let parsed = name.rsplit_once('.').and_then(|(imu, kind)| {
            let k = model.imu_info.iter().position(|s| s.name == imu)?;
            match kind {
                "gyro" => Some((k, false)),
                "acc" => Some((k, true)),
                _ => None,
            }
        });
        let Some(b) = parsed else {
            let imus: Vec<&str> = model.imu_info.iter().map(|s| s.name.as_str()).collect();
            return Err(RunError(format!(
                "held-out block \"{name}\": expected <imu>.gyro or <imu>.acc with an IMU of the model ({})",
                imus.join(", ")
            )));
        };
        if out.contains(&b) {
            return Err(RunError(format!("held-out block \"{name}\" given twice")));
        }
        out.push(b);
    }
    Ok(out)
}

/// Appends each held-out block's residual of the loaded sample: measured minus predicted
/// at the state after the update, NaN where the filter's own test rejects the reading.
pub(crate) fn push_held_out<R: Real, M: DynamicsModel<R>>(
    f: &mut Iekf<'_, R, M>,
    dims: &FilterDims,
    cfg: &RunConfig,
    hold: &[(usize, bool)],
    held: &[[f64; 3]],
    out: &mut [HeldOutBlock],
) {
    for ((h, &(i, is_acc)), o) in held.iter().zip(hold).zip(out.iter_mut()) {
        let range = if is_acc {
            cfg.filter.acc_range
        } else {
            cfg.filter.gyro_range
        };
        // the filter's own test of a reading: a missing or saturated one is not compared
        let mut p = [R::from_f64(0.0); 3];
        let predicted = dynamocap_estimator::filter::reading_usable(h, range)
            && f.predicted_block(dims.imu_block(i, is_acc), &mut p)
                .is_some();
        o.residual.push(if predicted {
            [0, 1, 2].map(|a| h[a] - p[a].to_f64())
        } else {
            [f64::NAN; 3]
        });
    }
}

//! The sensor readings: noise-free from the truth, then the error model ([`NoiseModel`](super::NoiseModel))
//! per IMU triad and marker, and the time stamps.

use dynamocap_codegen::{HostModel, LoadedModel};
use dynamocap_estimator::DynamicsModel;

use super::error::{dyn_err, SimError};
use super::integrate::Truth;
use super::options::SimOptions;
use super::report::ImuErrorReport;
use super::rng::{Rng, Stream};

/// Per-triad fixed errors.
struct TriadParams {
    bias: [f64; 3],
    scale: [f64; 3],
    matrix: [[f64; 3]; 3],
}

fn draw_triad(rng: &mut Rng, bias_std: f64, scale_std: f64, mis_std: f64) -> TriadParams {
    let mut bias = [0.0; 3];
    let mut scale = [0.0; 3];
    let mut mis = [[0.0; 3]; 3];
    for b in &mut bias {
        *b = bias_std * rng.normal();
    }
    for s in &mut scale {
        *s = scale_std * rng.normal();
    }
    for (r, row) in mis.iter_mut().enumerate() {
        for (c, m) in row.iter_mut().enumerate() {
            let z = rng.normal();
            if r != c {
                *m = mis_std * z;
            }
        }
    }
    let mut matrix = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            let ident = if r == c { 1.0 } else { 0.0 };
            matrix[r][c] = (1.0 + scale[r]) * (ident + mis[r][c]);
        }
    }
    TriadParams {
        bias,
        scale,
        matrix,
    }
}

fn apply_matrix(m: &[[f64; 3]; 3], v: &[f64]) -> [f64; 3] {
    let mut o = [0.0; 3];
    for r in 0..3 {
        o[r] = m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2];
    }
    o
}

/// Quantization then saturation (so clipped values are exactly `+-range`).
fn digitize(x: f64, lsb: f64, range: f64, saturated: &mut usize) -> f64 {
    let mut y = if lsb > 0.0 {
        (x / lsb).round() * lsb
    } else {
        x
    };
    if range > 0.0 && y.abs() > range {
        *saturated += 1;
        y = range.copysign(y);
    }
    y
}

/// The noise-free readings of every sample, `[sample][6 per IMU (gyro, acc), 3 per marker]`,
/// at the truth's `(q, qd, qdd)`.
pub(crate) fn clean_readings(
    model: &LoadedModel,
    host: &mut HostModel<f64>,
    truth: &Truth,
    opts: &SimOptions,
) -> Result<Vec<Vec<f64>>, SimError> {
    let ny = 6 * model.imus.len() + 3 * model.markers.len();
    let mut clean = vec![vec![0.0; ny]; truth.q.len()];
    for (k, y) in clean.iter_mut().enumerate() {
        let t = k as f64 / opts.rate;
        host.sensors(&truth.q[k], &truth.qd[k], &truth.qdd[k], y)
            .map_err(dyn_err(t))?;
    }
    Ok(clean)
}

/// The readings `clean` with the sensor errors of `opts.noise` drawn per IMU (and marker)
/// from their own streams, and per IMU what was drawn; saturated IMUs add a warning.
pub(crate) fn with_sensor_errors(
    model: &LoadedModel,
    clean: &[Vec<f64>],
    opts: &SimOptions,
    warnings: &mut Vec<String>,
) -> (Vec<Vec<f64>>, Vec<ImuErrorReport>) {
    let n_imu = model.imus.len();
    let n_mk = model.markers.len();
    let nm = &opts.noise;
    let dt = 1.0 / opts.rate;
    let mut noisy = clean.to_vec();
    let mut imu_reports = Vec::with_capacity(n_imu);
    for (s, info) in model.imu_info.iter().enumerate() {
        let mut prng = Rng::new(opts.seed, Stream::ImuParams, s as u64);
        let gp = draw_triad(&mut prng, nm.gyro_bias, nm.scale_error, nm.misalignment);
        let ap = draw_triad(&mut prng, nm.acc_bias, nm.scale_error, nm.misalignment);
        let mut nrng = Rng::new(opts.seed, Stream::ImuNoise, s as u64);
        let mut drng = Rng::new(opts.seed, Stream::Drop, s as u64);
        let (mut gw, mut aw) = ([0.0f64; 3], [0.0f64; 3]);
        let (mut dropped, mut gsat, mut asat) = (0usize, 0usize, 0usize);
        let gstep = nm.gyro_bias_walk * dt.sqrt();
        let astep = nm.acc_bias_walk * dt.sqrt();
        for (k, row) in noisy.iter_mut().enumerate() {
            let block = &mut row[6 * s..6 * s + 6];
            // the random walk is at its k-th value at sample k (0 at t = 0)
            if k > 0 {
                for w in &mut gw {
                    *w += gstep * nrng.normal();
                }
                for w in &mut aw {
                    *w += astep * nrng.normal();
                }
            }
            let g = apply_matrix(&gp.matrix, &block[0..3]);
            let f = apply_matrix(&ap.matrix, &block[3..6]);
            let mut wn = [0.0; 6];
            for w in &mut wn {
                *w = nrng.normal();
            }
            for a in 0..3 {
                let gv = g[a] + gp.bias[a] + gw[a] + nm.gyro_noise * wn[a];
                let av = f[a] + ap.bias[a] + aw[a] + nm.acc_noise * wn[3 + a];
                block[a] = digitize(gv, nm.gyro_lsb, nm.gyro_range, &mut gsat);
                block[3 + a] = digitize(av, nm.acc_lsb, nm.acc_range, &mut asat);
            }
            if drng.uniform() <= nm.drop_rate && nm.drop_rate > 0.0 {
                block.fill(f64::NAN);
                dropped += 1;
            }
        }
        if gsat > 0 || asat > 0 {
            warnings.push(format!(
                "imu \"{}\": {gsat} gyroscope and {asat} accelerometer axis-samples saturated",
                info.name
            ));
        }
        let add = |a: [f64; 3], b: [f64; 3]| [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
        imu_reports.push(ImuErrorReport {
            name: info.name.clone(),
            gyro_bias: gp.bias,
            acc_bias: ap.bias,
            gyro_scale: gp.scale,
            acc_scale: ap.scale,
            gyro_matrix: gp.matrix,
            acc_matrix: ap.matrix,
            gyro_bias_final: add(gp.bias, gw),
            acc_bias_final: add(ap.bias, aw),
            dropped,
            gyro_saturated: gsat,
            acc_saturated: asat,
        });
    }
    for m in 0..n_mk {
        let mut mrng = Rng::new(opts.seed, Stream::Marker, m as u64);
        let off = 6 * n_imu + 3 * m;
        for row in noisy.iter_mut() {
            for v in &mut row[off..off + 3] {
                *v += nm.marker_noise * mrng.normal();
            }
        }
    }

    (noisy, imu_reports)
}

/// The nominal sample times and the measured ones (the nominal with the truncated jitter of
/// `opts.noise`, drawn from the time stream).
pub(crate) fn time_stamps(samples: usize, opts: &SimOptions) -> (Vec<f64>, Vec<f64>) {
    let nm = &opts.noise;
    let dt = 1.0 / opts.rate;
    let t_true: Vec<f64> = (0..samples).map(|k| k as f64 / opts.rate).collect();
    let t_meas: Vec<f64> = if nm.jitter > 0.0 {
        let mut trng = Rng::new(opts.seed, Stream::Time, 0);
        let lim = 0.45 * dt;
        t_true
            .iter()
            .map(|t| t + (nm.jitter * trng.normal()).clamp(-lim, lim))
            .collect()
    } else {
        t_true.clone()
    };

    (t_true, t_meas)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digitize_quantizes_then_clips() {
        let mut sat = 0;
        assert_eq!(digitize(0.26, 0.1, 0.0, &mut sat), 0.30000000000000004);
        assert_eq!(digitize(5.0, 0.1, 1.0, &mut sat), 1.0);
        assert_eq!(digitize(-5.0, 0.0, 1.0, &mut sat), -1.0);
        assert_eq!(sat, 2);
    }
}

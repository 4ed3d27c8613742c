//! A filter configuration derived from recordings alone (IMU columns, no ground truth): the
//! analysis of the signals. `workflow::derive_config` runs it on trials (with the probe run
//! of the filter that gives the motion's joint angles and the gyroscope biases).
//!
//! The procedure, for sampled IMU data with time stamps `t` (any rate, irregular allowed):
//! 1. **Sensor noise** per IMU: from static intervals (windows of at least 0.5 s in which
//!    every IMU's readings scatter no more than their noise), the pooled standard deviation
//!    about each window's mean; where the trial has less than 1 s of them, from the residual
//!    of a local quadratic fit: the third divided difference over four consecutive samples,
//!    scaled to unit gain for white noise, annihilates any quadratic and so the smooth motion
//!    (its third derivative leaks in as `y''' h^3 / sqrt(20)`, 0.3 % of the KUKA's noise
//!    variance at 50 Hz), robust to outliers (a trimmed RMS about the median absolute value).
//!    The filter's noise is the largest IMU's (RMS over its axes).
//! 2. **Gyroscope bias**: a static interval's mean gyroscope reading is its bias (a fixed
//!    base at rest turns only with the earth, 7e-5 rad/s); without static intervals, the bias
//!    states of the probe run. Bias states are on when a bias exceeds both [`BIAS_SIGMAS`]
//!    standard errors and [`BIAS_NOISE_FRACTION`] of the gyroscope noise.
//! 3. **Process noise from the motion's spectrum**: the joint angles of the probe run,
//!    resampled at the median interval, detrended and windowed (4-term Blackman-Harris, whose
//!    -92 dB side lobes keep a line's leakage below the band's edge), give per joint the
//!    typical jerk `j = sqrt(2) RMS(q''')` (an amplitude `A` sine at `w` has `A w^3`) and the
//!    band's jerk-weighted frequency `w = RMS(q'''') / RMS(q''')`, counting the spectral
//!    bins that stand above both 1e-7 of the joint's peak and ten times the spectrum's
//!    high-frequency floor, up to the band's edge. The torque is an integrated random walk
//!    (torque-rate states) whose rate follows an inertia-shaped jerk walk of intensity
//!    `j sqrt(w)` (`process.tau_jerk`; the filter multiplies it by the mass matrix, which is
//!    where the model's inertia enters); the torque itself gets the change of the acceleration
//!    within one sample interval, `j sqrt(h)` (`process.tau_accel`), no isotropic walk
//!    (`process.tau = 0`); the jerk is in the prediction step (`filter.jerk_step`), so no
//!    velocity noise (`process.qd = 0`). The largest joint's values are used (one isotropic
//!    intensity).

use std::collections::BTreeMap;
use std::f64::consts::PI;

/// Standard errors a bias must exceed to count as shown.
pub const BIAS_SIGMAS: f64 = 5.0;
/// Fraction of the gyroscope noise a bias must exceed to count as shown (below it the bias
/// is smaller than what one sample's noise already hides; 0.1 of 0.004 rad/s is 4e-4 rad/s,
/// five times the earth's rotation).
pub const BIAS_NOISE_FRACTION: f64 = 0.1;
/// Shortest trial the derivation reads, s: the motion's spectrum needs a few periods of the
/// band (a 4 s trial resolves 0.25 Hz, the slowest motion of the shared trials is 0.1-0.15 Hz
/// but its jerk and acceleration come from the faster components), and the probe run's bias
/// states need time to settle.
pub const MIN_DURATION: f64 = 4.0;
/// Shortest static window, s.
pub const STATIC_WINDOW: f64 = 0.5;
/// Static time a trial needs for the noise to come from its static intervals, s.
pub const MIN_STATIC: f64 = 1.0;

/// The noise of one IMU in one trial, and where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct ImuNoise {
    /// The IMU.
    pub imu: String,
    /// Gyroscope noise, rad/s (RMS over the axes).
    pub gyro: f64,
    /// Accelerometer noise, m/s^2 (RMS over the axes).
    pub acc: f64,
    /// Seconds of static intervals the values come from (0: from the smooth-fit residual).
    pub static_seconds: f64,
    /// Mean gyroscope reading over the static intervals (its bias), when there are any.
    pub static_gyro_mean: Option<[f64; 3]>,
    /// Mean accelerometer reading over the static intervals, when there are any.
    pub static_acc_mean: Option<[f64; 3]>,
    /// Samples in the static intervals.
    pub static_samples: usize,
}

/// The sample interval of `t`: the median of its positive steps, s.
pub fn median_interval(t: &[f64]) -> Option<f64> {
    let mut d: Vec<f64> = t
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    if d.is_empty() {
        return None;
    }
    d.sort_by(f64::total_cmp);
    Some(d[d.len() / 2])
}

/// The white-noise standard deviation of `y(t)` from the residual of a local quadratic fit:
/// third divided differences of four consecutive finite samples, each scaled to unit
/// gain for white noise, their trimmed RMS (see the module documentation). `None` with fewer
/// than 8 usable samples.
pub fn fit_residual_std(t: &[f64], y: &[f64]) -> Option<f64> {
    let mut e = Vec::with_capacity(y.len());
    for k in 0..y.len().saturating_sub(3) {
        let (ts, ys) = (&t[k..k + 4], &y[k..k + 4]);
        if ys.iter().chain(ts).any(|v| !v.is_finite()) {
            continue;
        }
        let mut c = [0.0; 4];
        let mut ok = true;
        for i in 0..4 {
            let mut p = 1.0;
            for j in 0..4 {
                if i != j {
                    p *= ts[i] - ts[j];
                }
            }
            ok &= p != 0.0;
            c[i] = 1.0 / p;
        }
        if !ok {
            continue;
        }
        let norm = c.iter().map(|v| v * v).sum::<f64>().sqrt();
        e.push((0..4).map(|i| c[i] * ys[i]).sum::<f64>() / norm);
    }
    robust_rms(&e)
}

/// RMS of `e` without the values beyond four robust standard deviations (1.4826 times the
/// median absolute value); the plain RMS when that median is zero (quantized data).
fn robust_rms(e: &[f64]) -> Option<f64> {
    if e.len() < 5 {
        return None;
    }
    let mut a: Vec<f64> = e.iter().map(|v| v.abs()).collect();
    a.sort_by(f64::total_cmp);
    let s = 1.4826 * a[a.len() / 2];
    let keep: Vec<f64> = if s > 0.0 {
        e.iter().copied().filter(|v| v.abs() <= 4.0 * s).collect()
    } else {
        e.to_vec()
    };
    Some((keep.iter().map(|v| v * v).sum::<f64>() / keep.len() as f64).sqrt())
}

/// One IMU's six columns (gyro x, y, z, acc x, y, z).
pub type ImuChannels<'a> = (&'a str, [&'a [f64]; 6]);

/// The noise of every IMU of one trial (step 1 and the static part of step 2).
pub fn imu_noise(t: &[f64], imus: &[ImuChannels]) -> Vec<ImuNoise> {
    let fit: Vec<[f64; 6]> = imus
        .iter()
        .map(|(_, ch)| std::array::from_fn(|a| fit_residual_std(t, ch[a]).unwrap_or(f64::NAN)))
        .collect();
    // static windows: every axis of every IMU within 1.5 times its fitted noise
    let h = median_interval(t).unwrap_or(0.01);
    let w = ((STATIC_WINDOW / h).ceil() as usize).max(25);
    let mut windows = Vec::new();
    let mut k = 0;
    while k + w <= t.len() {
        let still = imus.iter().zip(&fit).all(|((_, ch), f)| {
            (0..6).all(|a| std_of(&ch[a][k..k + w]).is_some_and(|s| s <= 1.5 * f[a]))
        });
        if still {
            windows.push(k..k + w);
        }
        k += w;
    }
    let static_samples: usize = windows.iter().map(|r| r.len()).sum();
    let static_seconds = static_samples as f64 * h;
    let use_static = static_seconds >= MIN_STATIC;
    imus.iter()
        .zip(&fit)
        .map(|((name, ch), f)| {
            let axis = |a: usize| -> f64 {
                if !use_static {
                    return f[a];
                }
                let (mut s, mut n) = (0.0, 0usize);
                for r in &windows {
                    let x = &ch[a][r.clone()];
                    let m = mean(x);
                    s += x.iter().map(|v| (v - m).powi(2)).sum::<f64>();
                    n += x.len() - 1;
                }
                (s / n as f64).sqrt()
            };
            let rms3 = |o: usize| ((0..3).map(|a| axis(o + a).powi(2)).sum::<f64>() / 3.0).sqrt();
            let static_mean = |o: usize| -> Option<[f64; 3]> {
                use_static.then(|| {
                    std::array::from_fn(|a| {
                        let all: Vec<f64> = windows
                            .iter()
                            .flat_map(|r| ch[o + a][r.clone()].to_vec())
                            .collect();
                        mean(&all)
                    })
                })
            };
            ImuNoise {
                imu: name.to_string(),
                gyro: rms3(0),
                acc: rms3(3),
                static_seconds: if use_static { static_seconds } else { 0.0 },
                static_gyro_mean: static_mean(0),
                static_acc_mean: static_mean(3),
                static_samples: if use_static { static_samples } else { 0 },
            }
        })
        .collect()
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn std_of(x: &[f64]) -> Option<f64> {
    if x.iter().any(|v| !v.is_finite()) || x.len() < 2 {
        return None;
    }
    let m = mean(x);
    Some((x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt())
}

/// The largest static-interval gyroscope bias of `noise` as a multiple of its standard error
/// and in rad/s, over IMUs and axes: `(sigmas, rad/s, imu)`; `None` without static intervals.
pub fn static_gyro_bias(noise: &[ImuNoise]) -> Option<(f64, f64, String)> {
    let mut best: Option<(f64, f64, String)> = None;
    for n in noise {
        let (Some(m), true) = (n.static_gyro_mean, n.static_samples > 0) else {
            continue;
        };
        let se = n.gyro / (n.static_samples as f64).sqrt();
        for b in m {
            let z = b.abs() / se;
            if best.as_ref().is_none_or(|x| b.abs() > x.1) {
                best = Some((z, b.abs(), n.imu.clone()));
            }
        }
    }
    best
}

/// The largest static-interval deviation of the accelerometer's norm from gravity's,
/// `|g|` m/s^2, over IMUs: `(sigmas, m/s^2, imu)` (an accelerometer at rest reads gravity
/// alone, so a deviation is the bias, or scale error, along it); `None` without static
/// intervals.
pub fn static_acc_bias(noise: &[ImuNoise], g: f64) -> Option<(f64, f64, String)> {
    let mut best: Option<(f64, f64, String)> = None;
    for n in noise {
        let (Some(m), true) = (n.static_acc_mean, n.static_samples > 0) else {
            continue;
        };
        let d = ((m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt() - g).abs();
        let z = d / (n.acc / (n.static_samples as f64).sqrt());
        if best.as_ref().is_none_or(|x| d > x.1) {
            best = Some((z, d, n.imu.clone()));
        }
    }
    best
}

/// One joint's motion from its angle spectrum (step 3).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct JointMotion {
    /// Typical jerk `sqrt(2) RMS(q''')`, rad/s^3.
    pub jerk: f64,
    /// Jerk-weighted frequency `RMS(q'''') / RMS(q''')`, rad/s.
    pub omega: f64,
    /// Typical acceleration `sqrt(2) RMS(q'')`, rad/s^2.
    pub accel: f64,
    /// Acceleration-weighted frequency `RMS(q''') / RMS(q'')`, rad/s.
    pub omega_accel: f64,
    /// The band's edge, Hz.
    pub edge_hz: f64,
}

/// What the motion's spectrum gives (step 3), per joint and the largest values.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionSpectrum {
    /// Per joint.
    pub joints: Vec<JointMotion>,
    /// The largest of each field over the joints.
    pub max: JointMotion,
}

/// The spectrum of the joint angles `q[joint][sample]` at times `t` (step 3).
pub fn motion_spectrum(t: &[f64], q: &[Vec<f64>]) -> MotionSpectrum {
    let h = median_interval(t).unwrap_or(0.01);
    let joints: Vec<JointMotion> = q.iter().map(|qj| joint_spectrum(t, qj, h)).collect();
    let max = |f: fn(&JointMotion) -> f64| joints.iter().map(f).fold(0.0, f64::max);
    let max = JointMotion {
        jerk: max(|j| j.jerk),
        omega: max(|j| j.omega),
        accel: max(|j| j.accel),
        omega_accel: max(|j| j.omega_accel),
        edge_hz: max(|j| j.edge_hz),
    };
    MotionSpectrum { joints, max }
}

fn joint_spectrum(t: &[f64], q: &[f64], h: f64) -> JointMotion {
    let x = resample_detrended(t, q, h);
    let n = x.len();
    if n < 16 {
        return JointMotion::default();
    }
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    let win = |k: usize| {
        let a = 2.0 * PI * k as f64 / (n - 1) as f64;
        0.35875 - 0.48829 * a.cos() + 0.14128 * (2.0 * a).cos() - 0.01168 * (3.0 * a).cos()
    };
    let m = n.next_power_of_two() * 2;
    let mut re = vec![0.0; m];
    let mut im = vec![0.0; m];
    for k in 0..n {
        re[k] = x[k] * win(k);
    }
    fft(&mut re, &mut im);
    let p: Vec<f64> = (0..=m / 2).map(|k| re[k] * re[k] + im[k] * im[k]).collect();
    let df = 1.0 / (m as f64 * h);
    let peak = p.iter().copied().fold(0.0, f64::max);
    let mut upper: Vec<f64> = p[p.len() / 2..].to_vec();
    upper.sort_by(f64::total_cmp);
    let floor = upper[upper.len() / 2];
    let thr = (1e-7 * peak).max(10.0 * floor);
    // the band's edge: the last bin above the threshold before 0.5 Hz (or a tenth of the
    // band to Nyquist, if less) of bins below it
    let gap = ((0.5 / df) as usize).min(p.len() / 10).max(4);
    let (mut edge, mut below) = (0, 0);
    for (k, &v) in p.iter().enumerate().skip(1) {
        if v > thr {
            edge = k;
            below = 0;
        } else {
            below += 1;
            if below > gap && edge > 0 {
                break;
            }
        }
    }
    let total: f64 = p.iter().sum();
    let (mut s4, mut s6, mut s8) = (0.0, 0.0, 0.0);
    for (k, &v) in p.iter().enumerate().take(edge + 1).skip(1) {
        if v > thr {
            let w = 2.0 * PI * k as f64 * df;
            s4 += w.powi(4) * v;
            s6 += w.powi(6) * v;
            s8 += w.powi(8) * v;
        }
    }
    if total <= 0.0 || s6 <= 0.0 {
        return JointMotion::default();
    }
    let typical = |sn: f64| 2f64.sqrt() * rms * (sn / total).sqrt();
    JointMotion {
        jerk: typical(s6),
        omega: (s8 / s6).sqrt(),
        accel: typical(s4),
        omega_accel: (s6 / s4).sqrt(),
        edge_hz: edge as f64 * df,
    }
}

/// `q(t)` linearly interpolated at `t0 + k h`, its least-squares line removed (NaN samples
/// skipped).
fn resample_detrended(t: &[f64], q: &[f64], h: f64) -> Vec<f64> {
    let pts: Vec<(f64, f64)> = t
        .iter()
        .zip(q)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .collect();
    if pts.len() < 2 {
        return Vec::new();
    }
    let (t0, t1) = (pts[0].0, pts[pts.len() - 1].0);
    let n = ((t1 - t0) / h).floor() as usize + 1;
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    for k in 0..n {
        let tk = t0 + k as f64 * h;
        while j + 2 < pts.len() && pts[j + 1].0 < tk {
            j += 1;
        }
        let ((ta, ya), (tb, yb)) = (pts[j], pts[j + 1]);
        let f = if tb > ta { (tk - ta) / (tb - ta) } else { 0.0 };
        out.push(ya + f.clamp(0.0, 1.0) * (yb - ya));
    }
    let nf = n as f64;
    let (mx, my) = ((nf - 1.0) / 2.0, mean(&out));
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (k, y) in out.iter().enumerate() {
        sxy += (k as f64 - mx) * (y - my);
        sxx += (k as f64 - mx).powi(2);
    }
    let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    for (k, y) in out.iter_mut().enumerate() {
        *y -= my + slope * (k as f64 - mx);
    }
    out
}

/// In-place radix-2 FFT (`re.len()` a power of two).
fn fft(re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let a = -2.0 * PI / len as f64;
        for s in (0..n).step_by(len) {
            for k in 0..len / 2 {
                let (wr, wi) = ((a * k as f64).cos(), (a * k as f64).sin());
                let (u, v) = (s + k, s + k + len / 2);
                let (xr, xi) = (re[v] * wr - im[v] * wi, re[v] * wi + im[v] * wr);
                re[v] = re[u] - xr;
                im[v] = im[u] - xi;
                re[u] += xr;
                im[u] += xi;
            }
        }
        len <<= 1;
    }
}

/// Where each derived value came from: `"<section>.<key>"` to a one-line comment.
pub type Provenance = BTreeMap<String, String>;

/// `text` (a commented configuration as `shipped::commented_config` writes it) with a
/// `# derived: <why>` line above each key that `notes` names.
pub fn annotate(text: &str, notes: &Provenance) -> String {
    let mut out = String::with_capacity(text.len() + 2048);
    let mut section = String::new();
    for line in text.lines() {
        let l = line.trim();
        if l.starts_with('[') && l.ends_with(']') {
            section = l[1..l.len() - 1].to_string();
        } else if let Some((key, _)) = l.split_once(" = ") {
            if !l.starts_with('#') {
                if let Some(why) = notes.get(&format!("{section}.{key}")) {
                    out.push_str(&format!("# derived: {why}\n"));
                }
            }
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic standard-normal sequence (Box-Muller over a small LCG).
    fn normals(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let mut u = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| (-2.0 * u().ln()).sqrt() * (2.0 * PI * u()).cos())
            .collect()
    }

    #[test]
    fn fit_residual_recovers_white_noise_on_motion_at_any_rate_and_jitter() {
        for (rate, jitter) in [(50.0, 0.0), (100.0, 0.3), (200.0, 0.0), (1000.0, 0.4)] {
            let n = (20.0 * rate) as usize;
            let jit = normals(n, 3);
            let t: Vec<f64> = (0..n)
                .map(|k| (k as f64 + jitter * jit[k].clamp(-1.0, 1.0)) / rate)
                .collect();
            let e = normals(n, 7);
            let y: Vec<f64> = t
                .iter()
                .zip(&e)
                .map(|(t, e)| 2.5 * (2.0 * PI * 0.8 * t).sin() + 0.004 * e)
                .collect();
            let s = fit_residual_std(&t, &y).unwrap();
            assert!((s / 0.004 - 1.0).abs() < 0.08, "{rate} Hz: {s}");
        }
    }

    #[test]
    fn spectrum_gives_the_jerk_and_frequency_of_sines() {
        let h = 0.01;
        let t: Vec<f64> = (0..3000).map(|k| k as f64 * h).collect();
        let (a, f) = (0.5, [0.165, 0.38, 0.825]);
        let q: Vec<f64> = t
            .iter()
            .map(|t| f.iter().map(|f| a * (2.0 * PI * f * t + f).sin()).sum())
            .collect();
        let s = motion_spectrum(&t, &[q]);
        let w = 2.0 * PI * 0.825;
        assert!((s.max.jerk / (a * w.powi(3)) - 1.0).abs() < 0.1, "{s:?}");
        assert!((s.max.omega / w - 1.0).abs() < 0.05, "{s:?}");
    }

    #[test]
    fn static_intervals_give_noise_and_bias() {
        let n = 1000;
        let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
        let cols: Vec<Vec<f64>> = (0..6)
            .map(|a| {
                let e = normals(n, a as u64 + 11);
                let off = if a == 0 { 0.01 } else { 0.0 };
                t.iter()
                    .zip(&e)
                    .map(|(t, e)| {
                        let motion = if *t > 5.0 { (3.0 * t).sin() } else { 0.0 };
                        off + motion + 0.004 * e
                    })
                    .collect()
            })
            .collect();
        let ch: [&[f64]; 6] = std::array::from_fn(|a| cols[a].as_slice());
        let noise = imu_noise(&t, &[("imu", ch)]);
        assert!(noise[0].static_seconds >= 4.0, "{noise:?}");
        assert!((noise[0].gyro / 0.004 - 1.0).abs() < 0.1, "{noise:?}");
        let (z, b, _) = static_gyro_bias(&noise).unwrap();
        assert!(z > BIAS_SIGMAS && (b - 0.01).abs() < 0.001, "{z} {b}");
    }

    #[test]
    fn annotate_marks_keys_in_their_section() {
        let mut notes = Provenance::new();
        notes.insert("noise.gyro".into(), "static intervals".into());
        let out = annotate(
            "[filter]\ngyro = 1\n[noise]\n# gyro = 0\ngyro = 2\n",
            &notes,
        );
        assert_eq!(
            out,
            "[filter]\ngyro = 1\n[noise]\n# gyro = 0\n# derived: static intervals\ngyro = 2\n"
        );
    }
}

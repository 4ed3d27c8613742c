//! `dynamocap simulate`: a synthetic trial (IMU readings with sensor errors, markers, ground
//! truth) for a model, in the trial CSV format.

use std::path::PathBuf;

use super::terminal::Stderr;
use dynamocap_host::error::Result;
use dynamocap_host::simulate::{
    parse_skin, Motion, NoiseModel, SimOptions, SkinOptions, DEFAULT_ACC_BIAS,
    DEFAULT_ACC_BIAS_WALK, DEFAULT_ACC_LSB, DEFAULT_ACC_NOISE, DEFAULT_ACC_RANGE,
    DEFAULT_GYRO_BIAS, DEFAULT_GYRO_BIAS_WALK, DEFAULT_GYRO_LSB, DEFAULT_GYRO_NOISE,
    DEFAULT_GYRO_RANGE, DEFAULT_MARKER_NOISE, DEFAULT_MISALIGNMENT, DEFAULT_SCALE_ERROR,
};
use dynamocap_host::workflow::simulate::{simulate_to_files, SimFiles};

/// Shown at the end of `dynamocap simulate --help`.
pub const AFTER_HELP: &str = "\
Example:
  dynamocap simulate --model-dir models/arm6 --motion track --duration 20 --rate 100 --seed 1 \\
      --out /tmp/sim.csv --meta /tmp/sim.meta.json
  dynamocap run --model-dir models/arm6 --trial /tmp/sim.csv

The filter's own process model (for checking consistency: white noise only, the filter told
process.tau_accel = 0.5, process.qd = 0, filter.jerk_step = true):
  dynamocap simulate --model-dir models/pendulum3 --motion walk --torque-walk-accel 0.5 --seed 1 \
      --gyro-bias 0 --acc-bias 0 --gyro-bias-walk 0 --acc-bias-walk 0 --scale-error 0 \
      --misalignment 0 --gyro-lsb 0 --acc-lsb 0 --gyro-range 0 --acc-range 0 --out /tmp/walk.csv
A chain under a torque walk can pick up energy and spin; the report's qd_absmax tells.
A person drinking from a cup:
  dynamocap model human-arm --height 1.75 --mass 72 --out /tmp/person
  dynamocap simulate --model-dir /tmp/person --motion drink --duration 8 --out /tmp/drink.csv";

/// Flags of `dynamocap simulate`.
#[derive(clap::Args, Debug, Clone)]
pub struct SimulateCmd {
    /// Model directory (model.toml + URDF).
    #[arg(long, value_name = "DIR")]
    pub model_dir: PathBuf,
    /// Motion, timing, seed and sensor errors.
    #[command(flatten)]
    pub sim: SimulateArgs,
    /// Trial CSV to write.
    #[arg(long, value_name = "TRIAL.csv")]
    pub out: PathBuf,
    /// Also write the report (drawn parameters, checks) as JSON here.
    #[arg(long, value_name = "META.json")]
    pub meta: Option<PathBuf>,
    /// Also write the noise-free twin of the trial here.
    #[arg(long, value_name = "CLEAN.csv")]
    pub clean: Option<PathBuf>,
}

/// `dynamocap simulate`.
pub fn simulate(a: &SimulateCmd, stderr: &mut Stderr) -> Result {
    let files = SimFiles {
        out: &a.out,
        meta: a.meta.as_deref(),
        clean: a.clean.as_deref(),
    };
    let (model, out) = simulate_to_files(&a.model_dir, &sim_options(&a.sim), &files, stderr)?;
    println!(
        "simulated {} ({}, {} s at {} Hz, seed {}): {} samples",
        model.name,
        out.report.motion,
        out.report.duration,
        out.report.rate,
        out.report.seed,
        out.report.samples
    );
    println!("wrote {}", a.out.display());
    for p in [&a.meta, &a.clean].into_iter().flatten() {
        println!("wrote {}", p.display());
    }
    Ok(())
}

/// `--motion`: one of [`Motion::ALL`] by name.
fn parse_motion(s: &str) -> std::result::Result<Motion, String> {
    s.parse()
}

/// Command-line flags of `dynamocap simulate` (flatten into the subcommand next to
/// `--model-dir` and `--out`); convert with [`sim_options`].
#[derive(clap::Args, Clone, Debug)]
pub struct SimulateArgs {
    /// Motion: sines (prescribed, exact), track (computed-torque tracking, RK4), release
    /// (hold, then passive swing, RK4) or walk (a torque random walk from rest, RK4: the
    /// filter's own process model); on a `model human-arm` model also the daily tasks reach,
    /// drink, comb and rom (shoulder range of motion): minimum-jerk moves between key poses.
    #[arg(long, value_parser = parse_motion, default_value_t = Motion::Sines)]
    pub motion: Motion,
    /// Trial length, s (samples at 0, 1/rate, ..., duration).
    #[arg(long, default_value_t = 20.0)]
    pub duration: f64,
    /// IMU sample rate (output rows), Hz.
    #[arg(long, default_value_t = 100.0)]
    pub rate: f64,
    /// Seed of all random draws (motion, sensor errors, noise); same seed, same trial.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Integration rate, Hz: an integer multiple of --rate [default: the smallest multiple of
    /// --rate at or above 1000 Hz].
    #[arg(long)]
    pub sim_rate: Option<f64>,
    /// White gyroscope noise, rad/s (std per sample).
    #[arg(long, default_value_t = DEFAULT_GYRO_NOISE)]
    pub gyro_noise: f64,
    /// White accelerometer noise, m/s^2 (std per sample).
    #[arg(long, default_value_t = DEFAULT_ACC_NOISE)]
    pub acc_noise: f64,
    /// Std of the constant gyroscope bias drawn per axis, rad/s.
    #[arg(long, default_value_t = DEFAULT_GYRO_BIAS)]
    pub gyro_bias: f64,
    /// Gyroscope bias random walk, rad/s/sqrt(s).
    #[arg(long, default_value_t = DEFAULT_GYRO_BIAS_WALK)]
    pub gyro_bias_walk: f64,
    /// Std of the constant accelerometer bias drawn per axis, m/s^2.
    #[arg(long, default_value_t = DEFAULT_ACC_BIAS)]
    pub acc_bias: f64,
    /// Accelerometer bias random walk, m/s^2/sqrt(s).
    #[arg(long, default_value_t = DEFAULT_ACC_BIAS_WALK)]
    pub acc_bias_walk: f64,
    /// Std of the scale error per axis (fraction, 0.01 = 1 %), fixed per sensor.
    #[arg(long, default_value_t = DEFAULT_SCALE_ERROR)]
    pub scale_error: f64,
    /// Std of each cross-axis misalignment term, rad, fixed per sensor.
    #[arg(long, default_value_t = DEFAULT_MISALIGNMENT)]
    pub misalignment: f64,
    /// Gyroscope quantization step, rad/s (0 = off).
    #[arg(long, default_value_t = DEFAULT_GYRO_LSB)]
    pub gyro_lsb: f64,
    /// Accelerometer quantization step, m/s^2 (0 = off).
    #[arg(long, default_value_t = DEFAULT_ACC_LSB)]
    pub acc_lsb: f64,
    /// Gyroscope full scale, rad/s: readings saturate at +-range (0 = off).
    #[arg(long, default_value_t = DEFAULT_GYRO_RANGE)]
    pub gyro_range: f64,
    /// Accelerometer full scale, m/s^2: readings saturate at +-range (0 = off).
    #[arg(long, default_value_t = DEFAULT_ACC_RANGE)]
    pub acc_range: f64,
    /// Probability that one IMU's sample is lost (its six columns NaN).
    #[arg(long, default_value_t = 0.0)]
    pub drop_rate: f64,
    /// Timestamp jitter, s (std, truncated at +-0.45 sample periods so time stays increasing).
    #[arg(long, default_value_t = 0.0)]
    pub jitter: f64,
    /// Marker noise, m (std per coordinate).
    #[arg(long, default_value_t = DEFAULT_MARKER_NOISE)]
    pub marker_noise: f64,
    /// Turn every sensor error off (noise, biases, scale, misalignment, quantization,
    /// saturation, drops, jitter, marker noise).
    #[arg(long)]
    pub no_noise: bool,
    /// sines/track: peak joint excursion from the centre, rad (m for prismatic joints), scaled
    /// down to 90 % of the half range when the URDF gives limits.
    #[arg(long, default_value_t = 1.0)]
    pub amplitude: f64,
    /// sines/track: lowest sine frequency, Hz.
    #[arg(long, default_value_t = 0.15)]
    pub freq_min: f64,
    /// sines/track: highest sine frequency, Hz.
    #[arg(long, default_value_t = 0.8)]
    pub freq_max: f64,
    /// sines/track: number of sines per joint.
    #[arg(long, default_value_t = 3)]
    pub components: usize,
    /// track: closed-loop bandwidth, Hz (Kp = (2 pi f)^2, Kd = 2 (2 pi f), critically damped).
    #[arg(long, default_value_t = 2.0)]
    pub track_bandwidth: f64,
    /// release/walk: the held (walk: start) pose, one value per joint, comma separated
    /// [default: drawn from the seed, within +-0.9 rad (walk: +-0.2) and the joint limits].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub release_pose: Option<Vec<f64>>,
    /// release: how long the pose is held still before the release, s.
    #[arg(long, default_value_t = 1.0)]
    pub hold: f64,
    /// Viscous joint damping, N m s/rad (extra force -d qd, not in the tau column).
    #[arg(long, default_value_t = 0.0)]
    pub damping: f64,
    /// walk: intensity of the torque random walk, N m/sqrt(s) per joint (the variance grows
    /// by torque_walk^2 per second; the filter's process.tau).
    #[arg(long, default_value_t = 0.0)]
    pub torque_walk: f64,
    /// walk: intensity of the inertia-shaped torque random walk, rad/s^2/sqrt(s): torque
    /// increments M(q) torque_walk_accel sqrt(dt) xi, i.e. the acceleration walks equally on
    /// every joint whatever its inertia (the filter's process.tau_accel).
    #[arg(long, default_value_t = 0.5)]
    pub torque_walk_accel: f64,
    /// On a person's skin, comma separated: soft-tissue, random-mount, icm42688 (README).
    #[arg(long, value_parser = parse_skin, default_value = "none", value_name = "LIST")]
    pub skin: SkinOptions,
}

/// Converts the command-line flags (no validation here: `simulate` checks everything).
pub fn sim_options(a: &SimulateArgs) -> SimOptions {
    let noise = if a.no_noise {
        NoiseModel::none()
    } else {
        NoiseModel {
            gyro_noise: a.gyro_noise,
            acc_noise: a.acc_noise,
            gyro_bias: a.gyro_bias,
            gyro_bias_walk: a.gyro_bias_walk,
            acc_bias: a.acc_bias,
            acc_bias_walk: a.acc_bias_walk,
            scale_error: a.scale_error,
            misalignment: a.misalignment,
            gyro_lsb: a.gyro_lsb,
            acc_lsb: a.acc_lsb,
            gyro_range: a.gyro_range,
            acc_range: a.acc_range,
            drop_rate: a.drop_rate,
            jitter: a.jitter,
            marker_noise: a.marker_noise,
        }
    };
    SimOptions {
        motion: a.motion,
        duration: a.duration,
        rate: a.rate,
        sim_rate: a.sim_rate,
        seed: a.seed,
        noise,
        reference: None,
        amplitude: a.amplitude,
        freq_min: a.freq_min,
        freq_max: a.freq_max,
        components: a.components,
        track_bandwidth: a.track_bandwidth,
        release_pose: a.release_pose.clone(),
        hold: a.hold,
        damping: a.damping,
        torque_walk: a.torque_walk,
        torque_walk_accel: a.torque_walk_accel,
        skin: a.skin,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        sim: SimulateArgs,
    }

    #[test]
    fn command_line_flags_parse() {
        let cli = Cli::try_parse_from([
            "x",
            "--motion",
            "release",
            "--duration",
            "3",
            "--rate",
            "128",
            "--seed",
            "7",
            "--release-pose",
            "-0.5,0.25",
            "--drop-rate",
            "0.01",
            "--jitter",
            "0.002",
            "--damping",
            "0.02",
        ])
        .unwrap();
        let o = sim_options(&cli.sim);
        assert_eq!(o.motion, Motion::Release);
        assert_eq!((o.duration, o.rate, o.seed), (3.0, 128.0, 7));
        assert_eq!(o.release_pose, Some(vec![-0.5, 0.25]));
        assert_eq!(o.noise.drop_rate, 0.01);
        assert_eq!(o.noise.jitter, 0.002);
        assert_eq!(o.damping, 0.02);
        assert_eq!(o.noise.gyro_noise, NoiseModel::default().gyro_noise);

        // defaults of the flags equal SimOptions::default()
        let d = Cli::try_parse_from(["x"]).unwrap();
        assert_eq!(sim_options(&d.sim), SimOptions::default());
        let quiet = Cli::try_parse_from(["x", "--no-noise", "--gyro-noise", "0.3"]).unwrap();
        assert_eq!(sim_options(&quiet.sim).noise, NoiseModel::none());
        assert!(Cli::try_parse_from(["x", "--motion", "dance"]).is_err());
    }
}

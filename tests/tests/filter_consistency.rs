//! Consistency of the filter where its model is the truth: the project's pendulum driven by
//! the filter's own process model (`dynamocap simulate --motion walk`: an inertia-shaped
//! torque random walk from rest near the hanging pose, RK4 at 1 kHz, white sensor noise),
//! estimated with exactly those noise levels. There the normalized innovations and errors
//! must follow their chi-square distributions: mean NIS per measurement block and mean NEES
//! per joint and state, pooled over several seeds, inside the two-sided chi-square intervals
//! of their effective sample counts, at a family-wise level of 99% over all the checks
//! (Bonferroni: 17 checks for the pendulum, each at 1 - 0.01/17). A filter with a mis-stated
//! torque noise must fail the same checks. The smoother, which reuses the prediction's
//! Jacobian, must improve on the filter there. Needs nothing from ../shared.

use dynamocap_codegen::{load_model_dir, LoadedModel};
use dynamocap_host::config::RunConfig;
use dynamocap_host::io::Trial;
use dynamocap_host::pipeline::{run_trial, RunOptions, RunOutput};
use dynamocap_host::simulate::SimOptions;
use dynamocap_tests::{chi2_mean_interval_at, effective_samples, effective_samples_of_series};
use std::path::Path;

const GYRO_STD: f64 = 0.005;
const ACC_STD: f64 = 0.05;
/// Inertia-shaped torque walk, rad/s^2/sqrt(s): the acceleration wanders by about 2.7 rad/s^2
/// over the trial, the pendulum swings by up to about 0.8 rad.
const TORQUE_WALK_ACCEL: f64 = 0.5;
/// Seeds of the trials pooled. A chain under a torque walk can pick up energy and spin (seed
/// 10 of these settings does); the trials are checked to stay slow.
const SEEDS: [u64; 8] = [1, 2, 3, 4, 5, 6, 7, 8];
const T_FROM: f64 = 1.0;
/// Family-wise probability that a consistent filter fails one of the checks.
const ALPHA: f64 = 0.01;

fn pendulum() -> LoadedModel {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/pendulum3");
    load_model_dir(&dir, Default::default()).expect("models/pendulum3")
}

fn walk_trial(model: &LoadedModel, seed: u64) -> Trial {
    let opts = SimOptions::own_model_walk(30.0, seed, GYRO_STD, ACC_STD, TORQUE_WALK_ACCEL);
    // a walk that spins the chain up needs another seed
    dynamocap_tests::simulate_within_speed(model, &opts, 5.0, &format!("seed {seed}"))
}

/// The filter told the truth (`SimOptions::own_model_config`), with the torque walk given and
/// the per-block NIS computed.
fn matched_config(torque_walk_accel: f64) -> RunConfig {
    let mut cfg = SimOptions::own_model_walk(30.0, 1, GYRO_STD, ACC_STD, torque_walk_accel)
        .own_model_config();
    cfg.filter.block_nis = true;
    cfg
}

fn run(model: &LoadedModel, trial: &Trial, cfg: &RunConfig) -> RunOutput {
    run_trial(model, trial, cfg, &RunOptions::default()).expect("run")
}

/// One pooled statistic: its name, mean, effective sample count and the tested interval.
struct Check {
    name: String,
    mean: f64,
    n_eff: f64,
    lo: f64,
    hi: f64,
}

impl Check {
    fn inside(&self) -> bool {
        self.mean >= self.lo && self.mean <= self.hi
    }
}

/// NEES per joint and state and NIS per block, pooled over the runs.
fn checks(model: &LoadedModel, runs: &[(Trial, RunOutput)]) -> Vec<Check> {
    let n_checks = 3 * model.dof() + runs[0].1.block_nis.len();
    let alpha = ALPHA / n_checks as f64;
    let mut out = Vec::new();
    for (j, info) in model.joint_info.iter().enumerate() {
        for what in ["q", "qd", "tau"] {
            let (mut sum, mut count, mut n_eff) = (0.0, 0usize, 0.0);
            for (trial, o) in runs {
                let truth = trial.column(&format!("{}.{what}", info.name)).unwrap();
                let o = &o.estimates;
                let (est, std) = match what {
                    "q" => (&o.q, &o.q_std),
                    "qd" => (&o.qd, &o.qd_std),
                    _ => (&o.tau, &o.tau_std),
                };
                let e: Vec<f64> = (0..o.t.len())
                    .filter(|&k| o.t[k] >= T_FROM)
                    .map(|k| (est[j][k] - truth[k]) / std[j][k])
                    .collect();
                sum += e.iter().map(|v| v * v).sum::<f64>();
                count += e.len();
                n_eff += effective_samples(&e);
            }
            let (lo, hi) = chi2_mean_interval_at(n_eff, alpha);
            out.push(Check {
                name: format!("NEES {}.{what}", info.name),
                mean: sum / count as f64,
                n_eff,
                lo,
                hi,
            });
        }
    }
    let blocks = runs[0].1.block_nis.len();
    for b in 0..blocks {
        let (mut sum, mut count, mut n_eff, mut dof) = (0.0, 0usize, 0.0, 3.0);
        for (_, o) in runs {
            let name = &o.block_nis[b].0;
            if name.ends_with(".encoder") || name.ends_with(".zero_torque") {
                dof = 1.0;
            }
            let t = &o.estimates.t;
            let x: Vec<f64> = (0..t.len())
                .filter(|&k| t[k] >= T_FROM)
                .map(|k| o.step_nis[k][b])
                .filter(|v| v.is_finite())
                .collect();
            if x.is_empty() {
                continue;
            }
            sum += x.iter().sum::<f64>();
            count += x.len();
            n_eff += effective_samples_of_series(&x);
        }
        if count == 0 {
            continue;
        }
        // the mean of N independent chi2(d) values is chi2(d N) / N
        let (lo, hi) = chi2_mean_interval_at(dof * n_eff, alpha);
        out.push(Check {
            name: format!("NIS {}", runs[0].1.block_nis[b].0),
            mean: sum / count as f64 / dof,
            n_eff,
            lo,
            hi,
        });
    }
    out
}

fn print(label: &str, cs: &[Check]) {
    for c in cs {
        eprintln!(
            "{label}: {} {:.3} (per degree of freedom; {:.0} effective samples, interval [{:.3}, {:.3}]){}",
            c.name,
            c.mean,
            c.n_eff,
            c.lo,
            c.hi,
            if c.inside() { "" } else { "  OUTSIDE" }
        );
    }
}

#[test]
fn filter_is_consistent_on_its_own_process_model() {
    let model = pendulum();
    let trials: Vec<Trial> = SEEDS.iter().map(|&s| walk_trial(&model, s)).collect();
    let cfg = matched_config(TORQUE_WALK_ACCEL);
    let runs: Vec<(Trial, RunOutput)> = trials
        .into_iter()
        .map(|t| {
            let o = run(&model, &t, &cfg);
            (t, o)
        })
        .collect();
    for (_, o) in &runs {
        assert_eq!(o.counters.recoveries, 0, "the filter needed recoveries");
    }
    let cs = checks(&model, &runs);
    print("matched", &cs);
    assert_eq!(cs.len(), 3 * model.dof() + 2 * model.imus.len());
    let bad: Vec<String> = cs
        .iter()
        .filter(|c| !c.inside())
        .map(|c| {
            format!(
                "{} {:.3} outside [{:.3}, {:.3}]",
                c.name, c.mean, c.lo, c.hi
            )
        })
        .collect();
    assert!(bad.is_empty(), "not consistent: {}", bad.join("; "));

    // The same checks catch a filter that misstates its torque noise (half and double the
    // truth): their power, on the same data.
    for scale in [0.5, 2.0] {
        let cfg = matched_config(scale * TORQUE_WALK_ACCEL);
        let runs: Vec<(Trial, RunOutput)> = runs
            .iter()
            .map(|(t, _)| (t.clone(), run(&model, t, &cfg)))
            .collect();
        let cs = checks(&model, &runs);
        let outside = cs.iter().filter(|c| !c.inside()).count();
        eprintln!(
            "torque noise x{scale}: {outside} of {} checks outside",
            cs.len()
        );
        assert!(
            outside > 0,
            "torque noise x{scale}: every check passed; the test has no power"
        );
    }
}

/// The smoother uses the Jacobian the jerk step propagated with: on the filter's own model it
/// must improve on the filter everywhere (more data per estimate, same model).
#[test]
fn smoother_with_the_jerk_step_improves_on_the_filter() {
    let model = pendulum();
    let trial = walk_trial(&model, 1);
    let cfg = matched_config(TORQUE_WALK_ACCEL);
    let opts = RunOptions {
        smooth: true,
        ..RunOptions::default()
    };
    let filtered = run(&model, &trial, &cfg);
    let smoothed = run_trial(&model, &trial, &cfg, &opts).expect("smoother");
    let f = dynamocap_host::pipeline::rmsd(&model, &trial, &filtered, T_FROM, None).unwrap();
    let s = dynamocap_host::pipeline::rmsd(&model, &trial, &smoothed, T_FROM, None).unwrap();
    for (a, b) in f.iter().zip(&s) {
        eprintln!(
            "{}: q {:.4} -> {:.4} deg, tau {:.4} -> {:.4} N m",
            a.joint, a.q_deg, b.q_deg, a.tau_nm, b.tau_nm
        );
        assert!(b.q_deg < a.q_deg, "{}: smoothed q worse", a.joint);
        assert!(b.tau_nm < a.tau_nm, "{}: smoothed tau worse", a.joint);
    }
}

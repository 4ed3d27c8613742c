//! Root-mean-square differences of a run's estimates against its trial's ground truth.

use crate::io::Trial;
use crate::pipeline::RunOutput;
use dynamocap_codegen::LoadedModel;

/// Root-mean-square differences per joint between estimates and truth columns
/// (`<joint>.q`, `.qd`, `.tau`) over the samples with `t >= t_from` and `mask` true.
#[derive(Clone, Debug, PartialEq)]
pub struct JointRmsd {
    /// Joint name.
    pub joint: String,
    /// Angle RMSD, degrees.
    pub q_deg: f64,
    /// Velocity RMSD, rad/s.
    pub qd_rad_s: f64,
    /// Torque RMSD, N m.
    pub tau_nm: f64,
}

/// RMSD per joint of a run against the truth columns of its trial; `None` if the trial has
/// no truth.
pub fn rmsd(
    model: &LoadedModel,
    trial: &Trial,
    out: &RunOutput,
    t_from: f64,
    mask: Option<&[f64]>,
) -> Option<Vec<JointRmsd>> {
    let mut res = Vec::new();
    for (j, info) in model.joint_info.iter().enumerate() {
        let q = trial.column(&format!("{}.q", info.name))?;
        let qd = trial.column(&format!("{}.qd", info.name));
        let tau = trial.column(&format!("{}.tau", info.name));
        let mut acc = [0.0f64; 3];
        let mut cnt = [0usize; 3];
        let e = &out.estimates;
        for k in 0..e.t.len() {
            if e.t[k] < t_from {
                continue;
            }
            if let Some(m) = mask {
                if m[k].is_nan() || m[k] <= 0.5 {
                    continue;
                }
            }
            let add = |a: &mut f64, c: &mut usize, e: f64| {
                if e.is_finite() {
                    *a += e * e;
                    *c += 1;
                }
            };
            add(&mut acc[0], &mut cnt[0], e.q[j][k] - q[k]);
            if let Some(c) = qd {
                add(&mut acc[1], &mut cnt[1], e.qd[j][k] - c[k]);
            }
            if let Some(c) = tau {
                add(&mut acc[2], &mut cnt[2], e.tau[j][k] - c[k]);
            }
        }
        let r = |i: usize| {
            if cnt[i] > 0 {
                (acc[i] / cnt[i] as f64).sqrt()
            } else {
                f64::NAN
            }
        };
        res.push(JointRmsd {
            joint: info.name.clone(),
            q_deg: r(0).to_degrees(),
            qd_rad_s: r(1),
            tau_nm: r(2),
        });
    }
    Some(res)
}

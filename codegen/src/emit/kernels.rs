//! The six kernel bodies of one model: the estimator's algorithms run on [`Sym`] with name
//! hints for the emitted `let`s, each rendered in its own context.

use super::algorithms::{sym_forward, sym_inverse, sym_mass_matrix, Factor};
use super::derivatives::sym_rnea_derivative_sections;
use super::graph::{Ex, Op};
use super::names::sanitize;
use super::render::{build, Body};
use super::symbolic::{cst, hint, hint_existing, indexed_outputs, val, var, Sym};
use crate::model::LoadedModel;
use dynamocap_estimator::dynamics::kinematics::{self, LinkState};
use dynamocap_estimator::dynamics::{rnea, sensors};
use dynamocap_estimator::BodyRef;

/// A rendered kernel: its body and its number of arithmetic statements.
pub(super) type Rendered = (String, usize);

/// The kernel bodies of a model (see the module doc of `emit` for what each computes).
pub(super) struct Kernels {
    /// `mass_matrix_kernel`.
    pub(super) mass_matrix: Rendered,
    /// `inverse_dynamics_kernel`.
    pub(super) inverse_dynamics: Rendered,
    /// `sensors_kernel`.
    pub(super) sensors: Rendered,
    /// `forward_dynamics_kernel`.
    pub(super) forward_dynamics: Rendered,
    /// `derivatives_kernel`, with its runtime arrays and the final assembly.
    pub(super) derivatives: Rendered,
    /// `forward_dynamics_derivatives_kernel`, likewise.
    pub(super) forward_dynamics_derivatives: Rendered,
}

/// Identifiers of the joints and of the links they move, for name hints.
struct Names {
    joints: Vec<String>,
    links: Vec<String>,
}

/// Names the link states `what` (`p`, `w`, `al`, `a`, `f`, `m`) after their links.
fn hint_links(links: &[LinkState<Sym>], names: &Names, what: &[&str]) {
    const AX: [&str; 3] = ["x", "y", "z"];
    for (i, l) in links.iter().enumerate() {
        let ln = &names.links[i];
        for (k, ax) in AX.iter().enumerate() {
            for w in what {
                let (s, p) = match *w {
                    "p" => (l.p_world.0[k], "p_world"),
                    "w" => (l.omega.0[k], "omega"),
                    "al" => (l.alpha.0[k], "alpha"),
                    "a" => (l.acc.0[k], "acc"),
                    "f" => (l.force.0[k], "force"),
                    "m" => (l.moment.0[k], "moment"),
                    _ => continue,
                };
                hint(s, format!("{p}_{ln}_{ax}"));
            }
        }
        for r in 0..3 {
            for c in 0..3 {
                hint(l.rot_world.0[r][c], format!("rot_world_{ln}_{r}{c}"));
                hint(l.rot_parent.0[r][c], format!("rot_{ln}_{r}{c}"));
            }
        }
    }
}

/// The input array `arr[0..n]`, named after the joints, seeded in directions `dir0 + i`.
fn inputs(n: usize, arr: &str, names: &Names, dir0: Option<usize>) -> Vec<Sym> {
    (0..n)
        .map(|i| {
            var(
                &format!("{arr}[{i}]"),
                format!("{arr}_{}", names.joints[i]),
                dir0.map(|d| d + i),
            )
        })
        .collect()
}

/// Names the sines and cosines of the joint angles `s_<joint>`, `c_<joint>`.
fn hint_trig(q: &[Sym], names: &Names) {
    for (i, s) in q.iter().enumerate() {
        let v = val(*s);
        hint_existing(&Op::Sin(v), format!("s_{}", names.joints[i]));
        hint_existing(&Op::Cos(v), format!("c_{}", names.joints[i]));
    }
}

/// The outputs `diag` and `pivots` for the factor check and, with a `prefix`, the factor.
fn factor_outputs(o: &mut Vec<(String, Ex)>, m: &[Vec<Sym>], f: &Factor, prefix: &str) {
    for (i, row) in m.iter().enumerate() {
        o.push((format!("diag[{i}]"), val(row[i])));
    }
    for (j, p) in f.pivots.iter().enumerate() {
        o.push((format!("pivots[{j}]"), val(*p)));
    }
    if !prefix.is_empty() {
        let n = m.len();
        for i in 0..n {
            for j in 0..n {
                o.push((format!("{prefix}[{}]", i * n + j), val(f.l[i][j])));
            }
        }
    }
}

/// Runs the algorithms symbolically and renders every kernel body of `model`.
pub(super) fn kernels(model: &LoadedModel) -> Kernels {
    let mbody = model.multibody();
    let n = model.dof();
    let ny = mbody.sensor_len();
    let names = Names {
        joints: model.joint_info.iter().map(|j| sanitize(&j.name)).collect(),
        links: model
            .joint_info
            .iter()
            .map(|j| sanitize(&j.child_link))
            .collect(),
    };
    let fresh_links = || vec![LinkState::<Sym>::new(); n];

    // mass matrix
    let (mass_body, mass_ops) = build(0, || {
        let q = inputs(n, "q", &names, None);
        let mut links = fresh_links();
        let m = sym_mass_matrix(&mbody, &q, &mut links);
        hint_trig(&q, &names);
        let mut o = Vec::new();
        for (i, row) in m.iter().enumerate() {
            for (j, x) in row.iter().enumerate() {
                if j <= i {
                    hint(*x, format!("m_{i}_{j}"));
                }
                o.push((format!("m[{}]", i * n + j), val(*x)));
            }
        }
        Body::new(o)
    });

    // inverse dynamics
    // the inputs (q, qd, qdd) and the kinematic pass that inverse dynamics and the sensors
    // share
    let moving_links = || {
        let q = inputs(n, "q", &names, None);
        let qd = inputs(n, "qd", &names, None);
        let qdd = inputs(n, "qdd", &names, None);
        let mut links = fresh_links();
        kinematics::positions(&mbody, &q, &mut links);
        kinematics::motion(&mbody, Some(&qd), &qdd, true, &mut links);
        (q, links)
    };
    let (id_body, id_ops) = build(0, || {
        let (q, mut links) = moving_links();
        let mut tau = vec![cst(0.0); n];
        rnea::backward(&mbody, &mut links, &mut tau);
        hint_trig(&q, &names);
        hint_links(&links, &names, &["w", "al", "a", "f", "m"]);
        Body::new(indexed_outputs("tau", &tau))
    });

    // sensors
    let (sens_body, sens_ops) = build(0, || {
        let (q, links) = moving_links();
        let mut y = vec![cst(0.0); ny];
        sensors::readings(&mbody, &links, &mut y);
        hint_trig(&q, &names);
        hint_links(&links, &names, &["p", "w", "al", "a"]);
        Body::new(indexed_outputs("y", &y))
    });

    // forward dynamics
    let (fd_body, fd_ops) = build(0, || {
        let q = inputs(n, "q", &names, None);
        let qd = inputs(n, "qd", &names, None);
        let tau = inputs(n, "tau", &names, None);
        let mut links = fresh_links();
        let (m, f, qdd) = sym_forward(&mbody, &q, &qd, &tau, &mut links);
        hint_trig(&q, &names);
        let mut o = Vec::new();
        for (i, x) in qdd.iter().enumerate() {
            hint(*x, format!("qdd_{}", names.joints[i]));
            o.push((format!("qdd[{i}]"), val(*x)));
        }
        factor_outputs(&mut o, &m, &f, "");
        Body::new(o)
    });

    // Forward-dynamics derivatives: the forward dynamics, then `d tau/d(q, qd)` in loops over
    // the derivative directions (see `sym_rnea_derivative_sections`) and
    // `d qdd/dx = -M^-1 d tau/dx`.
    let rnea_derivatives = |with_sensors: bool| {
        build(1, || {
            let q = inputs(n, "q", &names, None);
            let qd = inputs(n, "qd", &names, None);
            let tau = inputs(n, "tau", &names, None);
            let mut links = fresh_links();
            let (m, f, qdd) = sym_forward(&mbody, &q, &qd, &tau, &mut links);
            let mut o = Vec::new();
            if with_sensors {
                kinematics::positions(&mbody, &q, &mut links);
                kinematics::motion(&mbody, Some(&qd), &qdd, true, &mut links);
                let mut y = vec![cst(0.0); ny];
                sensors::readings(&mbody, &links, &mut y);
                hint_links(&links, &names, &["p", "w", "al", "a"]);
                for (r, yr) in y.iter().enumerate() {
                    o.push((format!("o.y[{r}]"), val(*yr)));
                }
            }
            hint_trig(&q, &names);
            let minv = sym_inverse(&f);
            for (i, x) in qdd.iter().enumerate() {
                hint(*x, format!("qdd_{}", names.joints[i]));
                o.push((format!("o.qdd[{i}]"), val(*x)));
            }
            factor_outputs(
                &mut o,
                &m,
                &f,
                if with_sensors { "o.mass_chol" } else { "" },
            );
            for (i, row) in minv.iter().enumerate() {
                for (c, x) in row.iter().enumerate() {
                    o.push((format!("o.dqdd_dtau[{}]", i * n + c), val(*x)));
                }
            }
            let sections = sym_rnea_derivative_sections(&mbody, &q, &qd, &qdd, with_sensors);
            Body {
                outputs: o,
                sections,
            }
        })
    };
    let (der_body, der_ops) = rnea_derivatives(true);
    let (fdd_body, fdd_ops) = rnea_derivatives(false);
    // runtime arrays of the loops (see `sym_rnea_derivative_sections`), declared when used
    let chain = mbody
        .joints
        .iter()
        .any(|j| matches!(j.parent, BodyRef::Joint(_)));
    let arrays = |nt: usize| {
        let wr = if chain {
            format!("    let mut wr = [[[S::zero(); 6]; {}]; {n}];\n", 2 * n)
        } else {
            String::new()
        };
        format!(
            "    let mut tan = [[[S::zero(); 9]; {nt}]; {n}];\n{wr}    \
             let mut dtau = [[S::zero(); {nd}]; {n}];\n",
            nd = 2 * n
        )
    };
    let fd_assembly = format!(
        "    neg_mul_cols(o.dqdd_dtau, &dtau, 0, o.dqdd_dq);\n    \
         neg_mul_cols(o.dqdd_dtau, &dtau, {n}, o.dqdd_dqd);\n"
    );
    let fdd_body = format!("{}{fdd_body}{fd_assembly}", arrays(2 * n));
    let moving_marker = mbody
        .markers
        .iter()
        .any(|m| matches!(m.body, BodyRef::Joint(_)));
    let pos_array = if !moving_marker {
        String::new()
    } else {
        format!("    let mut pos = [[[S::zero(); 12]; {n}]; {n}];\n")
    };
    let der_body = format!(
        "{}{pos_array}    let mut dy = [[S::zero(); {n3}]; {ny}];\n{der_body}{fd_assembly}    \
         sensor_assembly(&dy, o.dqdd_dq, o.dqdd_dqd, o.dqdd_dtau, o.dy_dq, o.dy_dqd, o.dy_dtau);\n",
        arrays(3 * n),
        n3 = 3 * n
    );
    Kernels {
        mass_matrix: (mass_body, mass_ops),
        inverse_dynamics: (id_body, id_ops),
        sensors: (sens_body, sens_ops),
        forward_dynamics: (fd_body, fd_ops),
        derivatives: (der_body, der_ops),
        forward_dynamics_derivatives: (fdd_body, fdd_ops),
    }
}

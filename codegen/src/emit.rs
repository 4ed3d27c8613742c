//! Emits straight-line Rust dynamics code for one validated model (RobCoGen style).
//!
//! The generator runs the estimator's own generic algorithms (kinematics, RNEA, sensors) on
//! a *symbolic* scalar [`Sym`]: every arithmetic operation records a node in a hash-consed
//! expression graph instead of computing a number. Constants of the model are folded,
//! structural zeros and ones are pruned (exact comparisons only), common subexpressions are
//! shared, and only what the outputs need is emitted. The symbolic scalar also carries
//! sparse forward-mode derivatives, so the exact Jacobians are emitted as plain code too
//! (no dual numbers at run time, and directions that are structurally zero cost nothing).
//!
//! The emitted module is `no_std`, heap-free, generic over the scalar (`S: Scalar`, so
//! `f32`, `f64` or a dual number), and implements [`dynamocap_estimator::DynamicsModel`]
//! for a unit struct:
//! - `mass_matrix`: the generic core's unit-acceleration RNEA columns, folded; the lower
//!   triangle is emitted and mirrored;
//! - `forward_dynamics`: `M`, the bias `RNEA(q, qd, 0)`, an unrolled Cholesky factor and the
//!   two triangular solves, fused into one function;
//! - `forward_dynamics_derivatives` (what Pinocchio's `computeABADerivatives` computes): the
//!   forward dynamics above, `M^-1 = L^-T L^-1` unrolled, then `d tau/d(q, qd)` of RNEA
//!   (the RNEA-derivative route: `d qdd/dx = -M^-1 d tau/dx`) as short loops over the
//!   derivative directions, link by link, whose loop-invariant coefficients are straight-line
//!   code before the loops (see `sym_rnea_derivative_sections`), and the dense product with
//!   `-M^-1` as a loop;
//! - `derivatives`: the same, plus the sensor readings and their partials in the `3n`
//!   directions `(q, qd, qdd)` by the same loops (motion tangents in the qdd directions too,
//!   pose tangents for markers), and the same assembly as `GenericModel::derivatives`
//!   (`d y/dx += d y/d qdd d qdd/dx`, `d y/d tau = d y/d qdd M^-1`) as a loop.
//!
//! Straight-line kernels are emitted depth-first from the outputs (each value shortly before
//! its first use); the kernels with loops in creation order (see `render`). Fully unrolled derivative code is large (about 100 KB of x86 code
//! for a 6-DoF arm with dense joint rotations), runs from outside the instruction cache and
//! costs flash on the MCU; the loops keep the per-direction work small and cached.

// The symbolic linear algebra below mirrors the numeric kernels index for index.
#![allow(clippy::needless_range_loop)]

use crate::load::LoadedModel;
use dynamocap_estimator::dynamics::kinematics::{self, LinkState};
use dynamocap_estimator::dynamics::{rnea, sensors};
use dynamocap_estimator::{BodyRef, Joint, JointKind, Mat3, Multibody, Scalar, Vec3};
use std::cell::RefCell;
use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};
use std::path::Path;

// ---------------------------------------------------------------------------------------
// Expression graph
// ---------------------------------------------------------------------------------------

/// A scalar expression: structural zero, a folded constant (never 0.0; `-0.0` counts as
/// zero) or a node of the graph.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
enum Ex {
    Zero,
    C(u64),
    N(u32),
}

impl Ex {
    fn c(x: f64) -> Ex {
        if x == 0.0 {
            Ex::Zero
        } else {
            Ex::C(x.to_bits())
        }
    }
    fn val(self) -> Option<f64> {
        match self {
            Ex::Zero => Some(0.0),
            Ex::C(b) => Some(f64::from_bits(b)),
            Ex::N(_) => None,
        }
    }
}

#[derive(Clone, PartialEq, Eq, Hash, Debug)]
enum Op {
    In(String),
    Add(Ex, Ex),
    Sub(Ex, Ex),
    Mul(Ex, Ex),
    Neg(Ex),
    Div(Ex, Ex),
    Sin(Ex),
    Cos(Ex),
    Sqrt(Ex),
}

impl Op {
    fn args(&self) -> [Option<Ex>; 2] {
        match *self {
            Op::In(_) => [None, None],
            Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) | Op::Div(a, b) => [Some(a), Some(b)],
            Op::Neg(a) | Op::Sin(a) | Op::Cos(a) | Op::Sqrt(a) => [Some(a), None],
        }
    }
}

#[derive(Default)]
struct Graph {
    ops: Vec<Op>,
    map: HashMap<Op, u32>,
    hint: Vec<Option<String>>,
}

impl Graph {
    fn node(&mut self, op: Op) -> Ex {
        if let Some(&i) = self.map.get(&op) {
            return Ex::N(i);
        }
        let i = self.ops.len() as u32;
        self.ops.push(op.clone());
        self.hint.push(None);
        self.map.insert(op, i);
        Ex::N(i)
    }
    fn op(&self, e: Ex) -> Option<&Op> {
        match e {
            Ex::N(i) => Some(&self.ops[i as usize]),
            _ => None,
        }
    }
    fn neg_of(&self, e: Ex) -> Option<Ex> {
        match self.op(e) {
            Some(Op::Neg(x)) => Some(*x),
            _ => None,
        }
    }
    fn input(&mut self, name: &str, hint: String) -> Ex {
        let e = self.node(Op::In(name.to_string()));
        self.set_hint(e, hint);
        e
    }
    fn set_hint(&mut self, e: Ex, h: String) {
        if let Ex::N(i) = e {
            let slot = &mut self.hint[i as usize];
            if slot.is_none() {
                *slot = Some(h);
            }
        }
    }
    fn add(&mut self, a: Ex, b: Ex) -> Ex {
        match (a.val(), b.val()) {
            (Some(x), Some(y)) => return Ex::c(x + y),
            (Some(0.0), _) => return b,
            (_, Some(0.0)) => return a,
            _ => {}
        }
        if let Some(y) = self.neg_of(b) {
            return self.sub(a, y);
        }
        if let Some(x) = self.neg_of(a) {
            return self.sub(b, x);
        }
        // Rodrigues' diagonal on a coordinate axis: c + (1 - c) = 1 (to rounding)
        for (x, y) in [(a, b), (b, a)] {
            if let Some(Op::Sub(one, z)) = self.op(y) {
                if one.val() == Some(1.0) && *z == x {
                    return Ex::c(1.0);
                }
            }
        }
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        self.node(Op::Add(a, b))
    }
    fn sub(&mut self, a: Ex, b: Ex) -> Ex {
        match (a.val(), b.val()) {
            (Some(x), Some(y)) => return Ex::c(x - y),
            (_, Some(0.0)) => return a,
            (Some(0.0), _) => return self.neg(b),
            _ => {}
        }
        if a == b {
            // x - x = 0 for every finite x (a structural zero of the algorithm)
            return Ex::Zero;
        }
        if let Some(y) = self.neg_of(b) {
            return self.add(a, y);
        }
        if let Some(x) = self.neg_of(a) {
            // -x - b = -(x + b)
            let s = self.add(x, b);
            return self.neg(s);
        }
        self.node(Op::Sub(a, b))
    }
    fn neg(&mut self, a: Ex) -> Ex {
        if let Some(x) = a.val() {
            return Ex::c(-x);
        }
        match self.op(a) {
            Some(Op::Neg(x)) => *x,
            Some(Op::Sub(x, y)) => {
                let (x, y) = (*x, *y);
                self.sub(y, x)
            }
            _ => self.node(Op::Neg(a)),
        }
    }
    fn mul(&mut self, a: Ex, b: Ex) -> Ex {
        // constants first
        let (a, b) = if b.val().is_some() && a.val().is_none() {
            (b, a)
        } else {
            (a, b)
        };
        match (a.val(), b.val()) {
            (Some(x), Some(y)) => return Ex::c(x * y),
            (Some(0.0), _) => return Ex::Zero,
            (Some(1.0), _) => return b,
            (Some(-1.0), _) => return self.neg(b),
            _ => {}
        }
        // pull negations out, fold constant chains
        if let Some(y) = self.neg_of(b) {
            let p = self.mul(a, y);
            return self.neg(p);
        }
        if let Some(x) = self.neg_of(a) {
            let p = self.mul(x, b);
            return self.neg(p);
        }
        if let Some(k) = a.val() {
            if let Some(Op::Mul(c2, y)) = self.op(b) {
                if let Some(k2) = c2.val() {
                    let y = *y;
                    return self.mul(Ex::c(k * k2), y);
                }
            }
            return self.node(Op::Mul(a, b));
        }
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        self.node(Op::Mul(a, b))
    }
    fn div(&mut self, a: Ex, b: Ex) -> Ex {
        match (a.val(), b.val()) {
            (Some(x), Some(y)) => return Ex::c(x / y),
            (Some(0.0), _) => return Ex::Zero,
            (_, Some(1.0)) => return a,
            _ => {}
        }
        self.node(Op::Div(a, b))
    }
    fn sin(&mut self, a: Ex) -> Ex {
        match a.val() {
            Some(x) => Ex::c(x.sin()),
            None => self.node(Op::Sin(a)),
        }
    }
    fn cos(&mut self, a: Ex) -> Ex {
        match a.val() {
            Some(x) => Ex::c(x.cos()),
            None => self.node(Op::Cos(a)),
        }
    }
    fn sqrt(&mut self, a: Ex) -> Ex {
        match a.val() {
            Some(x) => Ex::c(x.sqrt()),
            None => self.node(Op::Sqrt(a)),
        }
    }
}

// ---------------------------------------------------------------------------------------
// Symbolic scalar with sparse forward-mode derivatives
// ---------------------------------------------------------------------------------------

struct Entry {
    v: Ex,
    d: Option<Box<[Ex]>>,
}

struct Ctx {
    g: Graph,
    ndir: usize,
    entries: Vec<Entry>,
}

thread_local! {
    static CTX: RefCell<Option<Ctx>> = const { RefCell::new(None) };
}

fn with<T>(f: impl FnOnce(&mut Ctx) -> T) -> T {
    CTX.with(|c| {
        f(c.borrow_mut()
            .as_mut()
            .expect("symbolic context not active"))
    })
}

/// The symbolic scalar the generator runs the estimator's algorithms on: a handle to a
/// value expression and its derivatives in the active emission context.
///
/// Only meaningful inside the generator; `re()` has no numeric value and panics.
#[derive(Clone, Copy, Debug)]
pub struct Sym(u32);

impl Ctx {
    fn push(&mut self, v: Ex, d: Option<Box<[Ex]>>) -> Sym {
        let d = d.filter(|d| d.iter().any(|e| *e != Ex::Zero));
        self.entries.push(Entry { v, d });
        Sym(self.entries.len() as u32 - 1)
    }
    fn get(&self, s: Sym) -> (Ex, Option<Box<[Ex]>>) {
        let e = &self.entries[s.0 as usize];
        (e.v, e.d.clone())
    }
    fn value(&self, s: Sym) -> Ex {
        self.entries[s.0 as usize].v
    }
    fn deriv(&self, s: Sym, k: usize) -> Ex {
        match &self.entries[s.0 as usize].d {
            Some(d) => d[k],
            None => Ex::Zero,
        }
    }
    fn lin(&mut self, a: Sym, b: Sym, sign: f64) -> Sym {
        let (av, ad) = self.get(a);
        let (bv, bd) = self.get(b);
        let g = &mut self.g;
        let v = if sign > 0.0 {
            g.add(av, bv)
        } else {
            g.sub(av, bv)
        };
        let d = match (ad, bd) {
            (None, None) => None,
            (Some(x), None) => Some(x),
            (None, Some(y)) => Some(if sign > 0.0 {
                y
            } else {
                y.iter().map(|e| g.neg(*e)).collect()
            }),
            (Some(x), Some(y)) => Some(
                x.iter()
                    .zip(y.iter())
                    .map(|(p, q)| {
                        if sign > 0.0 {
                            g.add(*p, *q)
                        } else {
                            g.sub(*p, *q)
                        }
                    })
                    .collect(),
            ),
        };
        self.push(v, d)
    }
    fn mul(&mut self, a: Sym, b: Sym) -> Sym {
        let (av, ad) = self.get(a);
        let (bv, bd) = self.get(b);
        let g = &mut self.g;
        let v = g.mul(av, bv);
        let d = match (ad, bd) {
            (None, None) => None,
            (Some(x), None) => Some(x.iter().map(|e| g.mul(*e, bv)).collect()),
            (None, Some(y)) => Some(y.iter().map(|e| g.mul(av, *e)).collect()),
            (Some(x), Some(y)) => Some(
                x.iter()
                    .zip(y.iter())
                    .map(|(p, q)| {
                        let l = g.mul(*p, bv);
                        let r = g.mul(av, *q);
                        g.add(l, r)
                    })
                    .collect(),
            ),
        };
        self.push(v, d)
    }
    fn div(&mut self, a: Sym, b: Sym) -> Sym {
        let (av, ad) = self.get(a);
        let (bv, bd) = self.get(b);
        let g = &mut self.g;
        let v = g.div(av, bv);
        let n = self.ndir;
        let d = if ad.is_none() && bd.is_none() {
            None
        } else {
            let z = vec![Ex::Zero; n].into_boxed_slice();
            let (x, y) = (ad.unwrap_or_else(|| z.clone()), bd.unwrap_or(z));
            Some(
                x.iter()
                    .zip(y.iter())
                    .map(|(p, q)| {
                        let t = g.mul(v, *q);
                        let num = g.sub(*p, t);
                        g.div(num, bv)
                    })
                    .collect(),
            )
        };
        self.push(v, d)
    }
    /// `f(a)` with derivative factor `df` (an expression) applied to `a`'s derivatives.
    fn chain(&mut self, a: Sym, v: Ex, df: Ex) -> Sym {
        let (_, ad) = self.get(a);
        let g = &mut self.g;
        let d = ad.map(|x| x.iter().map(|e| g.mul(*e, df)).collect());
        self.push(v, d)
    }
}

fn cst(x: f64) -> Sym {
    with(|c| c.push(Ex::c(x), None))
}

impl Add for Sym {
    type Output = Sym;
    fn add(self, o: Sym) -> Sym {
        with(|c| c.lin(self, o, 1.0))
    }
}
impl Sub for Sym {
    type Output = Sym;
    fn sub(self, o: Sym) -> Sym {
        with(|c| c.lin(self, o, -1.0))
    }
}
impl Mul for Sym {
    type Output = Sym;
    fn mul(self, o: Sym) -> Sym {
        with(|c| c.mul(self, o))
    }
}
impl Div for Sym {
    type Output = Sym;
    fn div(self, o: Sym) -> Sym {
        with(|c| c.div(self, o))
    }
}
impl Neg for Sym {
    type Output = Sym;
    fn neg(self) -> Sym {
        cst(0.0) - self
    }
}
impl AddAssign for Sym {
    fn add_assign(&mut self, o: Sym) {
        *self = *self + o;
    }
}
impl SubAssign for Sym {
    fn sub_assign(&mut self, o: Sym) {
        *self = *self - o;
    }
}
impl MulAssign for Sym {
    fn mul_assign(&mut self, o: Sym) {
        *self = *self * o;
    }
}

impl Scalar for Sym {
    type Real = f64;
    fn cst(r: f64) -> Sym {
        cst(r)
    }
    fn re(self) -> f64 {
        panic!("Sym has no numeric value")
    }
    fn scale(self, r: f64) -> Sym {
        self * cst(r)
    }
    fn sin(self) -> Sym {
        with(|c| {
            let v = c.value(self);
            let s = c.g.sin(v);
            let co = c.g.cos(v);
            c.chain(self, s, co)
        })
    }
    fn cos(self) -> Sym {
        with(|c| {
            let v = c.value(self);
            let s = c.g.sin(v);
            let co = c.g.cos(v);
            let ms = c.g.neg(s);
            c.chain(self, co, ms)
        })
    }
    fn sqrt(self) -> Sym {
        with(|c| {
            let v = c.value(self);
            let r = c.g.sqrt(v);
            let d = c.g.div(Ex::c(0.5), r);
            c.chain(self, r, d)
        })
    }
}

/// A symbolic input variable `name` (e.g. `q[3]`), seeded in derivative direction `dir`.
fn var(name: &str, hint: String, dir: Option<usize>) -> Sym {
    with(|c| {
        let v = c.g.input(name, hint);
        let d = dir.map(|k| {
            let mut d = vec![Ex::Zero; c.ndir];
            d[k] = Ex::c(1.0);
            d.into_boxed_slice()
        });
        c.push(v, d)
    })
}

/// A symbolic variable whose value is an existing expression, seeded in direction `dir`.
fn seeded(value: Sym, dir: usize) -> Sym {
    with(|c| {
        let v = c.value(value);
        let mut d = vec![Ex::Zero; c.ndir];
        d[dir] = Ex::c(1.0);
        c.push(v, Some(d.into_boxed_slice()))
    })
}

fn val(s: Sym) -> Ex {
    with(|c| c.value(s))
}
/// The outputs `name[i] = values[i]`.
fn indexed_outputs(name: &str, values: &[Sym]) -> Vec<(String, Ex)> {
    values
        .iter()
        .enumerate()
        .map(|(i, v)| (format!("{name}[{i}]"), val(*v)))
        .collect()
}
fn hint(s: Sym, h: String) {
    with(|c| {
        let v = c.value(s);
        c.g.set_hint(v, h)
    })
}

// ---------------------------------------------------------------------------------------
// Emission of one function body
// ---------------------------------------------------------------------------------------

/// One generated function: its outputs (target place expressions and their values).
struct Body {
    outputs: Vec<(String, Ex)>,
    /// Code after the straight-line part, in order: loops over derivative directions and
    /// straight-line corrections (see [`Section`]).
    sections: Vec<Section>,
}

impl Body {
    fn new(outputs: Vec<(String, Ex)>) -> Body {
        Body {
            outputs,
            sections: Vec::new(),
        }
    }
}

/// A part of a generated function after its straight-line code: with a `head` (`for d in
/// [..] {`, see [`loop_head`]), a loop whose body computes the outputs that depend on loop inputs (runtime array
/// elements indexed by `d`, see [`is_loop_input`]); everything loop-invariant is computed
/// once before all sections. Outputs are `(place, value, accumulate)`: `place = value` or
/// `place += value`.
struct Section {
    head: Option<String>,
    outputs: Vec<(String, Ex, bool)>,
}

fn lit(x: f64) -> String {
    format!("r({x:?})")
}

fn sanitize(s: &str) -> String {
    let mut o: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect();
    if o.is_empty() || o.starts_with(|c: char| c.is_ascii_digit()) {
        o.insert(0, '_');
    }
    o
}

/// Runs `f` in a fresh symbolic context with `ndir` derivative directions and renders the
/// statements that compute its outputs. Returns the body text and the number of emitted
/// arithmetic statements.
fn build(ndir: usize, f: impl FnOnce() -> Body) -> (String, usize) {
    CTX.with(|c| {
        *c.borrow_mut() = Some(Ctx {
            g: Graph::default(),
            ndir,
            entries: Vec::new(),
        })
    });
    let body = f();
    let ctx = CTX.with(|c| c.borrow_mut().take()).expect("context");
    render(&ctx.g, &body)
}

/// Marks the nodes the given outputs depend on.
fn live_set<'a>(g: &Graph, outputs: impl Iterator<Item = &'a Ex>) -> Vec<bool> {
    let n = g.ops.len();
    let mut live = vec![false; n];
    let mut stack: Vec<u32> = outputs
        .filter_map(|e| match e {
            Ex::N(i) => Some(*i),
            _ => None,
        })
        .collect();
    while let Some(i) = stack.pop() {
        if live[i as usize] {
            continue;
        }
        live[i as usize] = true;
        for a in g.ops[i as usize].args().into_iter().flatten() {
            if let Ex::N(j) = a {
                if !live[j as usize] {
                    stack.push(j);
                }
            }
        }
    }
    live
}

/// Marks a loop-variant input: runtime array elements read inside an emitted loop are named
/// with the loop index `[d]`.
fn is_loop_input(name: &str) -> bool {
    name.contains("[d]")
}

/// Depth-first post-order from `roots` over the nodes not yet `done` (and, with `only`,
/// within that set): each value is computed shortly before its first use, so live ranges
/// stay short (fewer register spills in long straight-line code than creation order,
/// which interleaves all derivative directions).
fn dfs_order(g: &Graph, roots: &[Ex], done: &mut [bool], only: Option<&[bool]>) -> Vec<usize> {
    let mut order = Vec::new();
    let mut stack: Vec<(u32, bool)> = Vec::new();
    let skip = |j: usize, done: &[bool]| done[j] || only.is_some_and(|o| !o[j]);
    for e in roots {
        let Ex::N(root) = *e else { continue };
        if skip(root as usize, done) {
            continue;
        }
        stack.push((root, false));
        while let Some((i, expanded)) = stack.pop() {
            if done[i as usize] {
                continue;
            }
            if expanded {
                done[i as usize] = true;
                order.push(i as usize);
                continue;
            }
            stack.push((i, true));
            for a in g.ops[i as usize].args().into_iter().flatten().rev() {
                if let Ex::N(j) = a {
                    if !skip(j as usize, done) {
                        stack.push((j, false));
                    }
                }
            }
        }
    }
    order
}

fn render(g: &Graph, body: &Body) -> (String, usize) {
    let n = g.ops.len();
    let all_roots: Vec<Ex> = body
        .outputs
        .iter()
        .map(|(_, e)| *e)
        .chain(
            body.sections
                .iter()
                .flat_map(|s| s.outputs.iter().map(|o| o.1)),
        )
        .collect();
    let live = live_set(g, all_roots.iter());
    // loop-variant nodes: depend on a loop input (creation order is topological)
    let mut variant = vec![false; n];
    for i in 0..n {
        variant[i] = match &g.ops[i] {
            Op::In(name) => is_loop_input(name),
            op => op
                .args()
                .into_iter()
                .flatten()
                .any(|a| matches!(a, Ex::N(j) if variant[j as usize])),
        };
    }
    let mut names: Vec<String> = vec![String::new(); n];
    let mut used = HashSet::new();
    for i in 0..n {
        if !live[i] {
            continue;
        }
        let base = match &g.hint[i] {
            Some(h) if !variant[i] => sanitize(h),
            _ => format!("t{i}"),
        };
        let mut name = base.clone();
        if used.contains(&name) {
            name = format!("{base}_{i}");
        }
        used.insert(name.clone());
        names[i] = name;
    }
    let arg = |e: Ex| -> String {
        match e {
            Ex::Zero => "S::zero()".to_string(),
            Ex::C(b) => format!("S::cst({})", lit(f64::from_bits(b))),
            Ex::N(i) => names[i as usize].clone(),
        }
    };
    let stmt = |i: usize| -> String {
        let rhs = match &g.ops[i] {
            Op::In(s) => s.clone(),
            Op::Add(a, b) => match (a.val(), b.val()) {
                (Some(_), None) => format!("{} + {}", arg(*b), arg(*a)),
                _ => format!("{} + {}", arg(*a), arg(*b)),
            },
            Op::Sub(a, b) => format!("{} - {}", arg(*a), arg(*b)),
            Op::Mul(a, b) => match (a.val(), b.val()) {
                (Some(k), None) => format!("{}.scale({})", arg(*b), lit(k)),
                (None, Some(k)) => format!("{}.scale({})", arg(*a), lit(k)),
                _ => format!("{} * {}", arg(*a), arg(*b)),
            },
            Op::Neg(a) => format!("-{}", arg(*a)),
            Op::Div(a, b) => format!("{} / {}", arg(*a), arg(*b)),
            Op::Sin(a) => format!("{}.sin()", arg(*a)),
            Op::Cos(a) => format!("{}.cos()", arg(*a)),
            Op::Sqrt(a) => format!("{}.sqrt()", arg(*a)),
        };
        format!("let {} = {};", names[i], rhs)
    };
    let is_op = |i: &&usize| !matches!(g.ops[**i], Op::In(_));
    // Loop-invariant nodes first (the outputs' values, then what each section needs from
    // outside its loop), then each section's loop body.
    let invariant: Vec<bool> = variant.iter().map(|v| !v).collect();
    let mut done = vec![false; n];
    let mut primal = dfs_order(
        g,
        &body.outputs.iter().map(|o| o.1).collect::<Vec<_>>(),
        &mut done,
        Some(&invariant),
    );
    for sec in &body.sections {
        let roots: Vec<Ex> = sec.outputs.iter().map(|o| o.1).collect();
        let sec_live = live_set(g, roots.iter());
        let frontier: Vec<Ex> = (0..n)
            .filter(|&i| sec_live[i] && !variant[i])
            .map(|i| Ex::N(i as u32))
            .collect();
        primal.extend(dfs_order(g, &frontier, &mut done, None));
    }
    if !body.sections.is_empty() {
        // With the derivative directions in loops, the straight-line part holds only values
        // (and loop coefficients) and the algorithm's own (creation) order measured as fast or
        // faster (KUKA `derivatives` f64 about 9 % faster); depth-first pays off when
        // unrolled code interleaves many derivative directions.
        primal.sort_unstable();
    }
    let mut count = primal.iter().filter(is_op).count();
    // Straight-line code in blocks of CHUNK statements, each returning the values used after
    // it: a flat sequence of thousands of `let`s nests as many lexical scopes, which
    // overflows the stack of LLVM's debug-info writer; blocks keep the nesting shallow.
    const CHUNK: usize = 256;
    let mut last_use = vec![0usize; n];
    for (pos, &i) in primal.iter().enumerate() {
        for a in g.ops[i].args().into_iter().flatten() {
            if let Ex::N(j) = a {
                last_use[j as usize] = pos;
            }
        }
    }
    for e in &all_roots {
        if let Ex::N(j) = e {
            last_use[*j as usize] = usize::MAX;
        }
    }
    for i in 0..n {
        if variant[i] && live[i] {
            for a in g.ops[i].args().into_iter().flatten() {
                if let Ex::N(j) = a {
                    last_use[j as usize] = usize::MAX;
                }
            }
        }
    }
    let mut out = String::new();
    if primal.len() <= CHUNK {
        for &i in &primal {
            let _ = writeln!(out, "    {}", stmt(i));
        }
    } else {
        for (c, chunk) in primal.chunks(CHUNK).enumerate() {
            let end = (c + 1) * CHUNK;
            let exported: Vec<&str> = chunk
                .iter()
                .filter(|&&i| last_use[i] >= end)
                .map(|&i| names[i].as_str())
                .collect();
            let list = exported.join(", ");
            if exported.is_empty() {
                let _ = writeln!(out, "    {{");
            } else {
                let _ = writeln!(out, "    let [{list}] = {{");
            }
            for &i in chunk {
                let _ = writeln!(out, "        {}", stmt(i));
            }
            if exported.is_empty() {
                let _ = writeln!(out, "    }}");
            } else {
                let _ = writeln!(out, "        [{list}]\n    }};");
            }
        }
    }
    for sec in &body.sections {
        let roots: Vec<Ex> = sec.outputs.iter().map(|o| o.1).collect();
        // variant values are computed afresh in each loop
        let mut sec_done = done.clone();
        let inner = dfs_order(g, &roots, &mut sec_done, None);
        count += inner.iter().filter(is_op).count();
        let ind = if sec.head.is_some() {
            "        "
        } else {
            "    "
        };
        if let Some(h) = &sec.head {
            let _ = writeln!(out, "    {h}");
        }
        for &i in &inner {
            let _ = writeln!(out, "{ind}{}", stmt(i));
        }
        for (place, e, acc) in &sec.outputs {
            let op = if *acc { "+=" } else { "=" };
            let _ = writeln!(out, "{ind}{place} {op} {};", arg(*e));
        }
        if sec.head.is_some() {
            let _ = writeln!(out, "    }}");
        }
    }
    for (place, e) in &body.outputs {
        let _ = writeln!(out, "    {place} = {};", arg(*e));
    }
    (out, count)
}

// ---------------------------------------------------------------------------------------
// The algorithms, run symbolically
// ---------------------------------------------------------------------------------------

struct Names {
    joints: Vec<String>,
    links: Vec<String>,
}

fn mb(m: &LoadedModel) -> Multibody<'_, f64> {
    m.multibody()
}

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

fn hint_trig(q: &[Sym], names: &Names) {
    with(|c| {
        for (i, s) in q.iter().enumerate() {
            let v = c.value(*s);
            if let Some(&si) = c.g.map.get(&Op::Sin(v)) {
                c.g.set_hint(Ex::N(si), format!("s_{}", names.joints[i]));
            }
            if let Some(&ci) = c.g.map.get(&Op::Cos(v)) {
                c.g.set_hint(Ex::N(ci), format!("c_{}", names.joints[i]));
            }
        }
    });
}

/// Lower triangle of `M(q)` (`m[i][j]`, `i >= j`), from unit-acceleration RNEA columns.
fn sym_mass_matrix(
    model: &Multibody<'_, f64>,
    q: &[Sym],
    links: &mut [LinkState<Sym>],
) -> Vec<Vec<Sym>> {
    let n = q.len();
    kinematics::positions(model, q, links);
    let mut m = vec![vec![cst(0.0); n]; n];
    let mut tau = vec![cst(0.0); n];
    for c in 0..n {
        let qdd: Vec<Sym> = (0..n)
            .map(|i| cst(if i == c { 1.0 } else { 0.0 }))
            .collect();
        kinematics::motion(model, None, &qdd, false, links);
        rnea::backward(model, links, &mut tau);
        for i in c..n {
            m[i][c] = tau[i];
            m[c][i] = tau[i];
        }
    }
    m
}

// ---------------------------------------------------------------------------------------
// Forward dynamics derivatives with loops over derivative directions
// ---------------------------------------------------------------------------------------

/// A value-only symbol of an expression.
fn vsym(e: Ex) -> Sym {
    with(|c| c.push(e, None))
}

/// A symbol with value `v` and derivative `dv` in the single direction of a loop body.
fn tsym(v: Ex, dv: Ex) -> Sym {
    with(|c| {
        debug_assert_eq!(c.ndir, 1);
        c.push(v, Some(vec![dv].into_boxed_slice()))
    })
}

fn set_ndir(k: usize) {
    with(|c| c.ndir = k)
}

/// A loop input: the runtime array element `name` (which contains the loop index `[d]`).
fn loop_in(name: String) -> Ex {
    debug_assert!(is_loop_input(&name));
    with(|c| c.g.node(Op::In(name)))
}

fn dv(s: Sym, k: usize) -> Ex {
    with(|c| c.deriv(s, k))
}

/// Tangent symbols of a vector: primal values `v`, derivatives from the loop inputs
/// `{arr}[{k0 + k}]`.
fn tvec(v: &Vec3<Sym>, arr: &str, k0: usize) -> Vec3<Sym> {
    Vec3([0, 1, 2].map(|k| tsym(val(v.0[k]), loop_in(format!("{arr}[{}]", k0 + k)))))
}

/// `R_parent_link`, `r_parent_link` of joint `j` at `q`, as [`kinematics::positions`].
fn joint_transform(j: &Joint<f64>, q: Sym) -> (Mat3<Sym>, Vec3<Sym>) {
    match j.kind {
        JointKind::Revolute => {
            let (s, c) = q.sin_cos();
            let rj = Mat3::axis_angle(&j.axis, s, c);
            (
                j.rot_parent_joint.mul_mat_s(&rj),
                Vec3::cst(j.r_parent_joint),
            )
        }
        JointKind::Prismatic => {
            let d = j.rot_parent_joint.apply(&j.axis.times(q));
            (
                Mat3::cst(&j.rot_parent_joint),
                d.add_real(&j.r_parent_joint),
            )
        }
    }
}

/// One link of [`kinematics::motion`] (with velocity and gravity): the link's angular
/// velocity, angular acceleration and acceleration from its parent's.
#[allow(clippy::too_many_arguments)]
fn motion_step(
    j: &Joint<f64>,
    w_p: Vec3<Sym>,
    al_p: Vec3<Sym>,
    a_p: Vec3<Sym>,
    rt: &Mat3<Sym>,
    r: &Vec3<Sym>,
    qd: Sym,
    qdd: Sym,
) -> [Vec3<Sym>; 3] {
    let a_o = a_p + al_p.cross(r) + w_p.cross(&w_p.cross(r));
    let w_c = rt.tr_mul_vec(&w_p);
    let al_c = rt.tr_mul_vec(&al_p);
    let a_c = rt.tr_mul_vec(&a_o);
    match j.kind {
        JointKind::Revolute => {
            let wj = j.axis.times(qd);
            let alpha = al_c + j.axis.times(qdd) + w_c.cross(&wj);
            [w_c + wj, alpha, a_c]
        }
        JointKind::Prismatic => {
            let vj = j.axis.times(qd);
            let acc = a_c + j.axis.times(qdd) + w_c.cross(&vj).scale(2.0);
            [w_c, al_c, acc]
        }
    }
}

/// The link's own wrench (force, moment about its origin) from its motion, as
/// [`rnea::backward`].
fn own_wrench(j: &Joint<f64>, w: Vec3<Sym>, al: Vec3<Sym>, acc: Vec3<Sym>) -> [Vec3<Sym>; 2] {
    let a_com = acc + al.cross_real(&j.com) + w.cross(&w.cross_real(&j.com));
    let f_own = a_com.scale(j.mass);
    let iw = j.inertia_com.apply(&w);
    let n_own = j.inertia_com.apply(&al) + w.cross(&iw) - f_own.cross_real(&j.com);
    [f_own, n_own]
}

/// A child's wrench in its parent's frame.
fn propagate(rp: &Mat3<Sym>, rr: &Vec3<Sym>, f: &Vec3<Sym>, m: &Vec3<Sym>) -> [Vec3<Sym>; 2] {
    let f_p = rp.mul_vec(f);
    let m_p = rp.mul_vec(m) + rr.cross(&f_p);
    [f_p, m_p]
}

fn joint_tau(j: &Joint<f64>, f: &Vec3<Sym>, m: &Vec3<Sym>) -> Sym {
    match j.kind {
        JointKind::Revolute => m.dot_real(&j.axis),
        JointKind::Prismatic => f.dot_real(&j.axis),
    }
}

/// The opening of a loop over the directions `ds` (a block for a single one).
fn loop_head(ds: &[usize]) -> String {
    if let [d] = ds {
        return format!("{{\n        let d = {d};");
    }
    let items: Vec<String> = ds.iter().map(|d| d.to_string()).collect();
    format!("for d in [{}] {{", items.join(", "))
}

/// `d tau / d(q, qd)` at `(q, qd, qdd)` into the runtime array `dtau[i][d]` (directions
/// `d < n`: `q[d]`, `d >= n`: `qd[d - n]`), as loops over the directions instead of
/// straight-line forward mode: per link, the tangent of the motion (`tan[i][d]`: angular
/// velocity, angular acceleration, acceleration) is a linear map of the parent's and the
/// tangent of the transmitted wrench (`wr[i][d]`: force, moment) a linear map of the link's
/// motion tangent and the children's wrench tangents; their coefficients are loop-invariant
/// (computed once, before the loops), the loop bodies are short. The link's own directions
/// (`q[i]` and `qd[i]` seed its motion; `q[i]` also rotates its wrench into the parent's
/// frame) are straight-line corrections. Directions without any effect (e.g. a vertical
/// first axis under gravity) are left out. Much less code than unrolled forward mode in
/// `2n` directions, which matters for the instruction cache and the MCU's flash.
///
/// With `with_sensors`, also the sensor partials `dy[r][d]` (directions `d >= 2n`: `qdd[d - 2n]`):
/// motion tangents in the qdd directions for the links that carry IMUs (or have them
/// downstream), world-pose tangents `pos[i][d]` (rotation row-major, origin) in the q
/// directions for the links with markers, and one loop per sensor.
fn sym_rnea_derivative_sections(
    model: &Multibody<'_, f64>,
    q: &[Sym],
    qd: &[Sym],
    qdd: &[Sym],
    with_sensors: bool,
) -> Vec<Section> {
    let n = q.len();
    let mut links = vec![LinkState::<Sym>::new(); n];
    kinematics::positions(model, q, &mut links);
    kinematics::motion(model, Some(qd), qdd, true, &mut links);
    let mut tau = vec![cst(0.0); n];
    rnea::backward(model, &mut links, &mut tau);
    let parent_motion = |i: usize| {
        let pm = kinematics::body_motion(model, &links, model.joints[i].parent, true);
        (pm.omega, pm.alpha, pm.acc)
    };
    let parent_of = |i: usize| match model.joints[i].parent {
        BodyRef::Joint(p) => Some(p),
        BodyRef::Root => None,
    };
    // links with an IMU (marker) on them or on a descendant: only those need motion
    // tangents in the qdd directions (pose tangents)
    let mut imu_sub = vec![false; n];
    let mut mk_sub = vec![false; n];
    if with_sensors {
        let bodies = model.imus.iter().map(|s| (s.body, true));
        for (body, imu) in bodies.chain(model.markers.iter().map(|s| (s.body, false))) {
            let mut b = body;
            while let BodyRef::Joint(i) = b {
                if imu {
                    imu_sub[i] = true;
                } else {
                    mk_sub[i] = true;
                }
                b = model.joints[i].parent;
            }
        }
    }
    // own directions: motion tangents seeded by q[i] (0), qd[i] (1) and qdd[i] (2), the
    // derivative of the wrench propagated to the parent by q[i], and the derivative of
    // the link's world pose (rotation, origin) by q[i]
    set_ndir(3);
    let mut own = Vec::with_capacity(n);
    let mut special = Vec::with_capacity(n);
    let mut own_pos: Vec<[Ex; 12]> = Vec::with_capacity(n);
    for i in 0..n {
        let j = &model.joints[i];
        let qs = seeded(q[i], 0);
        let qds = seeded(qd[i], 1);
        let qdds = seeded(qdd[i], 2);
        let (rt, r) = joint_transform(j, qs);
        let (w_p, al_p, a_p) = parent_motion(i);
        let mo = motion_step(j, w_p, al_p, a_p, &rt, &r, qds, qdds);
        let t: [[Ex; 9]; 3] = [0, 1, 2].map(|k| std::array::from_fn(|c| dv(mo[c / 3].0[c % 3], k)));
        own.push(t);
        let sp: Option<[Ex; 6]> = parent_of(i).map(|_| {
            let w = propagate(&rt, &r, &links[i].force, &links[i].moment);
            std::array::from_fn(|c| dv(w[c / 3].0[c % 3], 0))
        });
        special.push(sp);
        let pm = kinematics::body_motion(model, &links, j.parent, true);
        let rw = pm.rot_world.mul_mat(&rt);
        let pw = pm.p_world + pm.rot_world.mul_vec(&r);
        own_pos.push(std::array::from_fn(|c| {
            dv(
                if c < 9 {
                    rw.0[c / 3][c % 3]
                } else {
                    pw.0[c - 9]
                },
                0,
            )
        }));
    }
    let nz = |v: &[Ex]| v.iter().any(|e| *e != Ex::Zero);
    // directions q (0..n), qd (n..2n) and, for the sensors, qdd (2n..3n)
    let mut active = vec![false; 3 * n];
    for i in 0..n {
        active[i] =
            nz(&own[i][0]) || special[i].is_some_and(|s| nz(&s)) || (mk_sub[i] && nz(&own_pos[i]));
        active[n + i] = nz(&own[i][1]);
        active[2 * n + i] = imu_sub[i] && nz(&own[i][2]);
    }
    // directions that move link i: those of its ancestors and its own (`dirs3` with qdd)
    let mut dirs3: Vec<Vec<usize>> = Vec::with_capacity(n);
    for i in 0..n {
        let mut d = parent_of(i).map(|p| dirs3[p].clone()).unwrap_or_default();
        d.extend([i, n + i, 2 * n + i].into_iter().filter(|&k| active[k]));
        d.sort_unstable();
        dirs3.push(d);
    }
    let dirs: Vec<Vec<usize>> = dirs3
        .iter()
        .map(|d| d.iter().copied().filter(|&k| k < 2 * n).collect())
        .collect();
    let dirs_pos: Vec<Vec<usize>> = dirs3
        .iter()
        .map(|d| d.iter().copied().filter(|&k| k < n).collect())
        .collect();
    let all: Vec<usize> = (0..2 * n).filter(|&k| active[k]).collect();
    set_ndir(1);
    let mut secs = Vec::new();
    for i in 0..n {
        let j = &model.joints[i];
        let l = &links[i];
        if let Some(p) = parent_of(i) {
            let fwd = if imu_sub[i] { &dirs3[p] } else { &dirs[p] };
            if !fwd.is_empty() {
                let (w_p, al_p, a_p) = parent_motion(i);
                let arr = format!("tan[{p}][d]");
                let (w_p, al_p, a_p) = (
                    tvec(&w_p, &arr, 0),
                    tvec(&al_p, &arr, 3),
                    tvec(&a_p, &arr, 6),
                );
                let mo = motion_step(j, w_p, al_p, a_p, &l.rot_parent, &l.r_parent, qd[i], qdd[i]);
                let outputs = (0..9)
                    .map(|c| {
                        (
                            format!("tan[{i}][d][{c}]"),
                            dv(mo[c / 3].0[c % 3], 0),
                            false,
                        )
                    })
                    .collect();
                secs.push(Section {
                    head: Some(loop_head(fwd)),
                    outputs,
                });
            }
            if mk_sub[i] && !dirs_pos[p].is_empty() {
                // world pose: R_i = R_p rt, p_i = p_p + R_p r
                let pm = kinematics::body_motion(model, &links, j.parent, true);
                let arr = format!("pos[{p}][d]");
                let rp = tmat(&pm.rot_world, &arr);
                let pp = tvec(&pm.p_world, &arr, 9);
                let rw = rp.mul_mat(&l.rot_parent);
                let pw = pp + rp.mul_vec(&l.r_parent);
                let outputs = (0..12)
                    .map(|c| {
                        let e = if c < 9 {
                            rw.0[c / 3][c % 3]
                        } else {
                            pw.0[c - 9]
                        };
                        (format!("pos[{i}][d][{c}]"), dv(e, 0), false)
                    })
                    .collect();
                secs.push(Section {
                    head: Some(loop_head(&dirs_pos[p])),
                    outputs,
                });
            }
        }
        let mut outputs = Vec::new();
        for (k, d) in [i, n + i, 2 * n + i].into_iter().enumerate() {
            if active[d] {
                for c in 0..9 {
                    outputs.push((format!("tan[{i}][{d}][{c}]"), own[i][k][c], false));
                }
            }
        }
        if mk_sub[i] && active[i] {
            for c in 0..12 {
                outputs.push((format!("pos[{i}][{i}][{c}]"), own_pos[i][c], false));
            }
        }
        secs.push(Section {
            head: None,
            outputs,
        });
    }
    for i in (0..n).rev() {
        let j = &model.joints[i];
        let l = &links[i];
        let children: Vec<usize> = (0..n).filter(|&c| parent_of(c) == Some(i)).collect();
        let has_parent = parent_of(i).is_some();
        let others: Vec<usize> = all
            .iter()
            .copied()
            .filter(|d| !dirs[i].contains(d))
            .collect();
        for (moving, ds) in [(true, &dirs[i]), (false, &others)] {
            if ds.is_empty() || (!moving && children.is_empty()) {
                continue;
            }
            let mut f = Vec3::zero();
            let mut m = Vec3::zero();
            for &c in &children {
                let arr = format!("wr[{c}][d]");
                let (fc, mc) = (
                    tvec(&links[c].force, &arr, 0),
                    tvec(&links[c].moment, &arr, 3),
                );
                let [fp, mp] = propagate(&links[c].rot_parent, &links[c].r_parent, &fc, &mc);
                f = f + fp;
                m = m + mp;
            }
            if moving {
                let arr = format!("tan[{i}][d]");
                let (w, al, acc) = (
                    tvec(&l.omega, &arr, 0),
                    tvec(&l.alpha, &arr, 3),
                    tvec(&l.acc, &arr, 6),
                );
                let [fo, mo] = own_wrench(j, w, al, acc);
                f = f + fo;
                m = m + mo;
            }
            let mut outputs = Vec::new();
            if has_parent {
                for c in 0..6 {
                    let e = if c < 3 { f.0[c] } else { m.0[c - 3] };
                    outputs.push((format!("wr[{i}][d][{c}]"), dv(e, 0), false));
                }
            }
            outputs.push((format!("dtau[{i}][d]"), dv(joint_tau(j, &f, &m), 0), false));
            secs.push(Section {
                head: Some(loop_head(ds)),
                outputs,
            });
        }
        let mut outputs = Vec::new();
        for &c in &children {
            let Some(sp) = special[c] else { continue };
            if !active[c] || !nz(&sp) {
                continue;
            }
            if has_parent {
                for (k, e) in sp.iter().enumerate() {
                    outputs.push((format!("wr[{i}][{c}][{k}]"), *e, true));
                }
            }
            let sf = Vec3([0, 1, 2].map(|k| vsym(sp[k])));
            let sm = Vec3([0, 1, 2].map(|k| vsym(sp[3 + k])));
            outputs.push((format!("dtau[{i}][{c}]"), val(joint_tau(j, &sf, &sm)), true));
        }
        if !outputs.is_empty() {
            secs.push(Section {
                head: None,
                outputs,
            });
        }
    }
    if with_sensors {
        // sensor partials `dy[r][d]`: IMUs from their body's motion tangent, markers from
        // its pose tangent (sensors on the root have none)
        for (k, imu) in model.imus.iter().enumerate() {
            let BodyRef::Joint(b) = imu.body else {
                continue;
            };
            if dirs3[b].is_empty() {
                continue;
            }
            let l = &links[b];
            let arr = format!("tan[{b}][d]");
            let w = tvec(&l.omega, &arr, 0);
            let al = tvec(&l.alpha, &arr, 3);
            let a = tvec(&l.acc, &arr, 6);
            let r = &imu.r_link_sensor;
            let a_s = a + al.cross_real(r) + w.cross(&w.cross_real(r));
            let g = imu.rot_link_sensor.apply_tr(&w);
            let f = imu.rot_link_sensor.apply_tr(&a_s);
            let outputs = (0..6)
                .map(|c| {
                    let e = if c < 3 { g.0[c] } else { f.0[c - 3] };
                    (format!("dy[{}][d]", 6 * k + c), dv(e, 0), false)
                })
                .collect();
            secs.push(Section {
                head: Some(loop_head(&dirs3[b])),
                outputs,
            });
        }
        let off = 6 * model.imus.len();
        for (k, mk) in model.markers.iter().enumerate() {
            let BodyRef::Joint(b) = mk.body else {
                continue;
            };
            if dirs_pos[b].is_empty() {
                continue;
            }
            let l = &links[b];
            let arr = format!("pos[{b}][d]");
            let rw = tmat(&l.rot_world, &arr);
            let pw = tvec(&l.p_world, &arr, 9);
            let p = pw + rw.mul_vec(&Vec3::cst(mk.r_link_marker));
            let outputs = (0..3)
                .map(|c| (format!("dy[{}][d]", off + 3 * k + c), dv(p.0[c], 0), false))
                .collect();
            secs.push(Section {
                head: Some(loop_head(&dirs_pos[b])),
                outputs,
            });
        }
    }
    secs
}

/// Tangent symbols of a rotation: primal `m`, derivatives from the loop inputs
/// `{arr}[0..9]` (row-major).
fn tmat(m: &Mat3<Sym>, arr: &str) -> Mat3<Sym> {
    Mat3(std::array::from_fn(|r| {
        std::array::from_fn(|c| tsym(val(m.0[r][c]), loop_in(format!("{arr}[{}]", 3 * r + c))))
    }))
}

struct Factor {
    /// Lower factor, full n x n (upper entries zero).
    l: Vec<Vec<Sym>>,
    inv_diag: Vec<Sym>,
    pivots: Vec<Sym>,
}

fn sym_cholesky(m: &[Vec<Sym>]) -> Factor {
    let n = m.len();
    let mut l = vec![vec![cst(0.0); n]; n];
    let mut inv_diag = Vec::with_capacity(n);
    let mut pivots = Vec::with_capacity(n);
    for j in 0..n {
        let mut d = m[j][j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        pivots.push(d);
        let ljj = d.sqrt();
        l[j][j] = ljj;
        let inv = cst(1.0) / ljj;
        inv_diag.push(inv);
        for i in j + 1..n {
            let mut s = m[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s * inv;
        }
    }
    Factor {
        l,
        inv_diag,
        pivots,
    }
}

fn sym_solve(f: &Factor, b: &[Sym]) -> Vec<Sym> {
    let n = b.len();
    let mut x = b.to_vec();
    for i in 0..n {
        let mut s = x[i];
        for k in 0..i {
            s -= f.l[i][k] * x[k];
        }
        x[i] = s * f.inv_diag[i];
    }
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in i + 1..n {
            s -= f.l[k][i] * x[k];
        }
        x[i] = s * f.inv_diag[i];
    }
    x
}

/// `M^-1 = L^-T L^-1` (symmetric, both triangles).
fn sym_inverse(f: &Factor) -> Vec<Vec<Sym>> {
    let n = f.l.len();
    // X = L^-1, lower triangular, column by column
    let mut x = vec![vec![cst(0.0); n]; n];
    for c in 0..n {
        for i in c..n {
            let mut s = cst(if i == c { 1.0 } else { 0.0 });
            for k in c..i {
                s -= f.l[i][k] * x[k][c];
            }
            x[i][c] = s * f.inv_diag[i];
        }
    }
    let mut inv = vec![vec![cst(0.0); n]; n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = cst(0.0);
            for row in x.iter().skip(i) {
                s += row[i] * row[j];
            }
            inv[i][j] = s;
            inv[j][i] = s;
        }
    }
    inv
}

/// The forward dynamics of `(q, qd, tau)`: factor and `qdd`.
fn sym_forward(
    model: &Multibody<'_, f64>,
    q: &[Sym],
    qd: &[Sym],
    tau: &[Sym],
    links: &mut [LinkState<Sym>],
) -> (Vec<Vec<Sym>>, Factor, Vec<Sym>) {
    let n = q.len();
    let m = sym_mass_matrix(model, q, links);
    let f = sym_cholesky(&m);
    let zero: Vec<Sym> = (0..n).map(|_| cst(0.0)).collect();
    kinematics::motion(model, Some(qd), &zero, true, links);
    let mut b = zero.clone();
    rnea::backward(model, links, &mut b);
    let rhs: Vec<Sym> = (0..n).map(|i| tau[i] - b[i]).collect();
    let qdd = sym_solve(&f, &rhs);
    (m, f, qdd)
}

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

// ---------------------------------------------------------------------------------------
// The generated module
// ---------------------------------------------------------------------------------------

fn camel_to_snake(s: &str) -> String {
    let mut o = String::new();
    for (i, c) in s.chars().enumerate() {
        if c.is_ascii_uppercase() {
            if i > 0 {
                o.push('_');
            }
            o.push(c.to_ascii_lowercase());
        } else {
            o.push(c);
        }
    }
    o
}

/// The Rust type name the generator uses for a model directory name: `kuka_iiwa7` ->
/// `KukaIiwa7`.
pub fn type_name_for(dir_name: &str) -> String {
    let mut o = String::new();
    let mut up = true;
    for c in dir_name.chars() {
        if c.is_ascii_alphanumeric() {
            if up {
                o.push(c.to_ascii_uppercase());
            } else {
                o.push(c);
            }
            up = false;
        } else {
            up = true;
        }
    }
    if o.is_empty() || o.starts_with(|c: char| c.is_ascii_digit()) {
        o.insert(0, 'M');
    }
    o
}

/// The module name the generated code is wrapped in for a type name: `KukaIiwa7` ->
/// `kuka_iiwa7`.
pub fn module_name_for(type_name: &str) -> String {
    camel_to_snake(type_name)
}

fn str_array(v: &[String]) -> String {
    let items: Vec<String> = v.iter().map(|s| format!("{s:?}")).collect();
    format!("[{}]", items.join(", "))
}

fn input_files(model: &LoadedModel) -> Vec<(String, String)> {
    let dirname = model
        .dir
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut files = vec![model.urdf_path.clone()];
    let toml = model.dir.join("model.toml");
    if toml.is_file() {
        files.push(toml);
    }
    files
        .iter()
        .map(|p| {
            let name = p
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let hash = std::fs::read(p)
                .map(|b| sha256_hex(&b))
                .unwrap_or_else(|_| "unreadable".into());
            (format!("{dirname}/{name}"), hash)
        })
        .collect()
}

/// Emits the Rust source of a `no_std` module `<snake(type_name)>` implementing
/// [`dynamocap_estimator::DynamicsModel`] for `pub struct <type_name>;` with the model's
/// constants folded in. The result is meant for `include!` (or as a module file) in a
/// crate that depends on `dynamocap-estimator`.
pub fn emit_rust(model: &LoadedModel, type_name: &str) -> String {
    let mbody = mb(model);
    let n = model.dof();
    let ny = mbody.sensor_len();
    let nn = n * n;
    let link_of = |b: BodyRef| match b {
        BodyRef::Root => model.root_link.clone(),
        BodyRef::Joint(i) => model.joint_info[i].child_link.clone(),
    };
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
            for i in 0..n {
                for c in 0..n {
                    o.push((format!("o.dqdd_dtau[{}]", i * n + c), val(minv[i][c])));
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

    // ----- assemble the module text -----
    let module = module_name_for(type_name);
    let files = input_files(model);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "// @generated by dynamocap-codegen {} (codegen::emit::emit_rust). Do not edit by hand:",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        s,
        "// regenerate with `dynamocap codegen --model-dir DIR --out FILE.rs` or the build script."
    );
    let _ = writeln!(
        s,
        "// Model: {:?} (URDF robot name), type {type_name}",
        model.name
    );
    let _ = writeln!(s, "// Inputs (sha256):");
    for (f, h) in &files {
        let _ = writeln!(s, "//   {f}  {h}");
    }
    let _ = writeln!(s, "// Root link: {}", model.root_link);
    let _ = writeln!(
        s,
        "// Joints (tool order): index, URDF joint, type, parent link -> child link [merged links]"
    );
    for (i, j) in model.joint_info.iter().enumerate() {
        let merged = if j.merged_links.is_empty() {
            String::new()
        } else {
            format!(" [{}]", j.merged_links.join(", "))
        };
        let _ = writeln!(
            s,
            "//   {i}: {} ({}) {} -> {}{merged}",
            j.name, j.urdf_type, j.parent_link, j.child_link
        );
    }
    for (k, imu) in model.imu_info.iter().enumerate() {
        let _ = writeln!(
            s,
            "//   imu {k}: {} on {} (body {}), y[{}..{}] = gyro, accelerometer",
            imu.name,
            imu.link,
            imu.body_link,
            6 * k,
            6 * k + 6
        );
    }
    let off = 6 * model.imus.len();
    for (k, mk) in model.marker_info.iter().enumerate() {
        let _ = writeln!(
            s,
            "//   marker {k}: {} on {} (body {}), y[{}..{}]",
            mk.name,
            mk.link,
            mk.body_link,
            off + 3 * k,
            off + 3 * k + 3
        );
    }
    let _ = writeln!(
        s,
        "// Emitted arithmetic statements: mass matrix {mass_ops}, inverse dynamics {id_ops}, \
         sensors {sens_ops}, forward dynamics {fd_ops}, forward-dynamics derivatives {fdd_ops}, \
         derivatives {der_ops}."
    );
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "/// Generated dynamics of the model `{}` ({n} DoF, {} IMUs, {} markers): see [`{module}::{type_name}`].",
        model.name,
        model.imus.len(),
        model.markers.len()
    );
    // Lints inherent to generated straight-line code: literals are printed with f64's
    // shortest round-trip representation (clippy::excessive_precision,
    // clippy::approx_constant: folded model constants may look like pi fractions) and the
    // kernels are long (clippy::too_many_lines).
    let _ = writeln!(
        s,
        "#[allow(clippy::excessive_precision, clippy::approx_constant, clippy::too_many_lines, clippy::needless_range_loop)]"
    );
    let _ = writeln!(s, "pub mod {module} {{");
    let _ = writeln!(
        s,
        "    use dynamocap_estimator::dynamics::{{check_len, Derivatives, DynamicsError, DynamicsModel}};"
    );
    let _ = writeln!(s, "    use dynamocap_estimator::linalg::FactorError;");
    let _ = writeln!(s, "    use dynamocap_estimator::{{Real, Scalar}};");
    let _ = writeln!(s);
    let _ = writeln!(s, "    /// Degrees of freedom.");
    let _ = writeln!(s, "    pub const DOF: usize = {n};");
    let _ = writeln!(s, "    /// Length of the sensor vector.");
    let _ = writeln!(s, "    pub const NY: usize = {ny};");
    let _ = writeln!(s, "    /// URDF joint names, tool order.");
    let _ = writeln!(
        s,
        "    pub const JOINT_NAMES: [&str; {n}] = {};",
        str_array(&model.joint_names())
    );
    let _ = writeln!(s, "    /// URDF link moved by each joint (its child link).");
    let child: Vec<String> = model
        .joint_info
        .iter()
        .map(|j| j.child_link.clone())
        .collect();
    let _ = writeln!(
        s,
        "    pub const LINK_NAMES: [&str; {n}] = {};",
        str_array(&child)
    );
    let _ = writeln!(s, "    /// The root link (world frame).");
    let _ = writeln!(s, "    pub const ROOT_LINK: &str = {:?};", model.root_link);
    let _ = writeln!(s, "    /// IMU names, model.toml order.");
    let _ = writeln!(
        s,
        "    pub const IMU_NAMES: [&str; {}] = {};",
        model.imus.len(),
        str_array(&model.imu_names())
    );
    let imu_links: Vec<String> = model.imus.iter().map(|i| link_of(i.body)).collect();
    let _ = writeln!(s, "    /// Body link of each IMU.");
    let _ = writeln!(
        s,
        "    pub const IMU_LINKS: [&str; {}] = {};",
        model.imus.len(),
        str_array(&imu_links)
    );
    let _ = writeln!(s, "    /// Marker names, model.toml order.");
    let _ = writeln!(
        s,
        "    pub const MARKER_NAMES: [&str; {}] = {};",
        model.markers.len(),
        str_array(&model.marker_names())
    );
    let _ = writeln!(s, "    /// Gravity in the world frame, m/s^2.");
    let _ = writeln!(s, "    pub const GRAVITY: [f64; 3] = {:?};", model.gravity);
    let _ = writeln!(s);
    let _ = write!(
        s,
        r#"    /// The model `{name}` with its constants folded in; implements [`DynamicsModel`]
    /// for `f32` and `f64` without heap or scratch storage.
    #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
    pub struct {ty};

    #[inline(always)]
    fn r<R: Real>(x: f64) -> R {{
        R::from_f64(x)
    }}

    fn arr<'a, T, const K: usize>(what: &'static str, s: &'a [T]) -> Result<&'a [T; K], DynamicsError> {{
        check_len(what, s, K)?;
        s.try_into().map_err(|_| DynamicsError::Dimension {{ what, expected: K, actual: s.len() }})
    }}

    fn arr_mut<'a, T, const K: usize>(what: &'static str, s: &'a mut [T]) -> Result<&'a mut [T; K], DynamicsError> {{
        check_len(what, s, K)?;
        let actual = s.len();
        s.try_into().map_err(|_| DynamicsError::Dimension {{ what, expected: K, actual }})
    }}

    /// The generic core's pivot test: fails on a non-finite diagonal or a pivot
    /// `<= n eps max|diag|`.
    fn check_factor<R: Real>(diag: &[R; {n}], pivots: &[R; {n}]) -> Result<(), DynamicsError> {{
        let mut dmax = R::from_f64(0.0);
        for d in diag {{
            if !d.is_finite() {{
                return Err(DynamicsError::SingularMassMatrix(FactorError::NotFinite));
            }}
            if d.abs() > dmax {{
                dmax = d.abs();
            }}
        }}
        let tol = dmax * R::EPSILON * R::from_f64({n}.0);
        for (pivot, d) in pivots.iter().enumerate() {{
            if d.partial_cmp(&tol) != Some(core::cmp::Ordering::Greater) {{
                return Err(DynamicsError::SingularMassMatrix(if d.is_finite() {{
                    FactorError::NotPositiveDefinite {{ pivot }}
                }} else {{
                    FactorError::NotFinite
                }}));
            }}
        }}
        Ok(())
    }}

    /// `out = -a b[.., off..off + {n}]` (`d qdd/dx = -M^-1 d tau/dx` for one block of the
    /// directions of `b[i][d] = d tau[i] / d x[d]`).
    #[inline(never)]
    fn neg_mul_cols<S: Scalar>(a: &[S; {nn}], b: &[[S; {nd}]; {n}], off: usize, out: &mut [S; {nn}]) {{
        for i in 0..{n} {{
            for c in 0..{n} {{
                let mut s = S::zero();
                for k in 0..{n} {{
                    s -= a[i * {n} + k] * b[k][off + c];
                }}
                out[i * {n} + c] = s;
            }}
        }}
    }}

    /// The total sensor Jacobians from the partials `dy[r][d]` (directions q, qd, qdd):
    /// `d y/dx = dy/dx + dy/d qdd d qdd/dx`, `d y/d tau = dy/d qdd M^-1` (row-major `r * {n} + c`).
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn sensor_assembly<S: Scalar>(
        dy: &[[S; {n3}]; {ny}],
        dqdd_dq: &[S; {nn}],
        dqdd_dqd: &[S; {nn}],
        minv: &[S; {nn}],
        dy_dq: &mut [S; {nyn}],
        dy_dqd: &mut [S; {nyn}],
        dy_dtau: &mut [S; {nyn}],
    ) {{
        for r in 0..{ny} {{
            for c in 0..{n} {{
                let mut sq = dy[r][c];
                let mut sqd = dy[r][{n} + c];
                let mut st = S::zero();
                for k in 0..{n} {{
                    let a = dy[r][{n2} + k];
                    sq += a * dqdd_dq[k * {n} + c];
                    sqd += a * dqdd_dqd[k * {n} + c];
                    st += a * minv[k * {n} + c];
                }}
                dy_dq[r * {n} + c] = sq;
                dy_dqd[r * {n} + c] = sqd;
                dy_dtau[r * {n} + c] = st;
            }}
        }}
    }}

    /// Output arrays of [`forward_dynamics_derivatives_kernel`].
    pub struct FdDerivativeArrays<'a, S> {{
        /// Forward dynamics.
        pub qdd: &'a mut [S; {n}],
        /// `d qdd / d q`.
        pub dqdd_dq: &'a mut [S; {nn}],
        /// `d qdd / d qd`.
        pub dqdd_dqd: &'a mut [S; {nn}],
        /// `d qdd / d tau = M^-1`.
        pub dqdd_dtau: &'a mut [S; {nn}],
    }}

    /// Output arrays of [`derivatives_kernel`] (see [`Derivatives`] for their meaning).
    pub struct DerivativeArrays<'a, S> {{
        /// Forward dynamics.
        pub qdd: &'a mut [S; {n}],
        /// Lower Cholesky factor of `M`.
        pub mass_chol: &'a mut [S; {nn}],
        /// `d qdd / d q`.
        pub dqdd_dq: &'a mut [S; {nn}],
        /// `d qdd / d qd`.
        pub dqdd_dqd: &'a mut [S; {nn}],
        /// `M^-1`.
        pub dqdd_dtau: &'a mut [S; {nn}],
        /// Sensor readings.
        pub y: &'a mut [S; {ny}],
        /// `d y / d q`.
        pub dy_dq: &'a mut [S; {nyn}],
        /// `d y / d qd`.
        pub dy_dqd: &'a mut [S; {nyn}],
        /// `d y / d tau`.
        pub dy_dtau: &'a mut [S; {nyn}],
    }}

"#,
        name = model.name,
        ty = type_name,
        nyn = ny * n,
        nd = 2 * n,
        n2 = 2 * n,
        n3 = 3 * n,
    );
    let kernels = [
        (
            "Joint-space mass matrix `M(q)`, row-major (lower triangle computed, mirrored).",
            format!("pub fn mass_matrix_kernel<S: Scalar>(q: &[S; {n}], m: &mut [S; {nn}])"),
            mass_body,
        ),
        (
            "Inverse dynamics `tau = RNEA(q, qd, qdd)`.",
            format!("pub fn inverse_dynamics_kernel<S: Scalar>(q: &[S; {n}], qd: &[S; {n}], qdd: &[S; {n}], tau: &mut [S; {n}])"),
            id_body,
        ),
        (
            "Sensor readings at `(q, qd, qdd)`: per IMU gyro then accelerometer, then marker positions.",
            format!("pub fn sensors_kernel<S: Scalar>(q: &[S; {n}], qd: &[S; {n}], qdd: &[S; {n}], y: &mut [S; {ny}])"),
            sens_body,
        ),
        (
            "Forward dynamics through an unrolled Cholesky factor of `M`; writes `M`'s diagonal and the\n    /// pivots to `diag` and `pivots` for [`check_factor`].",
            format!("pub fn forward_dynamics_kernel<S: Scalar>(q: &[S; {n}], qd: &[S; {n}], tau: &[S; {n}], qdd: &mut [S; {n}], diag: &mut [S; {n}], pivots: &mut [S; {n}])"),
            fd_body,
        ),
        (
            "Forward dynamics, sensor readings and their exact first derivatives (`d tau/d(q, qd)` of\n    /// RNEA and the sensor partials in loops over the directions, then `d qdd/dx = -M^-1 d tau/dx`\n    /// and `d y/dx += d y/d qdd d qdd/dx`); writes `M`'s diagonal and the pivots to `diag` and\n    /// `pivots` for [`check_factor`].",
            format!("pub fn derivatives_kernel<S: Scalar>(q: &[S; {n}], qd: &[S; {n}], tau: &[S; {n}], o: &mut DerivativeArrays<'_, S>, diag: &mut [S; {n}], pivots: &mut [S; {n}])"),
            der_body,
        ),
        (
            "Forward dynamics and its derivatives only (what Pinocchio's `computeABADerivatives`\n    /// computes: `qdd`, `d qdd/dq`, `d qdd/dqd`, `M^-1`), without the sensor models.",
            format!("pub fn forward_dynamics_derivatives_kernel<S: Scalar>(q: &[S; {n}], qd: &[S; {n}], tau: &[S; {n}], o: &mut FdDerivativeArrays<'_, S>, diag: &mut [S; {n}], pivots: &mut [S; {n}])"),
            fdd_body,
        ),
    ];
    for (doc, sig, body) in kernels {
        let _ = writeln!(s, "    /// {doc}");
        let _ = writeln!(s, "    #[inline(never)]");
        let _ = writeln!(s, "    {sig} {{");
        for line in body.lines() {
            let _ = writeln!(s, "    {line}");
        }
        let _ = writeln!(s, "    }}\n");
    }
    let _ = write!(
        s,
        r#"    impl {ty} {{
        /// Forward dynamics and its derivatives without the sensor models (slices of length
        /// n and n x n, row-major), like Pinocchio's `computeABADerivatives`.
        pub fn forward_dynamics_derivatives<R: Real>(
            &mut self,
            q: &[R],
            qd: &[R],
            tau: &[R],
            out: &mut Derivatives<'_, R>,
        ) -> Result<(), DynamicsError> {{
            let (q, qd, tau) = (arr("q", q)?, arr("qd", qd)?, arr("tau", tau)?);
            let mut o = FdDerivativeArrays {{
                qdd: arr_mut("qdd", out.qdd)?,
                dqdd_dq: arr_mut("dqdd_dq", out.dqdd_dq)?,
                dqdd_dqd: arr_mut("dqdd_dqd", out.dqdd_dqd)?,
                dqdd_dtau: arr_mut("dqdd_dtau", out.dqdd_dtau)?,
            }};
            let mut diag = [R::from_f64(0.0); {n}];
            let mut pivots = [R::from_f64(0.0); {n}];
            forward_dynamics_derivatives_kernel(q, qd, tau, &mut o, &mut diag, &mut pivots);
            check_factor(&diag, &pivots)
        }}
    }}

    impl<R: Real> DynamicsModel<R> for {ty} {{
        fn dof(&self) -> usize {{
            DOF
        }}
        fn imu_count(&self) -> usize {{
            {nimu}
        }}
        fn marker_count(&self) -> usize {{
            {nmk}
        }}
        fn mass_matrix(&mut self, q: &[R], m: &mut [R]) -> Result<(), DynamicsError> {{
            let q = arr("q", q)?;
            let m = arr_mut("M", m)?;
            mass_matrix_kernel(q, m);
            Ok(())
        }}
        fn inverse_dynamics(&mut self, q: &[R], qd: &[R], qdd: &[R], tau: &mut [R]) -> Result<(), DynamicsError> {{
            let (q, qd, qdd) = (arr("q", q)?, arr("qd", qd)?, arr("qdd", qdd)?);
            inverse_dynamics_kernel(q, qd, qdd, arr_mut("tau", tau)?);
            Ok(())
        }}
        fn forward_dynamics(&mut self, q: &[R], qd: &[R], tau: &[R], qdd: &mut [R]) -> Result<(), DynamicsError> {{
            let (q, qd, tau) = (arr("q", q)?, arr("qd", qd)?, arr("tau", tau)?);
            let qdd = arr_mut("qdd", qdd)?;
            let mut diag = [R::from_f64(0.0); {n}];
            let mut pivots = [R::from_f64(0.0); {n}];
            forward_dynamics_kernel(q, qd, tau, qdd, &mut diag, &mut pivots);
            check_factor(&diag, &pivots)
        }}
        fn sensors(&mut self, q: &[R], qd: &[R], qdd: &[R], y: &mut [R]) -> Result<(), DynamicsError> {{
            let (q, qd, qdd) = (arr("q", q)?, arr("qd", qd)?, arr("qdd", qdd)?);
            sensors_kernel(q, qd, qdd, arr_mut("y", y)?);
            Ok(())
        }}
        fn derivatives(&mut self, q: &[R], qd: &[R], tau: &[R], out: &mut Derivatives<'_, R>) -> Result<(), DynamicsError> {{
            let (q, qd, tau) = (arr("q", q)?, arr("qd", qd)?, arr("tau", tau)?);
            out.check(DOF, NY)?;
            let mut o = DerivativeArrays {{
                qdd: arr_mut("qdd", out.qdd)?,
                mass_chol: arr_mut("mass_chol", out.mass_chol)?,
                dqdd_dq: arr_mut("dqdd_dq", out.dqdd_dq)?,
                dqdd_dqd: arr_mut("dqdd_dqd", out.dqdd_dqd)?,
                dqdd_dtau: arr_mut("dqdd_dtau", out.dqdd_dtau)?,
                y: arr_mut("y", out.y)?,
                dy_dq: arr_mut("dy_dq", out.dy_dq)?,
                dy_dqd: arr_mut("dy_dqd", out.dy_dqd)?,
                dy_dtau: arr_mut("dy_dtau", out.dy_dtau)?,
            }};
            let mut diag = [R::from_f64(0.0); {n}];
            let mut pivots = [R::from_f64(0.0); {n}];
            derivatives_kernel(q, qd, tau, &mut o, &mut diag, &mut pivots);
            check_factor(&diag, &pivots)
        }}
    }}
}}
"#,
        ty = type_name,
        nimu = model.imus.len(),
        nmk = model.markers.len(),
    );
    s
}

/// Loads `model_dir` and writes the generated module for it to `out` (type name from the
/// directory name, see [`type_name_for`]). Returns the type name.
pub fn generate_file(
    model_dir: &Path,
    out: &Path,
    type_name: Option<&str>,
) -> Result<String, Box<dyn std::error::Error>> {
    let model = crate::load::load_model_dir(model_dir, crate::load::LoadOptions::default())?;
    let ty = match type_name {
        Some(t) => t.to_string(),
        None => type_name_for(
            &model_dir
                .canonicalize()?
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| model.name.clone()),
        ),
    };
    let code = emit_rust(&model, &ty);
    if std::fs::read_to_string(out).ok().as_deref() != Some(code.as_str()) {
        std::fs::write(out, code)?;
    }
    Ok(ty)
}

// ---------------------------------------------------------------------------------------
// SHA-256 (input file hashes in the header)
// ---------------------------------------------------------------------------------------

/// Lower-case hex SHA-256 of `data`.
pub fn sha256_hex(data: &[u8]) -> String {
    const K: [u32; 64] = [
        0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4,
        0xab1c5ed5, 0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe,
        0x9bdc06a7, 0xc19bf174, 0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f,
        0x4a7484aa, 0x5cb0a9dc, 0x76f988da, 0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7,
        0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967, 0x27b70a85, 0x2e1b2138, 0x4d2c6dfc,
        0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85, 0xa2bfe8a1, 0xa81a664b,
        0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070, 0x19a4c116,
        0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
        0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7,
        0xc67178f2,
    ];
    let mut h: [u32; 8] = [
        0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab,
        0x5be0cd19,
    ];
    let mut msg = data.to_vec();
    let bits = (data.len() as u64).wrapping_mul(8);
    msg.push(0x80);
    while msg.len() % 64 != 56 {
        msg.push(0);
    }
    msg.extend_from_slice(&bits.to_be_bytes());
    for chunk in msg.chunks(64) {
        let mut w = [0u32; 64];
        for (i, b) in chunk.chunks(4).enumerate() {
            w[i] = u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
        }
        for i in 16..64 {
            let s0 = w[i - 15].rotate_right(7) ^ w[i - 15].rotate_right(18) ^ (w[i - 15] >> 3);
            let s1 = w[i - 2].rotate_right(17) ^ w[i - 2].rotate_right(19) ^ (w[i - 2] >> 10);
            w[i] = w[i - 16]
                .wrapping_add(s0)
                .wrapping_add(w[i - 7])
                .wrapping_add(s1);
        }
        let mut v = h;
        for i in 0..64 {
            let s1 = v[4].rotate_right(6) ^ v[4].rotate_right(11) ^ v[4].rotate_right(25);
            let ch = (v[4] & v[5]) ^ (!v[4] & v[6]);
            let t1 = v[7]
                .wrapping_add(s1)
                .wrapping_add(ch)
                .wrapping_add(K[i])
                .wrapping_add(w[i]);
            let s0 = v[0].rotate_right(2) ^ v[0].rotate_right(13) ^ v[0].rotate_right(22);
            let maj = (v[0] & v[1]) ^ (v[0] & v[2]) ^ (v[1] & v[2]);
            let t2 = s0.wrapping_add(maj);
            v = [
                t1.wrapping_add(t2),
                v[0],
                v[1],
                v[2],
                v[3].wrapping_add(t1),
                v[4],
                v[5],
                v[6],
            ];
        }
        for (a, b) in h.iter_mut().zip(v) {
            *a = a.wrapping_add(b);
        }
    }
    h.iter().map(|x| format!("{x:08x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_known_values() {
        assert_eq!(
            sha256_hex(b""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn folding_prunes_zeros_and_ones() {
        let (text, ops) = build(0, || {
            let x = var("q[0]", "q_a".into(), None);
            let y = (x * cst(1.0) + cst(0.0)) * cst(2.0) * cst(3.0) - cst(0.0) * x;
            Body::new(vec![("out[0]".into(), val(y))])
        });
        assert_eq!(ops, 1, "{text}");
        assert!(text.contains("q_a.scale(r(6.0))"), "{text}");
    }

    #[test]
    fn names_are_identifiers() {
        assert_eq!(type_name_for("kuka_iiwa7"), "KukaIiwa7");
        assert_eq!(module_name_for("KukaIiwa7"), "kuka_iiwa7");
        assert_eq!(sanitize("Link-1"), "link_1");
    }
}

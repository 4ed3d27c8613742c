//! The symbolic scalar [`Sym`]: runs the estimator's generic algorithms unchanged, recording
//! every operation in the active [`Graph`], with sparse forward-mode derivatives in a fixed
//! number of directions.

use super::graph::{is_loop_input, Ex, Graph, Op};
use dynamocap_estimator::Scalar;
use std::cell::RefCell;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// Derivatives in every direction (`None`: all structurally zero).
type Derivs = Option<Box<[Ex]>>;

/// A value and its derivatives.
struct Entry {
    v: Ex,
    d: Derivs,
}

/// `f` of the two derivative vectors, direction by direction.
fn zip_with(x: &[Ex], y: &[Ex], mut f: impl FnMut(Ex, Ex) -> Ex) -> Box<[Ex]> {
    x.iter().zip(y).map(|(p, q)| f(*p, *q)).collect()
}

/// The active emission context: the graph, the number of derivative directions and the
/// values behind the [`Sym`] handles.
struct Ctx {
    g: Graph,
    ndir: usize,
    entries: Vec<Entry>,
}

// `Sym` implements the estimator's `Scalar` (plain operators, no context argument), so the
// context it records into is thread-local.
thread_local! {
    static CTX: RefCell<Option<Ctx>> = const { RefCell::new(None) };
}

/// Runs `f` on the active context.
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
    /// A binary operation on `a` and `b`: its value `value(g, av, bv)`, then its derivatives
    /// `deriv(g, [v, av, bv], ad, bd)` from the operands' (`None`: all structurally zero).
    fn binary(
        &mut self,
        a: Sym,
        b: Sym,
        value: impl FnOnce(&mut Graph, Ex, Ex) -> Ex,
        deriv: impl FnOnce(&mut Graph, [Ex; 3], Derivs, Derivs) -> Derivs,
    ) -> Sym {
        let (av, ad) = self.get(a);
        let (bv, bd) = self.get(b);
        let v = value(&mut self.g, av, bv);
        let d = deriv(&mut self.g, [v, av, bv], ad, bd);
        self.push(v, d)
    }
    fn lin(&mut self, a: Sym, b: Sym, sign: f64) -> Sym {
        let op = |g: &mut Graph, p: Ex, q: Ex| {
            if sign > 0.0 {
                g.add(p, q)
            } else {
                g.sub(p, q)
            }
        };
        self.binary(a, b, op, |g, _, ad, bd| match (ad, bd) {
            (None, None) => None,
            (Some(x), None) => Some(x),
            (None, Some(y)) => Some(if sign > 0.0 {
                y
            } else {
                y.iter().map(|e| g.neg(*e)).collect()
            }),
            (Some(x), Some(y)) => Some(zip_with(&x, &y, |p, q| op(g, p, q))),
        })
    }
    fn mul(&mut self, a: Sym, b: Sym) -> Sym {
        self.binary(
            a,
            b,
            |g, av, bv| g.mul(av, bv),
            |g, [_, av, bv], ad, bd| match (ad, bd) {
                (None, None) => None,
                (Some(x), None) => Some(x.iter().map(|e| g.mul(*e, bv)).collect()),
                (None, Some(y)) => Some(y.iter().map(|e| g.mul(av, *e)).collect()),
                (Some(x), Some(y)) => Some(zip_with(&x, &y, |p, q| {
                    let l = g.mul(p, bv);
                    let r = g.mul(av, q);
                    g.add(l, r)
                })),
            },
        )
    }
    fn div(&mut self, a: Sym, b: Sym) -> Sym {
        let n = self.ndir;
        self.binary(
            a,
            b,
            |g, av, bv| g.div(av, bv),
            |g, [v, _, bv], ad, bd| {
                if ad.is_none() && bd.is_none() {
                    return None;
                }
                let z = vec![Ex::Zero; n].into_boxed_slice();
                let (x, y) = (ad.unwrap_or_else(|| z.clone()), bd.unwrap_or(z));
                Some(zip_with(&x, &y, |p, q| {
                    let t = g.mul(v, q);
                    let num = g.sub(p, t);
                    g.div(num, bv)
                }))
            },
        )
    }
    /// `f(a)` with derivative factor `df` (an expression) applied to `a`'s derivatives.
    fn chain(&mut self, a: Sym, v: Ex, df: Ex) -> Sym {
        let (_, ad) = self.get(a);
        let g = &mut self.g;
        let d = ad.map(|x| x.iter().map(|e| g.mul(*e, df)).collect());
        self.push(v, d)
    }
}

/// The constant `x`.
pub(super) fn cst(x: f64) -> Sym {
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
    // Each value and derivative factor in the order the generated code computes them (a
    // tuple evaluates left to right).
    fn sin(self) -> Sym {
        unary(self, |g, v| (g.sin(v), g.cos(v)))
    }
    fn cos(self) -> Sym {
        unary(self, |g, v| {
            let s = g.sin(v);
            (g.cos(v), g.neg(s))
        })
    }
    fn sqrt(self) -> Sym {
        unary(self, |g, v| {
            let r = g.sqrt(v);
            (r, g.div(Ex::c(0.5), r))
        })
    }
}

/// A function of `a`: `f(g, value of a)` gives its value and derivative factor, applied by
/// [`Ctx::chain`].
fn unary(a: Sym, f: impl FnOnce(&mut Graph, Ex) -> (Ex, Ex)) -> Sym {
    with(|c| {
        let v = c.value(a);
        let (value, df) = f(&mut c.g, v);
        c.chain(a, value, df)
    })
}

/// A symbolic input variable `name` (e.g. `q[3]`), seeded in derivative direction `dir`.
pub(super) fn var(name: &str, hint: String, dir: Option<usize>) -> Sym {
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
pub(super) fn seeded(value: Sym, dir: usize) -> Sym {
    with(|c| {
        let v = c.value(value);
        let mut d = vec![Ex::Zero; c.ndir];
        d[dir] = Ex::c(1.0);
        c.push(v, Some(d.into_boxed_slice()))
    })
}

/// The value expression of `s`.
pub(super) fn val(s: Sym) -> Ex {
    with(|c| c.value(s))
}
/// The outputs `name[i] = values[i]`.
pub(super) fn indexed_outputs(name: &str, values: &[Sym]) -> Vec<(String, Ex)> {
    values
        .iter()
        .enumerate()
        .map(|(i, v)| (format!("{name}[{i}]"), val(*v)))
        .collect()
}
/// Proposes the name `h` for the `let` that computes `s` (the first proposal wins).
pub(super) fn hint(s: Sym, h: String) {
    with(|c| {
        let v = c.value(s);
        c.g.set_hint(v, h)
    })
}

/// A value-only symbol of an expression.
pub(super) fn vsym(e: Ex) -> Sym {
    with(|c| c.push(e, None))
}

/// A symbol with value `v` and derivative `dv` in the single direction of a loop body.
pub(super) fn tsym(v: Ex, dv: Ex) -> Sym {
    with(|c| {
        debug_assert_eq!(c.ndir, 1);
        c.push(v, Some(vec![dv].into_boxed_slice()))
    })
}

/// Sets the number of derivative directions of the symbols created from now on.
pub(super) fn set_ndir(k: usize) {
    with(|c| c.ndir = k)
}

/// A loop input: the runtime array element `name` (which contains the loop index `[d]`).
pub(super) fn loop_in(name: String) -> Ex {
    debug_assert!(is_loop_input(&name));
    with(|c| c.g.node(Op::In(name)))
}

/// The derivative of `s` in direction `k`.
pub(super) fn dv(s: Sym, k: usize) -> Ex {
    with(|c| c.deriv(s, k))
}

/// Proposes the name `h` for the node `op` if the graph already has it (creates nothing).
pub(super) fn hint_existing(op: &Op, h: String) {
    with(|c| {
        if let Some(e) = c.g.existing(op) {
            c.g.set_hint(e, h);
        }
    })
}

/// Runs `f` in a fresh context with `ndir` derivative directions; returns its result and
/// the graph it recorded.
pub(super) fn in_context<T>(ndir: usize, f: impl FnOnce() -> T) -> (T, Graph) {
    CTX.with(|c| {
        *c.borrow_mut() = Some(Ctx {
            g: Graph::default(),
            ndir,
            entries: Vec::new(),
        })
    });
    let out = f();
    let ctx = CTX.with(|c| c.borrow_mut().take()).expect("context");
    (out, ctx.g)
}

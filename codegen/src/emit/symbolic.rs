//! The symbolic scalar [`Sym`]: runs the estimator's generic algorithms unchanged, recording
//! every operation in the active [`Graph`], with sparse forward-mode derivatives in a fixed
//! number of directions.

use super::graph::{is_loop_input, Ex, Graph, Op};
use dynamocap_estimator::Scalar;
use std::cell::RefCell;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A value and its derivatives (`None`: all structurally zero).
struct Entry {
    v: Ex,
    d: Option<Box<[Ex]>>,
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

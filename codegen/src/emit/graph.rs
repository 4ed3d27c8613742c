//! The hash-consed expression graph the symbolic scalar records into: every node is
//! created once, constants are folded and structural zeros, ones and negations pruned
//! (exact comparisons only, so the emitted code computes what the numeric algorithm does).

use std::collections::HashMap;

/// A scalar expression: structural zero, a folded constant (never 0.0; `-0.0` counts as
/// zero) or a node of the graph.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub(super) enum Ex {
    /// Structural zero.
    Zero,
    /// A constant, as its `f64` bits (so it can be hashed).
    C(u64),
    /// Node `i` of the graph.
    N(u32),
}

impl Ex {
    /// The constant `x` (`Zero` for both signed zeros).
    pub(super) fn c(x: f64) -> Ex {
        if x == 0.0 {
            Ex::Zero
        } else {
            Ex::C(x.to_bits())
        }
    }
    /// The constant's value, `None` for a node.
    pub(super) fn val(self) -> Option<f64> {
        match self {
            Ex::Zero => Some(0.0),
            Ex::C(b) => Some(f64::from_bits(b)),
            Ex::N(_) => None,
        }
    }
}

/// A node: a named input (a runtime array element such as `q[3]`) or an operation.
#[derive(Clone, PartialEq, Eq, Hash, Debug)]
pub(super) enum Op {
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
    /// The operands.
    pub(super) fn args(&self) -> [Option<Ex>; 2] {
        match *self {
            Op::In(_) => [None, None],
            Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) | Op::Div(a, b) => [Some(a), Some(b)],
            Op::Neg(a) | Op::Sin(a) | Op::Cos(a) | Op::Sqrt(a) => [Some(a), None],
        }
    }
}

/// The nodes and their index (hash-consing).
#[derive(Default)]
pub(super) struct Graph {
    /// The nodes, in creation order (which is topological).
    pub(super) ops: Vec<Op>,
    map: HashMap<Op, u32>,
    /// Name hints for the emitted `let`s, by node.
    pub(super) hint: Vec<Option<String>>,
}

impl Graph {
    pub(super) fn node(&mut self, op: Op) -> Ex {
        if let Some(&i) = self.map.get(&op) {
            return Ex::N(i);
        }
        let i = self.ops.len() as u32;
        self.ops.push(op.clone());
        self.hint.push(None);
        self.map.insert(op, i);
        Ex::N(i)
    }
    /// The node that `op` made, if the graph has one (looks up without creating).
    pub(super) fn existing(&self, op: &Op) -> Option<Ex> {
        self.map.get(op).map(|&i| Ex::N(i))
    }
    pub(super) fn op(&self, e: Ex) -> Option<&Op> {
        match e {
            Ex::N(i) => Some(&self.ops[i as usize]),
            _ => None,
        }
    }
    pub(super) fn neg_of(&self, e: Ex) -> Option<Ex> {
        match self.op(e) {
            Some(Op::Neg(x)) => Some(*x),
            _ => None,
        }
    }
    pub(super) fn input(&mut self, name: &str, hint: String) -> Ex {
        let e = self.node(Op::In(name.to_string()));
        self.set_hint(e, hint);
        e
    }
    pub(super) fn set_hint(&mut self, e: Ex, h: String) {
        if let Ex::N(i) = e {
            let slot = &mut self.hint[i as usize];
            if slot.is_none() {
                *slot = Some(h);
            }
        }
    }
    pub(super) fn add(&mut self, a: Ex, b: Ex) -> Ex {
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
    pub(super) fn sub(&mut self, a: Ex, b: Ex) -> Ex {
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
    pub(super) fn neg(&mut self, a: Ex) -> Ex {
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
    pub(super) fn mul(&mut self, a: Ex, b: Ex) -> Ex {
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
    pub(super) fn div(&mut self, a: Ex, b: Ex) -> Ex {
        match (a.val(), b.val()) {
            (Some(x), Some(y)) => return Ex::c(x / y),
            (Some(0.0), _) => return Ex::Zero,
            (_, Some(1.0)) => return a,
            _ => {}
        }
        self.node(Op::Div(a, b))
    }
    pub(super) fn sin(&mut self, a: Ex) -> Ex {
        match a.val() {
            Some(x) => Ex::c(x.sin()),
            None => self.node(Op::Sin(a)),
        }
    }
    pub(super) fn cos(&mut self, a: Ex) -> Ex {
        match a.val() {
            Some(x) => Ex::c(x.cos()),
            None => self.node(Op::Cos(a)),
        }
    }
    pub(super) fn sqrt(&mut self, a: Ex) -> Ex {
        match a.val() {
            Some(x) => Ex::c(x.sqrt()),
            None => self.node(Op::Sqrt(a)),
        }
    }
}

/// Marks a loop-variant input: runtime array elements read inside an emitted loop are named
/// with the loop index `[d]`.
pub(super) fn is_loop_input(name: &str) -> bool {
    name.contains("[d]")
}

//! One generated function body: the statements that compute its outputs from the graph, in
//! an order that keeps live ranges short, with loop-invariant values hoisted out of the
//! loops over derivative directions.

use super::graph::{is_loop_input, Ex, Graph, Op};
use super::names::sanitize;
use super::symbolic::in_context;
use std::collections::HashSet;
use std::fmt::Write as _;

/// One generated function: its outputs (target place expressions and their values).
pub(super) struct Body {
    pub(super) outputs: Vec<(String, Ex)>,
    /// Code after the straight-line part, in order: loops over derivative directions and
    /// straight-line corrections (see [`Section`]).
    pub(super) sections: Vec<Section>,
}

impl Body {
    /// A body of straight-line code only.
    pub(super) fn new(outputs: Vec<(String, Ex)>) -> Body {
        Body {
            outputs,
            sections: Vec::new(),
        }
    }
}

/// A part of a generated function after its straight-line code: with a `head` (`for d in
/// [..] {`, see `derivatives::loop_head`), a loop whose body computes the outputs that
/// depend on loop inputs (runtime array elements indexed by `d`, see [`is_loop_input`]);
/// everything loop-invariant is computed once before all sections. Outputs are `(place,
/// value, accumulate)`: `place = value` or `place += value`.
pub(super) struct Section {
    pub(super) head: Option<String>,
    pub(super) outputs: Vec<(String, Ex, bool)>,
}

/// A literal of the generated code's scalar `R`, from its shortest round-trip `f64` text.
fn lit(x: f64) -> String {
    format!("r({x:?})")
}

/// Runs `f` in a fresh symbolic context with `ndir` derivative directions and renders the
/// statements that compute its outputs. Returns the body text and the number of emitted
/// arithmetic statements.
pub(super) fn build(ndir: usize, f: impl FnOnce() -> Body) -> (String, usize) {
    let (body, graph) = in_context(ndir, f);
    render(&graph, &body)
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

/// The statements of `body` and the number of arithmetic ones among them.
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::emit::symbolic::{cst, val, var};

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
}

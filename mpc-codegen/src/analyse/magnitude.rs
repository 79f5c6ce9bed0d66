//! Magnitudes of the entries of the decoupling matrix, for the one singularity rule shared by the
//! compile-time check at the operating point and the run-time law
//! (`mpc_runtime::feedback::solve_decoupling`): A(x) is refused where det A, relative to the
//! magnitudes of the entries of each row, falls below `singular_tolerance`.
//!
//! The magnitude S(e) of an expression bounds |e| by the sizes of the terms it is computed from,
//! so that a value small only by cancellation (x1 − x2 at x1 ≈ x2) or by a zero of a bounded
//! function (a·cos x2 at x2 = π/2, where `f64` gives 6e-17·a) is seen as small relative to
//! S(e), while a value that is small because its coefficients are (a constant input gain
//! 1e-10) is not:
//!
//! | e | S(e) |
//! | --- | --- |
//! | constant c, parameter p | \|c\|, \|p\| |
//! | state x | 1 + \|x\| (states are compared on a unit scale near zero) |
//! | c + Σ kᵢtᵢ | \|c\| + Σ \|kᵢ\|·S(tᵢ) |
//! | Π bᵢ^nᵢ | Π S(bᵢ)^nᵢ over nᵢ > 0, times Π \|bᵢ\|^nᵢ over nᵢ < 0 |
//! | sin, cos, tanh | 1 (their amplitude) |
//! | \|a\| | S(a) |
//! | atan2 | π |
//! | any other function, a^b | its own absolute value |
//!
//! S(e) ≥ |e| everywhere, with equality for a monomial in the parameters.

use crate::expr::{ExprId, Func, Graph, Node};
use std::collections::HashMap;

/// S(e) for each root (simplified), as expressions of the same graph.
pub fn magnitudes(gr: &mut Graph, roots: &[ExprId], states: &[String]) -> Vec<ExprId> {
    let mut memo: HashMap<ExprId, ExprId> = HashMap::new();
    let order = gr.reachable(roots);
    for e in order {
        let s = magnitude_of(gr, e, states, &memo);
        memo.insert(e, s);
    }
    roots
        .iter()
        .map(|r| {
            let s = memo[r];
            gr.simplify(s)
        })
        .collect()
}

/// S(e), given S of every child in `memo` (ascending ids are a topological order).
fn magnitude_of(
    gr: &mut Graph,
    e: ExprId,
    states: &[String],
    memo: &HashMap<ExprId, ExprId>,
) -> ExprId {
    let abs = |gr: &mut Graph, a: ExprId| gr.func(Func::Abs, a);
    match gr.node(e).clone() {
        Node::Const(c) => gr.constant(c.abs()),
        Node::Var(name) => {
            let a = abs(gr, e);
            if states.iter().any(|s| s.as_str() == &*name) {
                let one = gr.constant(1.0);
                gr.add(one, a)
            } else {
                a
            }
        }
        Node::Add(terms, c) => {
            let ts: Vec<(ExprId, f64)> = terms.iter().map(|&(t, k)| (memo[&t], k.abs())).collect();
            gr.sum(&ts, c.abs())
        }
        Node::Mul(factors) => {
            let fs: Vec<(ExprId, i32)> = factors
                .iter()
                .map(|&(b, n)| {
                    if n > 0 {
                        (memo[&b], n)
                    } else {
                        (abs(gr, b), n)
                    }
                })
                .collect();
            gr.product(&fs)
        }
        Node::Func(Func::Sin | Func::Cos | Func::Tanh, _) => gr.constant(1.0),
        Node::Func(Func::Abs, a) => memo[&a],
        Node::Atan2(..) => gr.constant(core::f64::consts::PI),
        Node::Func(..) | Node::Pow(..) => abs(gr, e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(gr: &Graph, e: ExprId, env: &[(&str, f64)]) -> f64 {
        gr.eval(e, &|n| env.iter().find(|(k, _)| *k == n).map(|(_, v)| *v))
            .unwrap()
    }

    #[test]
    fn magnitudes_bound_the_value_and_see_cancellation() {
        let mut gr = Graph::new();
        let states = vec!["x1".to_string(), "x2".to_string()];
        let known: Vec<String> = vec!["x1".into(), "x2".into(), "a".into()];
        let cases = [
            // (expression, env, expected S)
            (
                "a * x2.cos()",
                vec![("a", -2.0), ("x1", 0.0), ("x2", 1.0)],
                2.0,
            ),
            ("x1 - x2", vec![("a", 1.0), ("x1", 1.0), ("x2", 1.0)], 4.0),
            (
                "1e-10 + 0.0 * x1",
                vec![("a", 1.0), ("x1", 3.0), ("x2", 0.0)],
                1e-10,
            ),
            ("a / x1", vec![("a", 3.0), ("x1", -0.5), ("x2", 0.0)], 6.0),
            (
                "2.0 * a * x1 * x2",
                vec![("a", 0.5), ("x1", 1.0), ("x2", -3.0)],
                8.0,
            ),
        ];
        for (text, env, want) in cases {
            let e = gr.parse_str(text, &known).unwrap();
            let e = gr.simplify(e);
            let s = magnitudes(&mut gr, &[e], &states)[0];
            let (v, m) = (eval(&gr, e, &env), eval(&gr, s, &env));
            assert!(
                (m - want).abs() < 1e-12 * want,
                "{text}: S = {m}, want {want}"
            );
            assert!(m >= v.abs(), "{text}: S = {m} < |e| = {}", v.abs());
        }
    }
}

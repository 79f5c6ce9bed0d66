//! Golden tests of Rust emission (string compare of tokens) and op counts.

use mpc_codegen::expr::{EmitOptions, Graph};
use quote::{format_ident, quote};

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn emit(g: &Graph, roots: &[mpc_codegen::expr::ExprId]) -> mpc_codegen::expr::Emitted {
    let var = |n: &str| {
        let id = format_ident!("{}", n);
        quote!(#id)
    };
    g.emit_rust(
        roots,
        &EmitOptions {
            var: &var,
            temp_prefix: "__mpc_t",
        },
    )
}

#[test]
fn golden_single_expression() {
    let mut g = Graph::new();
    let e = g
        .parse_str("2.0 * x1 * (x1 * x1 + x2) + x1", &names(&["x1", "x2"]))
        .unwrap();
    let out = emit(&g, &[e]);
    assert!(out.lets.is_empty());
    assert_eq!(
        out.roots[0].to_string(),
        quote!(x1 * (T::lit(1.0_f64) + T::lit(2.0_f64) * (x1 * x1 + x2))).to_string()
    );
    assert_eq!(out.ops, 5);
    assert_eq!(g.count_ops(e), 5);
}

#[test]
fn golden_shared_subterms_are_bound_once() {
    let mut g = Graph::new();
    let k = names(&["x", "y"]);
    let a = g.parse_str("(x + y).sin() * x + 0.1", &k).unwrap();
    let b = g.parse_str("(x + y).sin().powi(3) - y", &k).unwrap();
    let out = emit(&g, &[a, b]);
    let lets: Vec<String> = out.lets.iter().map(|t| t.to_string()).collect();
    assert_eq!(
        lets,
        vec![quote!(let __mpc_t0 = (x + y).sin();).to_string()]
    );
    assert_eq!(
        out.roots[0].to_string(),
        quote!(__mpc_t0 * x + T::lit(0.1_f64)).to_string()
    );
    assert_eq!(
        out.roots[1].to_string(),
        quote!(__mpc_t0.powi(3) - y).to_string()
    );
    // sin, +, ×, + once; powi, − ; the tree form counts sin and + twice.
    assert_eq!(out.ops, 6);
    assert_eq!(g.count_ops_many(&[a, b]), 8);
}

#[test]
fn golden_negation_and_literals() {
    let mut g = Graph::new();
    let k = names(&["x", "y"]);
    let e = g.parse_str("-x - 3.0 * y", &k).unwrap();
    let out = emit(&g, &[e]);
    assert_eq!(
        out.roots[0].to_string(),
        quote!(-x - T::lit(3.0_f64) * y).to_string()
    );
    let e = g.parse_str("-3.0 * y - 1.0", &k).unwrap();
    let out = emit(&g, &[e]);
    assert_eq!(
        out.roots[0].to_string(),
        quote!(T::lit(-1.0_f64) - T::lit(3.0_f64) * y).to_string()
    );
    let e = g.parse_str("-(x * y) / 3.0", &k).unwrap();
    let out = emit(&g, &[e]);
    assert_eq!(
        out.roots[0].to_string(),
        quote!(T::lit(-0.3333333333333333_f64) * (x * y)).to_string()
    );
    assert_eq!(out.ops, 2);
    let e = g.parse_str("(-x).exp() / y", &k).unwrap();
    let out = emit(&g, &[e]);
    assert_eq!(out.roots[0].to_string(), quote!((-x).exp() / y).to_string());
}

#[test]
fn variable_tokens_from_the_caller() {
    let mut g = Graph::new();
    let k = names(&["x1", "x2"]);
    let e = g.parse_str("x1.sin() * x2", &k).unwrap();
    let var = |n: &str| {
        let i = proc_macro2::Literal::usize_unsuffixed(if n == "x1" { 0 } else { 1 });
        quote!(x[#i])
    };
    let out = g.emit_rust(
        &[e],
        &EmitOptions {
            var: &var,
            temp_prefix: "__mpc_t",
        },
    );
    assert_eq!(
        out.roots[0].to_string(),
        quote!(x[0].sin() * x[1]).to_string()
    );
}

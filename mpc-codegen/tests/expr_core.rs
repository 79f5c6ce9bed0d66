//! Core behaviour of the symbolic engine: parsing, canonical form, derivatives, evaluation.

use mpc_codegen::expr::{EvalError, Graph};

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// Parses Rust syntax over the variables x, y, z, x1, x2.
fn p(g: &mut Graph, s: &str) -> mpc_codegen::expr::ExprId {
    g.parse_str(s, &names(&["x", "y", "z", "x1", "x2", "u"]))
        .unwrap()
}

/// `input` simplifies to `expected` (both in Rust syntax), compared as nodes.
fn rule(input: &str, expected: &str) {
    let mut g = Graph::new();
    let a = p(&mut g, input);
    let a = g.simplify(a);
    let b = p(&mut g, expected);
    assert_eq!(a, b, "{input} → {} , expected {expected}", g.to_math(a));
}

#[test]
fn simplification_rules() {
    rule("x + 0.0", "x"); // add-0
    rule("x * 1.0", "x"); // mul-1
    rule("x * 0.0", "0.0"); // mul-0
    rule("x - x", "0.0"); // sub-self
    rule("x / x", "1.0"); // div-self
    rule("x * x.powi(-1)", "1.0"); // mul-inverse
    rule("x * x", "x.powi(2)"); // collect-powers
    rule("x * x.powi(2) / x", "x.powi(2)"); // powers-cancel
    rule("x + x", "2.0 * x"); // collect-terms
    rule("2.0 * x + 3.0 * x - x", "4.0 * x"); // collect-coefficients
    rule("y + x", "x + y"); // add-commutes
    rule("y * x", "x * y"); // mul-commutes
    rule("(x + y) + z", "x + (y + z)"); // add-associates
    rule("(x * y) * z", "x * (y * z)"); // mul-associates
    rule("2.0 * 3.0 + x", "x + 6.0"); // fold-constants
    rule("2.0 * (x + y)", "2.0 * x + 2.0 * y"); // distribute-number
    rule("(2.0 * x).powi(2)", "4.0 * x * x"); // power-of-scaled
    rule("(x * y).powi(3)", "x.powi(3) * y.powi(3)"); // power-of-product
    rule("x.powi(2).powi(3)", "x.powi(6)"); // power-of-power
    rule("-(-x)", "x"); // neg-neg
    rule("0.0.sin()", "0.0"); // fold-function
    rule("(-x).sin()", "-x.sin()"); // sin-odd
    rule("(-x).cos()", "x.cos()"); // cos-even
    rule("(y - x).cos()", "(x - y).cos()"); // cos-even-sum
    rule("(-x).abs()", "x.abs()"); // abs-even
    rule("x.exp().ln()", "x"); // ln-exp
    rule("x.sqrt() * x.sqrt()", "x"); // sqrt-square
    rule("x.powi(2).sqrt()", "x.abs()"); // sqrt-of-square
    rule("x.powf(2.0)", "x.powi(2)"); // powf-integer
    rule("x.powf(0.5)", "x.sqrt()"); // powf-half
    rule("x.powi(0)", "1.0"); // pow-0
    rule("x.sin().powi(2) + x.cos().powi(2)", "1.0"); // pythagoras
    rule(
        "3.0 * y * x.sin().powi(2) + 3.0 * y * x.cos().powi(2) + z",
        "3.0 * y + z",
    ); // pythagoras-scaled
    rule("PI", "3.141592653589793"); // consts
    rule("std::f64::consts::FRAC_PI_2 * 2.0", "PI"); // consts-path
}

#[test]
fn hash_consing_shares_equal_subterms() {
    let mut g = Graph::new();
    let a = p(&mut g, "(x + y).sin() * (y + x).sin()");
    let b = p(&mut g, "(x + y).sin().powi(2)");
    assert_eq!(a, b);
    let n = g.len();
    let _ = p(&mut g, "(x + y).sin()");
    assert_eq!(g.len(), n, "no new node for an existing subterm");
}

#[test]
fn derivatives() {
    let mut g = Graph::new();
    let cases = [
        ("x.powi(3)", "x", "3.0 * x.powi(2)"),
        ("x * y", "x", "y"),
        ("x.sin()", "x", "x.cos()"),
        ("x.cos()", "x", "-x.sin()"),
        ("x.exp()", "x", "x.exp()"),
        ("x.ln()", "x", "1.0 / x"),
        ("x.sqrt()", "x", "0.5 / x.sqrt()"),
        ("x.tan()", "x", "1.0 + x.tan().powi(2)"),
        ("x.tanh()", "x", "1.0 - x.tanh().powi(2)"),
        ("1.0 / x", "x", "-1.0 / x.powi(2)"),
        ("y.atan2(x)", "x", "-y / (x.powi(2) + y.powi(2))"),
        ("(x * y).sin()", "y", "x * (x * y).cos()"),
        ("x.powf(y)", "y", "x.powf(y) * x.ln()"),
        ("x.powf(2.5)", "x", "2.5 * x.powf(1.5)"),
        ("y.powi(2) + 3.0", "x", "0.0"),
    ];
    for (e, v, d) in cases {
        let e1 = p(&mut g, e);
        let got = g.diff(e1, v);
        let want = p(&mut g, d);
        let want = g.simplify(want);
        assert_eq!(got, want, "d/d{v} {e} = {}, expected {d}", g.to_math(got));
    }
}

#[test]
fn lie_derivative_of_the_seed_example() {
    // (2.162): x1' = x1^2 + x2, x2' = x1 + u, y = x1; (2.166) L_f h = x1^2 + x2.
    let mut g = Graph::new();
    let x = names(&["x1", "x2"]);
    let f = vec![p(&mut g, "x1 * x1 + x2"), p(&mut g, "x1")];
    let gv = vec![g.constant(0.0), g.constant(1.0)];
    let h = p(&mut g, "x1");
    let lf = g.lie_derivative(h, &f, &x);
    assert_eq!(lf, f[0]);
    let lf2 = g.lie_derivative(lf, &f, &x);
    assert_eq!(g.to_math(lf2), "2*x1*(x1^2 + x2) + x1");
    let lglf = g.lie_derivative(lf, &gv, &x);
    assert_eq!(g.is_constant(lglf), Some(1.0));
    // [f, g] = (∂g/∂x) f − (∂f/∂x) g = −(∂f/∂x)(0, 1) = (−1, 0).
    let br = g.lie_bracket(&f, &gv, &x);
    assert_eq!(
        br.iter().map(|&b| g.is_constant(b)).collect::<Vec<_>>(),
        [Some(-1.0), Some(0.0)]
    );
}

#[test]
fn jacobian_and_substitute_and_depends() {
    let mut g = Graph::new();
    let x = names(&["x", "y"]);
    let f = vec![p(&mut g, "x * y"), p(&mut g, "x.sin() + y")];
    let j = g.jacobian(&f, &x);
    let env = |n: &str| match n {
        "x" => Some(0.5),
        "y" => Some(2.0),
        _ => None,
    };
    let vals: Vec<Vec<f64>> = j
        .iter()
        .map(|r| r.iter().map(|&e| g.eval(e, &env).unwrap()).collect())
        .collect();
    assert_eq!(vals, vec![vec![2.0, 0.5], vec![0.5f64.cos(), 1.0]]);
    let two = g.constant(2.0);
    let s = g.substitute(f[0], "y", two);
    let want = p(&mut g, "2.0 * x");
    assert_eq!(s, want);
    assert!(g.depends_on(f[1], "y"));
    assert!(!g.depends_on(s, "y"));
}

#[test]
fn eval_errors_are_values() {
    let mut g = Graph::new();
    let e = p(&mut g, "x + y");
    let env = |n: &str| (n == "x").then_some(1.0);
    assert_eq!(g.eval(e, &env), Err(EvalError::UnknownVariable("y".into())));
    let e = p(&mut g, "x.ln()");
    let env = |_: &str| Some(-1.0);
    assert!(matches!(g.eval(e, &env), Err(EvalError::NonFinite { .. })));
}

#[test]
fn zero_test() {
    let mut g = Graph::new();
    for (e, z) in [
        ("x.sin().powi(2) + x.cos().powi(2) - 1.0", true),
        ("(x + y).powi(2) - x * x - 2.0 * x * y - y * y", true),
        ("(2.0 * x).sin() - 2.0 * x.sin() * x.cos()", true),
        ("x.exp() * y.exp() - (x + y).exp()", true),
        ("x - 1e-12", false),
        ("x.sin() - x", false),
        ("1e-300 * x", false),
        (
            "(x + y).powi(2) - x * x - 2.0 * x * y - 1.000001 * y * y",
            false,
        ),
    ] {
        let e1 = p(&mut g, e);
        assert_eq!(g.is_zero(e1), z, "{e}");
    }
}

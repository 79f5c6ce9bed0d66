//! The syn front end of the engine: what is accepted, and the errors for everything else.

use mpc_codegen::expr::Graph;

fn known() -> Vec<String> {
    ["x1", "x2", "theta", "u"]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

fn ok(s: &str, want: f64) {
    let mut g = Graph::new();
    let e = g
        .parse_str(s, &known())
        .unwrap_or_else(|e| panic!("{s}: {e}"));
    let env = |n: &str| match n {
        "x1" => Some(0.3),
        "x2" => Some(-1.7),
        "theta" => Some(2.0),
        "u" => Some(0.5),
        _ => None,
    };
    let got = g.eval(e, &env).unwrap();
    assert!(
        (got - want).abs() <= 1e-14 * want.abs().max(1.0),
        "{s}: {got} vs {want}"
    );
}

fn err(s: &str) -> String {
    let mut g = Graph::new();
    match g.parse_str(s, &known()) {
        Ok(e) => panic!("{s} parsed as {}", g.to_math(e)),
        Err(e) => e.to_string(),
    }
}

#[test]
fn accepted_syntax() {
    let (x1, x2, th, u) = (0.3f64, -1.7f64, 2.0f64, 0.5f64);
    ok("x1 * x1 + x2", x1 * x1 + x2);
    ok("-x1 - (x2 - 3)", -x1 - (x2 - 3.0));
    ok("2 * x1 / 4e-1", 2.0 * x1 / 0.4);
    ok("1_000.5_f64 * u", 1000.5 * u);
    ok(
        "theta.sin() * theta.cos().powi(3)",
        th.sin() * th.cos().powi(3),
    );
    ok(
        "x1.tan() + x1.exp() - theta.ln() + theta.sqrt() + x2.abs() + x1.tanh()",
        x1.tan() + x1.exp() - th.ln() + th.sqrt() + x2.abs() + x1.tanh(),
    );
    ok(
        "theta.powf(1.5) + theta.powf(x1) + x2.atan2(x1)",
        th.powf(1.5) + th.powf(x1) + x2.atan2(x1),
    );
    ok(
        "sin(theta) + f64::cos(theta) + atan2(x2, x1) + powi(x1, 2) + f64::powf(theta, u)",
        th.sin() + th.cos() + x2.atan2(x1) + x1.powi(2) + th.powf(u),
    );
    ok("x1.powi(-2)", x1.powi(-2));
    ok("PI * theta", std::f64::consts::PI * th);
    ok(
        "std::f64::consts::FRAC_PI_2 + core::f64::consts::E + f64::consts::TAU + consts::LN_2",
        std::f64::consts::FRAC_PI_2
            + std::f64::consts::E
            + std::f64::consts::TAU
            + std::f64::consts::LN_2,
    );
    ok("((x1))", x1);
}

#[test]
fn unknown_identifier_suggests_the_closest() {
    let m = err("x1 + x3");
    assert!(m.contains("unknown identifier `x3`"), "{m}");
    assert!(m.contains("did you mean `x1`?"), "{m}");
    assert!(m.contains("`x1`, `x2`, `theta`, `u`"), "{m}");
    let m = err("theta + thetta");
    assert!(m.contains("did you mean `theta`?"), "{m}");
    let m = err("zzzzz");
    assert!(!m.contains("did you mean"), "{m}");
}

#[test]
fn rejected_syntax_says_what_is_accepted() {
    let m = err("x1 ^ 2");
    assert!(m.contains("`^` is bitwise xor"), "{m}");
    assert!(m.contains("powi"), "{m}");
    assert!(err("x1 % 2").contains("operator `%` is not accepted"));
    assert!(err("x1.sinh()").contains("unknown function `sinh`"));
    assert!(err("x1.sine()").contains("did you mean `sin`?"));
    assert!(err("x1.powi(u)").contains("integer constant exponent"));
    assert!(err("x1.powi(0.5)").contains("integer constant exponent"));
    assert!(err("x1.sin(2)").contains("`sin` takes 0 arguments, found 1"));
    assert!(err("atan2(x1)").contains("`atan2` takes 2 arguments, found 1"));
    assert!(err("x1.atan2()").contains("`atan2` takes 1 argument, found 0"));
    assert!(err("\"x\"").contains("only number literals"));
    assert!(err("!x1").contains("only unary `-`"));
    assert!(err("x1 as f64").contains("a cast"));
    assert!(err("if x1 { 1.0 } else { 2.0 }").contains("an `if` expression"));
    assert!(err("x[0]").contains("an index expression"));
    assert!(err("std::f64::consts::PII").contains("did you mean `PI`?"));
    assert!(err("foo::bar").contains("paths are accepted only for `std::f64::consts::*`"));
    assert!(err("libm::sin(x1)").contains("unknown function `libm :: sin`"));
    assert!(err("x1.sin::<f64>()").contains("type arguments"));
    assert!(err("1e400").contains("too large"));
    // Every rejection lists the accepted forms or names the fix.
    for bad in [
        "x1 as f64",
        "x1.sinh()",
        "[x1]",
        "x1.powi(u)",
        "x1 ^ 2",
        "q",
    ] {
        let m = err(bad);
        assert!(
            m.contains("accepted")
                || m.contains("write")
                || m.contains("use")
                || m.contains("declared"),
            "{bad}: {m}"
        );
    }
}

/// The columns `[start, end)` the error of `s` is spanned on.
fn span_of(s: &str) -> (usize, usize) {
    let mut g = Graph::new();
    let e: syn::Expr = syn::parse_str(s).unwrap();
    let sp = g.parse(&e, &known()).unwrap_err().span();
    (sp.start().column, sp.end().column)
}

#[test]
fn errors_point_at_the_offending_token() {
    assert_eq!(span_of("x1 * x3.sin()"), (5, 7)); // `x3`
    assert_eq!(span_of("x1 * x2.sinh()"), (8, 12)); // `sinh`
    assert_eq!(span_of("x1 ^ 2"), (3, 4)); // `^`
    assert_eq!(span_of("x1.powi(u) + 1.0"), (8, 9)); // `u`
    assert_eq!(span_of("(x1 + \"a\") * 2.0"), (6, 9)); // `"a"`
    assert_eq!(span_of("x1 + std::f64::consts::PII"), (23, 26)); // `PII`
}

#[test]
fn plain_math_parser() {
    let mut g = Graph::new();
    let k: Vec<String> = ["x", "y"].iter().map(|s| s.to_string()).collect();
    let a = g
        .parse_math(
            "-x^2 + 2*x**3/y - (-2)^x + sqrt(y) + Abs(x) + log(y) + atan2(y, x)",
            Some(&k),
        )
        .unwrap();
    let env = |n: &str| match n {
        "x" => Some(1.5),
        "y" => Some(0.25),
        _ => None,
    };
    let (x, y) = (1.5f64, 0.25f64);
    let want =
        -(x * x) + 2.0 * x.powi(3) / y - (-2f64).powf(x) + y.sqrt() + x.abs() + y.ln() + y.atan2(x);
    // (-2)^1.5 is NaN in the reals: evaluation reports it instead of returning NaN.
    assert!(g.eval(a, &env).is_err(), "{want}");
    let b = g.parse_math("-x^2 + x^-1 * 3 - 2^-x", Some(&k)).unwrap();
    let got = g.eval(b, &env).unwrap();
    assert!((got - (-(x * x) + 3.0 / x - 2f64.powf(-x))).abs() < 1e-14);
    let e = g.parse_math("x + q", Some(&k)).unwrap_err();
    assert_eq!((e.pos, e.msg.as_str()), (4, "unknown identifier `q`"));
    assert!(g.parse_math("x +", Some(&k)).is_err());
    assert!(g.parse_math("x $ y", Some(&k)).is_err());
    assert!(g.parse_math("(x", Some(&k)).is_err());
    assert!(
        g.parse_math(&"(".repeat(10_000), None).is_err(),
        "deep nesting is an error, not a stack overflow"
    );
}

//! Golden tests of the plain-math (SymPy-readable) and LaTeX printers.

use mpc_codegen::expr::Graph;

fn k() -> Vec<String> {
    ["x", "y", "x1", "x2", "theta"]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

fn math(s: &str) -> String {
    let mut g = Graph::new();
    let e = g.parse_str(s, &k()).unwrap();
    g.to_math(e)
}

fn latex(s: &str) -> String {
    let mut g = Graph::new();
    let e = g.parse_str(s, &k()).unwrap();
    g.to_latex(e)
}

#[test]
fn plain_math() {
    assert_eq!(
        math("2.0 * x1 * (x1 * x1 + x2) + x1"),
        "2*x1*(x1^2 + x2) + x1"
    );
    assert_eq!(math("-(x * x)"), "-x^2");
    assert_eq!(math("(-x).powi(2)"), "x^2");
    assert_eq!(math("(-2.0_f64).powf(x)"), "(-2)^x");
    assert_eq!(math("x.powf(y + 1.0)"), "x^(y + 1)");
    assert_eq!(math("(x + y).powf(2.5)"), "(x + y)^2.5");
    assert_eq!(math("x / (y * y)"), "x/y^2");
    assert_eq!(math("1.0 / (x * y)"), "1/(x*y)");
    assert_eq!(math("3.0 / x"), "3/x");
    assert_eq!(math("x - 0.1"), "x - 0.1");
    assert_eq!(math("1e-20 * x"), "1e-20*x");
    assert_eq!(
        math("x.ln() + y.sqrt() + x.abs() + y.atan2(x)"),
        "abs(x) + atan2(y, x) + ln(x) + sqrt(y)"
    );
    assert_eq!(math("x.sin().powi(2) * y"), "y*sin(x)^2");
    assert_eq!(math("-x - y"), "-x - y");
    assert_eq!(math("y - x"), "-x + y");
}

#[test]
fn latex_forms() {
    assert_eq!(
        latex("x1 / 2.0 + x2.sin()"),
        "0.5 x_{1} + \\sin{\\left(x_{2}\\right)}"
    );
    assert_eq!(
        latex("theta.cos().powi(2)"),
        "\\cos^{2}{\\left(\\theta\\right)}"
    );
    assert_eq!(latex("x / (y * y)"), "\\frac{x}{y^{2}}");
    assert_eq!(
        latex("x.sqrt() * (x + y)"),
        "\\sqrt{x} \\left(x + y\\right)"
    );
    assert_eq!(latex("x.powf(y + 1.0)"), "x^{y + 1}");
    assert_eq!(latex("1e-20 * x"), "1 \\cdot 10^{-20} x");
    assert_eq!(latex("x.abs()"), "\\left|{x}\\right|");
}

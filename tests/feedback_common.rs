//! Shared helpers of the feedback tests: a small evaluator of the fixture's SymPy strings (an
//! independent reference: it shares no code with the compiler's symbolic engine), the fixture
//! loader, and an RK4 step.
#![allow(dead_code)]

use serde_json::Value;

/// The fixture file, read from the repository copy.
pub fn fixture() -> Value {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/feedback_linearization.json"
    ))
    .expect("fixture");
    serde_json::from_str(&text).expect("fixture JSON")
}

/// The system named `name`.
pub fn system<'a>(all: &'a Value, name: &str) -> &'a Value {
    all.as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == name)
        .unwrap_or_else(|| panic!("no system {name}"))
}

pub fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Evaluates a SymPy expression string (`+ - * / **`, parentheses, sin cos tan exp log sqrt).
pub fn eval(s: &str, env: &dyn Fn(&str) -> f64) -> f64 {
    let toks = lex(s);
    let mut p = P {
        t: &toks,
        i: 0,
        env,
    };
    let v = p.sum();
    assert_eq!(p.i, toks.len(), "trailing input in {s}");
    v
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Num(f64),
    Id(String),
    Op(char),
    Pow,
}

fn lex(s: &str) -> Vec<Tok> {
    let c: Vec<char> = s.chars().collect();
    let mut i = 0;
    let mut out = Vec::new();
    while i < c.len() {
        let ch = c[i];
        if ch.is_whitespace() {
            i += 1;
        } else if ch.is_ascii_digit() || ch == '.' {
            let st = i;
            while i < c.len()
                && (c[i].is_ascii_digit()
                    || c[i] == '.'
                    || c[i] == 'e'
                    || ((c[i] == '-' || c[i] == '+') && c[i - 1] == 'e'))
            {
                i += 1;
            }
            out.push(Tok::Num(
                c[st..i].iter().collect::<String>().parse().unwrap(),
            ));
        } else if ch.is_alphabetic() || ch == '_' {
            let st = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            out.push(Tok::Id(c[st..i].iter().collect()));
        } else if ch == '*' && i + 1 < c.len() && c[i + 1] == '*' {
            out.push(Tok::Pow);
            i += 2;
        } else {
            out.push(Tok::Op(ch));
            i += 1;
        }
    }
    out
}

struct P<'a> {
    t: &'a [Tok],
    i: usize,
    env: &'a dyn Fn(&str) -> f64,
}

impl P<'_> {
    fn peek(&self) -> Option<&Tok> {
        self.t.get(self.i)
    }
    fn sum(&mut self) -> f64 {
        let mut v = self.prod();
        while let Some(Tok::Op(c @ ('+' | '-'))) = self.peek().cloned() {
            self.i += 1;
            let r = self.prod();
            v = if c == '+' { v + r } else { v - r };
        }
        v
    }
    fn prod(&mut self) -> f64 {
        let mut v = self.unary();
        while let Some(Tok::Op(c @ ('*' | '/'))) = self.peek().cloned() {
            self.i += 1;
            let r = self.unary();
            v = if c == '*' { v * r } else { v / r };
        }
        v
    }
    fn unary(&mut self) -> f64 {
        if let Some(Tok::Op('-')) = self.peek() {
            self.i += 1;
            return -self.unary();
        }
        self.power()
    }
    fn power(&mut self) -> f64 {
        let b = self.atom();
        if let Some(Tok::Pow) = self.peek() {
            self.i += 1;
            let e = self.unary();
            return b.powf(e);
        }
        b
    }
    fn atom(&mut self) -> f64 {
        match self.peek().cloned() {
            Some(Tok::Num(v)) => {
                self.i += 1;
                v
            }
            Some(Tok::Op('(')) => {
                self.i += 1;
                let v = self.sum();
                assert_eq!(self.peek(), Some(&Tok::Op(')')));
                self.i += 1;
                v
            }
            Some(Tok::Id(name)) => {
                self.i += 1;
                if let Some(Tok::Op('(')) = self.peek() {
                    self.i += 1;
                    let a = self.sum();
                    assert_eq!(self.peek(), Some(&Tok::Op(')')));
                    self.i += 1;
                    match name.as_str() {
                        "sin" => a.sin(),
                        "cos" => a.cos(),
                        "tan" => a.tan(),
                        "exp" => a.exp(),
                        "log" => a.ln(),
                        "sqrt" => a.sqrt(),
                        other => panic!("function {other}"),
                    }
                } else {
                    (self.env)(&name)
                }
            }
            other => panic!("unexpected {other:?}"),
        }
    }
}

/// One classical Runge–Kutta step of ẋ = rhs(x).
pub fn rk4<const N: usize>(
    x: &nalgebra::SVector<f64, N>,
    dt: f64,
    rhs: &mut dyn FnMut(&nalgebra::SVector<f64, N>) -> nalgebra::SVector<f64, N>,
) -> nalgebra::SVector<f64, N> {
    let k1 = rhs(x);
    let k2 = rhs(&(x + k1 * (dt / 2.0)));
    let k3 = rhs(&(x + k2 * (dt / 2.0)));
    let k4 = rhs(&(x + k3 * dt));
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
}

#[test]
fn evaluator_reads_sympy() {
    let env = |n: &str| if n == "x" { 2.0 } else { 3.0 };
    assert_eq!(eval("x**2*y - -1", &env), 13.0);
    assert_eq!(eval("-x**2", &env), -4.0);
    assert!((eval("cos(x + y)/2", &env) - (5.0f64).cos() / 2.0).abs() < 1e-15);
}

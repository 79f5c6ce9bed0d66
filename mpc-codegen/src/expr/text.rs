//! A parser for the plain math syntax of [`Graph::to_math`], which also reads SymPy's `str`
//! output (`**` for powers, `log`, `Abs`). Used by tests (the SymPy references of the fixtures)
//! and by the CLI.

use super::{ExprId, Func, Graph};

/// A syntax error in plain math text, with the byte offset where it was found.
#[derive(Debug, Clone, PartialEq)]
pub struct MathError {
    /// Byte offset of the offending token.
    pub pos: usize,
    /// What was wrong.
    pub msg: String,
}

impl std::fmt::Display for MathError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "at byte {}: {}", self.pos, self.msg)
    }
}

impl std::error::Error for MathError {}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Num(f64),
    Ident(String),
    Op(char), // + - * / ^ ( ) , .
}

fn lex(s: &str) -> Result<Vec<(Tok, usize)>, MathError> {
    let b = s.as_bytes();
    let mut i = 0;
    let mut out = Vec::new();
    while i < b.len() {
        let c = b[i] as char;
        if c.is_ascii_whitespace() {
            i += 1;
        } else if c.is_ascii_digit() || (c == '.' && b.get(i + 1).is_some_and(u8::is_ascii_digit)) {
            let start = i;
            while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
                i += 1;
            }
            if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
                let mut j = i + 1;
                if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
                    j += 1;
                }
                if j < b.len() && b[j].is_ascii_digit() {
                    i = j;
                    while i < b.len() && b[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            let text = &s[start..i];
            let v: f64 = text.parse().map_err(|_| MathError {
                pos: start,
                msg: format!("bad number `{text}`"),
            })?;
            out.push((Tok::Num(v), start));
        } else if c.is_ascii_alphabetic() || c == '_' {
            let start = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            out.push((Tok::Ident(s[start..i].to_string()), start));
        } else if c == '*' && b.get(i + 1) == Some(&b'*') {
            out.push((Tok::Op('^'), i));
            i += 2;
        } else if "+-*/^(),.".contains(c) {
            out.push((Tok::Op(c), i));
            i += 1;
        } else {
            return Err(MathError {
                pos: i,
                msg: format!(
                    "unexpected character `{}`",
                    &s[i..].chars().next().unwrap_or(c)
                ),
            });
        }
    }
    Ok(out)
}

struct P<'a> {
    toks: Vec<(Tok, usize)>,
    i: usize,
    end: usize,
    known: Option<&'a [String]>,
}

impl P<'_> {
    fn peek(&self) -> Option<&Tok> {
        self.toks.get(self.i).map(|t| &t.0)
    }
    fn pos(&self) -> usize {
        self.toks.get(self.i).map_or(self.end, |t| t.1)
    }
    fn err<T>(&self, msg: impl Into<String>) -> Result<T, MathError> {
        Err(MathError {
            pos: self.pos(),
            msg: msg.into(),
        })
    }
    fn eat(&mut self, c: char) -> bool {
        if self.peek() == Some(&Tok::Op(c)) {
            self.i += 1;
            true
        } else {
            false
        }
    }
    fn expect(&mut self, c: char) -> Result<(), MathError> {
        if self.eat(c) {
            Ok(())
        } else {
            self.err(format!("expected `{c}`"))
        }
    }

    fn sum(&mut self, g: &mut Graph, depth: usize) -> Result<ExprId, MathError> {
        if depth > 200 {
            return self.err("expression nested too deeply");
        }
        let mut acc = self.product(g, depth)?;
        loop {
            if self.eat('+') {
                let r = self.product(g, depth)?;
                acc = g.add(acc, r);
            } else if self.eat('-') {
                let r = self.product(g, depth)?;
                acc = g.sub(acc, r);
            } else {
                return Ok(acc);
            }
        }
    }

    /// A chain `a*b/c*…` is built as one product, so that the result does not depend on how
    /// the chain associates (`-0.5*(x + 1)/x` is `-0.5·((x + 1)/x)`, not `(-0.5x - 0.5)/x`).
    fn product(&mut self, g: &mut Graph, depth: usize) -> Result<ExprId, MathError> {
        let first = self.unary(g, depth)?;
        let mut fs = vec![(first, 1)];
        loop {
            if self.eat('*') {
                fs.push((self.unary(g, depth)?, 1));
            } else if self.eat('/') {
                fs.push((self.unary(g, depth)?, -1));
            } else if fs.len() == 1 {
                return Ok(first);
            } else {
                return Ok(g.product(&fs));
            }
        }
    }

    /// Unary minus binds looser than `^`: `-x^2 = -(x^2)`.
    fn unary(&mut self, g: &mut Graph, depth: usize) -> Result<ExprId, MathError> {
        if depth > 200 {
            return self.err("expression nested too deeply");
        }
        if self.eat('-') {
            let a = self.unary(g, depth + 1)?;
            return Ok(g.neg(a));
        }
        if self.eat('+') {
            return self.unary(g, depth + 1);
        }
        self.power(g, depth)
    }

    /// `^` is right-associative and its exponent may carry a sign: `x^-2`.
    fn power(&mut self, g: &mut Graph, depth: usize) -> Result<ExprId, MathError> {
        let base = self.postfix(g, depth)?;
        if self.eat('^') {
            let e = self.unary(g, depth + 1)?;
            return Ok(g.powf(base, e));
        }
        Ok(base)
    }

    fn postfix(&mut self, g: &mut Graph, depth: usize) -> Result<ExprId, MathError> {
        let mut a = self.primary(g, depth)?;
        while self.eat('.') {
            let Some(Tok::Ident(m)) = self.peek().cloned() else {
                return self.err("expected a method name after `.`");
            };
            self.i += 1;
            self.expect('(')?;
            let mut args = vec![a];
            if !self.eat(')') {
                loop {
                    args.push(self.sum(g, depth + 1)?);
                    if self.eat(')') {
                        break;
                    }
                    self.expect(',')?;
                }
            }
            a = self.apply(g, &m, &args)?;
        }
        Ok(a)
    }

    fn apply(&mut self, g: &mut Graph, name: &str, args: &[ExprId]) -> Result<ExprId, MathError> {
        let arity = match name {
            "atan2" | "powi" | "powf" | "pow" => 2,
            _ => 1,
        };
        if args.len() != arity {
            return self.err(format!(
                "`{name}` takes {arity} argument(s), found {}",
                args.len()
            ));
        }
        let f = match name {
            "Abs" => Some(Func::Abs),
            _ => Func::from_name(name),
        };
        if let Some(f) = f {
            return Ok(g.func(f, args[0]));
        }
        match name {
            "atan2" => Ok(g.atan2(args[0], args[1])),
            "powi" | "powf" | "pow" => Ok(g.powf(args[0], args[1])),
            _ => self.err(format!("unknown function `{name}`")),
        }
    }

    fn primary(&mut self, g: &mut Graph, depth: usize) -> Result<ExprId, MathError> {
        match self.peek().cloned() {
            Some(Tok::Num(v)) => {
                self.i += 1;
                Ok(g.constant(v))
            }
            Some(Tok::Op('(')) => {
                self.i += 1;
                let e = self.sum(g, depth + 1)?;
                self.expect(')')?;
                Ok(e)
            }
            Some(Tok::Ident(name)) => {
                let at = self.pos();
                self.i += 1;
                if self.eat('(') {
                    let mut args = Vec::new();
                    if !self.eat(')') {
                        loop {
                            args.push(self.sum(g, depth + 1)?);
                            if self.eat(')') {
                                break;
                            }
                            self.expect(',')?;
                        }
                    }
                    return self.apply(g, &name, &args);
                }
                let is_known = self.known.is_none_or(|k| k.contains(&name));
                if is_known {
                    return Ok(g.var(&name));
                }
                match name.as_str() {
                    "pi" | "PI" => Ok(g.constant(std::f64::consts::PI)),
                    "E" => Ok(g.constant(std::f64::consts::E)),
                    _ => Err(MathError {
                        pos: at,
                        msg: format!("unknown identifier `{name}`"),
                    }),
                }
            }
            Some(t) => self.err(format!("unexpected `{t:?}`")),
            None => self.err("unexpected end of input"),
        }
    }
}

impl Graph {
    /// Parses plain math text (the syntax of [`Graph::to_math`], or SymPy's `str` with `**`).
    /// With `known = None` every identifier is a variable; otherwise only those listed, plus
    /// `pi` and `E`.
    pub fn parse_math(&mut self, s: &str, known: Option<&[String]>) -> Result<ExprId, MathError> {
        let toks = lex(s)?;
        let mut p = P {
            toks,
            i: 0,
            end: s.len(),
            known,
        };
        let e = p.sum(self, 0)?;
        if p.i != p.toks.len() {
            return p.err("unexpected token after the end of the expression");
        }
        Ok(e)
    }
}

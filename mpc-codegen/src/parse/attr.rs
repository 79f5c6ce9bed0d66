//! Generic parsing of macro attribute arguments: `key = value, key = value, …`.
//!
//! The values stay `syn::Expr` (so later stages can point at the user's tokens); typed accessors
//! turn them into identifier lists, expression lists and matrices, numbers and keywords, each
//! failing with an error spanned on the offending token that says what is accepted.

use super::ctxt::Ctxt;
use super::symbol::Symbol;
use proc_macro2::{Span, TokenStream};
use syn::parse::{Parse, ParseStream, Parser};
use syn::punctuated::Punctuated;
use syn::spanned::Spanned;
use syn::{Expr, Ident, Lit, Token};

/// One `key = value` argument.
#[derive(Clone)]
pub struct Arg {
    /// The keyword, with the user's span.
    pub key: Ident,
    /// The value, as written.
    pub value: Expr,
}

impl Parse for Arg {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let key: Ident = input.call(syn::ext::IdentExt::parse_any).map_err(|e| {
            syn::Error::new(e.span(), "expected an argument of the form `key = value`")
        })?;
        if !input.peek(Token![=]) {
            return Err(syn::Error::new(
                key.span(),
                format!("expected `=` after `{key}`: arguments have the form `key = value`"),
            ));
        }
        input.parse::<Token![=]>()?;
        let start = input.span();
        let value: Expr = input.parse()?;
        if let Some(depth) = too_deep(&value) {
            // syn's clone, drop and printing of the tree recurse on its depth: keep it away from
            // them (a compile error follows, the leak is bounded by the input).
            std::mem::forget(value);
            return Err(syn::Error::new(
                start,
                format!(
                    "the value of `{key}` is nested more than {MAX_EXPR_DEPTH} levels deep (at least {depth}; \
                     each term of a chain of `+ - * /` counts one level): that is the limit of an \
                     attribute value (up to {MAX_EXPR_DEPTH} terms per sum or product)"
                ),
            ));
        }
        Ok(Arg { key, value })
    }
}

/// Deepest syntax tree accepted as an attribute value. Rust's grammar nests chains, so
/// `a + b + … + z` of k terms is k levels deep: sums and products of up to this many terms.
/// syn clones, drops and prints its trees recursively; at this depth that stays within a
/// 2 MiB stack (rustc gives macros 8 MiB), where 4,000 levels do not.
pub const MAX_EXPR_DEPTH: usize = 1024;

/// Deepest nesting of brackets `( [ {` in an attribute, checked on the tokens before they are
/// parsed (the parser recurses into each group).
pub const MAX_GROUP_DEPTH: usize = 256;

/// `Some(depth)` when `e` is deeper than [`MAX_EXPR_DEPTH`]; walked without recursion.
fn too_deep(e: &Expr) -> Option<usize> {
    let mut stack: Vec<(&Expr, usize)> = vec![(e, 1)];
    while let Some((e, d)) = stack.pop() {
        if d > MAX_EXPR_DEPTH {
            return Some(d);
        }
        match e {
            Expr::Binary(b) => {
                stack.push((&b.left, d + 1));
                stack.push((&b.right, d + 1));
            }
            Expr::Unary(u) => stack.push((&u.expr, d + 1)),
            Expr::Paren(p) => stack.push((&p.expr, d + 1)),
            Expr::Group(g) => stack.push((&g.expr, d + 1)),
            Expr::MethodCall(m) => {
                stack.push((&m.receiver, d + 1));
                stack.extend(m.args.iter().map(|a| (a, d + 1)));
            }
            Expr::Call(c) => stack.extend(c.args.iter().map(|a| (a, d + 1))),
            Expr::Array(a) => stack.extend(a.elems.iter().map(|a| (a, d + 1))),
            Expr::Tuple(t) => stack.extend(t.elems.iter().map(|a| (a, d + 1))),
            _ => {}
        }
    }
    None
}

/// An error at the first bracket nested deeper than [`MAX_GROUP_DEPTH`]; walked without
/// recursion.
fn check_group_depth(tokens: &TokenStream) -> syn::Result<()> {
    let mut stack = vec![tokens.clone().into_iter()];
    while let Some(top) = stack.last_mut() {
        match top.next() {
            Some(proc_macro2::TokenTree::Group(g)) => {
                if stack.len() >= MAX_GROUP_DEPTH {
                    return Err(syn::Error::new(
                        g.span_open(),
                        format!(
                            "brackets are nested more than {MAX_GROUP_DEPTH} levels deep here: that is the limit \
                             of an attribute"
                        ),
                    ));
                }
                stack.push(g.stream().into_iter());
            }
            Some(_) => {}
            None => {
                stack.pop();
            }
        }
    }
    Ok(())
}

/// The arguments of one attribute, in the order written.
#[derive(Clone, Default)]
pub struct Args {
    /// Every argument as written.
    pub args: Vec<Arg>,
}

impl Args {
    /// Parses `key = value, …` (a trailing comma is allowed; an empty list is allowed).
    pub fn parse(tokens: TokenStream) -> syn::Result<Args> {
        check_group_depth(&tokens)?;
        let parser = Punctuated::<Arg, Token![,]>::parse_terminated;
        let list = parser.parse2(tokens)?;
        Ok(Args {
            args: list.into_iter().collect(),
        })
    }

    /// Reports, into `cx`, every key not in `allowed` (with a "did you mean" suggestion and the
    /// accepted list) and every key given twice.
    pub fn check_keys(&self, cx: &Ctxt, what: &str, allowed: &[Symbol]) {
        for (i, arg) in self.args.iter().enumerate() {
            let key = arg.key.to_string();
            if !allowed.iter().any(|s| s.0 == key) {
                let names: Vec<&str> = allowed.iter().map(|s| s.0).collect();
                let hint = match closest(&key, &names) {
                    Some(best) => format!("did you mean `{best}`? "),
                    None => String::new(),
                };
                cx.error_spanned_by(
                    &arg.key,
                    format!(
                        "unknown argument `{key}` of {what}: {hint}accepted arguments are {}",
                        quoted_list(&names)
                    ),
                );
            } else if self.args[..i].iter().any(|a| a.key == arg.key) {
                cx.error_spanned_by(&arg.key, format!("argument `{key}` is given twice"));
            }
        }
    }

    /// The argument named `key`, if given.
    pub fn get(&self, key: Symbol) -> Option<&Arg> {
        self.args.iter().find(|a| a.key == key)
    }

    /// The argument named `key`; if it is missing, an error at `span` into `cx`, saying `what`
    /// it is for.
    pub fn require(&self, cx: &Ctxt, span: Span, key: Symbol, what: &str) -> Option<&Arg> {
        let found = self.get(key);
        if found.is_none() {
            cx.error_at(span, format!("missing argument `{key} = …` ({what})"));
        }
        found
    }
}

/// `` `a`, `b` and `c` `` for messages.
pub fn quoted_list(names: &[&str]) -> String {
    let q: Vec<String> = names.iter().map(|n| format!("`{n}`")).collect();
    match q.len() {
        0 => String::new(),
        1 => q[0].clone(),
        n => format!("{} and {}", q[..n - 1].join(", "), q[n - 1]),
    }
}

/// Edit distance between two words: insertions, deletions, substitutions and transpositions of
/// adjacent characters each cost one (optimal string alignment).
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let w = b.len() + 1;
    let mut d = vec![0usize; (a.len() + 1) * w];
    for i in 0..=a.len() {
        d[i * w] = i;
    }
    for (j, cell) in d.iter_mut().enumerate().take(w) {
        *cell = j;
    }
    for i in 1..=a.len() {
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut best = (d[(i - 1) * w + j] + 1)
                .min(d[i * w + j - 1] + 1)
                .min(d[(i - 1) * w + j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                best = best.min(d[(i - 2) * w + j - 2] + 1);
            }
            d[i * w + j] = best;
        }
    }
    d[a.len() * w + b.len()]
}

/// The candidate closest to `word`, if it is close enough to be a plausible misspelling.
pub fn closest<'a>(word: &str, candidates: &[&'a str]) -> Option<&'a str> {
    let limit = (word.chars().count() / 3).max(1);
    candidates
        .iter()
        .map(|c| (edit_distance(word, c), *c))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// Strips parentheses and invisible groups around an expression.
pub fn unparen(mut e: &Expr) -> &Expr {
    loop {
        match e {
            Expr::Paren(p) => e = &p.expr,
            Expr::Group(g) => e = &g.expr,
            _ => return e,
        }
    }
}

/// The elements of an array expression `[a, b, …]`.
pub fn array_elems<'a>(e: &'a Expr, what: &str) -> syn::Result<Vec<&'a Expr>> {
    match unparen(e) {
        Expr::Array(a) => Ok(a.elems.iter().collect()),
        other => Err(syn::Error::new_spanned(
            other,
            format!("expected {what} as a list in brackets, e.g. `[a, b]`"),
        )),
    }
}

/// A list of names `["position", "velocity"]`: string literals, none empty, none repeated,
/// none with a control character (they are printed in docs and reports).
pub fn name_list(e: &Expr, what: &str) -> syn::Result<Vec<String>> {
    let mut out: Vec<String> = Vec::new();
    for el in array_elems(e, what)? {
        let name = match unparen(el) {
            Expr::Lit(syn::ExprLit {
                lit: syn::Lit::Str(s),
                ..
            }) => s.value(),
            other => {
                return Err(syn::Error::new_spanned(
                    other,
                    format!(
                        "expected a string literal in the list of {what}, e.g. `[\"position\", \"velocity\"]`"
                    ),
                ));
            }
        };
        let bad = if name.trim().is_empty() {
            Some("a name must not be empty".to_string())
        } else if name.chars().any(char::is_control) {
            Some("a name must not contain control characters (tabs, newlines)".to_string())
        } else if out.contains(&name) {
            Some(format!("`{name}` is named twice in {what}"))
        } else {
            None
        };
        if let Some(msg) = bad {
            return Err(syn::Error::new_spanned(el, msg));
        }
        out.push(name);
    }
    Ok(out)
}

/// A list of identifiers `[x1, x2]`, each a plain identifier, none repeated.
pub fn ident_list(e: &Expr, what: &str) -> syn::Result<Vec<Ident>> {
    let mut out: Vec<Ident> = Vec::new();
    for el in array_elems(e, what)? {
        let id = match unparen(el) {
            Expr::Path(p) if p.qself.is_none() && p.path.get_ident().is_some() => p
                .path
                .get_ident()
                .cloned()
                .unwrap_or_else(|| Ident::new("_", el.span())),
            other => {
                return Err(syn::Error::new_spanned(
                    other,
                    format!("expected an identifier in the list of {what}, e.g. `[x1, x2]`"),
                ));
            }
        };
        if out.contains(&id) {
            return Err(syn::Error::new_spanned(
                &id,
                format!("`{id}` appears twice in the list of {what}"),
            ));
        }
        out.push(id);
    }
    Ok(out)
}

/// A list of expressions `[e1, e2]`.
pub fn expr_list<'a>(e: &'a Expr, what: &str) -> syn::Result<Vec<&'a Expr>> {
    array_elems(e, what)
}

/// A matrix of expressions `[[a, b], [c, d]]`, all rows of equal length. A flat list `[a, b]`
/// is accepted as a single column when `flat_is_column`, else as a single row.
pub fn expr_matrix<'a>(
    e: &'a Expr,
    what: &str,
    flat_is_column: bool,
) -> syn::Result<Vec<Vec<&'a Expr>>> {
    let rows = array_elems(e, what)?;
    let nested = rows.iter().any(|r| matches!(unparen(r), Expr::Array(_)));
    if !nested {
        return Ok(if flat_is_column {
            rows.into_iter().map(|r| vec![r]).collect()
        } else {
            vec![rows]
        });
    }
    let mut out = Vec::with_capacity(rows.len());
    for r in rows {
        out.push(array_elems(r, &format!("a row of {what}"))?);
    }
    if let Some(first) = out.first() {
        let n = first.len();
        for (i, row) in out.iter().enumerate() {
            if row.len() != n {
                let bad = array_elems(unparen(e), what)?[i];
                return Err(syn::Error::new_spanned(
                    bad,
                    format!(
                        "row {} of {what} has {} entries, but row 1 has {n}: every row needs the same length",
                        i + 1,
                        row.len()
                    ),
                ));
            }
        }
    }
    Ok(out)
}

/// What [`number`] accepts, for error messages.
pub const NUMBER_ACCEPTED: &str = "a constant expression: number literals, `+ - * /`, parentheses, \
the functions of the model's expressions (`.sqrt()`, `.sin()`, `.powf(e)`, `.powi(n)`, `atan2(y, x)`, \
…) and the constants `PI`, `E`, `FRAC_PI_2`, … of `std::f64::consts`";

/// A numeric constant: any constant expression the model's expressions accept (literals,
/// `+ - * /`, the functions `sqrt`, `sin`, `powf`, …, and `PI`, `FRAC_PI_2`, … of
/// `std::f64::consts`), folded at compile time. A non-finite value (`1.0 / 0.0`,
/// `(-1.0).sqrt()`) is an error spanned on the offending subexpression.
pub fn number(e: &Expr) -> syn::Result<f64> {
    if let Expr::Lit(l) = unparen(e)
        && !matches!(l.lit, Lit::Float(_) | Lit::Int(_))
    {
        return Err(syn::Error::new_spanned(
            &l.lit,
            format!("expected a number, e.g. `1.0`, `-2`, `1e-3`, or {NUMBER_ACCEPTED}"),
        ));
    }
    let mut g = crate::expr::Graph::new();
    let id = g.parse(e, &[])?;
    match g.constant_value(id) {
        Some(v) if v.is_finite() => Ok(v),
        _ => Err(syn::Error::new_spanned(
            e,
            format!("expected a number; accepted: {NUMBER_ACCEPTED}"),
        )),
    }
}

/// A list of numbers `[1.0, -2.0]`.
pub fn number_list(e: &Expr, what: &str) -> syn::Result<Vec<f64>> {
    array_elems(e, what)?.into_iter().map(number).collect()
}

/// A list of bounds: numbers, where `f64::INFINITY` / `INFINITY` (and their negations, or
/// `f64::NEG_INFINITY`) mean "no bound on this side" and are stored as ±[`NO_BOUND`] (1e30),
/// the runtime's convention.
///
/// [`NO_BOUND`]: mpc_runtime::qp::NO_BOUND
pub fn bound_list(e: &Expr, what: &str) -> syn::Result<Vec<f64>> {
    array_elems(e, what)?.into_iter().map(bound).collect()
}

/// One bound entry (see [`bound_list`]).
fn bound(e: &Expr) -> syn::Result<f64> {
    fn infinite(e: &Expr) -> Option<f64> {
        match unparen(e) {
            Expr::Unary(u) if matches!(u.op, syn::UnOp::Neg(_)) => infinite(&u.expr).map(|v| -v),
            Expr::Path(p) => {
                let segs: Vec<String> = p
                    .path
                    .segments
                    .iter()
                    .map(|s| s.ident.to_string())
                    .collect();
                match segs.iter().map(String::as_str).collect::<Vec<_>>()[..] {
                    ["f64", "INFINITY"] | ["INFINITY"] => Some(mpc_runtime::qp::NO_BOUND),
                    ["f64", "NEG_INFINITY"] | ["NEG_INFINITY"] => Some(-mpc_runtime::qp::NO_BOUND),
                    _ => None,
                }
            }
            _ => None,
        }
    }
    match infinite(e) {
        Some(v) => Ok(v),
        None => number(e),
    }
}

/// A dense numeric matrix, row-major, with its dimensions.
#[derive(Clone, Debug, PartialEq)]
pub struct Matrix {
    /// Number of rows.
    pub rows: usize,
    /// Number of columns.
    pub cols: usize,
    /// Entries, row-major.
    pub data: Vec<f64>,
}

impl Matrix {
    /// Entry at row `i`, column `j`.
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.cols + j]
    }
}

/// A numeric matrix: `[[1.0, 0.1], [0.0, 1.0]]`, `diag(1.0, 0.5)`, or (when `flat_is_column`)
/// a flat list `[0.0, 1.0]` read as a column, else as a row.
pub fn number_matrix(e: &Expr, what: &str, flat_is_column: bool) -> syn::Result<Matrix> {
    if let Expr::Call(call) = unparen(e) {
        if let Expr::Path(p) = unparen(&call.func)
            && p.path.is_ident("diag")
        {
            let d: Vec<f64> = call.args.iter().map(number).collect::<syn::Result<_>>()?;
            let n = d.len();
            if n == 0 {
                return Err(syn::Error::new_spanned(
                    call,
                    "`diag()` needs at least one entry",
                ));
            }
            let mut data = vec![0.0; n * n];
            for (i, v) in d.iter().enumerate() {
                data[i * n + i] = *v;
            }
            return Ok(Matrix {
                rows: n,
                cols: n,
                data,
            });
        }
        return Err(syn::Error::new_spanned(
            &call.func,
            format!("expected {what} as `[[…], […]]` or `diag(…)`"),
        ));
    }
    let m = expr_matrix(e, what, flat_is_column)?;
    let rows = m.len();
    let cols = m.first().map_or(0, |r| r.len());
    let mut data = Vec::with_capacity(rows * cols);
    for row in m {
        for v in row {
            data.push(number(v)?);
        }
    }
    Ok(Matrix { rows, cols, data })
}

/// A non-negative integer literal.
pub fn usize_lit(e: &Expr, what: &str) -> syn::Result<usize> {
    match unparen(e) {
        Expr::Lit(l) => {
            if let Lit::Int(i) = &l.lit {
                return i.base10_parse::<usize>();
            }
            Err(syn::Error::new_spanned(
                l,
                format!("expected {what} as a whole number, e.g. `20`"),
            ))
        }
        other => Err(syn::Error::new_spanned(
            other,
            format!("expected {what} as a whole number, e.g. `20`"),
        )),
    }
}

/// One keyword out of `allowed` (e.g. `terminal = riccati`).
pub fn keyword(e: &Expr, what: &str, allowed: &[&str]) -> syn::Result<Ident> {
    if let Expr::Path(p) = unparen(e)
        && let Some(id) = p.path.get_ident()
    {
        let s = id.to_string();
        if allowed.contains(&s.as_str()) {
            return Ok(id.clone());
        }
        let hint = closest(&s, allowed)
            .map(|b| format!("did you mean `{b}`? "))
            .unwrap_or_default();
        return Err(syn::Error::new_spanned(
            id,
            format!(
                "unknown {what} `{s}`: {hint}accepted are {}",
                quoted_list(allowed)
            ),
        ));
    }
    Err(syn::Error::new_spanned(
        e,
        format!("expected {what}: one of {}", quoted_list(allowed)),
    ))
}

/// A boolean literal `true` / `false`.
pub fn bool_lit(e: &Expr, what: &str) -> syn::Result<bool> {
    if let Expr::Lit(l) = unparen(e)
        && let Lit::Bool(b) = &l.lit
    {
        return Ok(b.value);
    }
    Err(syn::Error::new_spanned(
        e,
        format!("expected {what} as `true` or `false`"),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::symbol;
    use quote::quote;

    #[test]
    fn bounds_accept_infinity_as_no_bound() {
        let e: Expr = syn::parse2(quote!([
            f64::INFINITY,
            -f64::INFINITY,
            f64::NEG_INFINITY,
            -INFINITY,
            2.5
        ]))
        .unwrap();
        assert_eq!(
            bound_list(&e, "bounds").unwrap(),
            vec![1e30, -1e30, -1e30, -1e30, 2.5]
        );
        let e: Expr = syn::parse2(quote!([f64::MAX * 10.0])).unwrap();
        assert!(
            bound_list(&e, "bounds").is_err(),
            "an overflow is not a way to say no bound"
        );
        let e: Expr = syn::parse2(quote!([f64::INFINITY])).unwrap();
        assert!(
            number_list(&e, "refs").is_err(),
            "a reference cannot be infinite"
        );
    }

    fn expr(ts: TokenStream) -> Expr {
        syn::parse2(ts).unwrap()
    }

    #[test]
    fn parses_args_and_reports_unknown_keys_with_suggestion() {
        let args = Args::parse(quote!(state = [x1, x2], inptu = [u], state = [y],)).unwrap();
        assert_eq!(args.args.len(), 3);
        let cx = Ctxt::new();
        args.check_keys(&cx, "`control_affine`", &[symbol::STATE, symbol::INPUT]);
        let msgs: Vec<String> = cx
            .check()
            .unwrap_err()
            .into_iter()
            .map(|e| e.to_string())
            .collect();
        assert_eq!(msgs.len(), 2);
        assert!(msgs[0].contains("did you mean `input`?"), "{}", msgs[0]);
        assert!(msgs[1].contains("given twice"), "{}", msgs[1]);
    }

    #[test]
    fn missing_equals_is_explained() {
        let err = Args::parse(quote!(state[x1])).err().unwrap();
        assert!(err.to_string().contains("expected `=` after `state`"));
    }

    #[test]
    fn numbers_lists_and_matrices() {
        assert_eq!(number(&expr(quote!(-1.5e-1))).unwrap(), -0.15);
        assert_eq!(number(&expr(quote!(1.0 / 4))).unwrap(), 0.25);
        assert!(number(&expr(quote!(x))).is_err());
        assert!(number(&expr(quote!(1.0 / 0.0))).is_err());
        // Constant expressions with the functions of the model (issue 11, item 23).
        let v = number(&expr(quote!(
            2.0_f64.sqrt() * FRAC_PI_2 + 2.0.powf(0.5) + PI.sin()
        )))
        .unwrap();
        let want = 2.0_f64.sqrt() * std::f64::consts::FRAC_PI_2
            + 2.0_f64.powf(0.5)
            + std::f64::consts::PI.sin();
        assert_eq!(v, want);
        assert_eq!(
            number(&expr(quote!(std::f64::consts::E.ln()))).unwrap(),
            1.0
        );
        assert_eq!(
            number(&expr(quote!(atan2(1.0, 1.0)))).unwrap(),
            std::f64::consts::FRAC_PI_4
        );
        let err = number(&expr(quote!((-1.0).sqrt())))
            .unwrap_err()
            .to_string();
        assert!(err.contains("not finite") && err.contains("sqrt"), "{err}");
        let err = number(&expr(quote!(x))).unwrap_err().to_string();
        assert!(err.contains("unknown identifier `x`"), "{err}");
        assert!(
            number(&expr(quote!("1.0")))
                .unwrap_err()
                .to_string()
                .contains("expected a number")
        );
        let m = number_matrix(&expr(quote!([[1.0, 0.1], [0.0, 1.0]])), "A", false).unwrap();
        assert_eq!((m.rows, m.cols, m.at(0, 1)), (2, 2, 0.1));
        let d = number_matrix(&expr(quote!(diag(1.0, 0.5))), "Q", false).unwrap();
        assert_eq!(d.data, vec![1.0, 0.0, 0.0, 0.5]);
        let c = number_matrix(&expr(quote!([0.005, 0.1])), "B", true).unwrap();
        assert_eq!((c.rows, c.cols), (2, 1));
        let err = number_matrix(&expr(quote!([[1.0, 2.0], [3.0]])), "A", false).unwrap_err();
        assert!(
            err.to_string().contains("row 2 of A has 1 entries"),
            "{err}"
        );
    }

    #[test]
    fn idents_and_keywords() {
        let ids = ident_list(&expr(quote!([x1, x2])), "states").unwrap();
        assert_eq!(ids.len(), 2);
        assert!(ident_list(&expr(quote!([x1, x1])), "states").is_err());
        assert!(ident_list(&expr(quote!([x1 + 1])), "states").is_err());
        let err =
            keyword(&expr(quote!(ricati)), "terminal cost", &["riccati", "none"]).unwrap_err();
        assert!(err.to_string().contains("did you mean `riccati`?"), "{err}");
        assert_eq!(closest("horizn", &["horizon", "q"]), Some("horizon"));
        assert_eq!(closest("zzz", &["horizon", "q"]), None);
    }
}

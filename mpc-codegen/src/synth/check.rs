//! Validation of a `#[linear_mpc]` declaration beyond its own shapes: what a model with
//! struct-field parameters (whose QP is built at run time, [`crate::emit::mpc`]'s parametric
//! controller) supports. Errors go to the [`Ctxt`], spanned on the user's tokens, so that
//! every unsupported option is reported in one build (as thiserror's `valid.rs`).

use crate::parse::ctxt::Ctxt;
use crate::parse::mpc::{MpcDecl, Spanned, Terminal};
use proc_macro2::{Ident, TokenStream};

/// Checks the shapes of a linearised model given as code (n×n and n×m entries).
/// Returns (n, m).
pub fn parametric_sizes(
    cx: &Ctxt,
    decl: &MpcDecl,
    a_c: &[Vec<TokenStream>],
    b_c: &[Vec<TokenStream>],
) -> Option<(usize, usize)> {
    let n = a_c.len();
    let m = b_c.first().map_or(0, |r| r.len());
    if n == 0 || m == 0 || a_c.iter().any(|r| r.len() != n) || b_c.len() != n {
        cx.error_at(
            decl.span,
            "the linearised model has inconsistent sizes (compiler bug)",
        );
        return None;
    }
    Some((n, m))
}

/// Reports every option of `decl` that a parametric controller does not support, each on its
/// tokens (or on the attribute when it has none).
pub fn parametric_options(cx: &Ctxt, decl: &MpcDecl, params: &[Ident]) {
    let e = |v: &Option<Spanned<Vec<f64>>>| v.as_ref().map(|s| s.expr.clone());
    let soft = decl.soft.as_ref().map(|s| s.expr.clone());
    let equality = (decl.terminal == Terminal::Equality)
        .then(|| decl.terminal_expr.clone())
        .flatten();
    let unsupported: Vec<(&str, bool, Option<syn::Expr>)> = vec![
        (
            "references (`x_ref`, `u_ref`, `y_ref`, `tracking`)",
            decl.tracking || decl.x_ref.is_some() || decl.u_ref.is_some() || decl.y_ref.is_some(),
            e(&decl.x_ref).or(e(&decl.u_ref)).or(e(&decl.y_ref)),
        ),
        (
            "`offset_free`",
            decl.offset_free.is_some(),
            decl.offset_free.clone(),
        ),
        ("soft constraints", decl.soft.is_some(), soft),
        (
            "`prestabilize`",
            decl.prestabilize.is_some(),
            decl.prestabilize.clone(),
        ),
        (
            "rate bounds",
            decl.du_min.is_some() || decl.du_max.is_some(),
            e(&decl.du_min).or(e(&decl.du_max)),
        ),
        (
            "`terminal = equality`",
            decl.terminal == Terminal::Equality,
            equality,
        ),
        (
            "the Kalman filter (`observer`, `process_noise`, `measurement_noise`)",
            decl.kalman.is_some(),
            decl.kalman.as_ref().map(|k| k.at.clone()),
        ),
        (
            "a box of states for pruning rows (`x0_min`, `x0_max`: the proof needs the \
             compile-time tables)",
            decl.x0_min.is_some() || decl.x0_max.is_some(),
            e(&decl.x0_min).or(e(&decl.x0_max)),
        ),
        (
            "`self_check` (its tables are only known at run time)",
            decl.self_check,
            None,
        ),
    ];
    for (what, used, at) in unsupported {
        if used {
            let p = params.first().map(|p| p.to_string()).unwrap_or_default();
            let msg = format!(
                "{what}: not supported yet on a model with struct-field parameters (`{p}`, …), whose QP is built at run time; supported there: input, state and output bounds with `terminal = riccati | none` or `p = [[…]]`"
            );
            match at {
                Some(x) => cx.error_spanned_by(x, msg),
                None => cx.error_at(decl.span, msg),
            }
        }
    }
}

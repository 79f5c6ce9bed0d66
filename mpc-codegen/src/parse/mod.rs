//! Stage 1, parse: macro attribute tokens → declaration AST, keeping the user's tokens so that
//! every later error can point at them.

pub mod attr;
pub mod capi;
pub mod ctxt;
pub mod model;
pub mod mpc;
pub mod nonlinear_mpc;
pub mod normal_form_mpc;
pub mod symbol;

/// A value read from a declaration together with the user's tokens it came from (for error
/// spans), used by every front-end (`control_affine`, `linear_mpc`, `normal_form_mpc`).
#[derive(Clone)]
pub struct Spanned<T> {
    /// The value.
    pub value: T,
    /// The user's tokens.
    pub expr: syn::Expr,
}

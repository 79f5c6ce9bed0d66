//! Procedural macros of the `mpc` controller compiler: thin shells over `mpc_codegen::expand`.
//! Use them through the `mpc` crate, which re-exports them.

use proc_macro::TokenStream;

/// Compiles a control-affine system ẋ = f(x) + g(x)u, y = h(x) (or a manipulator in mechanical
/// form M(q)q̈ + C(q, q̇)q̇ + g(q) = τ) declared on a struct into its feedback-linearising law.
/// See the `mpc` crate documentation.
#[proc_macro_attribute]
pub fn control_affine(attr: TokenStream, item: TokenStream) -> TokenStream {
    mpc_codegen::expand::control_affine(attr.into(), item.into()).into()
}

/// Compiles a linear MPC declared on a struct: condensed QP data as constants and a
/// receding-horizon controller `<Struct>Mpc` (see the `mpc` crate docs).
#[proc_macro_attribute]
pub fn linear_mpc(attr: TokenStream, item: TokenStream) -> TokenStream {
    mpc_codegen::expand::linear_mpc(attr.into(), item.into()).into()
}

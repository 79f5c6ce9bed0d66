//! Procedural macros of the `mpc` controller compiler: thin shells over `mpc_codegen::expand`.

use proc_macro::TokenStream;

/// Compiles a linear MPC declared on a struct: condensed QP data as constants and a
/// receding-horizon controller `<Struct>Mpc` (see the `mpc` crate docs).
#[proc_macro_attribute]
pub fn linear_mpc(attr: TokenStream, item: TokenStream) -> TokenStream {
    mpc_codegen::expand::linear_mpc(attr.into(), item.into()).into()
}

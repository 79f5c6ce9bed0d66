//! Stage 4, emit: quote tokens for the generated API, the stub emitted after an error, and the
//! reports of what was derived.

pub mod capi;
pub mod fallback;
mod integral;
mod jet;
pub mod model;
pub mod mpc;
pub mod nonlinear_mpc;
pub mod normal_form_mpc;
#[cfg(feature = "cli")]
pub mod report;
pub mod runtime_data;

use proc_macro2::TokenStream;
use quote::quote;

/// The emitted impls of one macro in an anonymous const, with the runtime's path aliased
/// (serde_derive's habit): `const _: () = { use ::mpc::__private as __mpc; … };`, so they write
/// `__mpc::controller::…` for `::mpc::__private::controller::…`. Impls are not scoped (the
/// methods, trait impls and their docs are the type's wherever they are written) and an
/// anonymous const is exempt from `non_local_definitions`; the alias is not visible outside
/// the block. What users name — the structs, their fields' types, type aliases, the `pub
/// const` tables — stays outside, with full paths. (No hygiene is needed for the alias: the
/// block holds emitted items only, and `__mpc` is a prefix reserved to the macros.)
pub(crate) fn private_impls(impls: TokenStream) -> TokenStream {
    if impls.is_empty() {
        return impls;
    }
    quote! {
        const _: () = {
            use ::mpc::__private as __mpc;
            #impls
        };
    }
}
